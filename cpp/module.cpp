// hybrid_grasp._core: the compiled kernels, bound with nanobind. Arrays cross the boundary (numpy
// in, numpy out); the Pinocchio model crosses it once, as its serialised text.
#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include "bilateral_dynamics.hpp"
#include "closure_decomposition.hpp"

namespace nb = nanobind;
using hybrid_grasp::BilateralDynamics;
using hybrid_grasp::Decomposition;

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

nb::dict decomposition_dict(const hybrid_grasp::Matrix & J, const hybrid_grasp::Matrix & G_O,
                            double rtol, bool canonical) {
  const Decomposition d = hybrid_grasp::decompose(J, G_O, rtol, canonical);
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

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "Compiled kernels of hybrid_grasp (see hybrid_grasp.simulation.compiled and "
            "hybrid_grasp.closure).";
  m.def("decompose", &decomposition_dict, nb::arg("J"), nb::arg("G_O"), nb::arg("rtol"),
        nb::arg("canonical"),
        "hybrid_grasp::decompose as a dict: every subspace (read-only arrays), "
        "'rank_decisions' (tuples: name, rank, threshold, smallest kept, largest dropped) and "
        "'spectra' (the kept singular values of J, G_O and E~_P2 G_OJ).");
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
    .def("object_rotation", &BilateralDynamics::object_rotation);
}
