"""The compiled control step against the readable reference, step for step along closed-loop runs.

``HybridClosureController(backend="compiled")`` (``hybrid_grasp.compiled_control``, C++) and
``backend="python"`` take the same inputs at every sampling instant: a shadow controller steps
both at the states of one simulated run (the reference's torque drives it) and the test compares
everything each step computed. Compared are the basis-free forms (the torques, the predicted and
designed contact forces and margins, E~_P2^T u_p, Lambda u_I, ...: what any orthonormal bases of
the same subspaces give), and the subspaces through their projectors, so that the check does not
depend on how two SVD codes pick bases within a space.

Tolerance: RTOL = 1e-12 relative (to the reference's largest entry, or 1), or eps cond(F)^2 where
that is larger, F the force map's internal-force columns: the design is a least-squares problem
in f~ with Hessian F^T F, and no two implementations of its solve agree more closely (cond(F) is
about 900 on the hyperstatic Allegro grasps with 8 and 12 contacts, below 10 on the others). A
step whose design is the maximum-margin fallback is held to FALLBACK_RTOL = 1e-6, the accuracy of
the interior-point solve that both backends make of it.
"""

from __future__ import annotations

import dataclasses
import tempfile
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from scipy.linalg import null_space

from hybrid_grasp import compiled_control, decompose, load_scenario
from hybrid_grasp.controller import ControlStep, HybridClosureController
from hybrid_grasp.exceptions import (
    ConfigurationError,
    FrictionFallbackWarning,
    InfeasibleInternalForces,
    ShapeError,
)
from hybrid_grasp.experiment import build_controller
from hybrid_grasp.internal_forces import InternalForceOptimizer
from hybrid_grasp.problems import load_problem
from hybrid_grasp.qp import QPSolution
from hybrid_grasp.simulation import Simulator
from hybrid_grasp.subspaces import projector
from hybrid_grasp.trajectory import DesiredMotion, MotionSettings
from tests.random_grasps import hybrid_grasp_of, random_grasps
from tests.test_compiled import RTOL, close

EPS = float(np.finfo(float).eps)
#: Designs known only to a solver's tolerance. The maximum-margin fallback's is solved by
#: Clarabel, in both backends (the reference optimiser takes such a step over), to its
#: interior-point tolerance on an optimal face that only a 1e-7 regularisation makes unique:
#: inputs that differ by round-off give designs that differ by up to about 1e-4 relative (4e-5
#: seen on random hands). A QP whose active set has more rows than variables cannot be polished
#: and keeps ProxQP's iterate (eps_abs = 1e-8). From such a step on, the design-dependent results
#: are left out; the value each attains (the fallback's margin, the norm of the QP's forces,
#: which the optimum makes stationary) is held to INEXACT_RTOL.
INEXACT_RTOL = 1e-6
#: The results that depend on the designs of this and the earlier steps (through the integral).
DESIGNED = ("tau", "f_predicted", "Lambda u_I", "Lambda f~_d", "design f", "design margins",
            "design's cone margins")
#: Registry grasps the controller can step (a~ > 0, E~_P2 G_OJ of full row rank: not the
#: single joint, whose grasp is indeterminate, nor the locked 30 x 40 hand, a~ = 0).
CONTROLLED = ("paper", "allegro-envelope", "allegro-4", "allegro-8", "allegro-12",
              "allegro-hybrid", "allegro-active", "mixed-joint", "continuous-planar",
              "three-link-planar")
#: The run: this many control periods of 1 ms.
STEPS = 12


class Shadow:
    """Steps the compiled and the reference controller at the same states; the run follows the
    reference's torque. ``pairs`` holds (compiled step, reference step) per sampling instant."""

    def __init__(self, compiled: HybridClosureController, reference: HybridClosureController):
        assert compiled.compiled and not reference.compiled
        self.compiled, self.reference = compiled, reference
        self.period = reference.period
        self.pairs: list[tuple[ControlStep, ControlStep]] = []

    def reset(self, state) -> None:
        self.compiled.reset(state)
        self.reference.reset(state)
        self.pairs = []

    def __call__(self, t, state, f_measured):
        tau_c = self.compiled(t, state, f_measured)
        tau_r = self.reference(t, state, f_measured)
        self.pairs.append((self.compiled.last, self.reference.last))
        assert tau_c.shape == tau_r.shape
        return tau_r

    def report(self):
        return {}


