"""Tests of hybrid_grasp.files: CSV and JSON documents written atomically."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from hybrid_grasp.files import remove_stale_temporaries, write_csv, write_json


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
