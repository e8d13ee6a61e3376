"""The paper's contact model as the simulator's plant: bilateral point contacts (Sec. III), their
per-step friction check and slip events.

The dynamics (the equations, the constraint frames, the integration step and the projection onto
the constraint) are :mod:`~hybrid_grasp.simulation.bilateral_dynamics`, the readable reference,
or :mod:`~hybrid_grasp.simulation.compiled`, the same operations in the compiled core (the
default). The multipliers lambda_c are the force applied **on the finger** in each contact's
constraint frame, which is fixed to the finger link and world-aligned at q0; the force by finger
i on the object, world axes, is f_i = -R_ci lambda_i. Each link-fixed contact normal is constant
in its frame, so the per-step friction check is one matrix product on lambda (an inscribed
pyramid first, exact margins when it says a force may be outside its cone); a normal fixed to the
object (``normal_on = "object"``) turns in the link's frame, R_c^T R_O n_O, and its contact is
checked exactly at every step.
"""

from __future__ import annotations

import numpy as np

from ..contacts import tangent_basis
from ..friction import friction_margins, pyramid_constraints
from ..grasp import Grasp
from .bilateral_dynamics import BilateralDynamics, constraint_rank
from .compiled import CompiledBilateralDynamics
from .results import SLIP, Event
from .state import out_of_bounds

#: The implementations of the bilateral dynamics: the compiled core, the Python reference.
BACKENDS = {"compiled": CompiledBilateralDynamics, "python": BilateralDynamics}

#: Facets of the inscribed pyramid of the cheap per-step friction check (exact margins follow
#: whenever the pyramid says a force may be outside its cone).
CHECK_FACETS = 8


