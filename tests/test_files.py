"""Tests of hybrid_grasp.files: CSV and JSON documents written atomically, folders that appear
only when complete."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from hybrid_grasp.exceptions import ConfigurationError
from hybrid_grasp.files import (
    PARTIAL_MARKER,
    check_new_folder,
    remove_stale_partials,
    remove_stale_temporaries,
    staged_folder,
    toml_text,
    write_csv,
    write_json,
    write_toml,
)


def test_csv_round_trips_exactly(tmp_path):
    values = np.array([0.1, 1.0 / 3.0, -2.5e-300, math.nan])
    path = write_csv(tmp_path / "t.csv", [("t", np.arange(4.0)), ("x", values)])
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["t", "x"]
    back = np.array([float(r[1]) for r in rows[1:]])
    np.testing.assert_array_equal(back[:3], values[:3])
    assert math.isnan(back[3])


def test_strict_json_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        write_json(tmp_path / "s.json", {"x": math.nan})
    assert not (tmp_path / "s.json").exists()
    assert not list(tmp_path.iterdir())  # no temporary left
    path = write_json(tmp_path / "s.json", {"x": math.nan}, strict=False)
    assert "NaN" in path.read_text()
    assert json.loads(write_json(tmp_path / "ok.json", {"a": [1, 2]}).read_text()) == {"a": [1, 2]}


def test_stale_temporaries_are_removed(tmp_path):
    (tmp_path / ".summary.json.abc123.tmp").write_text("half")
    (tmp_path / "summary.json").write_text("{}")
    removed = remove_stale_temporaries(tmp_path)
    assert [p.name for p in removed] == [".summary.json.abc123.tmp"]
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


# ---------------------------------------------------------------------- staged folders
def test_a_staged_folder_appears_only_when_complete(tmp_path):
    target = tmp_path / "runs" / "one"
    with staged_folder(target) as staging:
        assert staging.parent == target.parent and staging.name.startswith(".one.partial-")
        (staging / "a.txt").write_text("a")
        assert not target.exists()  # nothing under the final name while writing
    assert sorted(p.name for p in target.iterdir()) == ["a.txt"]
    assert [p.name for p in target.parent.iterdir()] == ["one"]


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_staged_folder_leaves_nothing(tmp_path, error):
    target = tmp_path / "two"
    with pytest.raises(error), staged_folder(target) as staging:
        (staging / "half.csv").write_text("t\n0\n")
        raise error()
    assert list(tmp_path.iterdir()) == []


def test_a_used_folder_or_one_under_a_file_is_refused_before_any_work(tmp_path):
    used = tmp_path / "used"
    used.mkdir()
    (used / "summary.json").write_text("{}")
    with pytest.raises(ConfigurationError, match="out_dir must be a new or empty folder"):
        check_new_folder(used)
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigurationError) as info:
        check_new_folder(tmp_path / "file" / "sub" / "run", "--out")
    assert str(info.value) == (f"--out must be a folder that can be created ({tmp_path / 'file'} "
                               f"is a file), got '{tmp_path / 'file' / 'sub' / 'run'}'")
    empty = tmp_path / "empty"
    empty.mkdir()
    with staged_folder(empty) as staging:  # an empty folder may be the target
        (staging / "x").write_text("x")
    assert (empty / "x").read_text() == "x"


def test_stale_partials_of_dead_processes_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    stale = tmp_path / f".old{PARTIAL_MARKER}{int(dead.stdout)}"
    alive = tmp_path / f".other{PARTIAL_MARKER}{os.getppid()}"  # a live process's: kept
    for folder in (stale, alive):
        folder.mkdir()
        (folder / "trajectory.csv").write_text("t\n")
    assert remove_stale_partials(tmp_path) == [stale]
    assert not stale.exists() and alive.exists()


def test_toml_documents_round_trip_and_refuse_what_toml_cannot_hold(tmp_path):
    import tomllib

    document = {"name": "a \"quoted\" name", "flag": True, "n": 3, "x": 0.1 + 0.2,
                "v": [1.0, -2.5e-17, 3], "m": [[1, 2], [3, 4]],
                "table": {"key with space": "s", "deeper": {"y": 1e300}},
                "rows": [{"a": 1}, {"a": 2, "b": [0.5]}]}
    path = write_toml(tmp_path / "doc.toml", document)
    assert tomllib.loads(path.read_text()) == document
    for bad in (math.nan, math.inf, None, {1, 2}):
        with pytest.raises(ConfigurationError) as info:
            toml_text({"table": {"value": bad}})
        assert str(info.value).startswith("table.value must be a string, a boolean, a finite "
                                          "number or a list of them (TOML)")
