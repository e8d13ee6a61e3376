// One step of the hybrid closure controller in compiled code: the law (36) with the servos (45)
// and (46), the reduced dynamics (29), (34) and the internal-force design (51) on friction
// pyramids, by the operations of the readable reference (hybrid_grasp/controller.py,
// hybrid_grasp/dynamics.py, hybrid_grasp/internal_forces.py, hybrid_grasp/friction.py, whose
// docstrings give the equations): one grasp state, one decomposition, bases aligned to the
// previous step's, one persistent QP.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "closure_decomposition.hpp"
#include "grasp_state.hpp"
#include "qp_solver.hpp"

namespace hybrid_grasp {

// The controller's settings (hybrid_grasp.controller.ControllerSettings, gains sized); every
// value comes from the Python settings.
struct ControlSettings {
  Matrix K_P, K_V;  // (a~, a~) [1/s^2], [1/s]
  Matrix K_I;       // (b, b) [1/s]
  double period = 0.0;      // [s]
  bool lambda_ext = true;   // Lambda_ext, else the paper's Lambda of eq. (33)
  bool least_norm = false;
  double rtol = 0.0;        // of every rank decision
  Vector external_wrench;  // (D,) [N, N m]
  double posture_stiffness = 0.0, posture_damping = 0.0;
  Vector q0;  // (nq_hand,) the posture task's configuration
};

// The internal-force design's settings (InternalForceSettings with pyramids and ProxQP).
struct DesignSettings {
  bool torque_criterion = false;  // ||tau||^2, else ||f||^2
  double safety = 0.0, min_normal_force = 0.0;
  int facets = 0;
  Vector mu;  // (L,) the real friction coefficients
  double regularisation = 0.0;   // added to the criterion's Hessian
  double feasibility_tol = 0.0;  // design margin [N] counted as inside the cone
  double eps_abs = 0.0, qp_feasibility_tol = 0.0;  // the QP's (hybrid_grasp.qp.QPSolver)
  int max_iter = 0, max_iter_in = 0;
};

// How a step ended.
enum class Outcome {
  done,              // tau and every record computed
  design_needed,     // the QP found no design (or b = 0 outside the cones): call finish(f~_d)
  dimension_change,  // a~ or b changed since the previous step (nothing committed)
  hyperstatic,       // hyperstatic grasp without least_norm
  inconsistent,      // no contact forces balance the law's torques and wrench
};

// Contact forces as f = f0 + F f~ (hybrid_grasp.internal_forces.InternalForceMap).
struct ForceMap {
  Vector f0;   // (Ld,) [N]
  Matrix F;    // (Ld, b)
  Vector tau_c0;  // (M,) [N m]
};

// What one step computed, at the sampling instant (the reference's ControlStep and ControlState).
struct StepRecord {
  Outcome outcome = Outcome::done;
  long serial = 0;                     // the kernel's step count at this step
  // the state
  GraspTerms terms;
  Vector f_measured;                   // (Ld,) the contact forces read at the instant [N]
  Decomposition dec;
  bool canonical = false;              // dec's bases in canonical signs (the first step)
  Matrix E_P2, E_P1, E_P11, Lambda;    // aligned: (a~, D), (a~, M), (., M), (M, b)
  Vector qdd_p, vdot_p, h_tilde_q, h_tilde_Or;
  double compatibility_residual = 0.0;
  double orthogonality_residual = 0.0;  // ||E~_P2 Xi||_F of eq. (27)
  // the law
  Vector zeta, zeta_d, zeta_dot, zeta_dot_d, u_p, d_zeta_d, tau_motion;
  Vector outside_safc;                 // (2,) the desired twist's, acceleration's relative part
  ForceMap prediction;                 // f = f0 + F u_I for the law's required wrench w_O
  ForceMap planned;                    // the design's: w_O minus the expected external wrench
  // the design (online mode)
  bool designed = false;               // the compiled design was found (else f~_d came in)
  Vector f_tilde_design, f_design, margins, design_margins;
  QPResult qp;                         // b > 0 only
  bool has_qp = false;
  // the servo (after finish)
  Vector f_tilde_measured, f_tilde_d, u_I, tau, f_predicted;
  // the failures' facts
  int previous_a_tilde = 0, previous_b = 0, dim_hyperstatic = 0;
  double inconsistency = 0.0;
  // the step's results in one vector (after finish), in the order of results(): one array to
  // cross the boundary instead of one per result
  Vector packed;
  // (name, vector) of each result, in the order of packed (the design's four are empty unless
  // the core designed f~_d)
  std::vector<std::pair<const char *, const Vector *>> results() const;
  std::vector<std::pair<std::string, Eigen::Index>> layout() const;  // (name, size) in order
};

class ControlKernel {
 public:
  ControlKernel(std::shared_ptr<GraspModel> grasp, ControlSettings control, DesignSettings design);


  // One control step at hand q, q', the pose of Sigma_O (R_O, p_O), its world-aligned twist v_O,
  // the desired pose (R_d, p_d), twist and acceleration (D,), the contact forces measured at the
  // instant (Ld, world axes) and, in offline mode, Lambda f~_d (M,) (empty: online design).
  // Ends in finish when the design is found; else returns with outcome design_needed (call
  // finish with the f~_d found elsewhere), or with a failure outcome.
  std::unique_ptr<StepRecord> step(const Vector & q, const Vector & v, const Eigen::Matrix3d & R_O,
                                   const Eigen::Vector3d & p_O, const Vector & v_O,
                                   const Eigen::Matrix3d & R_d, const Eigen::Vector3d & p_d,
                                   const Vector & twist_d, const Vector & acceleration_d,
                                   const Vector & f_measured, const Vector & internal_torque);

  // The servo (46) and tau of the latest step, left at design_needed, with f~_d (b,).
  void finish(StepRecord & r, const Vector & f_tilde_d);

  // Undo what the latest finished step committed (its bases, the integral, the held f~_d), as
  // if it had not been taken: for a caller that fails after the core finished the step.
  void rollback();

 private:
  // The input checks of step (sizes; std::invalid_argument naming the argument).
  void check_inputs(const Vector & q, const Vector & v, const Vector & v_O,
                    const Vector & twist_d, const Vector & acceleration_d,
                    const Vector & f_measured, const Vector & internal_torque) const;
  ForceMap force_map(StepRecord & r, const Matrix & balance, const Vector & w_O) const;
  // The design's friction pyramids C f >= l at the record's contact frames.
  struct Cones {
    Matrix C;  // (L (k + 1), Ld): per contact its k faces, then its normal row
    Vector l;  // (L (k + 1),) [N]
  };
  Cones pyramids(const StepRecord & r) const;
  void design(StepRecord & r);
  // The servo, tau and the packed results; commits the step.
  void complete(StepRecord & r, const Vector & f_tilde_d);

  std::shared_ptr<GraspModel> grasp_;
  ControlSettings control_;
  DesignSettings design_;
  std::unique_ptr<QPSolver> qp_;
  long serial_ = 0;  // steps taken
  // What a finished step commits, and what it replaced (for rollback).
  struct Memory {
    bool has_previous = false;  // the previous step's bases
    Matrix previous_E_P2, previous_Lambda;
    Vector integral_torque;  // Lambda int (f~_d - f~) dt, as joint torques
    bool has_held = false;
    Vector held_internal_torque;  // Lambda f~_d of the period that is ending
  };
  Memory memory_, replaced_;
  bool can_roll_back_ = false;
};

}  // namespace hybrid_grasp