def _pair(grasp, motion, settings=None, design=None, **options) -> Shadow:
    """The compiled and the reference controller, each with its own optimiser (``design``: the
    optimiser's InternalForceSettings, or a dict of its fields)."""
    def optimizer():
        if isinstance(design, dict):
            return InternalForceOptimizer(**design)
        return InternalForceOptimizer(design)

    return Shadow(*(HybridClosureController(grasp, motion, settings, optimizer=optimizer(),
                                            backend=backend, **options)
                    for backend in ("compiled", "python")))


def _hold_still(key: str, design=None, **options) -> tuple[Shadow, Simulator]:
    """A registry grasp held at its initial pose, least-norm forces where it is hyperstatic
    (default design: the default optimiser with the maximum-margin fallback, as some of these
    grasps cannot hold their object inside the cones)."""
    design = {"fallback": True} if design is None else design
    grasp = load_problem(key)
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    kin = grasp.initial_state()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hyperstatic = decompose(kin.J, kin.G_O).classes.hyperstatic
    return (_pair(grasp, motion, design=design, least_norm=hyperstatic, **options),
            Simulator(grasp))


def _paper(**options) -> tuple[Shadow, Simulator]:
    scenario = load_scenario()
    grasp = load_problem("paper")
    base = build_controller(scenario, grasp)
    return (_pair(grasp, base.motion, base.settings, design=scenario.internal_forces, **options),
            Simulator(grasp))


def _rtol(step: ControlStep) -> float:
    """RTOL, or eps cond(F)^2 where that is larger (the module docstring)."""
    s = step.state
    F = s.dec.balance_pinv[:, :s.grasp_state.J.shape[1]] @ s.Lambda
    if F.shape[1] == 0:
        return RTOL
    return max(RTOL, EPS * np.linalg.cond(F) ** 2)


def _basis_free(step: ControlStep) -> dict[str, np.ndarray]:
    s = step.state
    E2, Lam = s.E_P2, s.Lambda
    out = {
        "tau": step.tau,
        "f_predicted": step.f_predicted,
        "E2^T u_p": E2.T @ step.u_p,
        "E2^T zeta": E2.T @ step.zeta,
        "E2^T zeta_d": E2.T @ step.zeta_d,
        "E2^T zeta_dot": E2.T @ step.zeta_dot,
        "E2^T zeta_dot_d": E2.T @ step.zeta_dot_d,
        "Lambda u_I": Lam @ step.u_I,
        "Lambda f~_d": Lam @ step.f_tilde_d,
        "Lambda f~": Lam @ step.f_tilde_measured,
        "E_P11^T d_zeta_d": s.E_P11.T @ step.d_zeta_d,
        "P(E_P2)": projector(E2.T),
        "P(Lambda)": projector(Lam),
        "M_W E2": s.M_W @ E2,
        "Q": s.Q,
        "motion outside the SAFC": np.array([step.motion_outside_safc]),
    }
    if step.design is not None:
        out |= {"design f": step.design.f, "design margins": step.design.margins,
                "design's cone margins": step.design.design_margins}
    return out


def _assert_same_run(shadow: Shadow) -> None:
    """Every step's basis-free results agree (relative to the reference's largest entry, or to
    1 in the quantity's SI unit where that is larger: an absolute 1e-12 on small quantities),
    and both orthogonality residuals (eq. (27)) are round-off."""
    assert len(shadow.pairs) >= 2
    after_inexact = False
    for i, (c, r) in enumerate(shadow.pairs):
        assert c.state.orthogonality_residual < 1e-12 and r.state.orthogonality_residual < 1e-12
        rtol = _rtol(r)
        expected, got = _basis_free(r), _basis_free(c)
        assert got.keys() == expected.keys()
        assert (c.design is None) == (r.design is None)
        if c.design is not None:
            assert (c.design.criterion, c.design.fallback) == (r.design.criterion,
                                                               r.design.fallback)
            if r.design.fallback:  # the attained margin, to the interior point's accuracy
                after_inexact = True
                assert close(c.design.design_margins.min(), r.design.design_margins.min(),
                             INEXACT_RTOL, floor=1.0), i
            elif _inexact(c.design) or _inexact(r.design):  # ProxQP's iterate, unpolished
                after_inexact = True
                assert close(np.linalg.norm(c.design.f), np.linalg.norm(r.design.f),
                             INEXACT_RTOL, floor=1.0), i
        for name in expected:
            if not (after_inexact and name in DESIGNED):
                assert close(got[name], expected[name], rtol, floor=1.0), (i, name)


