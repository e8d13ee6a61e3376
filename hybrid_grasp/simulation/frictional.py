"""The second contact model: unilateral Coulomb contacts that stick, slide and separate.

Where the paper pins each finger point to the object (:mod:`~hybrid_grasp.simulation.bilateral`),
this model lets the hand's collision shapes and the object's shape touch as real bodies do. Every
step of dt is a velocity-level (semi-implicit, impulse-based) time step of the grasp's one
Pinocchio model (hand + object joint):

1. **Contacts from geometry** at the step's configuration q
   (:class:`~hybrid_grasp.contact_detection.ContactDetector`: one ``computeDistances`` over the
   link-object pairs, coal's signed distances): for each touching pair within ``margin`` its
   point on the link p_k, its point on the object, the inward normal n_k and the gap phi_k.
2. **Contact velocities** in each contact's frame R_k = [t1, t2, -n_k] (the cone's axis, the third
   one, points from the object toward the link: a positive normal velocity separates): u = J_c v,
   J_c (3K, nv) = R_k^T (J_link(p_k) - J_object(p_k)), the point Jacobians of the link and the
   object at the contact (Pinocchio's joint Jacobians in ``LOCAL_WORLD_ALIGNED``, shifted to the
   point).
3. **The frictional contact problem**: with the free velocity v_f = v + dt M^-1 (tau - h) (M, h
   from ``computeAllTerms``), the Delassus matrix G = J_c M^-1 J_c^T and
   g = J_c v_f + (stabilisation on the normal rows), find impulses lambda (3K,) [N s] in the
   Coulomb cones ||lambda_t|| <= mu lambda_n with u = G lambda + g, u_n >= 0, u_n lambda_n = 0 and
   maximal dissipation (the exact nonlinear complementarity problem, with De Saxce's correction,
   not its convex relaxation). Pinocchio 4's ``ADMMConstraintSolver`` solves it (``solve_ncp``)
   on a dense Delassus operator, the contacts' cones given as ``PointContactConstraintModel`` s
   with their friction set; ``PGSConstraintSolver`` is the alternative (``solver = "pgs"``).
4. **Update**: v+ = v_f + M^-1 J_c^T lambda, q+ = q (+) dt v+ (``pin.integrate``).

Stabilisation (``baumgarte``, ``slop``): the normal rows ask for u_n >= -phi / dt where the shapes
are apart (phi > 0: they may close the gap within the step, no more) and u_n >= -beta (phi +
slop) / dt where they overlap by more than the slop (a fraction beta of the excess is removed per
step, at most ``max_correction_speed``); a contact inside the slop (1 um) is left where it is.
Penetrations therefore stay below the slop plus what one step of the pressing force makes, do not
drift, and a resting contact does not chatter between touching and apart (which would let it
creep).

The force by the finger on the object at contact k, world axes, is f_k = -R_k lambda_k / dt (the
impulse on the link is R_k lambda_k). Each contact found is credited to the designed contact on
the same moving body whose point on the link or on the object is nearest (each point of a patch
on its own): the credited forces are what a force sensor at the designed contact would read
(:meth:`FrictionalContacts.measure`); contacts on bodies without designed contacts act but are not
measured, with the smallest mu of the grasp. The velocity-product (Coriolis, gyroscopic) term of
the free velocity is taken at the step's start (explicit): a body spinning freely about an unstable
axis gains a little energy (1.4 % over 3 s at dt = 1e-3 for a box tumbling near its intermediate
axis); with contacts, each step's gain is only the penetration correction's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import cho_factor, cho_solve

from .. import validation
from ..contact_detection import ContactDetector, GeometricContact
from ..exceptions import SimulationError
from ..grasp import Grasp
from ..spatial import skew
from .contact_states import MIN_NORMAL_FORCE, ContactStates, StateRules, designed_contact
from .results import Event
from .state import check_state

#: Solvers of the per-step frictional contact problem.
SOLVERS = ("admm", "pgs")
#: A friction impulse within this relative distance of the cone's boundary is saturated.
SATURATION_RTOL = 1e-6


@dataclass(frozen=True)
class FrictionalSettings:
    """Settings of the frictional contact model (validated on construction).

    Attributes:
        solver: ``"admm"`` (Pinocchio's ``ADMMConstraintSolver``) or ``"pgs"``
            (``PGSConstraintSolver``).
        tolerance: absolute and relative feasibility and complementarity tolerance of the solver.
        max_iterations: cap on the solver's iterations per step.
        baumgarte: fraction beta of a penetration beyond ``slop`` removed per step (0 .. 1).
        slop: penetration left uncorrected [m] (a contact resting inside it has no restoring
            velocity, so it does not chatter between touching and apart).
        max_correction_speed: the fastest a penetration is pushed out [m/s] (a grasp closed
            with links a fraction of a millimetre inside the object is eased out, not kicked).
        compliance: regularisation of the Delassus matrix, relative to its largest diagonal
            entry (G + compliance max(diag G) I): a soft contact that yields in proportion to
            its impulse (biases the impulses by about that relative amount; 0: rigid).
        margin: shapes closer than this are contacts [m] (they may close the gap within a step).
        slip_speed, lost_slip, lost_separation: when a designed contact slides and when the
            grasp is lost (:class:`~hybrid_grasp.simulation.contact_states.StateRules`).
        dt: the frictional models' time step [s] (theirs and the MuJoCo peer's are first-order
            in dt, the bilateral model's RK4 fourth-order); ``None``: the simulation's ``dt``.
    """

    solver: str = "admm"
    tolerance: float = 1e-12
    max_iterations: int = 1000
    baumgarte: float = 0.2
    slop: float = 1e-6
    max_correction_speed: float = 1e-3
    compliance: float = 0.0
    margin: float = 1e-3
    slip_speed: float = 1e-6
    lost_slip: float = 0.01
    lost_separation: float = 0.02
    dt: float | None = None

    def __post_init__(self):
        validation.choice(self.solver, "solver", SOLVERS)
        values = {
            "dt": None if self.dt is None else validation.time_step(self.dt, "dt"),
            "tolerance": validation.real(self.tolerance, "tolerance", positive=True, high=1.0),
            "max_iterations": validation.integer(self.max_iterations, "max_iterations",
                                                 minimum=1, maximum=1_000_000),
            "baumgarte": validation.real(self.baumgarte, "baumgarte", nonnegative=True,
                                         high=1.0),
            "slop": validation.real(self.slop, "slop", nonnegative=True,
                                    high=validation.MAX_LENGTH, unit="[m]"),
            "max_correction_speed": validation.real(self.max_correction_speed,
                                                    "max_correction_speed", positive=True,
                                                    unit="[m/s]"),
            "compliance": validation.real(self.compliance, "compliance", nonnegative=True,
                                          high=1.0),
            "margin": validation.real(self.margin, "margin", positive=True,
                                      high=validation.MAX_LENGTH, unit="[m]"),
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)
        rules = self.rules  # (validated there)
        for name in ("slip_speed", "lost_slip", "lost_separation"):
            object.__setattr__(self, name, getattr(rules, name))

    @property
    def rules(self) -> StateRules:
        """The rules of the contact states (slip speed, lost grasp)."""
        return StateRules(self.slip_speed, self.lost_slip, self.lost_separation)


@dataclass(frozen=True)
class StepContacts:
    """The contacts of one frictional step (K found; world axes).

    Attributes:
        found: the K contacts found from geometry at the step's start.
        impulses: (K, 3) lambda in each contact's frame (t1, t2, -n) [N s].
        velocities: (K, 3) contact velocities u after the step, same frames [m/s].
        design: (K,) the designed contact each matches, or -1.
    """

    found: tuple[GeometricContact, ...]
    impulses: np.ndarray
    velocities: np.ndarray
    design: np.ndarray


class FrictionalContacts:
    """Velocity-level time stepping of a grasp with unilateral Coulomb contacts (see the module
    docstring).

    Args:
        grasp: the designed grasp; its model is the plant, its object's shape and its hand's
            collision shapes touch, its contacts are where forces are measured.
        settings: :class:`FrictionalSettings`.

    Attributes:
        last: the :class:`StepContacts` of the latest step (``None`` before the first).
        states: the designed contacts' :class:`~hybrid_grasp.simulation.contact_states.
            ContactStates` (the slip of a patch is its fastest point's).
    """

    name = "frictional"

    def __init__(self, grasp: Grasp, settings: FrictionalSettings | None = None):
        self.grasp = grasp
        self.settings = settings or FrictionalSettings()
        self.model = grasp.model
        self.data = grasp.model.createData()
        self.detector = ContactDetector(grasp.hand, grasp.object,
                                        tolerance=self.settings.margin)
        self.mu = np.array(grasp.mu, float)
        self.planar = grasp.mode == "planar"
        model = self.model
        self._link_joint = {f.name: f.parentJoint for f in model.frames}
        self._design_joint = np.array([model.frames[i].parentJoint for i in grasp.frame_ids])
        self._design_placements = [model.frames[i].placement for i in grasp.frame_ids]
        # the solver's cones (point contacts carrying a Coulomb cone), per tuple of mus
        self._cone_sets: dict[tuple, tuple] = {}
        self.last: StepContacts | None = None
        self.states = ContactStates(grasp.names, grasp.mu, self.settings.rules)
        self._measured = np.zeros((grasp.L, grasp.d))
        self.unconverged = 0  # steps whose solve ended above the tolerance
        self._frames = np.zeros((0, 3, 3))
        s = self.settings
        if s.solver == "admm":
            self._solver = pin.ADMMConstraintSolver()
            self._solver_settings = pin.ADMMSolverSettings()
            self._result = pin.ADMMSolverResult()
        else:
            self._solver = pin.PGSConstraintSolver()
            self._solver_settings = pin.PGSSolverSettings()
            self._result = pin.PGSSolverResult()
        ss = self._solver_settings
        ss.max_iterations = s.max_iterations
        ss.absolute_feasibility_tol = ss.absolute_complementarity_tol = s.tolerance
        ss.relative_feasibility_tol = ss.relative_complementarity_tol = s.tolerance
        ss.stat_record = False
        ss.solve_ncp = True  # the exact Coulomb problem, not its convex relaxation

    # ------------------------------------------------------------------ the simulator's plant
    def start(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The run's initial state (as given: unilateral contacts need no projection); the
        records of any earlier run are cleared."""
        self.states = ContactStates(self.grasp.names, self.grasp.mu, self.settings.rules)
        self._measured = np.zeros((self.grasp.L, self.grasp.d))
        self.last = None
        self.unconverged = 0
        return q, v

    def measure(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """f (L, d): the designed contacts' forces in the latest step (impulses / dt), the reading
        of a force sensor at each (zero before the first step and where nothing touches)."""
        return self._measured.copy()

    def hold(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """Start holding tau_full at (q, v): the forces recorded with it are the latest step's
        (a velocity-level model knows a torque's forces only after a step)."""
        return self._measured.copy()

    def advance(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray, dt: float,
                step: int, t_next: float) -> tuple[np.ndarray, np.ndarray]:
        """One frictional step of dt (:meth:`step`), then the designed contacts' records."""
        q, v = self.step(q, v, tau_full, dt)
        check_state(q, v, step, t_next)
        last = self.last
        d = self.grasp.d
        L = self.grasp.L
        measured = np.zeros((L, 3))
        pressing, saturated = np.zeros(L, dtype=bool), np.zeros(L, dtype=bool)
        speeds = np.zeros(L)
        for k, i in enumerate(last.design):
            if i < 0:
                continue
            impulse = last.impulses[k]
            measured[i] += -(self._frames[k] @ impulse) / dt
            if impulse[2] / dt > MIN_NORMAL_FORCE:
                pressing[i] = True
                speeds[i] = max(speeds[i], float(np.linalg.norm(last.velocities[k, :2])))
                saturated[i] |= bool(np.linalg.norm(impulse[:2]) >= self.mu[i] * impulse[2]
                                     * (1.0 - SATURATION_RTOL))
        self._measured = measured[:, :d]
        self.states.update(pressing, speeds, saturated, dt,
                           max((-c.gap for c in last.found), default=0.0), len(last.found))
        return q, v

    def friction_events(self, t: float, step: int) -> tuple[list[Event], bool]:
        """The designed contacts' events of the latest step and whether one slides or is
        separated (:meth:`~hybrid_grasp.simulation.contact_states.ContactStates.events`)."""
        return self.states.events(t, step)

    def report(self) -> dict[str, np.ndarray]:
        """The designed contacts' records at a control instant
        (:meth:`~hybrid_grasp.simulation.contact_states.ContactStates.report`), and
        ``solver_unconverged``: the steps since the run's start whose frictional problem the
        solver left above its tolerance (within ``max_iterations``)."""
        return {**self.states.report(), "solver_unconverged": np.array([float(self.unconverged)])}

    # ------------------------------------------------------------------ one step
    def step(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray, dt: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """Advance the whole model's (q (nq,), v (nv,)) by dt [s] under the generalised torques
        tau_full (nv,); the step's contacts are left in :attr:`last`."""
        model, data, grasp = self.model, self.data, self.grasp
        pin.computeAllTerms(model, data, q, v)
        factor = cho_factor(data.M)  # (computeAllTerms fills the upper triangle)
        v_free = v + dt * cho_solve(factor, tau_full - data.nle)
        hand_q, object_pose = grasp.split(q)[:2]
        found = tuple(self.detector.find(hand_q, object_pose))
        if not found:
            self.last = StepContacts((), np.zeros((0, 3)), np.zeros((0, 3)),
                                     np.zeros(0, dtype=int))
            self._frames = np.zeros((0, 3, 3))
            return pin.integrate(model, q, dt * v_free), v_free
        frames = self._contact_frames(np.array([c.normal for c in found]))
        J_c = self._contact_jacobian(found, frames)
        Minv_JT = cho_solve(factor, J_c.T)
        G = J_c @ Minv_JT
        G = 0.5 * (G + G.T)
        G[np.diag_indices_from(G)] += self.settings.compliance * float(np.max(np.diag(G)))
        g = J_c @ v_free
        gaps = np.array([c.gap for c in found])
        s = self.settings
        push = np.maximum(s.baumgarte * np.minimum(gaps + s.slop, 0.0) / dt,
                          -s.max_correction_speed)  # (penetration beyond the slop: pushed out)
        g[2::3] += np.where(gaps > 0.0, gaps / dt, push)
        design = self._match(found, data)
        mus = np.array([self.mu[i] if i >= 0 else float(np.min(self.mu)) for i in design])
        impulses = self._solve(G, g, mus)
        v_next = v_free + Minv_JT @ impulses
        velocities = (J_c @ v_next).reshape(-1, 3)
        self.last = StepContacts(found, impulses.reshape(-1, 3), velocities, design)
        self._frames = frames
        return pin.integrate(model, q, dt * v_next), v_next

    def _contact_frames(self, normals: np.ndarray) -> np.ndarray:
        """R (K, 3, 3) = [t1, t2, -n] for inward normals (K, 3): tangents, then the axis from the
        object toward the link (planar grasps: the normals' in-plane part, t2 = z, the direction
        no planar velocity has; spatial: t2 normal to n and a fixed helper axis, so that nearby
        normals get nearby frames)."""
        if self.planar:
            normals = normals * [1.0, 1.0, 0.0]
            normals = normals / np.linalg.norm(normals, axis=1)[:, None]
            t2 = np.tile([0.0, 0.0, 1.0], (len(normals), 1))
        else:
            helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
            t2 = np.cross(normals, helper)
            t2 /= np.linalg.norm(t2, axis=1)[:, None]
        t1 = np.cross(t2, -normals)
        t1 /= np.linalg.norm(t1, axis=1)[:, None]
        return np.stack([t1, t2, -normals], axis=2)

    def _contact_jacobian(self, found, frames: np.ndarray) -> np.ndarray:
        """J_c (3K, nv): contact velocities in the contact frames (link point minus object point,
        both at the contact), from the joint Jacobians computeAllTerms left in ``data``."""
        rows = np.empty((3 * len(found), self.model.nv))
        object_joint = self.grasp.object_joint
        for k, contact in enumerate(found):
            point = contact.point
            relative = (self._point_jacobian(self._link_joint[contact.link], point)
                        - self._point_jacobian(object_joint, point))
            rows[3 * k: 3 * k + 3] = frames[k].T @ relative
        return rows

    def _point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """(3, nv) world velocity of the material point of a joint's body at the world point."""
        if joint == 0:
            return np.zeros((3, self.model.nv))
        J = pin.getJointJacobian(self.model, self.data, joint, pin.LOCAL_WORLD_ALIGNED)
        return J[:3] - skew(point - self.data.oMi[joint].translation) @ J[3:]

    def _match(self, found, data) -> np.ndarray:
        """The designed contact (index, or -1) each contact found belongs to
        (:func:`~hybrid_grasp.simulation.contact_states.designed_contact`; each point of a patch
        on its own)."""
        on_links = np.array([data.oMi[j].act(self._design_placements[i].translation)
                             for i, j in enumerate(self._design_joint.tolist())])
        on_object = np.array([data.oMi[self.grasp.object_joint].act(p)
                              for p in self.grasp.points_in_object])
        return np.array([designed_contact(self._link_joint[c.link], c.point, c.object_point,
                                          self._design_joint, on_links, on_object)
                         for c in found], dtype=int)

    def _solve(self, G: np.ndarray, g: np.ndarray, mus: np.ndarray) -> np.ndarray:
        """Impulses lambda (3K,) of the frictional contact problem (G, g) with friction mus (K,)."""
        key = tuple(mus.tolist())
        if key not in self._cone_sets:
            models, datas = pin.StdVec_ConstraintModel(), pin.StdVec_ConstraintData()
            for mu in mus:
                cone = pin.PointContactConstraintModel(self.model, 0)  # (only its cone is read)
                cone.setFriction(float(mu))
                models.append(cone)
                datas.append(cone.createData())
            self._cone_sets[key] = (models, datas)
        models, datas = self._cone_sets[key]
        delassus = pin.DelassusOperatorDense(G)
        self._solver.solve(delassus, g, models, datas, self._solver_settings, self._result)
        impulses = np.array(self._result.retrieveConstraintImpulses())
        self.iterations, self.converged = self._result.iterations, self._result.converged
        self.unconverged += not self.converged
        if not np.all(np.isfinite(impulses)):
            raise SimulationError(f"the frictional contact solver returned non-finite impulses "
                                  f"for {len(mus)} contacts")
        return impulses
