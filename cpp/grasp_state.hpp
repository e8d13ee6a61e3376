// The grasp's state in compiled code: the terms hybrid_grasp/grasp.py (Grasp.state, the readable
// reference, whose docstrings give the definitions) reads from one set of Pinocchio passes on the
// grasp's one model (hand + object joint + contact frames), by the same operations.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "pinocchio/multibody.hpp"

namespace hybrid_grasp {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;

// Everything the paper reads at one state (world-aligned axes, SI units), as GraspState names it.
struct GraspTerms {
  Matrix J;         // (Ld, M) hand Jacobian
  Matrix G_O;       // (D, Ld) grasp matrix about Sigma_O
  Matrix points;    // (L, 3) contact points on the links [m]
  Matrix normals;   // (L, 3) inward unit normals
  Matrix tangents;  // (L (d - 1), 3) unit tangents, contact after contact
  Vector Jdot_qdot;  // (Ld,) J' q' [m/s^2]
  Vector c;         // (Ld,) J' q' - (G_O^T)' v_O [m/s^2]
  Matrix M_q;       // (M, M) [kg m^2]
  Vector h_q;       // (M,) [N m]
  Matrix M_Or;      // (D, D)
  Vector h_Or;      // (D,) [N, N m]
};

// The rigid object's inertia about G in its body axes (hybrid_grasp.rigid_object.RigidObject).
struct ObjectInertia {
  double mass = 0.0;              // [kg]
  Eigen::Vector3d com;            // G in Sigma_O [m]
  Eigen::Matrix3d inertia;        // I_G in Sigma_O's axes [kg m^2]
};

class GraspModel {
 public:
  // model_text: the grasp's model as pinocchio::Model::saveToString writes it; M: the hand's
  // velocity size (the object's joint follows); frame_ids: the contact frames; normals_local
  // (L x 3), tangents_local (L (d - 1) x 3): each contact's normal and tangents in the axes of the
  // body they are fixed to (the object where normal_on_object, else the link); gravity [m/s^2].
  GraspModel(const std::string & model_text, int M, bool planar,
             const std::vector<int> & frame_ids, const Matrix & normals_local,
             const Matrix & tangents_local, const std::vector<bool> & normal_on_object,
             const ObjectInertia & object, const Eigen::Vector3d & gravity);

  // The terms at hand q (nq_hand), q' (M), the pose of Sigma_O (rotation R_O, origin p_O) and its
  // world-aligned twist v_O (D), into t. Leaves the data at that state.
  void evaluate(const Vector & q, const Vector & v, const Eigen::Matrix3d & R_O,
                const Eigen::Vector3d & p_O, const Vector & v_O, GraspTerms & t);

  // The whole model's configuration (nq) from the hand's q and the pose of Sigma_O.
  Vector configuration(const Vector & q, const Eigen::Matrix3d & R_O,
                       const Eigen::Vector3d & p_O) const;

  const pinocchio::Model & model() const { return model_; }
  int M() const { return M_; }
  int nq_hand() const { return static_cast<int>(model_.nq) - (planar_ ? 4 : 7); }
  int L() const { return static_cast<int>(frame_ids_.size()); }
  int d() const { return planar_ ? 2 : 3; }
  int D() const { return planar_ ? 3 : 6; }
  bool planar() const { return planar_; }

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  int M_;
  bool planar_;
  std::vector<int> frame_ids_;
  Matrix normals_local_, tangents_local_;
  std::vector<bool> normal_on_object_;
  ObjectInertia object_;
  Eigen::Vector3d gravity_;
  Matrix frame_jacobian_;  // 6 x nv work space
};

}  // namespace hybrid_grasp
