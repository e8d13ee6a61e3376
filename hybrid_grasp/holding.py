"""Does the grasp really hold? The verdict of a run with frictional contacts.

A run with unilateral Coulomb contacts (:mod:`hybrid_grasp.simulation.frictional`) is compared
with the run of the same scenario under the paper's bilateral contacts (the controller's own model
of its grasp). The grasp is **held** when all of these are true:

* no designed contact slid more than :data:`MAX_SLIP` (1 mm) in total over the object's surface;
* no designed contact was separated (pressing with no force) for more than :data:`MAX_SEPARATION`
  (10 ms) in total;
* the object's pose stayed within :data:`MAX_POSITION_DEVIATION` (1 mm) and
  :data:`MAX_ROTATION_DEVIATION` (1 deg) of the bilateral run's at every common record (the
  active motion the controller commands is the one the designed grasp would make);
* the run was not ended by a lost grasp (``"grasp_lost"``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .simulation import GRASP_LOST, SimulationResult

#: Largest accumulated slip of a designed contact on a held grasp [m].
MAX_SLIP = 1e-3
#: Longest accumulated separation of a designed contact on a held grasp [s].
MAX_SEPARATION = 0.01
#: Largest distance of Sigma_O from its place in the bilateral run on a held grasp [m].
MAX_POSITION_DEVIATION = 1e-3
#: Largest rotation of the object from its attitude in the bilateral run on a held grasp [deg].
MAX_ROTATION_DEVIATION = 1.0


def pose_deviation(result: SimulationResult, reference: SimulationResult | Sequence[pin.SE3]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The object's distance [m] and rotation angle [deg] from the reference run's pose (or from
    given poses, one per record), at the records both have (the first min(T, T_ref) rows; the
    same control instants when both runs use the same period)."""
    poses = ([reference.pose_at(k) for k in range(reference.n_records)]
             if isinstance(reference, SimulationResult) else list(reference))
    n = min(result.n_records, len(poses))
    distance, angle = np.empty(n), np.empty(n)
    for k in range(n):
        a, b = result.pose_at(k), poses[k]
        distance[k] = np.linalg.norm(a.translation - b.translation)
        angle[k] = np.degrees(np.linalg.norm(pin.log3(b.rotation.T @ a.rotation)))
    return distance, angle


def holding_verdict(result: SimulationResult, reference: SimulationResult | None,
                    desired: Sequence[pin.SE3] | None = None) -> dict:
    """The held verdict of a frictional run (see the module docstring) and its figures,
    JSON-ready: per designed contact its accumulated slip [m] and separation [s]; the largest
    penetration [m]; the steps whose frictional problem the solver left unconverged; the pose
    deviation from the bilateral reference run (``None`` without one) and, for information,
    from the ``desired`` poses of Sigma_O at the records (both runs share the controller's
    transient, so the verdict compares the runs); ``held``, and ``why_not`` (the criteria that
    failed)."""
    records = result.contact_records
    slip = records["slip_m"][-1] if result.n_records else np.zeros(len(result.contact_names))
    separated = (records["separated_s"][-1] if result.n_records
                 else np.zeros(len(result.contact_names)))
    names = result.contact_names
    why_not = [f"contact {names[i]} slid {slip[i] * 1e3:.3g} mm (> {MAX_SLIP * 1e3:g} mm)"
               for i in np.flatnonzero(slip > MAX_SLIP)]
    why_not += [f"contact {names[i]} was separated for {separated[i] * 1e3:.3g} ms "
                f"(> {MAX_SEPARATION * 1e3:g} ms)"
                for i in np.flatnonzero(separated > MAX_SEPARATION)]
    why_not += [e.message for e in result.events if e.kind == GRASP_LOST]
    unconverged = records.get("solver_unconverged")
    verdict = {
        "solver_unconverged_steps": (int(np.nanmax(unconverged)) if unconverged is not None
                                     and unconverged.size else 0),
        "slip_m": {name: float(x) for name, x in zip(names, slip, strict=True)},
        "separated_s": {name: float(x) for name, x in zip(names, separated, strict=True)},
        "max_penetration_m": float(np.nanmax(records["penetration_m"], initial=0.0)),
        "max_position_deviation_vs_bilateral_m": None,
        "max_rotation_deviation_vs_bilateral_deg": None,
    }
    if desired is not None:
        distance, angle = pose_deviation(result, desired)
        verdict["max_position_error_vs_desired_m"] = float(np.max(distance, initial=0.0))
        verdict["max_rotation_error_vs_desired_deg"] = float(np.max(angle, initial=0.0))
    if reference is not None:
        distance, angle = pose_deviation(result, reference)
        verdict["max_position_deviation_vs_bilateral_m"] = float(np.max(distance, initial=0.0))
        verdict["max_rotation_deviation_vs_bilateral_deg"] = float(np.max(angle, initial=0.0))
        if distance.max(initial=0.0) > MAX_POSITION_DEVIATION:
            why_not.append(f"the object moved {distance.max() * 1e3:.3g} mm from the bilateral "
                           f"run's pose (> {MAX_POSITION_DEVIATION * 1e3:g} mm)")
        if angle.max(initial=0.0) > MAX_ROTATION_DEVIATION:
            why_not.append(f"the object turned {angle.max():.3g} deg from the bilateral run's "
                           f"attitude (> {MAX_ROTATION_DEVIATION:g} deg)")
    verdict["held"] = not why_not
    verdict["why_not"] = why_not
    return verdict
