"""Interrupting ``hybrid-grasp run``: Ctrl-C (SIGINT) at several moments and SIGKILL once.

Each case checks what a user finds afterwards: a one-line message naming what was interrupted
and the simulated time reached, exit code 130, and no run folder at all (a folder appears under
its name only when complete); after SIGKILL a hidden ``.partial-<pid>`` folder is left, which the
next run in the same parent folder removes.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time

import pytest

from hybrid_grasp.files import PARTIAL_MARKER
from tests.test_cli import _console_script

FILES = {"trajectory.csv", "summary.json", "result.npz", "figure3.png", "friction.png"}


def _start(out, duration: float) -> subprocess.Popen:
    """The paper's run at dt = 1e-4 s (ten times its scenario's steps: about 1 s of wall time per
    simulated second, so that an interrupt after 0.6 s falls inside the simulation)."""
    process = subprocess.Popen(
        [_console_script(), "run", "--out", str(out), "--duration", str(duration), "--dt",
         "1e-4", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout.readline().startswith("running paper-sec8")  # the run has begun
    return process


@pytest.mark.parametrize("delay", [0.0, 0.6])
def test_ctrl_c_prints_one_line_exits_130_and_writes_nothing(tmp_path, delay):
    out = tmp_path / "run"
    process = _start(out, 1.0)
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.fullmatch(r"hybrid-grasp: run interrupted( at simulated t = \d\.\d{4} s of 1 s)?; "
                        r"nothing was written \(a run folder appears only when complete\)",
                        lines[0]), lines[0]
    if delay > 0.0:
        assert "at simulated t = " in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_sigkill_leaves_only_a_partial_folder_that_the_next_run_removes(tmp_path):
    process = _start(tmp_path / "killed", 1.0)
    time.sleep(0.6)
    process.kill()
    process.communicate(timeout=60)
    left = [p.name for p in tmp_path.iterdir()]
    assert left == [f".killed{PARTIAL_MARKER}{process.pid}"]
    done = subprocess.run([_console_script(), "run", "--out", str(tmp_path / "next"),
                           "--duration", "0.01", "--no-progress"], capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["next"]
    assert {p.name for p in (tmp_path / "next").iterdir()} == FILES
    assert json.loads((tmp_path / "next" / "summary.json").read_text())["duration_s"] > 0


def test_ctrl_c_while_the_package_loads_is_one_line_too(tmp_path):
    process = subprocess.Popen(
        [_console_script(), "run", "--out", str(tmp_path / "run"), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)  # inside the imports (they take about a second)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hybrid-grasp: "), err
    assert "interrupted" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_a_ctrl_c_python_cannot_raise_while_loading_is_not_lost(monkeypatch, capsys):
    """A KeyboardInterrupt raised where Python only reports it (an object's __del__, as in an
    import lock's callback) while the package loads: one line, exit 130, nothing run."""
    import builtins

    from hybrid_grasp import __main__ as entry

    real_import = builtins.__import__

    class Interrupting:
        def __del__(self):
            raise KeyboardInterrupt

    def importing(name, *args, **kwargs):
        if name == "cli":
            Interrupting()  # (collected at once: an unraisable KeyboardInterrupt)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", importing)
    assert entry.main() == 130
    assert capsys.readouterr().err.strip() == \
        "hybrid-grasp: interrupted while starting; nothing was run"
