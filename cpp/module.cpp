// hybrid_grasp._core: the compiled kernels, bound with nanobind. Arrays cross the boundary (numpy
// in, numpy out); the Pinocchio model crosses it once, as its serialised text.
#include <type_traits>

#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/unique_ptr.h>
#include <nanobind/stl/vector.h>

#include "bilateral_dynamics.hpp"
#include "closure_decomposition.hpp"
#include "control_step.hpp"
#include "grasp_state.hpp"

namespace nb = nanobind;
using hybrid_grasp::BilateralDynamics;
using hybrid_grasp::ControlKernel;
using hybrid_grasp::Decomposition;
using hybrid_grasp::GraspModel;
using hybrid_grasp::Outcome;
using hybrid_grasp::StepRecord;

namespace {

// A read-only, C-contiguous numpy array holding its own copy of m (a matrix, or a vector when
// vector is true).
nb::object readonly_array(const Eigen::MatrixXd & m, bool vector = false) {
  auto * data = new double[static_cast<std::size_t>(m.size())];
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      data, m.rows(), m.cols()) = m;
  nb::capsule owner(data, [](void * p) noexcept { delete[] static_cast<double *>(p); });
  const std::size_t shape[2] = {static_cast<std::size_t>(m.rows()),
                                static_cast<std::size_t>(m.cols())};
  return nb::cast(nb::ndarray<nb::numpy, const double>(data, vector ? 1 : 2, shape, owner));
}

nb::dict decomposition_dict(const Decomposition & d) {
  nb::dict out;
  out["E_P11"] = readonly_array(d.E_P11);
  out["E_P2_tilde"] = readonly_array(d.E_P2_tilde);
  out["E_P1_tilde"] = readonly_array(d.E_P1_tilde);
  out["G_OJ"] = readonly_array(d.G_OJ);
  out["J_T_pinv"] = readonly_array(d.J_T_pinv);
  out["Xi"] = readonly_array(d.Xi);
  out["ker_J_T"] = readonly_array(d.ker_J_T);
  out["hyperstatic_forces"] = readonly_array(d.hyperstatic_forces);
  out["ker_G_O"] = readonly_array(d.ker_G_O);
  out["ker_G_O_T"] = readonly_array(d.ker_G_O_T);
  out["Lambda"] = readonly_array(d.Lambda);
  out["Lambda_ext"] = readonly_array(d.Lambda_ext);
  out["passive_force_map"] = readonly_array(d.passive_force_map);
  out["motion_torque_map"] = readonly_array(d.motion_torque_map);
  nb::dict spectra;
  spectra["J"] = readonly_array(d.J_singular_values, true);
  spectra["G_O"] = readonly_array(d.G_O_singular_values, true);
  spectra["E~_P2 G_OJ"] = readonly_array(d.K_singular_values, true);
  out["spectra"] = spectra;
  nb::list decisions;
  for (const auto & r : d.rank_decisions)
    decisions.append(nb::make_tuple(r.name, r.rank, r.threshold, r.smallest_kept,
                                    r.largest_dropped));
  out["rank_decisions"] = decisions;
  return out;
}

// A read-only numpy view of m (column-major; a vector when vector is true), kept alive by owner
// (a matrix or a vector of the record itself: never a temporary).
template <typename Plain>
nb::object view(const Plain & m, nb::handle owner, bool vector) {
  static_assert(std::is_same_v<Plain, Eigen::MatrixXd> || std::is_same_v<Plain, Eigen::VectorXd>,
                "a view of the record's own storage");
  const std::size_t shape[2] = {static_cast<std::size_t>(vector ? m.size() : m.rows()),
                                static_cast<std::size_t>(m.cols())};
  const int64_t strides[2] = {1, static_cast<int64_t>(m.rows())};
  return nb::cast(nb::ndarray<nb::numpy, const double>(m.data(), vector ? 1 : 2, shape, owner,
                                                       strides));
}

const char * outcome_name(Outcome outcome) {
  switch (outcome) {
    case Outcome::done: return "done";
    case Outcome::design_needed: return "design_needed";
    case Outcome::dimension_change: return "dimension_change";
    case Outcome::hyperstatic: return "hyperstatic";
    case Outcome::inconsistent: return "inconsistent";
  }
  return "unknown";
}

Eigen::Matrix3d rotation(const hybrid_grasp::Homogeneous & pose) {
  return pose.topLeftCorner<3, 3>();
}

