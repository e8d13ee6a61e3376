"""Writing files that are never half-written: atomic writes, CSV tables, JSON documents, and
folders that appear only when complete.

Every file the library writes goes through :func:`atomic_write`: the bytes go to a temporary file in
the target's folder, which then replaces the target with :func:`os.replace`. An error (or a signal)
while writing leaves the previous target (or no target), and the temporary file is removed; a
process killed outright (SIGKILL) can leave a hidden ``.<name>.*.tmp`` file, which
:func:`remove_stale_temporaries` cleans.

A folder of results (a run's) is written by :func:`staged_folder`: into a hidden sibling
``.<name>.partial-<pid>``, renamed to ``<name>`` once everything is in it. A folder with its
final name is therefore complete; an interrupted run leaves at most a ``.partial-<pid>`` folder
(none after Ctrl-C or an error; one after SIGKILL), which the next staged write in the same parent
folder removes once that process no longer exists.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO

import numpy as np

from .exceptions import ConfigurationError

#: Suffix of the temporary files of :func:`atomic_write`.
TEMPORARY_SUFFIX = ".tmp"
#: Marker of a folder being written by :func:`staged_folder`: ``.<name>.partial-<pid>``.
PARTIAL_MARKER = ".partial-"


def atomic_write(
    path: str | os.PathLike, write: Callable[[IO], None], *, binary: bool = False
) -> Path:
    """Write a file atomically: ``write(file)`` fills a temporary file that then replaces ``path``.

    The temporary file lives in the target's folder (so :func:`os.replace` is atomic), is flushed
    and fsynced before the replacement, and is removed if ``write`` raises; the exception
    propagates and any previous file at ``path`` is left untouched. Text files are UTF-8 with
    ``newline=""``. The target keeps its permission bits if it existed (else 0o644).

    Returns:
        The target path.
    """
    target = Path(path)
    try:
        mode = target.stat().st_mode & 0o777
    except FileNotFoundError:
        mode = 0o644
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                    suffix=TEMPORARY_SUFFIX)
    try:
        if binary:
            handle = os.fdopen(fd, "wb")
        else:
            handle = os.fdopen(fd, "w", encoding="utf-8", newline="")
        with handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, mode)
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise
    return target


def write_csv(path: str | os.PathLike, columns: Sequence[tuple[str, np.ndarray]]) -> Path:
    """A CSV table, atomically: one header line, then one row per entry of the (T,) columns.

    Floats are written with ``repr`` (17 significant digits: they read back exactly); NaN is
    written as ``nan``.
    """
    header = [name for name, _ in columns]
    table = np.column_stack([np.asarray(c, float) for _, c in columns]) if columns \
        else np.zeros((0, 0))

    def write(fh: IO) -> None:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        for row in table:
            writer.writerow([repr(float(x)) for x in row])

    return atomic_write(path, write)


def json_ready(value):
    """Plain data for strict JSON: numpy arrays and numbers as lists and floats, mappings and
    sequences converted throughout, infinities as the strings ``"inf"`` and ``"-inf"``, NaN as
    ``None`` (not computed)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    x = float(value)
    if math.isnan(x):
        return None
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def write_json(path: str | os.PathLike, document, *, strict: bool = True) -> Path:
    """A JSON document, atomically, indented; ``strict`` refuses NaN and infinities (not JSON)."""
    text = json.dumps(document, indent=2, allow_nan=not strict)
    return atomic_write(path, lambda fh: fh.write(text + "\n"))


