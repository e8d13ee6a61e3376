"""Tests of hybrid_grasp.simulation.results (the recorded run and its files),
hybrid_grasp.plots.friction_figure and hybrid_grasp.files (the atomic writes)."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

import hybrid_grasp.files as files_module
import hybrid_grasp.plots as plots_module
import hybrid_grasp.simulation.results as results_module
from hybrid_grasp.files import atomic_write
from hybrid_grasp.plots import friction_figure
from hybrid_grasp.problems import load_problem
from hybrid_grasp.simulation import Event, SimulationResult, Simulator

#: How each writer of a result is called: the result's own file methods, and its figure.
WRITERS = {
    "to_csv": lambda result, path: result.to_csv(path),
    "to_json": lambda result, path: result.to_json(path),
    "to_npz": lambda result, path: result.to_npz(path),
    "plot": friction_figure,
}


class _Reporting:
    """Zero torque; reports a scalar and a vector."""

    period = 1e-3

    def reset(self, state):
        self.n = 0

    def __call__(self, t, state, f_measured):
        self.n += 1
        return np.zeros(state.hand_v.shape)

    def report(self):
        return {"count": float(self.n), "pair": np.array([self.n, -self.n], float)}


@pytest.fixture(scope="module")
def result() -> SimulationResult:
    sim = Simulator(load_problem("paper"))
    return sim.run(_Reporting(), 0.005, sim.initial_state(object_twist=[0.0, 0.0, 0.2]))


def _leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


# ---------------------------------------------------------------------- atomic_write
def test_atomic_write_writes_text_and_bytes(tmp_path):
    target = atomic_write(tmp_path / "a.txt", lambda fh: fh.write("hello\n"))
    assert target.read_text() == "hello\n"
    atomic_write(tmp_path / "b.bin", lambda fh: fh.write(b"\x00\x01"), binary=True)
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert _leftovers(tmp_path) == []


def test_atomic_write_failure_leaves_no_file(tmp_path):
    def half_then_fail(fh):
        fh.write("half a file")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(tmp_path / "out.csv", half_then_fail)
    assert not (tmp_path / "out.csv").exists()
    assert _leftovers(tmp_path) == []


def test_atomic_write_failure_keeps_the_previous_file(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")
    os.chmod(target, 0o640)

    def fail(fh):
        fh.write("new")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, fail)
    assert target.read_text() == "old"
    atomic_write(target, lambda fh: fh.write("new"))
    assert target.read_text() == "new"
    assert (target.stat().st_mode & 0o777) == 0o640  # the replaced file keeps its mode
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("method", ["to_csv", "to_json", "to_npz", "plot"])
def test_a_failure_mid_write_leaves_no_target(result, tmp_path, monkeypatch, method):
    """Every writer goes through atomic_write: make the write itself fail half-way."""
    real = files_module.atomic_write

    def failing(path, write, *, binary=False):
        def broken(fh):
            write(fh)  # the whole content ...
            raise OSError("no space left on device")  # ... then the failure before the rename

        return real(path, broken, binary=binary)

    for module in (files_module, results_module, plots_module):  # wherever it is looked up
        monkeypatch.setattr(module, "atomic_write", failing)
    target = tmp_path / f"run.{method}"
    with pytest.raises(OSError, match="no space"):
        WRITERS[method](result, target)
    assert not target.exists()
    assert _leftovers(tmp_path) == []


# ---------------------------------------------------------------------- the result
def test_result_shapes_and_read_only(result):
    T = result.n_records
    assert T == 6  # t = 0, 1, ..., 5 ms
    np.testing.assert_allclose(result.t, np.arange(6) * 1e-3, atol=1e-15)
    assert result.q.shape == (T, 8) and result.v.shape == (T, 7)
    assert result.object_pose.shape == (T, 3) and result.object_twist.shape == (T, 3)
    assert result.tau.shape == (T, 4)
    assert result.forces.shape == (T, 3, 2)
    assert result.normal_forces.shape == (T, 3) and result.tangential_forces.shape == (T, 3, 1)
    assert result.friction_margins.shape == (T, 3)
    np.testing.assert_allclose(
        result.friction_margins,
        result.mu * result.normal_forces - np.abs(result.tangential_forces[:, :, 0]),
        atol=1e-14,
    )
    np.testing.assert_allclose(result.energy, result.kinetic_energy + result.potential_energy)
    assert result.controller["count"].shape == (T,)
    assert result.controller["pair"].shape == (T, 2)
    with pytest.raises(ValueError):
        result.t[0] = 1.0
    with pytest.raises(ValueError):
        result.controller["pair"][0, 0] = 1.0
    assert result.contact_names == ("C11", "C12", "C21")
    assert len(result.joint_names) == 4


def test_summary_and_to_dict(result):
    text = result.summary()
    for word in ("planar", "rk4", "C11", "C21", "constraint violation", "energy"):
        assert word in text
    data = result.to_dict()
    json.dumps(data)  # plain data
    assert data["forces"][0][0] == list(result.forces[0, 0])
    back = SimulationResult.from_dict(data)
    np.testing.assert_array_equal(back.forces, result.forces)
    assert back.events == result.events


def test_csv_has_a_header_and_one_row_per_record(result, tmp_path):
    path = result.to_csv(tmp_path / "run.csv")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert header[0] == "t"
    for column in ("q_0", "v_6", "object_theta", "object_wz", "tau_finger1_joint1", "f_C11_x",
                   "f_C21_y", "fn_C12", "ft_C12", "margin_C21", "position_violation",
                   "velocity_violation", "energy", "count", "pair_0", "pair_1"):
        assert column in header
    assert len(body) == result.n_records
    table = np.array(body, float)
    np.testing.assert_array_equal(table[:, header.index("t")], result.t)  # exact: repr floats
    np.testing.assert_array_equal(table[:, header.index("f_C21_y")], result.forces[:, 2, 1])
    np.testing.assert_array_equal(table[:, header.index("pair_1")], result.controller["pair"][:, 1])


def test_json_and_npz_round_trip(result, tmp_path):
    loaded = SimulationResult.from_dict(json.loads(result.to_json(tmp_path / "r.json").read_text()))
    np.testing.assert_array_equal(loaded.friction_margins, result.friction_margins)
    from_npz = SimulationResult.from_npz(result.to_npz(tmp_path / "r.npz"))
    for name in ("t", "q", "v", "forces", "energy", "tangential_forces"):
        np.testing.assert_array_equal(getattr(from_npz, name), getattr(result, name))
    np.testing.assert_array_equal(from_npz.controller["pair"], result.controller["pair"])
    assert from_npz.events == result.events
    assert from_npz.mode == "planar" and from_npz.dt == result.dt
    assert _leftovers(tmp_path) == []


def test_plot_writes_a_png(result, tmp_path):
    path = friction_figure(result, tmp_path / "run.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_events_serialise():
    event = Event("slip", 0.002, 20, 1, "C12", -0.1, "contact C12 left its friction cone")
    assert event.to_dict() == {"kind": "slip", "t": 0.002, "step": 20, "contact": 1,
                               "contact_name": "C12", "value": -0.1,
                               "message": "contact C12 left its friction cone"}
    assert Event(**event.to_dict()) == event
