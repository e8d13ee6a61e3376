// Friction margins in compiled code (hybrid_grasp.friction.friction_margins, the reference).
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace hybrid_grasp {

// The exact margin mu (n . f) - |T f| [N] of one contact force f (d: 2 or 3) [N], with its
// inward unit normal (3) and its d - 1 unit tangents (rows, (d - 1) x 3) in the axes of f; |T f|
// by hypot (no overflow of its square), as the reference.
inline double friction_margin(double mu, const Eigen::Vector3d & normal,
                              const Eigen::Ref<const Eigen::MatrixXd> & tangents,
                              const Eigen::Ref<const Eigen::VectorXd> & f) {
  const Eigen::Index d = f.size();
  double tangential = 0.0;
  for (Eigen::Index k = 0; k < d - 1; ++k)
    tangential = std::hypot(tangential, tangents.row(k).head(d).transpose().dot(f));
  return mu * normal.head(d).dot(f) - tangential;
}

}  // namespace hybrid_grasp
