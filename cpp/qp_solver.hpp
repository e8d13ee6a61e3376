// A persistent dense QP, min 1/2 x^T H x + g^T x subject to C x >= l, in compiled code: the
// algorithm of hybrid_grasp/qp.py (QPSolver, the readable reference, whose docstring explains it)
// for the internal-force design's problems (inequality rows with lower bounds only): the previous
// active set tried first as one KKT system, else ProxQP (warm, then cold), its result polished on
// the rows it holds active.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "proxsuite/proxqp/dense/dense.hpp"

namespace hybrid_grasp {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;

// One solve's result (hybrid_grasp.qp.QPSolution).
struct QPResult {
  Vector x;
  bool found = false;
  std::string status;
  int iterations = 0;
  double constraint_violation = 0.0;
  double solve_time = 0.0;  // [s]
  bool warm = false;
  bool exact = false;
};

class QPSolver {
 public:
  // n variables, n_in rows; eps_abs, max_iter, max_iter_in: ProxQP's settings; feasibility_tol:
  // the constraint violation above which a solution is rejected.
  QPSolver(int n, int n_in, double eps_abs, int max_iter, int max_iter_in,
           double feasibility_tol);

  QPResult solve(const Matrix & H, const Vector & g, const Matrix & C, const Vector & l);
  int n() const { return n_; }
  int n_in() const { return n_in_; }

 private:
  QPResult run(const Matrix & H, const Vector & g, const Matrix & C, const Vector & l, bool warm);

  int n_, n_in_;
  double feasibility_tol_;
  std::unique_ptr<proxsuite::proxqp::dense::QP<double>> qp_;
  Vector no_upper_;
  bool ready_ = false;                  // initialised, its last result a good warm start
  bool has_active_ = false;             // the rows held active by the last ProxQP solution
  Eigen::Array<bool, Eigen::Dynamic, 1> active_;
};

// The minimiser with the rows `active` held at their lower bounds, if its multipliers have an
// optimum's signs (qp._kkt_point); false when not (or the KKT system is singular).
bool kkt_point(const Matrix & H, const Vector & g, const Matrix & C, const Vector & l,
               const Eigen::Array<bool, Eigen::Dynamic, 1> & active, Vector & x);

// The largest violation of C x >= l (NaN when x or the rows are not finite).
double violation(const Vector & x, const Matrix & C, const Vector & l);

}  // namespace hybrid_grasp