Eigen::Vector3d translation(const hybrid_grasp::Homogeneous & pose) {
  return pose.topRightCorner<3, 1>();
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "Compiled kernels of hybrid_grasp (see hybrid_grasp.simulation.compiled and "
            "hybrid_grasp.closure).";
  m.def("decompose",
        [](const hybrid_grasp::Matrix & J, const hybrid_grasp::Matrix & G_O, double rtol,
           bool canonical) {
          return decomposition_dict(hybrid_grasp::decompose(J, G_O, rtol, canonical));
        }, nb::arg("J"), nb::arg("G_O"), nb::arg("rtol"),
        nb::arg("canonical"),
        "hybrid_grasp::decompose as a dict: every subspace (read-only arrays), "
        "'rank_decisions' (tuples: name, rank, threshold, smallest kept, largest dropped) and "
        "'spectra' (the kept singular values of J, G_O and E~_P2 G_OJ).");
  nb::class_<GraspModel>(m, "GraspModel")
    .def("__init__",
         [](GraspModel * self, const std::string & model_text, int M, bool planar,
            const std::vector<int> & frame_ids, const hybrid_grasp::Matrix & normals_local,
            const hybrid_grasp::Matrix & tangents_local, const std::vector<bool> & on_object,
            double mass, const Eigen::Vector3d & com, const Eigen::Matrix3d & inertia,
            const Eigen::Vector3d & gravity) {
           hybrid_grasp::ObjectInertia object;
           object.mass = mass;
           object.com = com;
           object.inertia = inertia;
           new (self) GraspModel(model_text, M, planar, frame_ids, normals_local,
                                 tangents_local, on_object, object, gravity);
         },
         nb::arg("model_text"), nb::arg("M"), nb::arg("planar"), nb::arg("frame_ids"),
         nb::arg("normals_local"), nb::arg("tangents_local"), nb::arg("normal_on_object"),
         nb::arg("mass"), nb::arg("com"), nb::arg("inertia"), nb::arg("gravity"));
  nb::class_<StepRecord>(m, "StepRecord")
    .def_prop_ro("outcome", [](const StepRecord & r) { return outcome_name(r.outcome); })
// every array a read-only view into the record (which the view keeps alive)
#define HG_VIEW(name, expr, vector) \
    .def_prop_ro(name, [](const StepRecord & r) { return view(expr, nb::find(&r), vector); })
#define HG_MATRIX(name) HG_VIEW(#name, r.name, false)
#define HG_VECTOR(name) HG_VIEW(#name, r.name, true)
#define HG_VALUE(name) .def_ro(#name, &StepRecord::name)
    HG_VIEW("J", r.terms.J, false) HG_VIEW("G_O", r.terms.G_O, false)
    HG_VIEW("points", r.terms.points, false) HG_VIEW("normals", r.terms.normals, false)
    HG_VIEW("tangents", r.terms.tangents, false) HG_VIEW("c", r.terms.c, true)
    HG_VIEW("Jdot_qdot", r.terms.Jdot_qdot, true)
    HG_VIEW("M_q", r.terms.M_q, false) HG_VIEW("h_q", r.terms.h_q, true)
    HG_VIEW("M_Or", r.terms.M_Or, false) HG_VIEW("h_Or", r.terms.h_Or, true)
    HG_MATRIX(E_P2) HG_MATRIX(E_P1) HG_MATRIX(E_P11) HG_MATRIX(Lambda)
    HG_VECTOR(qdd_p) HG_VECTOR(vdot_p) HG_VECTOR(h_tilde_q) HG_VECTOR(h_tilde_Or)
    HG_VECTOR(tau_motion) HG_VECTOR(outside_safc)
    HG_VIEW("planned_f0", r.planned.f0, true) HG_VIEW("planned_F", r.planned.F, false)
    HG_VIEW("planned_tau_c0", r.planned.tau_c0, true)
    HG_VECTOR(packed)
    .def("layout", &StepRecord::layout,
         "(name, size) of each result in packed, in order (the design's four are empty unless "
         "designed)")
    HG_VALUE(canonical) HG_VALUE(compatibility_residual) HG_VALUE(orthogonality_residual)
    HG_VALUE(designed) HG_VALUE(has_qp)
    HG_VALUE(previous_a_tilde) HG_VALUE(previous_b) HG_VALUE(dim_hyperstatic)
    HG_VALUE(inconsistency)
#undef HG_VALUE
#undef HG_VECTOR
#undef HG_MATRIX
#undef HG_VIEW
    .def_prop_ro("qp", [](const StepRecord & r) {
      const auto & s = r.qp;
      return nb::make_tuple(s.found, s.status, s.iterations, s.constraint_violation,
                            s.solve_time, s.warm, s.exact);
    }, "(found, status, iterations, constraint_violation, solve_time, warm, exact) of the QP "
       "(its x is f_tilde_design)")
    .def("decomposition", [](const StepRecord & r) { return decomposition_dict(r.dec); });
  // the settings structs, filled field by field from Python (hybrid_grasp.compiled_control)
#define HG_RW(type, name) .def_rw(#name, &hybrid_grasp::type::name)
  nb::class_<hybrid_grasp::ControlSettings>(m, "ControlSettings")
    .def(nb::init<>())
    HG_RW(ControlSettings, K_P) HG_RW(ControlSettings, K_V) HG_RW(ControlSettings, K_I)
    HG_RW(ControlSettings, period) HG_RW(ControlSettings, lambda_ext)
    HG_RW(ControlSettings, least_norm) HG_RW(ControlSettings, rtol)
    HG_RW(ControlSettings, external_wrench) HG_RW(ControlSettings, posture_stiffness)
    HG_RW(ControlSettings, posture_damping) HG_RW(ControlSettings, q0);
  nb::class_<hybrid_grasp::DesignSettings>(m, "DesignSettings")
    .def(nb::init<>())
    HG_RW(DesignSettings, torque_criterion) HG_RW(DesignSettings, safety)
    HG_RW(DesignSettings, min_normal_force) HG_RW(DesignSettings, facets)
    HG_RW(DesignSettings, mu) HG_RW(DesignSettings, regularisation)
    HG_RW(DesignSettings, feasibility_tol) HG_RW(DesignSettings, eps_abs)
    HG_RW(DesignSettings, qp_feasibility_tol) HG_RW(DesignSettings, max_iter)
    HG_RW(DesignSettings, max_iter_in);
#undef HG_RW
  nb::class_<ControlKernel>(m, "ControlKernel")
    .def(nb::init<std::shared_ptr<GraspModel>, hybrid_grasp::ControlSettings,
                  hybrid_grasp::DesignSettings>(),
         nb::arg("grasp"), nb::arg("control"), nb::arg("design"))
    .def("step",
         [](ControlKernel & k, const hybrid_grasp::Vector & q, const hybrid_grasp::Vector & v,
            const hybrid_grasp::Homogeneous & pose, const hybrid_grasp::Vector & v_O,
            const hybrid_grasp::Homogeneous & desired_pose,
            const hybrid_grasp::Vector & twist_d, const hybrid_grasp::Vector & acceleration_d,
            const hybrid_grasp::Vector & f_measured,
            const hybrid_grasp::Vector & internal_torque) {
           return k.step(q, v, rotation(pose), translation(pose), v_O, rotation(desired_pose),
                         translation(desired_pose), twist_d, acceleration_d, f_measured,
                         internal_torque);
         },
         nb::arg("q"), nb::arg("v"), nb::arg("pose"), nb::arg("v_O"), nb::arg("desired_pose"),
         nb::arg("twist_d"), nb::arg("acceleration_d"), nb::arg("f_measured"),
         nb::arg("internal_torque"))
    .def("finish", &ControlKernel::finish, nb::arg("record"), nb::arg("f_tilde_d"))
    .def("rollback", &ControlKernel::rollback);
  nb::class_<BilateralDynamics>(m, "BilateralDynamics")
    .def(nb::init<const std::string &, const std::vector<int> &,
                  const std::vector<hybrid_grasp::Homogeneous> &, int,
                  const std::vector<hybrid_grasp::Homogeneous> &, bool, double, double, int,
                  const std::string &, double, bool, double>(),
         nb::arg("model_text"), nb::arg("joints1"), nb::arg("placements1"), nb::arg("joint2"),
         nb::arg("placements2"), nb::arg("planar"), nb::arg("accuracy"), nb::arg("proximal_mu"),
         nb::arg("max_iterations"), nb::arg("integrator"), nb::arg("runaway_speed"),
         nb::arg("hyperstatic"), nb::arg("range_rtol"))
    .def("accelerations", &BilateralDynamics::accelerations, nb::arg("q"), nb::arg("v"),
         nb::arg("tau"), nb::rv_policy::copy)
    .def("step", &BilateralDynamics::step, nb::arg("q"), nb::arg("v"), nb::arg("tau"),
         nb::arg("a1"), nb::arg("h"))
    .def("project", &BilateralDynamics::project, nb::arg("q"), nb::arg("v"), nb::arg("tau"))
    .def("hold", &BilateralDynamics::hold, nb::arg("q"), nb::arg("v"), nb::arg("tau"))
    .def("advance", &BilateralDynamics::advance, nb::arg("q"), nb::arg("v"), nb::arg("tau"),
         nb::arg("h"))
    .def_prop_ro("latest_lambda", &BilateralDynamics::latest_lambda, nb::rv_policy::copy)
    .def("lambda_c", &BilateralDynamics::lambda_c)
    .def("constraint_rotations", &BilateralDynamics::constraint_rotations)
    .def("object_rotation", &BilateralDynamics::object_rotation)
    .def("set_friction", &BilateralDynamics::set_friction, nb::arg("d"), nb::arg("normals_c"),
         nb::arg("tangents_c"), nb::arg("on_object"), nb::arg("normals_local"),
         nb::arg("tangents_local"), nb::arg("mu"))
    .def("friction_margins", &BilateralDynamics::friction_margins);
}
