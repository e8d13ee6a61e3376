// The closure decomposition of Sec. IV-VI in compiled code: the subspaces of
// hybrid_grasp/closure.py (the readable reference, whose docstrings give the maths), computed by
// the same rules (singular value decompositions, one rank rule, the same norms as rank scales,
// the same sign convention) from J and G_O alone.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace hybrid_grasp {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;

// How one rank was decided (hybrid_grasp.subspaces.RankDecision).
struct RankDecision {
  std::string name;
  int rank = 0;
  double threshold = 0.0;        // singular values above this count
  double smallest_kept = 0.0;    // NaN when the rank is 0
  double largest_dropped = 0.0;  // 0 when none was dropped
};

// The four fundamental subspaces of A (m x n) from one SVD (hybrid_grasp.subspaces.SVDSubspaces):
// orthonormal columns; A = range diag(singular_values) corange^T.
struct Subspaces {
  Matrix range, corange, null, left_null;  // (m, r), (n, r), (n, n - r), (m, m - r)
  Vector singular_values;                  // (r,) kept, descending
  RankDecision decision;
  Matrix pinv() const;                     // A^+ (n, m) with this rank decision
};

// The subspaces of A: a singular value counts when it exceeds rtol * scale (scale < 0: the
// largest singular value of A).
Subspaces svd_subspaces(const Matrix & A, const std::string & name, double rtol,
                        double scale = -1.0);

// Each column flipped so that its entry of largest magnitude is positive (ties within a relative
// 1e-8 of the largest: the first decides).
Matrix canonical_signs(const Matrix & basis);

// Every subspace of a grasp (J: Ld x M, G_O: D x Ld), as ClosureDecomposition names them.
struct Decomposition {
  Matrix E_P11, E_P2_tilde, E_P1_tilde;     // (a - a~, M), (a~, D), (a~, M): row bases
  Matrix G_OJ, J_T_pinv;                    // (D, M), (Ld, M)
  Matrix Xi, ker_J_T, hyperstatic_forces;   // (D, p), (Ld, .), (Ld, .)
  Matrix ker_G_O, ker_G_O_T;                // (Ld, .), (D, .)
  Matrix Lambda, Lambda_ext;                // (M, b), (M, b')
  Matrix passive_force_map;                 // (Ld, D): N (G_O N)^+, N = ker J^T
  Matrix motion_torque_map;                 // (M, D): (E~_P2 G_OJ)^+ E~_P2
  Vector J_singular_values, G_O_singular_values, K_singular_values;  // kept, descending
  // J, G_O, G_O (ker J^T), G_OJ (Im J^T), E~_P2 G_OJ (Im J^T)
  std::vector<RankDecision> rank_decisions;
};

// The decomposition of (J, G_O) with rank tolerance rtol; canonical: apply canonical_signs to
// every basis (as the reference does with canonical=True).
Decomposition decompose(const Matrix & J, const Matrix & G_O, double rtol, bool canonical);

}  // namespace hybrid_grasp
