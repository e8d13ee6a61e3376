"""The dynamics of the paper's contact model, every contact a bilateral point-coincidence
constraint (Sec. III): the readable reference.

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
solve in the tests).

**Hyperstatic grasps.** When the constraint rows are dependent (rank A_O < Ld), lambda is
determined only up to a vector of ker A^T (an internal force the rigid pins cannot tell); the
proximal iterations from lambda = 0 converge to the least-norm lambda in exact arithmetic, but in
floating point every iteration moves lambda along ker A^T by the rhs's round-off over
``proximal_mu`` (4 N per iteration on the Allegro grasp with 12 contacts at 1e-12), which shows
up as spurious slip events and, through the accelerations' round-off, as energy drift; and at
1e-12 the KKT factorisation of a chain with many dependent rows can fail outright (NaN). So on a
hyperstatic grasp the multipliers are the least-norm ones, lambda projected onto Im A (one
pivoted QR of A per reading, :func:`range_basis`), and the defaults are ``proximal_mu`` = 1e-9
and two iterations: the range part is then converged to (proximal_mu / the Delassus operator's
smallest nonzero eigenvalue)^2, the forces agree with an independent least-squares KKT solve to
about 2e-11 and the energy drift is 1000 times smaller than at 1e-12 (measured on the Allegro
grasps with 8 and 12 contacts).

**Projection.** The integrators preserve the constraint only to their truncation error. After each
step the state is projected back: one Gauss-Newton step on the point coincidence,
q <- q (+) dq with A dq = -phi(q), and the velocity onto the constraint tangent space,
v <- v - dv with A dv = A v, both of least norm in the **mass metric**
(dv = M^-1 A^T (A M^-1 A^T)^-1 A v, the velocity closest to v in kinetic energy, so the projection
does not pump energy). A is the constraint Jacobian. Both solves reuse the KKT factorisation that
``constraintDynamics`` makes at the state; its accelerations also serve as the next step's first
RK4 stage. A second pass runs when the position correction was not negligible (semi-implicit
Euler, inconsistent inputs), so the velocity ends projected at the corrected configuration.

**Two implementations.** :class:`BilateralDynamics` below is the readable reference of the
constrained dynamics, the integration step and the projection; the compiled core
(:mod:`~hybrid_grasp.simulation.compiled`, the default) does the same operations in the same
order in C++ on the same Pinocchio model, and the tests hold the two to 1e-12 relative on every
test grasp. :class:`~hybrid_grasp.simulation.bilateral.BilateralContacts`, the contact model the
simulator talks to, runs on either.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..exceptions import SimulationError
from ..grasp import Grasp
from ..subspaces import svd_subspaces
from .integrators import STEPPERS
from .state import within_bounds

#: Accuracy asked of Pinocchio's proximal constraint solver (absolute and relative).
PROXIMAL_ACCURACY = 1e-13
#: Default damping of the proximal solver and cap on its iterations: with independent constraint
#: rows, and on a hyperstatic grasp (see the module docstring).
PROXIMAL_MU = 1e-12
PROXIMAL_MU_HYPERSTATIC = 1e-9
MAX_ITERATIONS = 20
MAX_ITERATIONS_HYPERSTATIC = 2
#: Rank rule of the constraint Jacobian A: singular values (of A_O, for is_hyperstatic) or QR
#: pivots (of A, for the least-norm multipliers) above this fraction of the largest count.
RANGE_RTOL = 1e-9


def constraint_rank(grasp: Grasp) -> int:
    """rank A_O at q0: the number of independent constraint rows (Ld when none depends on the
    others)."""
    return svd_subspaces(grasp.initial_state().A_O, "A_O", RANGE_RTOL).rank


def is_hyperstatic(grasp: Grasp) -> bool:
    """Whether the grasp's constraint rows are dependent at q0: rank A_O < Ld."""
    return constraint_rank(grasp) < grasp.L * grasp.d


def proximal_settings(hyperstatic: bool, proximal_mu: float | None,
                      max_iterations: int | None) -> tuple[float, int]:
    """(proximal_mu, max_iterations): the given ones, or the defaults for a grasp that is or is
    not hyperstatic (see the module docstring)."""
    if proximal_mu is None:
        proximal_mu = PROXIMAL_MU_HYPERSTATIC if hyperstatic else PROXIMAL_MU
    if max_iterations is None:
        max_iterations = MAX_ITERATIONS_HYPERSTATIC if hyperstatic else MAX_ITERATIONS
    return float(proximal_mu), int(max_iterations)


