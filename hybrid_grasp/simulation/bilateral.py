"""The paper's contact model: every contact a bilateral point-coincidence constraint (Sec. III).

The equations solved are eq. (12) for the hand, eq. (13) for the object and the no-slip constraint
eq. (3) differentiated once, on the grasp's one Pinocchio model (hand + object joint):

    M_q q'' + h_q + J^T f = tau,    M_Or v_O' + h_Or = G_O f,
    J q'' + J' q' = G_O^T v_O' + omega x (omega x r_i)   (per contact, r_i = p_Ci - p_O).

Each contact is a ``RigidConstraintModel`` of type ``CONTACT_3D`` between the finger-link point and
the object's material point; Pinocchio's ``constraintDynamics`` solves them (proximal iterations
with damping ``proximal_mu`` = 1e-12, three iterations in practice; a planar model's z rows are
identically zero and the damping keeps their multipliers at zero). Each constraint frame is
attached to the finger link and world-aligned at the initial configuration; the multipliers
``data.lambda_c`` are expressed in it (``ReferenceFrame.LOCAL``) and are the force applied **on the
finger** (joint 1 of the constraint). Hence the force by finger i on the object, world axes, is
f_i = -R_ci lambda_i, R_ci the constraint frame's rotation (verified against an independent KKT
solve in the tests). The frames being fixed to the links, each link-fixed contact normal is
constant in its frame, so the per-step friction check is one matrix product on lambda; a normal
fixed to the object (``normal_on = "object"``) turns in the link's frame, R_c^T R_O n_O, and its
contact is checked exactly at every step.

**Projection.** The integrators preserve the constraint only to their truncation error. After each
step the state is projected back: one Gauss-Newton step on the point coincidence,
q <- q (+) dq with A dq = -phi(q), and the velocity onto the constraint tangent space,
v <- v - dv with A dv = A v, both of least norm in the **mass metric**
(dv = M^-1 A^T (A M^-1 A^T)^-1 A v, the velocity closest to v in kinetic energy, so the projection
does not pump energy). A is the constraint Jacobian. Both solves reuse the KKT factorisation that
``constraintDynamics`` makes at the state; its accelerations also serve as the next step's first
RK4 stage. A second pass runs when the position correction was not negligible (semi-implicit
Euler, inconsistent inputs), so the velocity ends projected at the corrected configuration.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..contacts import tangent_basis
from ..friction import friction_margins, pyramid_constraints
from ..grasp import Grasp
from .integrators import STEPPERS
from .results import SLIP, Event
from .state import check_state

#: Facets of the inscribed pyramid of the cheap per-step friction check (exact margins follow
#: whenever the pyramid says a force may be outside its cone).
CHECK_FACETS = 8


class BilateralContacts:
    """Closed-chain dynamics of a grasp with bilateral point contacts (see the module docstring).

    Owns its own ``pin.Data`` of the grasp's model (the plant's, apart from the controller's).

    Args:
        grasp: the grasp; its model, contacts and initial state define the constraints.
        proximal_mu: damping of Pinocchio's proximal constraint solver (1e-12 .. 1e-9).
        max_iterations: cap on its proximal iterations (3 are typical).
        integrator: ``"rk4"`` or ``"euler"`` (:mod:`~hybrid_grasp.simulation.integrators`), for
            :meth:`advance`.

    Attributes:
        data: the plant's data; after :meth:`accelerations` it holds lambda_c, the constraint
            frames and the KKT factorisation at that state.
        nc: rows of the constraint Jacobian (3 per contact).
    """

    name = "bilateral"

    def __init__(self, grasp: Grasp, *, proximal_mu: float = 1e-12, max_iterations: int = 20,
                 integrator: str = "rk4"):
        self.grasp = grasp
        model = grasp.model
        self.model = model
        self.data = model.createData()
        L, d = grasp.L, grasp.d
        self.L, self.d, self.nc = L, d, 3 * L
        self.planar = grasp.mode == "planar"
        data0 = model.createData()
        pin.framesForwardKinematics(model, data0, grasp.initial_configuration())
        kin0 = grasp.initial_state()
        self.models = pin.StdVec_RigidConstraintModel()
        normals_c, tangents_c = [], []
        for i, frame_id in enumerate(grasp.frame_ids):
            frame = model.frames[frame_id]
            parent = frame.parentJoint
            # The constraint frame: at the contact point on the link, world-aligned at q0.
            placement1 = pin.SE3(data0.oMi[parent].rotation.T, frame.placement.translation)
            placement2 = pin.SE3(np.eye(3), np.array(grasp.points_in_object[i], float))
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, parent, placement1,
                                          grasp.object_joint, placement2,
                                          pin.ReferenceFrame.LOCAL)
            cm.name = f"contact_{i}"
            self.models.append(cm)
            # Constant in the constraint frame, which is world-aligned at q0.
            n = kin0.normals[i]
            normals_c.append(n)
            tangents_c.append(tangent_basis(n, d))
        self.datas = pin.StdVec_RigidConstraintData()
        for cm in self.models:
            self.datas.append(cm.createData())
        self._cdatas = list(self.datas)
        pin.initConstraintDynamics(model, self.data, self.models, self.datas)
        self._settings = pin.ProximalSettings(1e-13, float(proximal_mu), int(max_iterations))
        self.mu = np.array(grasp.mu, float)
        self._on_object = np.array(grasp.normal_on_object, bool)
        self._normals_c = np.array(normals_c)  # (L, 3), at q0 (the link-fixed ones for good)
        self._tangents_c = np.array(tangents_c)  # (L, d - 1, 3)
        # The cheap check: f = -lambda in the constraint frames; planar lambda rows are (x, y, z).
        pyramid = pyramid_constraints(self._normals_c, self._tangents_c, self.mu,
                                      facets=CHECK_FACETS)
        rows = pyramid.C.reshape(pyramid.C.shape[0], L, d)
        self._check_rows = np.zeros((pyramid.C.shape[0], L, 3))
        self._check_rows[:, :, :d] = -rows  # applied to lambda = -f
        self._check_rows = self._check_rows.reshape(-1, self.nc)
        self._rhs = np.zeros((self.nc + model.nv, 2))
        self._stepper = STEPPERS[integrator]
        self._latest = None  # (q, v, tau_full, a, lambda) at the latest state held or reached
        self._in_slip = np.zeros(L, dtype=bool)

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
        a = self.accelerations(q, v, tau_full)
        lam = self.data.lambda_c.copy()
        self._latest = (q, v, tau_full, a, lam)
        return self.forces(lam)

    def advance(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray, dt: float,
                step: int, t_next: float) -> tuple[np.ndarray, np.ndarray]:
        """One integration step of dt under tau_full, then the projection; the accelerations at
        the start are reused from :meth:`hold` or the previous step when the state is theirs."""
        latest = self._latest
        if latest is not None and all(np.array_equal(a, b) for a, b in
                                      zip(latest[:3], (q, v, tau_full), strict=True)):
            a1 = latest[3]
        else:
            a1 = self.accelerations(q, v, tau_full)
        q, v = self._stepper(self.model, lambda q_, v_: self.accelerations(q_, v_, tau_full),
                             q, v, a1, dt)
        check_state(q, v, step, t_next)
        q, v, a, lam = self.project(q, v, tau_full)
        self._latest = (q, v, tau_full, a, lam)
        return q, v

    def friction_events(self, t: float, step: int) -> tuple[list[Event], bool]:
        """Slip events at the latest state (a force entering the outside of its cone, once per
        episode), and whether some force is outside its cone now."""
        lam = self._latest[4]
        if not self.may_slip(lam):
            self._in_slip[:] = False
            return [], False
        margins = self.friction_margins(lam)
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
        """Constrained accelerations a (nv,) under whole-model torques tau_full (nv,); leaves
        lambda_c, the constraint frames and the KKT factorisation at (q, v) in ``data``."""
        return pin.constraintDynamics(self.model, self.data, q, v, tau_full, self.models,
                                      self.datas, self._settings)

    def forces(self, lam: np.ndarray | None = None) -> np.ndarray:
        """f (L, d): forces by the fingers on the object in world axes, from lambda (3L,) in the
        constraint frames of the latest :meth:`accelerations` state (default its lambda_c)."""
        lam = self.data.lambda_c if lam is None else lam
        f = np.empty((self.L, 3))
        for i, cd in enumerate(self._cdatas):
            f[i] = -(cd.oMc1.rotation @ lam[3 * i: 3 * i + 3])
        return f[:, : self.d]

    def may_slip(self, lam: np.ndarray) -> bool:
        """Whether some force may be outside its cone (inscribed-pyramid check on lambda (3L,),
        or the exact check when some normals are fixed to the object and turn in the constraint
        frames)."""
        if self._on_object.any():
            return bool(self.friction_margins(lam).min() < 0.0)
        return bool((self._check_rows @ lam).min() < 0.0)

    def friction_margins(self, lam: np.ndarray) -> np.ndarray:
        """Exact margins mu f_n - |f_t| (L,) [N] from lambda (3L,) in the constraint frames of the
        latest :meth:`accelerations` state."""
        f_c = -lam.reshape(self.L, 3)[:, : self.d]
        normals, tangents = self._normals_c, self._tangents_c
        if self._on_object.any():  # object-fixed axes, seen from the link's constraint frame
            normals, tangents = normals.copy(), tangents.copy()
            R_O = self.data.oMi[self.grasp.object_joint].rotation
            for i in np.flatnonzero(self._on_object):
                R = self._cdatas[i].oMc1.rotation.T @ R_O
                normals[i] = R @ self.grasp.normals_local[i]
                tangents[i] = self.grasp.tangents_local[i] @ R.T
        return friction_margins(normals, tangents, f_c, self.mu)

    def project(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray):
        """Project (q, v) onto the constraint (see the module docstring).

        Returns:
            (q, v, a, lambda): the projected state, and the accelerations and multipliers under
            tau_full at the state of the last pass (before its correction, which moves the state
            by round-off only).
        """
        rhs = self._rhs
        nc = self.nc
        for _ in range(3):
            a = self.accelerations(q, v, tau_full)
            lam = self.data.lambda_c.copy()
            for i, cd in enumerate(self._cdatas):
                rhs[3 * i: 3 * i + 3, 0] = cd.c1Mc2.translation  # = -phi_i, constraint frame
            jac = pin.getConstraintsJacobian(self.model, self.data, self.models, self.datas)
            rhs[:nc, 1] = jac @ v
            if self.planar:
                rhs[2:nc:3] = 0.0  # the z rows of a planar model are identically zero
            sol = self.data.constraint_chol.solve(rhs)
            dq = sol[nc:, 0]
            q = pin.integrate(self.model, q, dq)
            v = v - sol[nc:, 1]
            if float(dq @ dq) < 1e-20:
                break
        return q, v, a, lam
