"""hybrid_grasp.batch and hybrid_grasp.sampling: datasets analysed row by row, the same bytes on
every engine and number of workers, resumed after an interruption, bad rows reported."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hybrid_grasp.batch import BatchSettings, read_dataset, run_batch, write_dataset
from hybrid_grasp.cli import main, quality_report
from hybrid_grasp.exceptions import ConfigurationError
from hybrid_grasp.files import write_toml
from hybrid_grasp.sampling import sample_grasps, sample_row


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Six sampled grasps (the Allegro hand closed on boxes, perturbed paper grasps) and three
    bad rows: a misspelt key, a line that is not JSON and one with a NaN (not strict JSON)."""
    rows = sample_grasps(6, seed=3, kinds=("box", "paper"), progress=False)
    bad = dict(rows[1], objekt={"mass": 1.0})
    path = write_dataset(tmp_path_factory.mktemp("data") / "grasps.jsonl", [*rows, bad],
                         ids=[f"g{k}" for k in range(7)])
    with path.open("a") as fh:
        fh.write("{not json\n")
        fh.write('{"id": NaN, "scenario": {}}\n')
    return path


def _run(dataset, out, pictures: bool = False, **options):
    report = run_batch(dataset, out, BatchSettings(chunk_size=3, **options), progress=False,
                       pictures=pictures)
    return report, (out / "results.jsonl").read_bytes()


def test_every_engine_gives_the_same_table(dataset, tmp_path):
    """The local engine with 1 and 2 workers and Ray (a local instance) write byte-identical
    results; bad rows are errors that name the culprit, and the others are analysed."""
    report, one = _run(dataset, tmp_path / "one", pictures=True, workers=1)
    _, two = _run(dataset, tmp_path / "two", workers=2)
    _, ray = _run(dataset, tmp_path / "ray", engine="ray", workers=2)
    assert one == two == ray
    assert (report.rows, report.ok, report.errors, report.chunks) == (9, 6, 3, 3)
    results = [json.loads(line, parse_constant=lambda c: pytest.fail(f"{c} in the results"))
               for line in one.decode().splitlines()]
    assert [r["index"] for r in results] == list(range(9))
    assert [r["id"] for r in results[:7]] == [f"g{k}" for k in range(7)]
    assert results[6]["status"] == "error" and "objekt" in results[6]["message"]
    assert results[7]["error"] == "DatasetError"
    assert "line 8 is not strict JSON" in results[7]["message"]
    assert "line 9 is not strict JSON: NaN is not a JSON number" in results[8]["message"]
    for r in results[:6]:
        assert r["status"] == "ok" and r["dims"]["D"] in (3, 6)
        assert 0.0 <= r["mu_star_statics"] <= r["mu_star_commanded"] + 1e-9
    assert (tmp_path / "one" / "results.parquet").is_file()
    assert json.loads((tmp_path / "one" / "batch.json").read_text())["ok"] == 6
    # the pictures: histograms, and the scenes of the least and most demanding grasps
    assert (tmp_path / "one" / "distributions.png").stat().st_size > 10_000
    ranked = sorted((r["mu_star_statics"], r["index"]) for r in results[:6])
    for name in ("best", "worst"):
        assert (tmp_path / "one" / f"{name}.html").stat().st_size > 100_000
    assert ranked[0][0] < ranked[-1][0]


def test_an_interrupted_batch_resumes_without_recomputing(dataset, tmp_path):
    """A chunk missing (a batch stopped before writing it) is the only one computed again, and
    the table is the same."""
    _, first = _run(dataset, tmp_path / "out")
    (tmp_path / "out" / "chunk-00001.jsonl").unlink()
    marker = (tmp_path / "out" / "chunk-00000.jsonl").stat().st_mtime_ns
    report, again = _run(dataset, tmp_path / "out")
    assert report.computed == 1 and again == first
    assert (tmp_path / "out" / "chunk-00000.jsonl").stat().st_mtime_ns == marker


def test_a_folder_of_another_batch_is_refused(dataset, tmp_path):
    """Resuming checks the manifest: other settings (or another dataset) in the same folder are
    refused, naming what differs; a folder with chunks but no manifest too."""
    _run(dataset, tmp_path / "out")
    with pytest.raises(ConfigurationError, match="its chunk_size, measures differ"):
        run_batch(dataset, tmp_path / "out", BatchSettings(chunk_size=4, measures="full"),
                  progress=False, pictures=False)
    (tmp_path / "out" / "manifest.json").unlink()
    with pytest.raises(ConfigurationError, match="no manifest.json"):
        _run(dataset, tmp_path / "out")


def test_flattened_and_parquet_datasets_read_the_same(dataset, tmp_path):
    """The flattened layout (one column per key path, lists as JSON) in a Parquet file gives the
    rows of the nested JSON Lines layout (two rows of one schema: the perturbed paper grasps)."""
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    rows = [read_dataset(dataset)[k] for k in (1, 3)]
    flat = []
    for row in rows:
        record = {"id": row["id"]}
        for table, values in row["scenario"].items():
            if isinstance(values, dict):
                for key, value in values.items():
                    record[f"{table}.{key}"] = json.dumps(value) if isinstance(value, list) \
                        else value
            else:
                record[table] = json.dumps(values) if isinstance(values, list) else values
        flat.append(record)
    columns = sorted({k for r in flat for k in r})
    path = tmp_path / "flat.parquet"
    pq.write_table(pa.table({c: [r.get(c) for r in flat] for c in columns}), path)
    again = read_dataset(path)
    assert [r["scenario"] for r in again] == [r["scenario"] for r in rows]