def _inexact(design) -> bool:
    """Whether a design is a QP solution that is not exact on its active set."""
    return isinstance(design.solution, QPSolution) and not design.solution.exact


def _run(shadow: Shadow, sim: Simulator, steps: int = STEPS):
    twist = np.zeros(sim.grasp.D)
    twist[-1] = 0.3  # a rotation about z, projected onto what the grasp allows
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # projected initial twists, fallbacks, rank warnings
        state0 = sim.initial_state(object_twist=twist)
        result = sim.run(shadow, steps * shadow.period, state0)
    return result


@pytest.mark.parametrize("key", CONTROLLED)
def test_the_compiled_step_equals_the_reference_along_a_run(key):
    shadow, sim = _paper() if key == "paper" else _hold_still(key)
    _run(shadow, sim)
    _assert_same_run(shadow)


@pytest.mark.parametrize("options", [
    {"lambda_choice": "paper"},
    {"design_mode": "offline"},
    {"external_wrench": (0.3, -0.2, 0.01)},
    {"K_P": (2e4,), "K_V": (50.0,), "K_I": 30.0},
], ids=("lambda-paper", "offline", "external-wrench", "gains"))
def test_every_controller_option_is_the_same(options):
    shadow, sim = _paper(**options)
    _run(shadow, sim)
    _assert_same_run(shadow)


@pytest.mark.parametrize("key", ["continuous-planar", "mixed-joint"])
def test_a_grasp_without_internal_forces_is_the_same(key):
    """The paper's Lambda on grasps where it is empty (b = 0): the design only checks the
    cones of f0 (in the core, or the reference optimiser where a contact is outside)."""
    shadow, sim = _hold_still(key, lambda_choice="paper")
    _run(shadow, sim)
    _assert_same_run(shadow)
    assert all(c.u_I.size == 0 for c, _ in shadow.pairs)


def test_the_torque_criterion_and_the_posture_task_are_the_same():
    shadow, sim = _hold_still("allegro-4", design={"criterion": "torque"},
                              posture_stiffness=40.0, posture_damping=3.0, K_I=50.0)
    _run(shadow, sim)
    _assert_same_run(shadow)
    assert any(np.abs(c.d_zeta_d).max() > 1e-6 for c, _ in shadow.pairs)


def test_where_the_core_finds_no_design_the_reference_optimiser_decides():
    """Nearly frictionless cones (safety 0.02) and an external pull along x on the paper's
    grasp: no internal force holds it, so the core's QP fails and the reference optimiser falls
    back to the maximum-margin solution with its warning (fallback=True), or raises its error
    (fallback=False), in both backends alike."""
    grasp = load_problem("paper")
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    wrench = (40.0, 0.0, 0.0)
    state = Simulator(grasp).initial_state()
    args = (state.hand_q, state.hand_v, state.object_pose, state.object_twist,
            np.zeros(grasp.Ld))
    shadow = _pair(grasp, motion, design={"fallback": True, "safety": 0.02},
                   external_wrench=wrench)
    shadow.reset(state)
    for controller in (shadow.compiled, shadow.reference):
        with pytest.warns(FrictionFallbackWarning, match="internal forces infeasible"):
            controller.step(0.0, *args)
    c, r = shadow.compiled.last, shadow.reference.last
    assert c.design.fallback and r.design.fallback and c.design.criterion == "margin"
    shadow.pairs = [(c, r)] * 2
    _assert_same_run(shadow)
    errors = []
    for backend in ("compiled", "python"):
        controller = HybridClosureController(
            grasp, motion, external_wrench=wrench,
            optimizer=InternalForceOptimizer(safety=0.02), backend=backend)
        with pytest.raises(InfeasibleInternalForces) as info:
            controller.step(0.0, *args)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


