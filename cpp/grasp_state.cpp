#include "grasp_state.hpp"

#include <stdexcept>

#include <Eigen/Geometry>

#include "pinocchio/algorithm/compute-all-terms.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/serialization.hpp"

namespace hybrid_grasp {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d & a) {
  Eigen::Matrix3d S;
  S << 0.0, -a(2), a(1), a(2), 0.0, -a(0), -a(1), a(0), 0.0;
  return S;
}

}  // namespace

GraspModel::GraspModel(const std::string & model_text, int M, bool planar,
                       const std::vector<int> & frame_ids, const Matrix & normals_local,
                       const Matrix & tangents_local, const std::vector<bool> & normal_on_object,
                       const ObjectInertia & object, const Eigen::Vector3d & gravity)
: M_(M),
  planar_(planar),
  frame_ids_(frame_ids),
  normals_local_(normals_local),
  tangents_local_(tangents_local),
  normal_on_object_(normal_on_object),
  object_(object),
  gravity_(gravity) {
  model_.loadFromString(model_text);
  data_ = pinocchio::Data(model_);
  const auto L = static_cast<Eigen::Index>(frame_ids.size());
  if (M < 0 || M + D() != model_.nv)
    throw std::invalid_argument("the model's nv is not M + D");
  if (normals_local.rows() != L || normals_local.cols() != 3 ||
      tangents_local.rows() != L * (d() - 1) || tangents_local.cols() != 3 ||
      static_cast<Eigen::Index>(normal_on_object.size()) != L)
    throw std::invalid_argument("one normal, d - 1 tangents and one flag per contact needed");
  for (const int id : frame_ids)
    if (id < 0 || id >= static_cast<int>(model_.nframes))
      throw std::invalid_argument("contact frame index out of range");
  frame_jacobian_ = Matrix::Zero(6, model_.nv);
}

Vector GraspModel::configuration(const Vector & q, const Eigen::Matrix3d & R_O,
                                 const Eigen::Vector3d & p_O) const {
  Vector q_full(model_.nq);
  const Eigen::Index n = q.size();
  q_full.head(n) = q;
  if (planar_) {  // (x, y, cos theta, sin theta)
    q_full.tail(4) << p_O(0), p_O(1), R_O(0, 0), R_O(1, 0);
  } else {  // (p, quaternion x y z w), as pinocchio.SE3ToXYZQUAT
    q_full.segment<3>(n) = p_O;
    q_full.tail(4) = Eigen::Quaterniond(R_O).coeffs();
  }
  return q_full;
}

