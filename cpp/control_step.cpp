#include "control_step.hpp"
#include "friction.hpp"

#include <cmath>
#include <stdexcept>

#include <Eigen/SVD>

#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/spatial/explog.hpp"

namespace hybrid_grasp {

namespace {

// Pose error (D,) world-aligned: (p_d - p, log3(R_d R^T)) (planar: (dx, dy, dtheta)).
Vector pose_error(const Eigen::Matrix3d & R_d, const Eigen::Vector3d & p_d,
                  const Eigen::Matrix3d & R, const Eigen::Vector3d & p, bool planar) {
  const Eigen::Vector3d dp = p_d - p;
  const Eigen::Matrix3d relative = R_d * R.transpose();
  if (planar) return Eigen::Vector3d(dp(0), dp(1), std::atan2(relative(1, 0), relative(0, 0)));
  Vector e(6);
  e << dp, pinocchio::log3(relative);
  return e;
}

// Pose coordinates (D,): (x, y, theta) planar, (p, log3(R)) spatial.
Vector pose_coordinates(const Eigen::Matrix3d & R, const Eigen::Vector3d & p, bool planar) {
  if (planar) return Eigen::Vector3d(p(0), p(1), std::atan2(R(1, 0), R(0, 0)));
  Vector x(6);
  x << p, pinocchio::log3(R);
  return x;
}

// hybrid_grasp.subspaces.align_basis: basis (n, k) rotated within its span to be closest to
// reference (orthogonal Procrustes).
Matrix align_basis(const Matrix & basis, const Matrix & reference) {
  if (basis.cols() == 0) return basis;
  if (basis.cols() == 1) return basis.col(0).dot(reference.col(0)) >= 0.0 ? basis : Matrix(-basis);
  Eigen::JacobiSVD<Matrix> svd(basis.transpose() * reference,
                               Eigen::ComputeFullU | Eigen::ComputeFullV);
  return basis * (svd.matrixU() * svd.matrixV().transpose());
}

// The relative size of a twist-like vector's part outside the SAFC (rows of E2 orthonormal):
// sqrt(max(|x|^2 - |E2 x|^2, 0) / max(1, |x|^2)).
double outside(const Matrix & E2, const Vector & x) {
  const double length2 = x.squaredNorm();
  const double outside2 = std::max(length2 - (E2 * x).squaredNorm(), 0.0);
  return std::sqrt(outside2 / std::max(1.0, length2));
}

}  // namespace

std::vector<std::pair<const char *, const Vector *>> StepRecord::results() const {
  return {{"tau", &tau}, {"u_p", &u_p}, {"u_I", &u_I}, {"f_tilde_d", &f_tilde_d},
          {"f_tilde_measured", &f_tilde_measured}, {"f_predicted", &f_predicted},
          {"zeta", &zeta}, {"zeta_d", &zeta_d}, {"zeta_dot", &zeta_dot},
          {"zeta_dot_d", &zeta_dot_d}, {"d_zeta_d", &d_zeta_d}, {"outside_safc", &outside_safc},
          {"f_tilde_design", &f_tilde_design}, {"f_design", &f_design}, {"margins", &margins},
          {"design_margins", &design_margins}};
}

std::vector<std::pair<std::string, Eigen::Index>> StepRecord::layout() const {
  std::vector<std::pair<std::string, Eigen::Index>> out;
  for (const auto & [name, part] : results()) out.emplace_back(name, part->size());
  return out;
}

ControlKernel::ControlKernel(std::shared_ptr<GraspModel> grasp, ControlSettings control,
                             DesignSettings design)
: grasp_(std::move(grasp)), control_(std::move(control)), design_(std::move(design)) {
  const auto square = [](const Matrix & K) { return K.rows() == K.cols(); };
  if (!square(control_.K_P) || !square(control_.K_V) || !square(control_.K_I) ||
      control_.K_P.rows() != control_.K_V.rows())
    throw std::invalid_argument("K_P and K_V must be square of one size (a~), K_I square (b)");
  if (control_.external_wrench.size() != grasp_->D())
    throw std::invalid_argument("external_wrench must have D entries");
  if (control_.q0.size() != grasp_->nq_hand())
    throw std::invalid_argument("q0 must have the hand's nq entries");
  if (design_.mu.size() != grasp_->L())
    throw std::invalid_argument("mu must have one entry per contact");
  memory_.integral_torque = Vector::Zero(grasp_->M());
}

void ControlKernel::check_inputs(const Vector & q, const Vector & v, const Vector & v_O,
                                 const Vector & twist_d, const Vector & acceleration_d,
                                 const Vector & f_measured,
                                 const Vector & internal_torque) const {
  const GraspModel & g = *grasp_;
  const auto check = [](const char * name, const Vector & x, Eigen::Index size) {
    if (x.size() != size)
      throw std::invalid_argument(std::string(name) + " must have " + std::to_string(size) +
                                  " entries, got " + std::to_string(x.size()));
  };
  check("q", q, g.nq_hand());
  check("v", v, g.M());
  check("v_O", v_O, g.D());
  check("the desired twist", twist_d, g.D());
  check("the desired acceleration", acceleration_d, g.D());
  check("f_measured", f_measured, g.L() * g.d());
  if (internal_torque.size()) check("internal_torque", internal_torque, g.M());
}

std::unique_ptr<StepRecord> ControlKernel::step(
    const Vector & q, const Vector & v, const Eigen::Matrix3d & R_O, const Eigen::Vector3d & p_O,
    const Vector & v_O, const Eigen::Matrix3d & R_d, const Eigen::Vector3d & p_d,
    const Vector & twist_d, const Vector & acceleration_d, const Vector & f_measured,
    const Vector & internal_torque) {
  check_inputs(q, v, v_O, twist_d, acceleration_d, f_measured, internal_torque);
  GraspModel & grasp = *grasp_;
  const int D = grasp.D(), M = grasp.M();
  auto out = std::make_unique<StepRecord>();
  StepRecord & r = *out;
  r.serial = ++serial_;
  can_roll_back_ = false;
  // the state, its decomposition and the aligned bases (controller.evaluate_state)
  grasp.evaluate(q, v, R_O, p_O, v_O, r.terms);
  r.f_measured = f_measured;
  const GraspTerms & t = r.terms;
  const Memory & m = memory_;
  r.canonical = !m.has_previous;
  r.dec = decompose(t.J, t.G_O, control_.rtol, r.canonical);
  const Decomposition & dec = r.dec;
  Matrix E2 = dec.E_P2_tilde;
  Matrix Lambda = control_.lambda_ext ? dec.Lambda_ext : dec.Lambda;
  // the dimensions the gains (and the previous step's bases) were sized for
  const Eigen::Index a_tilde = m.has_previous ? m.previous_E_P2.rows() : control_.K_P.rows();
  const Eigen::Index b = m.has_previous ? m.previous_Lambda.cols() : control_.K_I.rows();
  if (E2.rows() != a_tilde || Lambda.cols() != b) {
    r.outcome = Outcome::dimension_change;
    r.previous_a_tilde = static_cast<int>(a_tilde);
    r.previous_b = static_cast<int>(b);
    r.E_P2 = E2;
    r.Lambda = Lambda;
    return out;
  }
  if (m.has_previous) {
    E2 = align_basis(E2.transpose(), m.previous_E_P2.transpose()).transpose();
    Lambda = align_basis(Lambda, m.previous_Lambda);
  }
  r.E_P2 = E2;
  r.orthogonality_residual = E2.size() && dec.Xi.size() ? (E2 * dec.Xi).norm() : 0.0;
  r.E_P1 = E2 * dec.G_OJ;
  r.E_P11 = dec.E_P11;
  r.Lambda = Lambda;
  // the reduced dynamics (dynamics.reduced_dynamics)
  r.vdot_p = dec.passive_force_map.transpose() * t.c;
  const Vector rhs = t.G_O.transpose() * r.vdot_p - t.c;
  r.compatibility_residual = dec.ker_J_T.size() ? (dec.ker_J_T.transpose() * rhs).norm() : 0.0;
  r.qdd_p = dec.J_T_pinv.transpose() * rhs;
  r.h_tilde_q = t.h_q + t.M_q * r.qdd_p;
  r.h_tilde_Or = t.h_Or + t.M_Or * r.vdot_p;
  // the law's motion part (HybridClosureController.step)
  const Vector e_pose = pose_error(R_d, p_d, R_O, p_O, grasp.planar());
  r.outside_safc = Eigen::Vector2d(outside(E2, twist_d), outside(E2, acceleration_d));
  const Vector e_p = E2 * e_pose;
  r.zeta = E2 * pose_coordinates(R_O, p_O, grasp.planar());
  r.zeta_d = r.zeta + e_p;
  r.zeta_dot = E2 * v_O;
  r.zeta_dot_d = E2 * twist_d;
  r.u_p = E2 * acceleration_d + control_.K_V * (r.zeta_dot_d - r.zeta_dot) + control_.K_P * e_p;
  const Vector w_O = t.M_Or * (E2.transpose() * r.u_p) + r.h_tilde_Or;
  const Eigen::Index k = dec.E_P11.rows();
  if (k == 0 || (control_.posture_stiffness == 0.0 && control_.posture_damping == 0.0)) {
    r.d_zeta_d = Vector::Zero(k);
  } else {
    const Vector q_full = grasp.configuration(q, R_O, p_O);
    Vector q0_full = q_full;
    q0_full.head(control_.q0.size()) = control_.q0;
    const Vector error = pinocchio::difference(grasp.model(), q_full, q0_full).head(M);
    r.d_zeta_d = dec.E_P11 * (control_.posture_stiffness * error - control_.posture_damping * v);
  }
  const Matrix M_W = t.M_q * r.E_P1.transpose() +
                     dec.motion_torque_map * (t.M_Or * E2.transpose());
  const Vector Q = r.h_tilde_q + dec.motion_torque_map * r.h_tilde_Or;
  r.tau_motion = M_W * r.u_p + Q + t.M_q * (dec.E_P11.transpose() * r.d_zeta_d);
  // the force maps f = f0 + F f~ (internal_forces.internal_force_map)
  r.dim_hyperstatic = static_cast<int>(dec.hyperstatic_forces.cols());
  if (r.dim_hyperstatic && !control_.least_norm) {
    r.outcome = Outcome::hyperstatic;
    return out;
  }
  Matrix balance(dec.J_T_pinv.rows(), M + D);  // B^+ = [(J^T)^+ - N_P G_OJ, N_P]
  balance.leftCols(M) = dec.J_T_pinv - dec.passive_force_map * dec.G_OJ;
  balance.rightCols(D) = dec.passive_force_map;
  r.prediction = force_map(r, balance, w_O);
  if (r.outcome != Outcome::done) return out;
  if (internal_torque.size()) {  // offline design: Lambda f~_d came in
    complete(r, Lambda.transpose() * internal_torque);
    return out;
  }
  if (control_.external_wrench.any()) {
    r.planned = force_map(r, balance, w_O - control_.external_wrench);
    if (r.outcome != Outcome::done) return out;
  } else {
    r.planned = r.prediction;
  }
  design(r);
  if (r.designed) {
    complete(r, r.f_tilde_design);
  } else {
    r.outcome = Outcome::design_needed;
  }
  return out;
}

ForceMap ControlKernel::force_map(StepRecord & r, const Matrix & balance,
                                  const Vector & w_O) const {
  const Decomposition & dec = r.dec;
  const int M = grasp_->M(), D = grasp_->D();
  ForceMap map;
  map.tau_c0 = dec.motion_torque_map * w_O;
  Vector rhs(M + D);
  rhs << map.tau_c0, w_O;
  map.f0 = balance * rhs;
  const bool fully_driven = dec.rank_decisions.back().rank == dec.E_P2_tilde.rows();
  if (!fully_driven) {  // contact_forces' consistency check
    Vector achieved(M + D);
    achieved << r.terms.J.transpose() * map.f0, r.terms.G_O * map.f0;
    const double residual = (achieved - rhs).norm();
    if (residual > 1e-8 * std::max(1.0, rhs.norm())) {
      r.outcome = Outcome::inconsistent;
      r.inconsistency = residual;
    }
  }
  map.F = balance.leftCols(M) * r.Lambda;
  return map;
}

ControlKernel::Cones ControlKernel::pyramids(const StepRecord & r) const {
  // friction.pyramid_constraints: per contact its k faces (bound 0), then n . f_i >= f_min
  const GraspModel & grasp = *grasp_;
  const int L = grasp.L(), d = grasp.d();
  const int k = d == 2 ? 2 : design_.facets;
  const int rows = k + 1;
  Cones cones{Matrix::Zero(L * rows, L * d), Vector::Zero(L * rows)};
  for (int i = 0; i < L; ++i) {
    const Eigen::VectorXd n = r.terms.normals.row(i).head(d).transpose();
    auto block = cones.C.block(i * rows, i * d, rows, d);
    if (d == 2) {
      const Eigen::VectorXd tangent = r.terms.tangents.row(i).head(2).transpose();
      const Eigen::VectorXd slope = (design_.safety * design_.mu(i)) * n;
      block.row(0) = (slope - tangent).transpose();
      block.row(1) = (slope + tangent).transpose();
    } else {
      const Eigen::Vector3d t0 = r.terms.tangents.row(2 * i).transpose();
      const Eigen::Vector3d t1 = r.terms.tangents.row(2 * i + 1).transpose();
      const double slope = design_.safety * design_.mu(i) * std::cos(M_PI / design_.facets);
      for (int j = 0; j < k; ++j) {
        const double angle = 2.0 * M_PI * j / design_.facets;
        const Eigen::Vector3d direction = std::cos(angle) * t0 + std::sin(angle) * t1;
        block.row(j) = (slope * n - direction).transpose();
      }
    }
    block.row(k) = n.transpose();
    cones.l(i * rows + k) = design_.min_normal_force;
  }
  return cones;
}

void ControlKernel::design(StepRecord & r) {
  const GraspModel & grasp = *grasp_;
  const int L = grasp.L(), d = grasp.d();
  const ForceMap & map = r.planned;
  const Eigen::Index b = map.F.cols();
  const Cones cones = pyramids(r);
  const int rows = static_cast<int>(cones.C.rows()) / L;
  const auto per_contact_min = [&](const Vector & f) {
    const Vector slack = cones.C * f - cones.l;
    Vector out(L);
    for (int i = 0; i < L; ++i) out(i) = slack.segment(i * rows, rows).minCoeff();
    return out;
  };
  Vector f_tilde = Vector::Zero(b);
  if (b == 0) {
    if (per_contact_min(map.f0).minCoeff() < -design_.feasibility_tol) return;
  } else {
    Matrix H;
    Vector g;
    if (design_.torque_criterion) {
      H = r.Lambda.transpose() * r.Lambda;
      g = r.Lambda.transpose() * r.tau_motion;
    } else {
      H = map.F.transpose() * map.F;
      g = map.F.transpose() * map.f0;
    }
    H.diagonal().array() += design_.regularisation;
    const Matrix C = cones.C * map.F;
    const Vector lower = cones.l - cones.C * map.f0;
    if (!qp_ || qp_->n() != b || qp_->n_in() != C.rows())
      qp_ = std::make_unique<QPSolver>(static_cast<int>(b), static_cast<int>(C.rows()),
                                       design_.eps_abs, design_.max_iter, design_.max_iter_in,
                                       design_.qp_feasibility_tol);
    r.qp = qp_->solve(H, g, C, lower);
    r.has_qp = true;
    if (!r.qp.found) return;
    f_tilde = r.qp.x;
  }
  // InternalForceOptimizer._finish: the forces, their margins with the real mu, design margins
  r.designed = true;
  r.f_tilde_design = f_tilde;
  r.f_design = map.f0 + map.F * f_tilde;
  r.margins.resize(L);
  for (int i = 0; i < L; ++i)
    r.margins(i) = friction_margin(design_.mu(i), r.terms.normals.row(i).transpose(),
                                   r.terms.tangents.middleRows(i * (d - 1), d - 1),
                                   r.f_design.segment(i * d, d));
  r.design_margins = per_contact_min(r.f_design);
}

void ControlKernel::finish(StepRecord & r, const Vector & f_tilde_d) {
  if (r.outcome != Outcome::design_needed || r.serial != serial_)
    throw std::invalid_argument("finish: only the latest step, left at design_needed");
  if (f_tilde_d.size() != r.Lambda.cols())
    throw std::invalid_argument("finish: f_tilde_d must have b = " +
                                std::to_string(r.Lambda.cols()) + " entries");
  complete(r, f_tilde_d);
}

void ControlKernel::complete(StepRecord & r, const Vector & f_tilde_d) {
  const Matrix & Lambda = r.Lambda;
  const Memory & m = memory_;
  r.f_tilde_d = f_tilde_d;
  r.f_tilde_measured = Lambda.transpose() * (r.terms.J.transpose() * r.f_measured);
  // the left Riemann sum of (46): the period that just ended, f~_d(t_k-1) - f~(t_k)
  Vector integral = Lambda.transpose() * m.integral_torque;
  if (m.has_held)
    integral += (Lambda.transpose() * m.held_internal_torque - r.f_tilde_measured) *
                control_.period;
  r.u_I = f_tilde_d + control_.K_I * integral;
  r.tau = r.tau_motion + Lambda * r.u_I;
  r.f_predicted = r.prediction.f0 + r.prediction.F * r.u_I;
  r.outcome = Outcome::done;
  Eigen::Index size = 0;
  for (const auto & [name, part] : r.results()) size += part->size();
  r.packed.resize(size);
  Eigen::Index at = 0;
  for (const auto & [name, part] : r.results()) {
    r.packed.segment(at, part->size()) = *part;
    at += part->size();
  }
  // commit, keeping what is replaced for rollback
  replaced_ = memory_;
  memory_.has_previous = true;
  memory_.previous_E_P2 = r.E_P2;
  memory_.previous_Lambda = Lambda;
  memory_.integral_torque = Lambda * integral;
  memory_.has_held = true;
  memory_.held_internal_torque = Lambda * f_tilde_d;
  can_roll_back_ = true;
}

void ControlKernel::rollback() {
  if (!can_roll_back_) throw std::invalid_argument("rollback: no finished step to undo");
  memory_ = replaced_;
  can_roll_back_ = false;
}

}  // namespace hybrid_grasp
