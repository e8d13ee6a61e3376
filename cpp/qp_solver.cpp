#include "qp_solver.hpp"

#include <chrono>
#include <cmath>
#include <limits>

#include <Eigen/LU>

namespace hybrid_grasp {

namespace {

// ProxSuite's own infinity is sqrt(DBL_MAX); the reference's smaller one keeps the scaling sane.
constexpr double kInfinity = 1e20;
// A multiplier counts as non-zero above this; a wrong sign below this relative size is round-off.
constexpr double kActiveTol = 1e-9;

std::string status_name(proxsuite::proxqp::QPSolverOutput status) {
  using proxsuite::proxqp::QPSolverOutput;
  switch (status) {
    case QPSolverOutput::PROXQP_SOLVED: return "PROXQP_SOLVED";
    case QPSolverOutput::PROXQP_MAX_ITER_REACHED: return "PROXQP_MAX_ITER_REACHED";
    case QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE: return "PROXQP_PRIMAL_INFEASIBLE";
    case QPSolverOutput::PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE:
      return "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE";
    case QPSolverOutput::PROXQP_DUAL_INFEASIBLE: return "PROXQP_DUAL_INFEASIBLE";
    case QPSolverOutput::PROXQP_NOT_RUN: return "PROXQP_NOT_RUN";
  }
  return "UNKNOWN";
}

}  // namespace

bool kkt_point(const Matrix & H, const Vector & g, const Matrix & C, const Vector & l,
               const Eigen::Array<bool, Eigen::Dynamic, 1> & active, Vector & x) {
  const Eigen::Index n = H.rows();
  const Eigen::Index m = active.count();
  if (m == 0 || m > n) return false;
  Matrix K = Matrix::Zero(n + m, n + m);
  Vector rhs(n + m);
  K.topLeftCorner(n, n) = H;
  rhs.head(n) = -g;
  for (Eigen::Index i = 0, k = 0; i < active.size(); ++i) {
    if (!active(i)) continue;
    K.block(n + k, 0, 1, n) = C.row(i);
    K.block(0, n + k, n, 1) = C.row(i).transpose();
    rhs(n + k) = l(i);
    ++k;
  }
  const Eigen::PartialPivLU<Matrix> lu(K);
  // LAPACK's dgesv (the reference) reports an exactly zero pivot as singular
  if ((lu.matrixLU().diagonal().array() == 0.0).any()) return false;
  const Vector solution = lu.solve(rhs);
  const Vector z = solution.tail(m);
  const double tolerance = kActiveTol * std::max(1.0, z.cwiseAbs().maxCoeff());
  if ((z.array() > tolerance).any()) return false;  // a lower bound's multiplier is <= 0
  x = solution.head(n);
  return true;
}

double violation(const Vector & x, const Matrix & C, const Vector & l) {
  if (!std::isfinite(x.dot(x))) return std::numeric_limits<double>::quiet_NaN();
  if (C.size() == 0) return 0.0;
  const Vector slack = l - C * x;
  if (slack.hasNaN()) return std::numeric_limits<double>::quiet_NaN();
  return std::max(0.0, slack.maxCoeff());
}

QPSolver::QPSolver(int n, int n_in, double eps_abs, int max_iter, int max_iter_in,
                   double feasibility_tol)
: n_(n),
  n_in_(n_in),
  feasibility_tol_(feasibility_tol),
  qp_(std::make_unique<proxsuite::proxqp::dense::QP<double>>(n, 0, n_in)),
  no_upper_(Vector::Constant(n_in, kInfinity)) {
  auto & s = qp_->settings;
  s.eps_abs = eps_abs;
  s.eps_rel = 0.0;
  s.max_iter = max_iter;
  s.max_iter_in = max_iter_in;
  s.verbose = false;
}

QPResult QPSolver::solve(const Matrix & H, const Vector & g, const Matrix & C, const Vector & l) {
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  if (ready_ && has_active_) {  // the previous active set, if still optimal
    Vector x;
    if (kkt_point(H, g, C, l, active_, x)) {
      const double v = violation(x, C, l);
      if (v <= feasibility_tol_) {
        QPResult r;
        r.x = x;
        r.found = true;
        r.status = "ACTIVE_SET";
        r.constraint_violation = v;
        r.warm = r.exact = true;
        r.solve_time = elapsed();
        return r;
      }
    }
  }
  QPResult result = run(H, g, C, l, ready_);
  if (!result.found && result.warm) result = run(H, g, C, l, false);
  ready_ = result.found;
  result.solve_time = elapsed();
  return result;
}

QPResult QPSolver::run(const Matrix & H, const Vector & g, const Matrix & C, const Vector & l,
                       bool warm) {
  using proxsuite::nullopt;
  using proxsuite::proxqp::InitialGuessStatus;
  auto & qp = *qp_;
  if (warm) {
    qp.settings.initial_guess = InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
    qp.update(H, g, nullopt, nullopt, C, l, no_upper_);
  } else {
    qp.settings.initial_guess = InitialGuessStatus::EQUALITY_CONSTRAINED_INITIAL_GUESS;
    qp.init(H, g, nullopt, nullopt, C, l, no_upper_);
  }
  qp.solve();
  QPResult r;
  r.x = qp.results.x;
  r.status = status_name(qp.results.info.status);
  r.iterations = static_cast<int>(qp.results.info.iter);
  r.warm = warm;
  const bool solved = qp.results.info.status == proxsuite::proxqp::QPSolverOutput::PROXQP_SOLVED;
  if (solved && n_in_) {  // polish: the exact optimum on the rows ProxQP holds active
    active_ = qp.results.z.array().abs() > kActiveTol;
    has_active_ = true;
    Vector polished;
    if (kkt_point(H, g, C, l, active_, polished)) {
      const double v = violation(polished, C, l);
      r.exact = v <= feasibility_tol_;
      if (r.exact) {
        r.x = polished;
        r.constraint_violation = v;
      }
    }
  }
  if (!r.exact) r.constraint_violation = violation(r.x, C, l);
  r.found = solved && r.constraint_violation <= feasibility_tol_;
  return r;
}

}  // namespace hybrid_grasp