void GraspModel::evaluate(const Vector & q, const Vector & v, const Eigen::Matrix3d & R_O,
                          const Eigen::Vector3d & p_O, const Vector & v_O, GraspTerms & t) {
  const int d = this->d(), D = this->D(), M = M_, L = this->L();
  const Vector q_full = configuration(q, R_O, p_O);
  Vector v_full(model_.nv);
  v_full.head(M) = v;
  if (planar_) {  // the object joint's velocity in its body frame: (v_x, v_y) rotated by -theta
    const double c = R_O(0, 0), s = R_O(1, 0);
    v_full.tail(3) << c * v_O(0) + s * v_O(1), -s * v_O(0) + c * v_O(1), v_O(2);
  } else {
    v_full.segment<3>(M) = R_O.transpose() * v_O.head<3>();
    v_full.tail(3) = R_O.transpose() * v_O.tail<3>();
  }
  pinocchio::computeAllTerms(model_, data_, q_full, v_full);
  pinocchio::updateFramePlacements(model_, data_);
  t.J.resize(L * d, M);
  t.points.resize(L, 3);
  t.normals.resize(L, 3);
  t.tangents.resize(L * (d - 1), 3);
  t.Jdot_qdot.resize(L * d);
  t.c.resize(L * d);
  t.G_O = Matrix::Zero(D, L * d);
  const Eigen::Vector3d omega = planar_ ? Eigen::Vector3d(0.0, 0.0, v_O(2))
                                        : Eigen::Vector3d(v_O.tail<3>());
  for (int i = 0; i < L; ++i) {
    const auto id = static_cast<pinocchio::FrameIndex>(frame_ids_[i]);
    const pinocchio::SE3 & oMf = data_.oMf[id];
    frame_jacobian_.setZero();
    pinocchio::getFrameJacobian(model_, data_, id, pinocchio::LOCAL_WORLD_ALIGNED,
                                frame_jacobian_);
    t.J.middleRows(i * d, d) = frame_jacobian_.topLeftCorner(d, M);
    const Eigen::Vector3d acc = pinocchio::getFrameClassicalAcceleration(
        model_, data_, id, pinocchio::LOCAL_WORLD_ALIGNED).linear();
    const Eigen::Vector3d p = oMf.translation();
    t.points.row(i) = p.transpose();
    const Eigen::Vector3d r = p - p_O;
    // G_O's block [I; [r x]] (planar: [[1, 0], [0, 1], [-r_y, r_x]])
    t.G_O.block(0, i * d, d, d).setIdentity();
    if (planar_) {
      t.G_O(2, i * d) = -r(1);
      t.G_O(2, i * d + 1) = r(0);
    } else {
      t.G_O.block<3, 3>(3, i * d) = skew(r);
    }
    // c = J' q' minus the object point's centripetal acceleration omega x (omega x r)
    const Eigen::Vector3d centripetal = planar_ ? Eigen::Vector3d(-(v_O(2) * v_O(2)) * r)
                                                : Eigen::Vector3d(omega.cross(omega.cross(r)));
    t.Jdot_qdot.segment(i * d, d) = acc.head(d);
    t.c.segment(i * d, d) = acc.head(d) - centripetal.head(d);
    const Eigen::Matrix3d R = normal_on_object_[i] ? R_O : oMf.rotation();
    t.normals.row(i) = (R * normals_local_.row(i).transpose()).transpose();
    for (int k = 0; k < d - 1; ++k)
      t.tangents.row(i * (d - 1) + k) =
          (R * tangents_local_.row(i * (d - 1) + k).transpose()).transpose();
  }
  // computeAllTerms fills M's upper triangle
  t.M_q = data_.M.topLeftCorner(M, M).selfadjointView<Eigen::Upper>();
  t.h_q = data_.nle.head(M);
  // M_Or, h_Or about Sigma_O's origin (RigidObject.inertia_terms)
  const double m = object_.mass;
  const Eigen::Vector3d r = R_O * object_.com;
  t.M_Or.resize(D, D);
  t.h_Or.resize(D);
  if (planar_) {
    const double w = v_O(2);
    const double fx = m * (-w * w * r(0) - gravity_(0)), fy = m * (-w * w * r(1) - gravity_(1));
    t.M_Or << m, 0.0, -m * r(1), 0.0, m, m * r(0), -m * r(1), m * r(0),
        object_.inertia(2, 2) + m * (r(0) * r(0) + r(1) * r(1));
    t.h_Or << fx, fy, r(0) * fy - r(1) * fx;
  } else {
    const Eigen::Matrix3d I_world = R_O * object_.inertia * R_O.transpose();
    const Eigen::Matrix3d S = skew(r);
    t.M_Or.topLeftCorner<3, 3>() = m * Eigen::Matrix3d::Identity();
    t.M_Or.topRightCorner<3, 3>() = -m * S;
    t.M_Or.bottomLeftCorner<3, 3>() = m * S;
    t.M_Or.bottomRightCorner<3, 3>() = I_world - m * (S * S);
    const Eigen::Vector3d force = m * (omega.cross(omega.cross(r)) - gravity_);
    t.h_Or.head<3>() = force;
    t.h_Or.tail<3>() = r.cross(force) + omega.cross(I_world * omega);
  }
}

}  // namespace hybrid_grasp
