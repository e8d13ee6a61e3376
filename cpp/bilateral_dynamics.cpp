#include "bilateral_dynamics.hpp"
#include "friction.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/QR>

#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/serialization.hpp"

namespace hybrid_grasp {

namespace {

pinocchio::SE3 to_se3(const Homogeneous & m) {
  return pinocchio::SE3(m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>());
}

Integrator integrator_named(const std::string & name) {
  if (name == "rk4") return Integrator::rk4;
  if (name == "euler") return Integrator::euler;
  throw std::invalid_argument("integrator must be 'rk4' or 'euler', got '" + name + "'");
}

}  // namespace

BilateralDynamics::BilateralDynamics(const std::string & model_text,
                                     const std::vector<int> & joints1,
                                     const std::vector<Homogeneous> & placements1, int joint2,
                                     const std::vector<Homogeneous> & placements2, bool planar,
                                     double accuracy, double proximal_mu, int max_iterations,
                                     const std::string & integrator, double runaway_speed,
                                     bool hyperstatic, double range_rtol)
: settings_(accuracy, proximal_mu, max_iterations),
  joint2_(joint2),
  planar_(planar),
  integrator_(integrator_named(integrator)),
  runaway_speed_(runaway_speed),
  hyperstatic_(hyperstatic),
  range_rtol_(range_rtol) {
  if (joints1.size() != placements1.size() || joints1.size() != placements2.size())
    throw std::invalid_argument("one link joint and two placements per contact are needed");
  model_.loadFromString(model_text);
  data_ = pinocchio::Data(model_);
  const auto njoints = static_cast<int>(model_.njoints);
  if (joint2 <= 0 || joint2 >= njoints)
    throw std::invalid_argument("object joint index out of range");
  for (std::size_t i = 0; i < joints1.size(); ++i) {
    if (joints1[i] < 0 || joints1[i] >= njoints)
      throw std::invalid_argument("link joint index of contact " + std::to_string(i) +
                                  " out of range");
    constraint_models_.emplace_back(pinocchio::CONTACT_3D, model_, joints1[i],
                                    to_se3(placements1[i]), joint2, to_se3(placements2[i]),
                                    pinocchio::LOCAL);
    constraint_datas_.emplace_back(constraint_models_.back());
  }
  pinocchio::initConstraintDynamics(model_, data_, constraint_models_, constraint_datas_);
  const auto nc = static_cast<Eigen::Index>(3 * joints1.size());
  rhs_ = Matrix::Zero(nc + model_.nv, 2);
  jacobian_ = Matrix::Zero(nc, model_.nv);
}

const Vector & BilateralDynamics::accelerations(const Vector & q, const Vector & v,
                                                const Vector & tau) {
  return pinocchio::constraintDynamics(model_, data_, q, v, tau, constraint_models_,
                                       constraint_datas_, settings_);
}

Vector BilateralDynamics::integrate(const Vector & q, const Vector & u) const {
  Vector out(model_.nq);
  pinocchio::integrate(model_, q, u, out);
  return out;
}

void BilateralDynamics::compute_jacobian() {
  jacobian_.setZero();
  pinocchio::getConstraintsJacobian(model_, data_, constraint_models_, constraint_datas_,
                                    jacobian_);
}

// bilateral_dynamics.least_norm / range_basis: Im A spanned by the first r columns of Q of a QR
// decomposition with column pivoting, r the number of |R_ii| above range_rtol |R_00|.
Vector BilateralDynamics::multipliers() const {
  if (!hyperstatic_) return data_.lambda_c;
  if (!data_.lambda_c.allFinite() || !jacobian_.allFinite())  // a failed KKT solve
    return Vector::Constant(data_.lambda_c.size(), std::numeric_limits<double>::quiet_NaN());
  Eigen::ColPivHouseholderQR<Matrix> qr(jacobian_);
  qr.setThreshold(range_rtol_);
  // Q_r Q_r^T lambda with the Householder reflectors applied, not Q formed: Q^T lambda, its
  // entries past the rank zeroed, Q times that.
  Vector coordinates = qr.householderQ().adjoint() * data_.lambda_c;
  coordinates.tail(coordinates.size() - qr.rank()).setZero();
  return qr.householderQ() * coordinates;
}

Vector BilateralDynamics::lambda_c() {
  if (hyperstatic_) compute_jacobian();
  return multipliers();
}

std::tuple<Vector, Vector> BilateralDynamics::step(const Vector & q, const Vector & v,
                                                   const Vector & tau, const Vector & a1,
                                                   double h) {
  if (q.size() != model_.nq || v.size() != model_.nv || tau.size() != model_.nv ||
      a1.size() != model_.nv)
    throw std::invalid_argument("step: q must have nq = " + std::to_string(model_.nq) +
                                " entries and v, tau, a1 nv = " + std::to_string(model_.nv));
  if (integrator_ == Integrator::rk4) return rk4_step(q, v, tau, a1, h);
  return euler_step(q, v, tau, a1, h);
}

// integrators.rk4_step: the commutator-free RK4 (CF4), same increments in the same order.
std::tuple<Vector, Vector> BilateralDynamics::rk4_step(const Vector & q, const Vector & v,
                                                       const Vector & tau, const Vector & a1,
                                                       double h) {
  const double hh = 0.5 * h, h2_12 = h * h / 12.0;
  const Vector half_step = hh * v;
  const Vector q2 = integrate(q, half_step);
  const Vector a2 = accelerations(q2, v + hh * a1, tau);
  const Vector a3 = accelerations(integrate(q, hh * (v + hh * a1)), v + hh * a2, tau);
  const Vector a4 = accelerations(integrate(q2, half_step + 0.5 * h * h * a2), v + h * a3, tau);
  const Vector c = half_step + h2_12 * (a1 + a2);
  Vector q_next = integrate(integrate(q, c - h2_12 * a3), c + 0.25 * h * h * a3);
  Vector v_next = v + (h / 6.0) * (a1 + a4) + (h / 3.0) * (a2 + a3);
  return {std::move(q_next), std::move(v_next)};
}

// integrators.euler_step: semi-implicit Euler.
std::tuple<Vector, Vector> BilateralDynamics::euler_step(const Vector & q, const Vector & v,
                                                         const Vector &, const Vector & a1,
                                                         double h) {
  Vector v_next = v + h * a1;
  Vector q_next = integrate(q, h * v_next);
  return {std::move(q_next), std::move(v_next)};
}

// BilateralDynamics.project of the reference: Gauss-Newton on the point coincidence and the
// mass-metric velocity projection, both through the KKT factorisation constraintDynamics left in
// data.
std::tuple<Vector, Vector, Vector, Vector> BilateralDynamics::project(const Vector & q0,
                                                                      const Vector & v0,
                                                                      const Vector & tau) {
  const Eigen::Index nc = jacobian_.rows(), nv = model_.nv;
  Vector q = q0, v = v0, a;
  for (int pass = 0; pass < 3; ++pass) {
    a = accelerations(q, v, tau);
    compute_jacobian();
    rhs_.setZero();
    for (std::size_t i = 0; i < constraint_datas_.size(); ++i)
      rhs_.block<3, 1>(3 * static_cast<Eigen::Index>(i), 0) =
        constraint_datas_[i].c1Mc2.translation();  // = -phi_i, constraint frame
    rhs_.col(1).head(nc).noalias() = jacobian_ * v;
    if (planar_)  // the z rows of a planar model are identically zero
      for (Eigen::Index r = 2; r < nc; r += 3) rhs_.row(r).setZero();
    data_.constraint_chol.solveInPlace(rhs_);
    const Vector dq = rhs_.col(0).tail(nv);
    q = integrate(q, dq);
    v -= rhs_.col(1).tail(nv);
    const double size = dq.dot(dq);
    if (size < 1e-20 || !std::isfinite(size)) break;  // converged, or the KKT solve failed
  }
  // lambda_c and jacobian_ are still the last pass's
  return {std::move(q), std::move(v), std::move(a), multipliers()};
}

// state.within_bounds: v finite with |v| < runaway_speed, q finite (NaN fails both).
bool BilateralDynamics::within_bounds(const Vector & q, const Vector & v) const {
  return v.dot(v) < runaway_speed_ * runaway_speed_ && q.allFinite();
}

void BilateralDynamics::hold(const Vector & q, const Vector & v, const Vector & tau) {
  latest_a_ = accelerations(q, v, tau);
  latest_lambda_ = lambda_c();
  latest_q_ = q;
  latest_v_ = v;
  latest_tau_ = tau;
  has_latest_ = true;
}

// BilateralDynamics.advance of the reference.
std::tuple<Vector, Vector, bool> BilateralDynamics::advance(const Vector & q, const Vector & v,
                                                            const Vector & tau, double h) {
  const bool from_latest = has_latest_ && q.size() == latest_q_.size() &&
                           v.size() == latest_v_.size() && tau.size() == latest_tau_.size() &&
                           q == latest_q_ && v == latest_v_ && tau == latest_tau_;
  const Vector a1 = from_latest ? latest_a_ : accelerations(q, v, tau);
  auto [q_next, v_next] = step(q, v, tau, a1, h);
  if (!within_bounds(q_next, v_next)) return {std::move(q_next), std::move(v_next), false};
  auto [q_p, v_p, a_p, lambda_p] = project(q_next, v_next, tau);
  if (!within_bounds(q_p, v_p))  // the KKT factorisation failed (NaN)
    return {std::move(q_p), std::move(v_p), false};
  latest_q_ = q_p;
  latest_v_ = v_p;
  latest_tau_ = tau;
  latest_a_ = std::move(a_p);
  latest_lambda_ = std::move(lambda_p);
  has_latest_ = true;
  return {std::move(q_p), std::move(v_p), true};
}

void BilateralDynamics::set_friction(int d, const Matrix & normals_c, const Matrix & tangents_c,
                                     const std::vector<bool> & on_object,
                                     const Matrix & normals_local, const Matrix & tangents_local,
                                     const Vector & mu) {
  const auto L = static_cast<Eigen::Index>(constraint_models_.size());
  if ((d != 2 && d != 3) || normals_c.rows() != L || normals_c.cols() != 3 ||
      tangents_c.rows() != L * (d - 1) || tangents_c.cols() != 3 ||
      static_cast<Eigen::Index>(on_object.size()) != L || normals_local.rows() != L ||
      normals_local.cols() != 3 || tangents_local.rows() != L * (d - 1) ||
      tangents_local.cols() != 3 || mu.size() != L)
    throw std::invalid_argument("set_friction: one normal, d - 1 tangents, a flag and mu per "
                                "contact are needed");
  friction_d_ = d;
  normals_c_ = normals_c;
  tangents_c_ = tangents_c;
  on_object_ = on_object;
  normals_local_ = normals_local;
  tangents_local_ = tangents_local;
  mu_ = mu;
}

Vector BilateralDynamics::friction_margins() const {
  const int d = friction_d_;
  const auto L = static_cast<Eigen::Index>(constraint_models_.size());
  if (d == 0) throw std::logic_error("friction_margins: set_friction first");
  if (latest_lambda_.size() != 3 * L) throw std::logic_error("friction_margins: no state held");
  const Eigen::Matrix3d R_O = object_rotation();
  Vector margins(L);
  for (Eigen::Index i = 0; i < L; ++i) {
    const Eigen::VectorXd f = -latest_lambda_.segment(3 * i, d);
    if (on_object_[i]) {  // object-fixed axes, seen from the link's constraint frame
      const Eigen::Matrix3d R = constraint_datas_[i].oMc1.rotation().transpose() * R_O;
      const Eigen::MatrixXd tangents =
          tangents_local_.middleRows(i * (d - 1), d - 1) * R.transpose();
      margins(i) = friction_margin(mu_(i), R * normals_local_.row(i).transpose(), tangents, f);
    } else {
      margins(i) = friction_margin(mu_(i), normals_c_.row(i).transpose(),
                                   tangents_c_.middleRows(i * (d - 1), d - 1), f);
    }
  }
  return margins;
}

Matrix BilateralDynamics::constraint_rotations() const {
  Matrix rotations(3 * constraint_datas_.size(), 3);
  for (std::size_t i = 0; i < constraint_datas_.size(); ++i)
    rotations.block<3, 3>(3 * static_cast<Eigen::Index>(i), 0) =
      constraint_datas_[i].oMc1.rotation();
  return rotations;
}

}  // namespace hybrid_grasp