def test_sampling_is_reproducible_on_any_number_of_workers():
    one = sample_grasps(4, seed=9, kinds=("box", "paper"), progress=False)
    two = sample_grasps(4, seed=9, kinds=("box", "paper"), workers=2, progress=False)
    assert json.dumps(one, sort_keys=True) == json.dumps(two, sort_keys=True)
    assert one[0]["object"]["shape"] == "box" and one[0]["contacts"]
    assert one[1]["object"]["mass"] != one[3]["object"]["mass"]
    assert json.dumps(sample_row(2, seed=9, kinds=("box", "paper")), sort_keys=True) == \
        json.dumps(one[2], sort_keys=True)
    with pytest.raises(ConfigurationError, match="kinds"):
        sample_row(0, kinds=())


def test_the_command_line_samples_and_analyses(tmp_path, capsys):
    data = tmp_path / "sampled.jsonl"
    assert main(["sample", "--out", str(data), "--count", "2", "--kinds", "paper",
                 "--no-progress"]) == 0
    assert f"wrote 2 grasps to {data}" in capsys.readouterr().out
    assert main(["batch", str(data), "--out", str(tmp_path / "res"), "--measures", "full",
                 "--no-progress", "--no-pictures"]) == 0
    assert "2 grasps: 2 ok, 0 with errors" in capsys.readouterr().out
    row = json.loads((tmp_path / "res" / "results.jsonl").read_text().splitlines()[0])
    assert row["epsilon_l1"] > 0.0 and "active_margin" in row
    # the epsilon set: the full set's L1 wrench space and singular values, no L-inf epsilon
    assert main(["batch", str(data), "--out", str(tmp_path / "eps"), "--measures", "epsilon",
                 "--no-progress", "--no-pictures"]) == 0
    capsys.readouterr()
    eps = json.loads((tmp_path / "eps" / "results.jsonl").read_text().splitlines()[0])
    for key in ("epsilon_l1", "volume_l1", "grasp_singular_values", "grasp_isotropy",
                "mu_star_statics", "mu_star_commanded", "passive_capacity", "dims"):
        assert eps[key] == row[key], key
    assert "epsilon_linf" not in eps and "active_margin" not in eps
    with pytest.raises(ConfigurationError, match="measures"):
        BatchSettings(measures="all")
    from hybrid_grasp.batch import MEASURES
    from hybrid_grasp.cli import build_parser

    for measures in MEASURES:  # the command line offers every measure set (and only those)
        args = build_parser().parse_args(["batch", "d.jsonl", "--out", "r", "--measures",
                                          measures])
        assert args.measures == measures
    with pytest.raises(SystemExit):
        build_parser().parse_args(["batch", "d.jsonl", "--out", "r", "--measures", "all"])
    shutil.rmtree(tmp_path / "res")


def test_a_row_has_the_measures_of_its_scenario(tmp_path):
    """A batch row (full measures) holds what ``hybrid-grasp quality --json`` reports for the same
    scenario, with the scenario's own internal-force settings (here not the defaults): every
    measure of the row equal to 1e-9 relative."""
    scenario = sample_grasps(1, seed=5, kinds=("paper",), progress=False)[0]
    scenario["internal_forces"] = {"safety": 1.0, "min_normal_force": 0.2}
    path = write_dataset(tmp_path / "one.jsonl", [scenario])
    scenario_file = write_toml(tmp_path / "one.toml", scenario)
    run_batch(path, tmp_path / "out", BatchSettings(measures="full"), progress=False,
              pictures=False)
    row = json.loads((tmp_path / "out" / "results.jsonl").read_text())
    assert row["status"] == "ok", row
    report = json.loads(json.dumps(quality_report(str(scenario_file), "ext")))
    compared = [k for k in row if k in report]
    assert {"mu_star_statics", "mu_star_commanded", "passive_capacity", "epsilon_l1"} <= \
        set(compared)
    for key in compared:  # (infinities are "inf" strings, which numpy reads)
        np.testing.assert_allclose(np.array(row[key], float), np.array(report[key], float),
                                   rtol=1e-9, err_msg=key)


def test_the_distributions_leave_out_infinite_measures(tmp_path):
    """Rows with infinite measures ("inf" in JSON-ready rows, as mu* above mu_max) and rows
    without a value: the histograms draw the finite values and count the others in the panel's
    title."""
    from hybrid_grasp.plots import measure_distributions

    rows = [{"status": "ok", "mu_star_statics": value, "mu_star_commanded": 0.3,
             "condition_numbers": {"G_O": 2.0}} for value in (0.2, 0.4, "inf", None)]
    path = measure_distributions(rows + [{"status": "error"}], tmp_path / "d.png")
    assert path.stat().st_size > 10_000


def test_the_best_and_worst_scenes_skip_infinite_mu_star(tmp_path):
    """best.html and worst.html show the grasps of the smallest and the largest *finite* mu*
    (a row needing more than mu_max, "inf", is neither)."""
    from hybrid_grasp.batch import write_pictures

    rows = [{"id": k, "scenario": s}
            for k, s in enumerate(sample_grasps(3, seed=2, kinds=("paper",), progress=False))]
    results = [{"index": k, "status": "ok", "mu_star_statics": value,
                "condition_numbers": {"G_O": 1.0}}
               for k, value in enumerate((0.3, "inf", 0.1))]
    write_pictures(rows, results, tmp_path, "grasps.jsonl")
    for name in ("best", "worst"):
        assert (tmp_path / f"{name}.html").stat().st_size > 100_000
