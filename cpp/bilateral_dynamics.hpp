// The paper's bilateral contact model in compiled code: the constrained dynamics, the two
// integrators and the projection of hybrid_grasp/simulation/bilateral.py (the readable reference,
// whose docstrings give the equations), step for step the same operations on the same Pinocchio
// model, so that both agree to round-off.
#pragma once

#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Core>

#include "pinocchio/multibody.hpp"
#include "pinocchio/algorithm/constrained-dynamics.hpp"

namespace hybrid_grasp {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using Homogeneous = Eigen::Matrix4d;

enum class Integrator { rk4, euler };

class BilateralDynamics {
 public:
  // model_text: the grasp's model as pinocchio::Model::saveToString writes it.
  // joints1, placements1 (4 x 4 homogeneous): each contact's link joint and constraint frame
  // in it; joint2, placements2: the object's joint and each contact's material point in it.
  BilateralDynamics(const std::string & model_text, const std::vector<int> & joints1,
                    const std::vector<Homogeneous> & placements1, int joint2,
                    const std::vector<Homogeneous> & placements2, bool planar, double accuracy,
                    double proximal_mu, int max_iterations, const std::string & integrator,
                    double runaway_speed, bool hyperstatic, double range_rtol);

  // Constrained accelerations a (nv) under whole-model torques tau (nv); leaves lambda_c, the
  // constraint frames and the KKT factorisation at (q, v).
  const Vector & accelerations(const Vector & q, const Vector & v, const Vector & tau);
  // One integration step of h from (q, v), a1 = accelerations(q, v, tau) given.
  std::tuple<Vector, Vector> step(const Vector & q, const Vector & v, const Vector & tau,
                                  const Vector & a1, double h);
  // The projection onto the constraint: (q, v, a, lambda) at the last pass.
  std::tuple<Vector, Vector, Vector, Vector> project(const Vector & q, const Vector & v,
                                                     const Vector & tau);
  // Start holding tau at (q, v): the accelerations there become the latest state's.
  void hold(const Vector & q, const Vector & v, const Vector & tau);
  // One step of h under tau, then the projection: (q, v, true), the projected state becoming
  // the latest (its accelerations the next step's first stage, reused when that step starts
  // from it under the same tau); or (q, v, false) when the step's state, or the projected one,
  // is not finite with |v| < runaway_speed (the first that is not).
  std::tuple<Vector, Vector, bool> advance(const Vector & q, const Vector & v,
                                           const Vector & tau, double h);
  // lambda (3L) at the latest state held or reached.
  const Vector & latest_lambda() const { return latest_lambda_; }
  // lambda_c (3L) of the latest accelerations, in the constraint frames (least-norm on a
  // hyperstatic grasp).
  Vector lambda_c();
  // The constraint frames' world rotations (3L x 3: contact i in rows 3i .. 3i + 2).
  Matrix constraint_rotations() const;
  // The object joint's world rotation (3 x 3) at the latest accelerations.
  Eigen::Matrix3d object_rotation() const { return data_.oMi[joint2_].rotation(); }
  // The contacts' friction model for friction_margins (hybrid_grasp.simulation.bilateral):
  // normals_c (L x 3) and tangents_c (L (d - 1) x 3) in the constraint frames at q0, mu (L),
  // and for the normals fixed to the object (on_object) their axes in Sigma_O, normals_local
  // (L x 3), tangents_local (L (d - 1) x 3); d = 2 or 3.
  void set_friction(int d, const Matrix & normals_c, const Matrix & tangents_c,
                    const std::vector<bool> & on_object, const Matrix & normals_local,
                    const Matrix & tangents_local, const Vector & mu);
  // Exact margins mu f_n - |f_t| (L) [N] of the latest lambda (f = -lambda in the constraint
  // frames), object-fixed normals turned into the constraint frames of the latest accelerations.
  Vector friction_margins() const;

 private:
  std::tuple<Vector, Vector> rk4_step(const Vector & q, const Vector & v, const Vector & tau,
                                      const Vector & a1, double h);
  std::tuple<Vector, Vector> euler_step(const Vector & q, const Vector & v, const Vector & tau,
                                        const Vector & a1, double h);
  Vector integrate(const Vector & q, const Vector & u) const;
  bool within_bounds(const Vector & q, const Vector & v) const;
  // The constraint Jacobian at the latest accelerations, into jacobian_.
  void compute_jacobian();
  // lambda_c, projected onto Im A (jacobian_ current) on a hyperstatic grasp.
  Vector multipliers() const;

  pinocchio::Model model_;
  pinocchio::Data data_;
  std::vector<pinocchio::RigidConstraintModel> constraint_models_;
  std::vector<pinocchio::RigidConstraintData> constraint_datas_;
  pinocchio::ProximalSettings settings_;
  int joint2_;
  bool planar_;
  Integrator integrator_;
  double runaway_speed_;
  bool hyperstatic_;
  double range_rtol_;
  Matrix rhs_;       // (nc + nv) x 2: the projection's right-hand sides, then its solutions
  Matrix jacobian_;  // nc x nv: the constraint Jacobian
  int friction_d_ = 0;  // 0 until set_friction
  Matrix normals_c_, tangents_c_, normals_local_, tangents_local_;
  std::vector<bool> on_object_;
  Vector mu_;
  bool has_latest_ = false;  // the latest state held or reached: q, v, tau, a, lambda there
  Vector latest_q_, latest_v_, latest_tau_, latest_a_, latest_lambda_;
};

}  // namespace hybrid_grasp
