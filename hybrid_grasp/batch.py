"""Grasp datasets analysed in bulk: one row per grasp, results per chunk, resumable, on a process
pool or a Ray cluster.

A **dataset** is a JSON Lines file (``.jsonl``) or a Parquet table (``.parquet``, with
``pyarrow``), one grasp per row, each row a scenario (the keys of a scenario file,
:mod:`hybrid_grasp.scenario`) in one of two layouts:

* nested: a column ``scenario`` holding the scenario as a JSON object (JSON Lines: an object;
  Parquet: a JSON string);
* flattened: one column per key path, ``hand.urdf``, ``object.mass``, ``contacts`` (a list, as
  JSON), ...

plus an optional ``id`` column, copied to the results. A relative URDF or mesh path is read next
to the dataset file.

The **results** folder holds ``chunk-00000.jsonl``, ``chunk-00001.jsonl``, ... (``chunk_size``
rows each, written atomically: a chunk is there complete or not at all, so an interrupted batch
resumes where it stopped and recomputes no finished chunk; ``manifest.json`` records the
dataset's SHA-256 and the settings, and a folder of another batch is refused), then
``results.jsonl`` (and
``results.parquet`` with pyarrow), the chunks concatenated in the dataset's order, and
``batch.json`` (the settings, the counts, the throughput), ``distributions.png`` (histograms of
the measures) and ``best.html``, ``worst.html`` (meshcat scenes of the grasps with the smallest
and the largest ``mu_star_statics``: the friction each needs at rest). Each result row has
``index``, ``id``, ``status`` (``"ok"`` or ``"error"``) and either the measures or ``error`` (the
exception's class) and ``message``: a bad row never stops the batch. The measures of a row
(``measures``):

* ``"fast"``: the decomposition's dims and classes, its condition numbers, the passive capacity
  along the SPFC columns, mu* (statics and commanded);
* ``"epsilon"``: also the L1 wrench space: its Ferrari-Canny epsilon and volume, G_O's singular
  values and isotropy;
* ``"full"``: also the L-inf and exact-cone epsilons, the active margin and the stiffness
  (:mod:`hybrid_grasp.quality`).

Rows are computed by a pure function of the row, so the tables are byte-identical whatever the
engine (``"local"``: a process pool; ``"ray"``: Ray tasks on a local instance or a cluster at
``address``) and the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import warnings
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import validation
from .exceptions import ConfigurationError
from .files import atomic_write, json_ready, write_json
from .internal_forces import InternalForceOptimizer
from .progress import Progress
from .quality import QualitySettings, grasp_quality, rest_design, rest_measures, wrench_space
from .scenario import parse_scenario, parse_scenario_grasp

#: The measure sets of a batch.
MEASURES = ("fast", "epsilon", "full")
#: The engines.
ENGINES = ("local", "ray")


@dataclass(frozen=True)
class BatchSettings:
    """How a batch runs (validated on construction).

    Attributes:
        measures: ``"fast"``, ``"epsilon"`` or ``"full"`` (see the module docstring).
        chunk_size: rows per chunk file.
        engine: ``"local"`` (a process pool) or ``"ray"``.
        workers: processes of the local engine (default: the machine's cores).
        address: the Ray cluster to join (default: start a local instance).
        lambda_choice: the internal-force basis of the designs (``"ext"`` or ``"paper"``).
    """

    measures: str = "fast"
    chunk_size: int = 200
    engine: str = "local"
    workers: int | None = None
    address: str | None = None
    lambda_choice: str = "ext"

    def __post_init__(self):
        validation.choice(self.measures, "measures", MEASURES)
        validation.choice(self.engine, "engine", ENGINES)
        validation.choice(self.lambda_choice, "lambda_choice", ("ext", "paper"))
        object.__setattr__(self, "chunk_size", validation.integer(
            self.chunk_size, "chunk_size", minimum=1, maximum=1_000_000))
        if self.workers is not None:
            object.__setattr__(self, "workers", validation.integer(
                self.workers, "workers", minimum=1, maximum=4096))


# ---------------------------------------------------------------------- datasets
def read_dataset(path: str | os.PathLike) -> list[dict]:
    """The rows of a dataset (JSON Lines or Parquet), each as ``{"id": ..., "scenario": dict}``
    (see the module docstring); a row that is not a scenario becomes ``{"error": message}``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError("dataset", str(path), "an existing .jsonl or .parquet file")
    if path.suffix == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise ConfigurationError("dataset", str(path), "a .jsonl file (reading Parquet "
                                     "needs pyarrow: pip install -e '.[datasets]')") from exc
        records = pq.read_table(path).to_pylist()
    elif path.suffix == ".jsonl":
        records = []
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                records.append(json.loads(line, parse_constant=_refuse_constant))
            except (json.JSONDecodeError, ValueError) as exc:
                message = exc.msg if isinstance(exc, json.JSONDecodeError) else str(exc)
                records.append({"_error": f"line {number} is not strict JSON: {message}"})
    else:
        raise ConfigurationError("dataset", str(path), "a .jsonl or .parquet file")
    return [_row(record) for record in records]


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _row(record: dict) -> dict:
    """One dataset record as ``{"id", "scenario"}`` or ``{"id", "error"}``."""
    if not isinstance(record, dict) or "_error" in record:
        return {"id": None, "error": record.get("_error", "not an object")
                if isinstance(record, dict) else "not an object"}
    ident = record.get("id")
    if "scenario" in record:
        scenario = record["scenario"]
        if isinstance(scenario, str):
            try:
                scenario = json.loads(scenario)
            except json.JSONDecodeError as exc:
                return {"id": ident, "error": f"column scenario is not JSON: {exc.msg}"}
        return {"id": ident, "scenario": scenario}
    nested: dict = {}
    for key, value in record.items():
        if key == "id" or value is None:
            continue
        if isinstance(value, str) and value[:1] in "[{":
            try:
                value = json.loads(value)
            except json.JSONDecodeError:
                pass
        *parents, leaf = key.split(".")
        table = nested
        for part in parents:
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                return {"id": ident, "error": f"column {key!r} is inside {part!r}, which is "
                        "not a table"}
        table[leaf] = value
    return {"id": ident, "scenario": nested}


def write_dataset(path: str | os.PathLike, scenarios: Iterable[dict],
                  ids: Iterable | None = None) -> Path:
    """Write scenarios (dicts) as a JSON Lines dataset (nested layout), atomically."""
    ids = list(ids) if ids is not None else None
    lines = [json.dumps({"id": None if ids is None else ids[k], "scenario": s},
                        sort_keys=True) for k, s in enumerate(scenarios)]
    return atomic_write(path, lambda fh: fh.write("".join(line + "\n" for line in lines)))


# ---------------------------------------------------------------------- one row
def analyse_row(index: int, row: dict, source: str, settings: BatchSettings,
                hands: dict) -> dict:
    """The result of one dataset row (see the module docstring), JSON-ready
    (:func:`~hybrid_grasp.files.json_ready`): never raises for a bad row."""
    out = {"index": index, "id": row.get("id")}
    if "error" in row:
        return {**out, "status": "error", "error": "DatasetError", "message": row["error"]}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (each row's warnings would drown the batch)
            out.update(_measures(row["scenario"], f"{source} row {index}", settings, hands))
        return json_ready({**out, "status": "ok"})
    except Exception as exc:  # a bad row never stops the batch; its error is named
        lines = str(exc).splitlines()
        return {**out, "status": "error", "error": type(exc).__name__,
                "message": (lines[0] if lines else repr(exc))[:500]}


def _measures(data: dict, source: str, settings: BatchSettings, hands: dict) -> dict:
    scenario, grasp = parse_scenario_grasp(data, source=source, hands=hands)
    quality_settings = QualitySettings(directions=0)
    optimizer = InternalForceOptimizer(scenario.internal_forces, fallback=True,
                                       qp_solver="clarabel")  # (one design per row)
    design = rest_design(grasp, grasp.q0, grasp.object_pose0, settings.lambda_choice, optimizer)
    dec = design.dec
    out = {"dims": dec.dims, "classes": dec.classes.to_dict(),
           "condition_numbers": dec.condition_numbers}
    if settings.measures == "full":
        quality = grasp_quality(grasp, design=design, settings=quality_settings).to_dict()
        out.update({k: quality[k] for k in (
            "epsilon_l1", "epsilon_linf", "epsilon_exact", "volume_l1", "grasp_singular_values",
            "grasp_isotropy", "passive_capacity", "active_margin", "mu_star_statics",
            "mu_star_commanded", "stiffness")})
        return out
    rest = rest_measures(design, np.array(grasp.mu, float), quality_settings)
    out.update({k: rest[k] for k in ("passive_capacity", "mu_star_statics", "mu_star_commanded")})
    if settings.measures == "epsilon":
        space = wrench_space(grasp, design.grasp_state, grasp.object_pose0, dec.rtol,
                             quality_settings)
        out.update({"epsilon_l1": space.epsilon_l1, "volume_l1": space.volume_l1,
                    "grasp_singular_values": space.grasp_singular_values,
                    "grasp_isotropy": space.grasp_isotropy})
    return out


def analyse_chunk(rows: list[tuple[int, dict]], source: str, settings: BatchSettings) -> str:
    """The JSON Lines text of a chunk's results (sorted keys: the same bytes on any engine)."""
    hands: dict = {}
    return "".join(json.dumps(analyse_row(i, row, source, settings, hands), sort_keys=True,
                              allow_nan=False) + "\n" for i, row in rows)


# ---------------------------------------------------------------------- the batch
@dataclass(frozen=True)
class BatchReport:
    """What :func:`run_batch` did.

    Attributes:
        rows: rows of the dataset; ok, errors: their outcome.
        chunks: chunk files; computed: of them, how many this call computed (the others were
            there from an interrupted batch).
        seconds: wall time of the computed chunks [s]; rows_per_second: their throughput.
        out_dir: the results folder.
    """

    rows: int
    ok: int
    errors: int
    chunks: int
    computed: int
    seconds: float
    rows_per_second: float | None
    out_dir: Path


def run_batch(dataset: str | os.PathLike, out_dir: str | os.PathLike,
              settings: BatchSettings | None = None, *, progress: bool | None = None,
              pictures: bool = True) -> BatchReport:
    """Analyse every row of a dataset into ``out_dir`` (created if missing; chunks already there
    are kept and not recomputed), then draw its pictures (``pictures``). See the module
    docstring."""
    settings = settings or BatchSettings()
    dataset = Path(dataset).resolve()  # (Ray workers elsewhere read paths next to it)
    rows = read_dataset(dataset)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _check_manifest(out, dataset, settings)
    size = settings.chunk_size
    chunks = [list(enumerate(rows))[k: k + size] for k in range(0, len(rows), size)]
    todo = [c for c in range(len(chunks)) if not _chunk_path(out, c).is_file()]
    source = str(dataset)
    started = time.perf_counter()
    with Progress(len(todo), "grasps (chunks)", show=progress) as bar:
        for done, (c, text) in enumerate(_engine(settings)(
                [(c, chunks[c]) for c in todo], source, settings), 1):
            atomic_write(_chunk_path(out, c), lambda fh, text=text: fh.write(text))
            bar.update(done)
    seconds = time.perf_counter() - started
    merged = "".join(_chunk_path(out, c).read_text(encoding="utf-8")
                     for c in range(len(chunks)))
    atomic_write(out / "results.jsonl", lambda fh: fh.write(merged))
    results = [json.loads(line) for line in merged.splitlines()]
    _write_parquet(out / "results.parquet", results)
    computed_rows = sum(len(chunks[c]) for c in todo)
    report = BatchReport(
        rows=len(rows), ok=sum(r["status"] == "ok" for r in results),
        errors=sum(r["status"] != "ok" for r in results), chunks=len(chunks),
        computed=len(todo), seconds=seconds,
        rows_per_second=computed_rows / seconds if todo and seconds > 0 else None, out_dir=out)
    write_json(out / "batch.json", {"dataset": str(dataset), "settings": asdict(settings),
                                    **{k: v for k, v in asdict(report).items()
                                       if k != "out_dir"}})
    if pictures:
        write_pictures(rows, results, out, source)
    return report


def write_pictures(rows: list[dict], results: list[dict], out: Path, source: str) -> None:
    """distributions.png, and the meshcat scenes best.html and worst.html of the grasps with the
    smallest and the largest finite mu_star_statics (none without such rows)."""
    from .plots import measure_distributions
    from .visualization import export_scene_html

    measure_distributions(results, out / "distributions.png", title=Path(source).name)
    rated = [r for r in results if r["status"] == "ok"
             and isinstance(r.get("mu_star_statics"), int | float)
             and math.isfinite(r["mu_star_statics"])]  # (not "inf": above mu_max)
    if not rated:
        return
    ranked = sorted(rated, key=lambda r: (r["mu_star_statics"], r["index"]))
    for name, result in (("best", ranked[0]), ("worst", ranked[-1])):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            grasp = parse_scenario(rows[result["index"]]["scenario"],
                                   source=f"{source} row {result['index']}").grasp()
        export_scene_html(grasp, None, None, out / f"{name}.html")


def _check_manifest(out: Path, dataset: Path, settings: BatchSettings) -> None:
    """Write the folder's manifest (the dataset's SHA-256, the settings that shape the rows), or
    check that a folder being resumed holds the same batch."""
    manifest = {"dataset_sha256": hashlib.sha256(dataset.read_bytes()).hexdigest(),
                "measures": settings.measures, "chunk_size": settings.chunk_size,
                "lambda_choice": settings.lambda_choice}
    path = out / "manifest.json"
    if path.is_file():
        before = json.loads(path.read_text())
        changed = sorted(k for k in manifest if before.get(k) != manifest[k])
        if changed:
            raise ConfigurationError("out_dir", str(out), f"a new folder, or the batch it holds: "
                                     f"its {', '.join(changed)} differ from this one's")
    elif any(out.glob("chunk-*.jsonl")):
        raise ConfigurationError("out_dir", str(out), "a folder without another batch's chunks "
                                 "(no manifest.json)")
    else:
        write_json(path, manifest)


def _chunk_path(out: Path, c: int) -> Path:
    return out / f"chunk-{c:05d}.jsonl"


def _write_parquet(path: Path, results: list[dict]) -> None:
    """results.parquet (every result as a JSON column next to index, id and status), when
    pyarrow is installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return
    table = pa.table({
        "index": [r["index"] for r in results],
        "id": [None if r["id"] is None else str(r["id"]) for r in results],
        "status": [r["status"] for r in results],
        "result": [json.dumps(r, sort_keys=True) for r in results],
    })
    buffer = pa.BufferOutputStream()
    pq.write_table(table, buffer)
    atomic_write(path, lambda fh: fh.write(buffer.getvalue().to_pybytes()), binary=True)


def _engine(settings: BatchSettings):
    return _local if settings.engine == "local" else _ray


def _local(work: list[tuple[int, list]], source: str, settings: BatchSettings):
    """(chunk, text) as each chunk finishes, on a process pool."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    workers = settings.workers or os.cpu_count() or 1
    if workers == 1 or len(work) <= 1:
        for c, rows in work:
            yield c, analyse_chunk(rows, source, settings)
        return
    with ProcessPoolExecutor(workers) as pool:
        futures = {pool.submit(analyse_chunk, rows, source, settings): c for c, rows in work}
        for future in as_completed(futures):
            yield futures[future], future.result()


def _ray(work: list[tuple[int, list]], source: str, settings: BatchSettings):
    """(chunk, text) as each chunk finishes, as Ray tasks."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigurationError("engine", "ray", "installed: pip install -e '.[cluster]'") \
            from exc
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=settings.address, num_cpus=settings.workers if settings.address is None
                 else None, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(analyse_chunk)
        chunk_of = {task.remote(rows, source, settings): c for c, rows in work}
        pending = list(chunk_of)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield chunk_of[done[0]], ray.get(done[0])
    finally:
        if started_here:
            ray.shutdown()
