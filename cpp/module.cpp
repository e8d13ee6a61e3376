// hybrid_grasp._core: the compiled kernels, bound with nanobind. Arrays cross the boundary (numpy
// in, numpy out); the Pinocchio model crosses it once, as its serialised text.
#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include "bilateral_dynamics.hpp"

namespace nb = nanobind;
using hybrid_grasp::BilateralDynamics;

NB_MODULE(_core, m) {
  m.doc() = "Compiled kernels of hybrid_grasp (see hybrid_grasp.simulation.compiled).";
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
