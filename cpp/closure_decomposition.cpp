#include "closure_decomposition.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/SVD>

namespace hybrid_grasp {

Matrix Subspaces::pinv() const {
  return (corange * singular_values.cwiseInverse().asDiagonal()) * range.transpose();
}

Subspaces svd_subspaces(const Matrix & A, const std::string & name, double rtol, double scale) {
  const Eigen::Index m = A.rows(), n = A.cols();
  Subspaces out;
  out.decision.name = name;
  if (m == 0 || n == 0) {
    out.range = Matrix::Zero(m, 0);
    out.corange = Matrix::Zero(n, 0);
    out.null = Matrix::Identity(n, n);
    out.left_null = Matrix::Identity(m, m);
    out.singular_values = Vector::Zero(0);
    out.decision.smallest_kept = std::numeric_limits<double>::quiet_NaN();
    return out;
  }
  Eigen::JacobiSVD<Matrix> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vector & s = svd.singularValues();
  if (scale < 0.0) scale = s.size() ? s(0) : 0.0;
  const double threshold = scale > 0.0 ? rtol * scale : std::numeric_limits<double>::min();
  Eigen::Index r = 0;
  while (r < s.size() && s(r) > threshold) ++r;
  out.decision.rank = static_cast<int>(r);
  out.decision.threshold = threshold;
  out.decision.smallest_kept = r > 0 ? s(r - 1) : std::numeric_limits<double>::quiet_NaN();
  out.decision.largest_dropped = r < s.size() ? s(r) : 0.0;
  const Matrix & U = svd.matrixU();
  const Matrix & V = svd.matrixV();
  out.range = U.leftCols(r);
  out.corange = V.leftCols(r);
  out.null = V.rightCols(n - r);
  out.left_null = U.rightCols(m - r);
  out.singular_values = s.head(r);
  return out;
}

Matrix canonical_signs(const Matrix & basis) {
  Matrix out = basis;
  for (Eigen::Index j = 0; j < out.cols(); ++j) {
    const double largest = out.col(j).cwiseAbs().maxCoeff();
    Eigen::Index first = 0;
    while (std::abs(out(first, j)) < (1.0 - 1e-8) * largest) ++first;
    if (out(first, j) < 0.0) out.col(j) *= -1.0;
  }
  return out;
}

Decomposition decompose(const Matrix & J, const Matrix & G_O, double rtol, bool canonical) {
  if (J.rows() != G_O.cols())
    throw std::invalid_argument("J has " + std::to_string(J.rows()) + " rows but G_O has " +
                                std::to_string(G_O.cols()) + " columns");
  const auto sign = [canonical](const Matrix & basis) {
    return canonical ? canonical_signs(basis) : basis;
  };
  Decomposition d;
  const Subspaces J_sub = svd_subspaces(J, "J", rtol);
  const Matrix & V_J = J_sub.corange;  // Im J^T (M, r)
  const Matrix & N_JT = J_sub.left_null;  // ker J^T (Ld, Ld - r)
  d.J_T_pinv = J_sub.pinv().transpose();  // (J^T)^+ = (J^+)^T = U S^-1 V^T
  d.G_OJ = G_O * d.J_T_pinv;
  const Subspaces passive = svd_subspaces(G_O * N_JT, "G_O (ker J^T)", rtol, G_O.norm());
  d.E_P2_tilde = sign(passive.left_null).transpose();
  d.E_P11 = sign(J_sub.null).transpose();
  d.E_P1_tilde = d.E_P2_tilde * d.G_OJ;
  d.passive_force_map = N_JT * passive.pinv();
  d.Xi = sign(passive.range);
  d.ker_J_T = sign(N_JT);
  d.hyperstatic_forces = sign(N_JT * passive.null);
  const Subspaces G_sub = svd_subspaces(G_O, "G_O", rtol);
  d.ker_G_O = sign(G_sub.null);
  d.ker_G_O_T = sign(G_sub.left_null);
  const double norm_GOJ = d.G_OJ.norm();
  const Subspaces lambda = svd_subspaces(d.G_OJ * V_J, "G_OJ (Im J^T)", rtol, norm_GOJ);
  d.Lambda = sign(V_J * lambda.null);
  const Subspaces K = svd_subspaces(d.E_P1_tilde * V_J, "E~_P2 G_OJ (Im J^T)", rtol, norm_GOJ);
  d.Lambda_ext = sign(V_J * K.null);
  d.motion_torque_map = V_J * (K.pinv() * d.E_P2_tilde);
  d.J_singular_values = J_sub.singular_values;
  d.G_O_singular_values = G_sub.singular_values;
  d.K_singular_values = K.singular_values;
  d.rank_decisions = {J_sub.decision, G_sub.decision, passive.decision, lambda.decision,
                      K.decision};
  return d;
}

}  // namespace hybrid_grasp