def remove_stale_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that a killed :func:`atomic_write` left in ``folder``.

    Returns:
        The files removed.
    """
    removed = []
    for candidate in Path(folder).glob(f".*{TEMPORARY_SUFFIX}"):
        with contextlib.suppress(FileNotFoundError):
            candidate.unlink()
            removed.append(candidate)
    return removed


def check_new_folder(target: str | os.PathLike, name: str = "out_dir") -> Path:
    """Check, before any long work, that ``target`` can become a new folder of results: it does
    not exist (or is an empty folder) and its parent can be created and written.

    Raises:
        ConfigurationError: naming ``name``, the path and the reason.
    """
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise ConfigurationError(name, str(target), "a folder (it is a file)")
    if target.is_dir() and any(target.iterdir()):
        raise ConfigurationError(name, str(target), "a new or empty folder (it holds files, of "
                                 "another run perhaps: choose another or remove it)")
    for ancestor in target.parents:
        if ancestor.exists():
            if not ancestor.is_dir():
                raise _uncreatable(name, target, f"{ancestor} is a file")
            break
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _uncreatable(name, target, f"{exc.strerror}: {exc.filename}") from None
    if not os.access(target.parent, os.W_OK | os.X_OK):
        raise _uncreatable(name, target, f"cannot write in {target.parent}")
    return target


def _uncreatable(name: str, target: Path, reason: str) -> ConfigurationError:
    return ConfigurationError(name, str(target), f"a folder that can be created ({reason})")


@contextlib.contextmanager
def staged_folder(target: str | os.PathLike, name: str = "out_dir") -> Iterator[Path]:
    """A folder that appears under its name only when complete (see the module docstring).

    Yields the hidden staging folder to write into; on a normal exit it is renamed to ``target``
    (which must not exist, or be an empty folder); on any exception (Ctrl-C included) it is
    removed and the exception propagates. Stale staging folders of dead processes in the same
    parent are removed first.

    Raises:
        ConfigurationError: ``target`` cannot be created (see :func:`check_new_folder`).
    """
    target = check_new_folder(target, name)
    remove_stale_partials(target.parent)
    staging = target.parent / f".{target.name}{PARTIAL_MARKER}{os.getpid()}"
    try:
        staging.mkdir()
    except OSError as exc:
        raise _uncreatable(name, target, f"{exc.strerror}: {exc.filename}") from None
    try:
        yield staging
        with contextlib.suppress(FileNotFoundError):
            target.rmdir()  # an empty folder given as the target
        os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def remove_stale_partials(folder: str | os.PathLike) -> list[Path]:
    """Remove the staging folders of :func:`staged_folder` in ``folder`` whose process no longer
    runs (a SIGKILLed run's).

    Returns:
        The folders removed.
    """
    removed = []
    for candidate in Path(folder).glob(f".*{PARTIAL_MARKER}*"):
        pid_text = candidate.name.rsplit(PARTIAL_MARKER, 1)[1]
        if not candidate.is_dir() or not pid_text.isdigit() or _process_exists(int(pid_text)):
            continue
        shutil.rmtree(candidate, ignore_errors=True)
        removed.append(candidate)
    return removed


def _process_exists(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def toml_text(document: dict) -> str:
    """A TOML document for the data of a scenario file: tables, arrays of tables, strings,
    booleans, finite numbers and (nested) lists of them; floats are written with ``repr`` (they
    read back exactly).

    Raises:
        ConfigurationError: a value TOML cannot hold (None, NaN, infinity, another type).
    """
    lines: list[str] = []
    _toml_table(document, (), lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_toml(path: str | os.PathLike, document: dict) -> Path:
    """A TOML document (:func:`toml_text`), atomically."""
    text = toml_text(document)
    return atomic_write(path, lambda fh: fh.write(text))


def _toml_table(table: dict, path: tuple[str, ...], lines: list[str]) -> None:
    nested = {k: v for k, v in table.items() if isinstance(v, dict) or (
        isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
    for key, value in table.items():
        if key not in nested:
            lines.append(f"{_toml_key(key)} = {_toml_value(value, (*path, key))}")
    for key, value in nested.items():
        full = ".".join(_toml_key(k) for k in (*path, key))
        if isinstance(value, dict):
            lines += ["", f"[{full}]"]
            _toml_table(value, (*path, key), lines)
        else:
            for entry in value:
                lines += ["", f"[[{full}]]"]
                _toml_table(entry, (*path, key), lines)


def _toml_key(key: str) -> str:
    return key if key and all(c.isalnum() or c in "_-" for c in key) else json.dumps(key)


def _toml_value(value, path: tuple[str, ...]) -> str:
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating) and np.isfinite(value):
        return repr(float(value))
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(v, path) for v in value) + "]"
    raise ConfigurationError(".".join(path), value, "a string, a boolean, a finite number or a "
                             "list of them (TOML)")