def test_a_design_the_core_does_not_have_runs_in_the_reference():
    grasp = load_problem("paper")
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    for design in ({"cones": "exact"}, {"criterion": "margin"}, {"qp_solver": "clarabel"}):
        controller = HybridClosureController(grasp, motion,
                                             optimizer=InternalForceOptimizer(**design))
        assert not controller.compiled, design
    assert HybridClosureController(grasp, motion).compiled
    assert not HybridClosureController(grasp, motion, backend="python").compiled
    with pytest.raises(ConfigurationError, match="backend"):
        HybridClosureController(grasp, motion, backend="fortran")


def test_a_compiled_steps_record_is_read_only_and_its_state_the_references():
    shadow, sim = _paper()
    _run(shadow, sim, steps=3)
    c, r = shadow.pairs[-1]
    for name in ("tau", "u_p", "u_I", "f_predicted", "zeta"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(c, name)[0] = 1.0
    cs, rs = c.state.grasp_state, r.state.grasp_state
    for name in ("J", "G_O", "points", "object_points", "normals", "tangents", "Jdot_qdot", "c",
                 "M_q", "h_q", "M_Or", "h_Or"):
        assert close(getattr(cs, name), getattr(rs, name), floor=1.0), name
        assert not getattr(cs, name).flags.writeable, name
    assert close(c.state.dyn.h_tilde_q, r.state.dyn.h_tilde_q, floor=1.0)
    assert close(c.state.dyn.h_tilde_Or, r.state.dyn.h_tilde_Or, floor=1.0)
    assert c.state.grasp_state is c.state.grasp_state  # assembled once


def test_bad_states_are_named_as_by_the_reference():
    grasp = load_problem("paper")
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    state = Simulator(grasp).initial_state()
    args = (state.hand_q, state.hand_v, state.object_pose, state.object_twist,
            np.zeros(grasp.Ld))
    messages = []
    for backend in ("compiled", "python"):
        controller = HybridClosureController(grasp, motion, backend=backend)
        found = []
        for i, bad in ((0, state.hand_q[:2]), (1, np.full(grasp.M, np.nan)),
                       (2, state.object_pose.homogeneous), (3, np.zeros(2))):
            wrong = list(args)
            wrong[i] = bad
            with pytest.raises(Exception) as info:
                controller.step(0.0, *wrong)
            found.append((type(info.value).__name__, str(info.value)))
        messages.append(found)
    assert messages[0] == messages[1]


def test_a_step_that_fails_after_the_core_finished_it_leaves_nothing_committed():
    """An error raised after the core finished a step (here the unreachable-motion check, as a
    warning turned into an error would) rolls the core back: the steps that follow are the
    reference's, which never committed that step."""
    shadow, sim = _paper()
    state = Simulator(shadow.compiled.grasp).initial_state()
    shadow.reset(state)
    f = np.zeros(shadow.compiled.grasp.Ld)
    args = (state.hand_q, state.hand_v, state.object_pose, state.object_twist, f)
    for controller in (shadow.compiled, shadow.reference):
        controller.step(0.0, *args)

        def fail(relative, t):
            raise RuntimeError("a warning turned into an error")

        controller._warn_if_unreachable = fail
        with pytest.raises(RuntimeError, match="turned into an error"):
            controller.step(1e-3, *args)
        del controller._warn_if_unreachable
    for k in (2, 3):
        c = shadow.compiled.step(k * 1e-3, *args)
        r = shadow.reference.step(k * 1e-3, *args)
        for name, value in _basis_free(r).items():
            assert close(_basis_free(c)[name], value, _rtol(r), floor=1.0), (k, name)
    assert np.abs(c.u_I - c.f_tilde_d).max() > 1e-6  # the integral is at work: a real check


def _kernel(key: str, **options):
    """A compiled step of a registry grasp's default controller (options override settings;
    ``gains`` overrides the sized gains)."""
    grasp = load_problem(key)
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    gains = options.pop("gains", None)
    controller = HybridClosureController(grasp, motion, least_norm=True, **options)
    controller.reset()
    settings = controller.settings
    core = compiled_control.CompiledControlStep(
        grasp, controller._core_model, settings,
        gains or (controller.K_P, controller.K_V, controller.K_I), controller.external_wrench,
        controller.optimizer.settings)
    state = Simulator(grasp).initial_state()
    return core, controller, state


def _core_step(core, controller, state, *, f=None, twist=None):
    grasp = controller.grasp
    desired = controller.motion.at(0.0)
    if twist is not None:
        desired = dataclasses.replace(desired, twist=twist)
    return core.step(state.hand_q, state.hand_v, state.object_pose.homogeneous,
                     state.object_twist, desired, np.zeros(grasp.Ld) if f is None else f, None)


def test_the_core_refuses_what_does_not_fit_and_names_it():
    core, controller, state = _kernel("paper")
    with pytest.raises(ShapeError, match="the desired twist must have 3 entries, got 2"):
        _core_step(core, controller, state, twist=np.zeros(2))
    with pytest.raises(ShapeError, match="f_measured must have 6 entries, got 2"):
        _core_step(core, controller, state, f=np.zeros(2))
    record = _core_step(core, controller, state)
    assert record.outcome == "done"
    with pytest.raises(ValueError, match="only the latest step, left at design_needed"):
        core.finish(record, np.zeros(3))  # a finished step cannot be finished again
    core.rollback()
    with pytest.raises(ValueError, match="no finished step to undo"):
        core.rollback()
    with pytest.raises(ValueError, match="K_P and K_V must be square"):
        _kernel("paper", gains=(np.eye(2), np.eye(1), np.eye(3)))


def test_gains_sized_for_other_dimensions_end_in_a_dimension_change():
    core, controller, state = _kernel("paper", gains=(np.eye(2), np.eye(2), np.eye(3)))
    record = _core_step(core, controller, state)
    assert record.outcome == "dimension_change"
    assert (record.previous_a_tilde, record.previous_b) == (2, 3)
    assert (record.E_P2.shape[0], record.Lambda.shape[1]) == (1, 3)


def test_a_hyperstatic_grasp_without_least_norm_is_named_by_the_core():
    core, controller, state = _kernel("allegro-8")
    no_least_norm = dataclasses.replace(controller.settings, least_norm=False)
    core = compiled_control.CompiledControlStep(
        controller.grasp, controller._core_model, no_least_norm,
        (controller.K_P, controller.K_V, controller.K_I), controller.external_wrench,
        controller.optimizer.settings)
    record = _core_step(core, controller, state)
    assert record.outcome == "hyperstatic" and record.dim_hyperstatic == 4


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(structure=random_grasps(kinds=("generic", "redundant", "hyperstatic", "pivot", "active")))
def test_the_compiled_step_equals_the_reference_on_random_hands(structure):
    """Random hands the registry does not have (tests/random_grasps.py), planar and spatial:
    three steps of both backends at q0 with a random velocity in ker A_O, holding the initial
    pose (a grasp the controller cannot step, a~ = 0 or E~_P2 G_OJ rank-deficient, is left
    out)."""
    with tempfile.TemporaryDirectory() as folder:
        grasp = hybrid_grasp_of(structure, folder)
    kin = grasp.initial_state()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = decompose(kin.J, kin.G_O)
    assume(dec.dims["a_tilde"] > 0 and dec.safc_fully_driven)
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    shadow = _pair(grasp, motion, design={"fallback": True},
                   least_norm=dec.classes.hyperstatic)
    rng = np.random.default_rng(0)
    x = null_space(kin.A_O) @ rng.normal(size=null_space(kin.A_O).shape[1])
    v, v_O = x[: grasp.M], x[grasp.M:]
    f = rng.normal(size=grasp.Ld)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # fallbacks, conditioning
        for controller in (shadow.compiled, shadow.reference):
            controller.reset()
        for k in range(3):
            c = shadow.compiled.step(k * 1e-3, grasp.q0, v, grasp.object_pose0, v_O, f)
            r = shadow.reference.step(k * 1e-3, grasp.q0, v, grasp.object_pose0, v_O, f)
            shadow.pairs.append((c, r))
    _assert_same_run(shadow)
