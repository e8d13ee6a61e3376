"""Writing files that are never half-written: atomic writes, CSV tables, JSON documents.

Every file the library writes goes through :func:`atomic_write`: the bytes go to a temporary file in
the target's folder, which then replaces the target with :func:`os.replace`. An error (or a signal)
while writing leaves the previous target (or no target), and the temporary file is removed; a
process killed outright (SIGKILL) can leave a hidden ``.<name>.*.tmp`` file, which
:func:`remove_stale_temporaries` cleans.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

import numpy as np

#: Suffix of the temporary files of :func:`atomic_write`.
TEMPORARY_SUFFIX = ".tmp"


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