def range_basis(jacobian: np.ndarray) -> np.ndarray:
    """(nc, r) orthonormal basis of Im A, A = jacobian (nc, nv), from a QR decomposition with
    column pivoting (LAPACK dgeqp3): the first r columns of Q, r the number of |R_ii| above
    RANGE_RTOL |R_00|. A few times cheaper than an SVD, which matters once per step; the rank
    gaps of the constraint Jacobians are wide (kept pivots above 1e-5, dropped ones round-off),
    so the rule decides like the SVD's."""
    Q, R, _ = scipy.linalg.qr(jacobian, mode="economic", pivoting=True)
    pivots = np.abs(np.diag(R))
    rank = int(np.count_nonzero(pivots > RANGE_RTOL * pivots[0])) if pivots.size else 0
    return Q[:, :rank]


def least_norm(jacobian: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """lambda (nc,) projected onto Im A, A = jacobian (nc, nv): the least-norm multipliers with
    the same generalised force A^T lambda."""
    if not (np.isfinite(lam).all() and np.isfinite(jacobian).all()):  # a failed KKT solve
        return np.full_like(lam, np.nan)
    basis = range_basis(jacobian)
    return basis @ (basis.T @ lam)


def constraint_frames(grasp: Grasp) -> tuple[list[int], np.ndarray, int, np.ndarray]:
    """The contacts' constraint frames (see the module docstring), for both implementations.

    Returns:
        (joints1, placements1, joint2, placements2): contact i's link joint and its constraint
        frame in that joint's frame, at the contact point and world-aligned at q0
        (placements1 (L, 4, 4), homogeneous); the object's joint and contact i's material point
        in its frame (placements2 (L, 4, 4), identity rotations).
    """
    model = grasp.model
    data0 = model.createData()
    pin.framesForwardKinematics(model, data0, grasp.initial_configuration())
    joints1 = []
    placements1 = np.empty((grasp.L, 4, 4))
    placements2 = np.empty((grasp.L, 4, 4))
    for i, frame_id in enumerate(grasp.frame_ids):
        frame = model.frames[frame_id]
        joints1.append(int(frame.parentJoint))
        placements1[i] = pin.SE3(data0.oMi[frame.parentJoint].rotation.T,
                                 frame.placement.translation).homogeneous
        placements2[i] = pin.SE3(np.eye(3), np.array(grasp.points_in_object[i], float)).homogeneous
    return joints1, placements1, int(grasp.object_joint), placements2


class BilateralDynamics:
    """The readable reference of the bilateral contacts' dynamics, on Pinocchio's Python API.

    One ``pin.Data`` of the grasp's model (apart from the controller's) and one
    ``RigidConstraintModel`` (``CONTACT_3D``) per contact, on the frames of
    :func:`constraint_frames`.

    Args:
        grasp: the grasp.
        proximal_mu: damping of Pinocchio's proximal constraint solver; ``None``: the default
            (:func:`proximal_settings`).
        max_iterations: cap on its proximal iterations; ``None``: the default.
        integrator: ``"rk4"`` or ``"euler"``, for :meth:`step`.

    Attributes:
        data: the data; after :meth:`accelerations` it holds the raw lambda_c, the constraint
            frames and the KKT factorisation at that state.
        hyperstatic: whether the constraint rows are dependent (:func:`is_hyperstatic`): the
            multipliers read are then the least-norm ones.
    """

    def __init__(self, grasp: Grasp, proximal_mu: float | None, max_iterations: int | None,
                 integrator: str):
        model = grasp.model
        self.model = model
        self.data = model.createData()
        self.planar = grasp.mode == "planar"
        self.nc = 3 * grasp.L
        self.hyperstatic = is_hyperstatic(grasp)
        joints1, placements1, joint2, placements2 = constraint_frames(grasp)
        self.object_joint = joint2
        self.models = pin.StdVec_RigidConstraintModel()
        for i, (joint1, placement1, placement2) in enumerate(
                zip(joints1, placements1, placements2, strict=True)):
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, joint1,
                                          pin.SE3(placement1), joint2, pin.SE3(placement2),
                                          pin.ReferenceFrame.LOCAL)
            cm.name = f"contact_{i}"
            self.models.append(cm)
        self.datas = pin.StdVec_RigidConstraintData()
        for cm in self.models:
            self.datas.append(cm.createData())
        self._cdatas = list(self.datas)
        pin.initConstraintDynamics(model, self.data, self.models, self.datas)
        self.proximal_mu, self.max_iterations = proximal_settings(self.hyperstatic, proximal_mu,
                                                                  max_iterations)
        self._settings = pin.ProximalSettings(PROXIMAL_ACCURACY, self.proximal_mu,
                                              self.max_iterations)
        self._rhs = np.zeros((self.nc + model.nv, 2))
        self._stepper = STEPPERS[integrator]
        self._latest = None  # (q, v, tau_full, a, lambda) at the latest state held or reached

    def accelerations(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """Constrained accelerations a (nv,) under whole-model torques tau_full (nv,); leaves
        lambda_c, the constraint frames and the KKT factorisation at (q, v) in ``data``."""
        return pin.constraintDynamics(self.model, self.data, q, v, tau_full, self.models,
                                      self.datas, self._settings)

    def _jacobian(self) -> np.ndarray:
        """A (nc, nv): the constraint Jacobian at the latest :meth:`accelerations` state."""
        return pin.getConstraintsJacobian(self.model, self.data, self.models, self.datas)

    def _multipliers(self, jacobian: np.ndarray | None = None) -> np.ndarray:
        """A copy of lambda_c, least-norm on a hyperstatic grasp (A given or computed)."""
        lam = self.data.lambda_c.copy()
        if not self.hyperstatic:
            return lam
        return least_norm(self._jacobian() if jacobian is None else jacobian, lam)

    @property
    def lambda_c(self) -> np.ndarray:
        """(3L,) the multipliers of the latest :meth:`accelerations`, in the constraint frames
        (the force on the finger; least-norm on a hyperstatic grasp) [N]."""
        return self._multipliers()

    def constraint_rotations(self) -> np.ndarray:
        """(L, 3, 3) the constraint frames' world rotations at the latest :meth:`accelerations`."""
        return np.array([cd.oMc1.rotation for cd in self._cdatas])

    def object_rotation(self) -> np.ndarray:
        """(3, 3) the object joint's world rotation at the latest :meth:`accelerations`."""
        return self.data.oMi[self.object_joint].rotation

    def step(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray, a1: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One integration step of dt [s] from (q, v) under tau_full; a1 = accelerations there."""
        if np.shape(a1) != (self.model.nv,):
            raise ValueError(f"step: a1 must have nv = {self.model.nv} entries, got shape "
                             f"{np.shape(a1)}")
        return self._stepper(self.model, lambda q_, v_: self.accelerations(q_, v_, tau_full),
                             q, v, a1, dt)

    def hold(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> None:
        """Start holding tau_full (nv,) at (q, v): its accelerations there become the latest
        state's."""
        a = self.accelerations(q, v, tau_full)
        self._latest = (q.copy(), v.copy(), tau_full.copy(), a, self._multipliers())

    def advance(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray,
                dt: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """One :meth:`step` of dt [s] under tau_full, then the projection onto the constraint.

        The accelerations at the start are reused from :meth:`hold` or the previous step when
        (q, v, tau_full) are theirs.

        Returns:
            (q, v, True), the projected state, which becomes the latest; or (q, v, False) when
            the step's state, or the projected one, is not
            :func:`~hybrid_grasp.simulation.state.within_bounds` (the first that is not).
        """
        latest = self._latest
        if latest is not None and all(np.array_equal(a, b) for a, b in
                                      zip(latest[:3], (q, v, tau_full), strict=True)):
            a1 = latest[3]
        else:
            a1 = self.accelerations(q, v, tau_full)
        q, v = self.step(q, v, tau_full, a1, dt)
        if not within_bounds(q, v):
            return q, v, False
        q, v, a, lam = self.project(q, v, tau_full)
        if not within_bounds(q, v):  # the KKT factorisation failed (NaN)
            return q, v, False
        self._latest = (q.copy(), v.copy(), tau_full.copy(), a, lam)
        return q, v, True

    @property
    def latest_lambda(self) -> np.ndarray:
        """(3L,) lambda at the latest state held or reached [N]."""
        if self._latest is None:
            raise SimulationError("no state held yet: hold(q, v, tau) starts a run")
        return self._latest[4]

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
            jac = self._jacobian()
            for i, cd in enumerate(self._cdatas):
                rhs[3 * i: 3 * i + 3, 0] = cd.c1Mc2.translation  # = -phi_i, constraint frame
            rhs[:nc, 1] = jac @ v
            if self.planar:
                rhs[2:nc:3] = 0.0  # the z rows of a planar model are identically zero
            sol = self.data.constraint_chol.solve(rhs)
            dq = sol[nc:, 0]
            q = pin.integrate(self.model, q, dq)
            v = v - sol[nc:, 1]
            size = float(dq @ dq)
            if size < 1e-20 or not np.isfinite(size):  # converged, or the KKT solve failed
                break
        return q, v, a, self._multipliers(jac)  # (data's lambda_c is the last pass's)