class BilateralContacts:
    """Closed-chain dynamics of a grasp with bilateral point contacts (see the module docstring):
    the simulator's plant, with its friction checks and slip events.

    Args:
        grasp: the grasp; its model, contacts and initial state define the constraints.
        proximal_mu: damping of Pinocchio's proximal constraint solver (1e-12 .. 1e-9);
            ``None``: 1e-12, or 1e-9 on a hyperstatic grasp
            (:mod:`~hybrid_grasp.simulation.bilateral_dynamics`).
        max_iterations: cap on its proximal iterations (3 are typical); ``None``: 20, or 2 on a
            hyperstatic grasp.
        integrator: ``"rk4"`` or ``"euler"`` (:mod:`~hybrid_grasp.simulation.integrators`), for
            :meth:`advance`.
        backend: ``"compiled"`` (the C++ core,
            :class:`~hybrid_grasp.simulation.compiled.CompiledBilateralDynamics`) or
            ``"python"`` (the reference, :class:`BilateralDynamics`).

    Attributes:
        dynamics: the constrained dynamics, integration step and projection (its own data of the
            grasp's model, apart from the controller's); after :meth:`accelerations` it holds
            lambda_c and the constraint frames at that state.
        nc: rows of the constraint Jacobian (3 per contact).
    """

    name = "bilateral"

    def __init__(self, grasp: Grasp, *, proximal_mu: float | None = None,
                 max_iterations: int | None = None, integrator: str = "rk4",
                 backend: str = "compiled"):
        self.grasp = grasp
        model = grasp.model
        self.model = model
        L, d = grasp.L, grasp.d
        self.L, self.d, self.nc = L, d, 3 * L
        self.dynamics = BACKENDS[backend](grasp, proximal_mu, max_iterations, integrator)
        self.backend = backend
        kin0 = grasp.initial_state()
        # Constant in the constraint frames, which are world-aligned at q0.
        normals_c = np.array(kin0.normals)
        tangents_c = np.array([tangent_basis(n, d) for n in normals_c])
        self.mu = np.array(grasp.mu, float)
        self._on_object = np.array(grasp.normal_on_object, bool)
        self._any_on_object = bool(self._on_object.any())
        self._normals_c = normals_c  # (L, 3), at q0 (the link-fixed ones for good)
        self._tangents_c = tangents_c  # (L, d - 1, 3)
        # The cheap check: f = -lambda in the constraint frames; planar lambda rows are (x, y, z).
        pyramid = pyramid_constraints(self._normals_c, self._tangents_c, self.mu,
                                      facets=CHECK_FACETS)
        rows = pyramid.C.reshape(pyramid.C.shape[0], L, d)
        self._check_rows = np.zeros((pyramid.C.shape[0], L, 3))
        self._check_rows[:, :, :d] = -rows  # applied to lambda = -f
        self._check_rows = self._check_rows.reshape(-1, self.nc)
        self._in_slip = np.zeros(L, dtype=bool)
        self._compiled_margins = backend == "compiled"
        if self._compiled_margins:
            self.dynamics.set_friction(normals_c, tangents_c, self.mu, grasp)

    # ------------------------------------------------------------------ the simulator's plant
    def start(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The run's initial state, projected onto the constraint."""
        q, v, _, _ = self.project(q, v, np.zeros(self.model.nv))
        return q, v

    def measure(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """f (L, d) at (q, v) under the torques held, as a force sensor reads them."""
        self.accelerations(q, v, tau_full)
        return self.forces()

    def hold(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """Start holding tau_full (nv,) at (q, v): the forces f (L, d) it produces there."""
        self.dynamics.hold(q, v, tau_full)
        return self.forces(self.dynamics.latest_lambda)

    def advance(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray, dt: float,
                step: int, t_next: float) -> tuple[np.ndarray, np.ndarray]:
        """One integration step of dt under tau_full, then the projection (the dynamics'
        ``advance``: the accelerations at the start are reused from :meth:`hold` or the previous
        step when the state is theirs).

        Raises:
            SimulationError: the step left a non-finite or runaway state (step ``step``, time
                ``t_next``).
        """
        q, v, within = self.dynamics.advance(q, v, tau_full, dt)
        if not within:
            hint = ""
            if self.dynamics.hyperstatic and not np.all(np.isfinite(q)):
                hint = (f"; the constraint's KKT factorisation failed: this grasp is "
                        f"hyperstatic (rank A_O = {constraint_rank(self.grasp)} < Ld = "
                        f"{self.grasp.Ld}), and proximal_mu = {self.dynamics.proximal_mu:g} may "
                        f"be too small to regularise its dependent rows (the default is 1e-9)")
            raise out_of_bounds(q, v, step, t_next, hint)
        return q, v

    def friction_events(self, t: float, step: int) -> tuple[list[Event], bool]:
        """Slip events at the latest state (a force entering the outside of its cone, once per
        episode), and whether some force is outside its cone now."""
        if self._any_on_object:  # exact margins at every step
            margins = self.latest_margins()
            if min(margins.tolist()) >= 0.0:  # (a few contacts: faster than numpy's min)
                self._in_slip[:] = False
                return [], False
        elif self.may_slip(self.dynamics.latest_lambda):
            margins = self.latest_margins()
        else:
            self._in_slip[:] = False
            return [], False
        outside = margins < 0.0
        names = self.grasp.names
        events = [Event(SLIP, t, step, int(i), names[i], float(margins[i]),
                        f"contact {names[i]} (index {i}) left its friction cone: margin "
                        f"{margins[i]:+.4g} N (mu = {self.mu[i]:g})")
                  for i in np.flatnonzero(outside & ~self._in_slip)]
        self._in_slip = outside
        return events, bool(outside.any())

    def report(self) -> dict[str, np.ndarray]:
        """Records of the contact model at a control instant (none: the forces say it all)."""
        return {}

    # ------------------------------------------------------------------ dynamics
    def accelerations(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """Constrained accelerations a (nv,) under whole-model torques tau_full (nv,); the
        multipliers and constraint frames at (q, v) stay in :attr:`dynamics`."""
        return self.dynamics.accelerations(q, v, tau_full)

    def forces(self, lam: np.ndarray | None = None) -> np.ndarray:
        """f (L, d): forces by the fingers on the object in world axes, from lambda (3L,) in the
        constraint frames of the latest :meth:`accelerations` state (default its lambda_c)."""
        lam = self.dynamics.lambda_c if lam is None else lam
        rotations = self.dynamics.constraint_rotations()
        f = -np.einsum("lij,lj->li", rotations, lam.reshape(self.L, 3))
        return f[:, : self.d]

    def may_slip(self, lam: np.ndarray) -> bool:
        """Whether some force may be outside its cone (inscribed-pyramid check on lambda (3L,),
        or the exact check when some normals are fixed to the object and turn in the constraint
        frames)."""
        if self._any_on_object:
            return bool(self.friction_margins(lam).min() < 0.0)
        return bool((self._check_rows @ lam).min() < 0.0)

    def latest_margins(self) -> np.ndarray:
        """:meth:`friction_margins` of the latest lambda (the latest state held or reached), by
        the compiled core when the dynamics are compiled."""
        if self._compiled_margins:
            return self.dynamics.friction_margins()
        return self.friction_margins(self.dynamics.latest_lambda)

    def friction_margins(self, lam: np.ndarray) -> np.ndarray:
        """Exact margins mu f_n - |f_t| (L,) [N] from lambda (3L,) in the constraint frames of the
        latest :meth:`accelerations` state."""
        f_c = -lam.reshape(self.L, 3)[:, : self.d]
        normals, tangents = self._normals_c, self._tangents_c
        if self._any_on_object:  # object-fixed axes, seen from the link's constraint frame
            normals, tangents = normals.copy(), tangents.copy()
            R_O = self.dynamics.object_rotation()
            rotations = self.dynamics.constraint_rotations()
            for i in np.flatnonzero(self._on_object):
                R = rotations[i].T @ R_O
                normals[i] = R @ self.grasp.normals_local[i]
                tangents[i] = self.grasp.tangents_local[i] @ R.T
        return friction_margins(normals, tangents, f_c, self.mu)

    def project(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray):
        """Project (q, v) onto the constraint (see the module docstring).

        Returns:
            (q, v, a, lambda): the projected state, and the accelerations and multipliers under
            tau_full at the state of the last pass.
        """
        return self.dynamics.project(q, v, tau_full)
