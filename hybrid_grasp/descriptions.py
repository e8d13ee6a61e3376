"""Where the hand models live: the project's own URDFs and those of ``example-robot-data``.

``example-robot-data`` (6.x) ships its models, not Python loaders, under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots``. That folder is found from the
installed distribution's file list, never from a hard-coded path. A robot is named by the stem of
its URDF file (``allegro_right_hand``, ``finger_edu``, ...).
"""

from __future__ import annotations

import difflib
import functools
import importlib.metadata
import importlib.resources
from pathlib import Path

from .exceptions import ModelError, RobotNotFound

#: The project's own hand models, shipped in ``urdf/``.
PROJECT_HANDS = ("two_finger_planar", "three_link_planar")


def project_urdf(name: str) -> Path:
    """Path of one of the project's own URDFs (``urdf/<name>.urdf``)."""
    if name not in PROJECT_HANDS:
        raise RobotNotFound(name, _closest(name, PROJECT_HANDS))
    return Path(str(importlib.resources.files("hybrid_grasp.urdf").joinpath(f"{name}.urdf")))


@functools.cache
def example_robot_data_root() -> Path:
    """The ``robots`` folder of the installed ``example-robot-data`` distribution."""
    dist = importlib.metadata.distribution("example-robot-data")
    marker = "share/example-robot-data/robots/"
    for file in dist.files or ():
        text = str(file).replace("\\", "/")
        if marker in text:
            prefix = text[: text.index(marker) + len(marker)]
            return Path(str(dist.locate_file(prefix))).resolve()
    # pragma: no cover - a broken installation
    raise ModelError("example-robot-data is installed without its robots folder")


@functools.cache
def example_robot_urdfs() -> dict[str, Path]:
    """Every URDF of example-robot-data, by file stem (``{"allegro_right_hand": Path, ...}``)."""
    root = example_robot_data_root()
    return {p.stem: p for p in sorted(root.glob("*/**/*.urdf"))}


def example_robot_urdf(name: str) -> Path:
    """Path of the example-robot-data URDF named ``name`` (its file stem)."""
    urdfs = example_robot_urdfs()
    if name not in urdfs:
        raise RobotNotFound(name, _closest(name, urdfs))
    return urdfs[name]


def package_dirs_for(urdf: Path) -> list[str]:
    """Folders against which ``package://`` mesh URIs of a URDF resolve (for visual meshes)."""
    urdf = Path(urdf).resolve()
    dirs = [str(p) for p in urdf.parents][:4]
    try:
        dirs[:0] = [str(example_robot_data_root()), str(example_robot_data_root().parents[1])]
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        pass
    return dirs


def resolve_hand(name_or_path: str | Path) -> Path:
    """A URDF path from a file path, a project hand name or an example-robot-data name."""
    text = str(name_or_path)
    path = Path(text)
    if text.endswith(".urdf") or "/" in text or path.exists():
        if not path.is_file():
            raise ModelError(f"no URDF file {text} (looked for {path.resolve()})")
        return path
    if text in PROJECT_HANDS:
        return project_urdf(text)
    urdfs = example_robot_urdfs()
    if text in urdfs:
        return urdfs[text]
    raise RobotNotFound(text, _closest(text, available_hands()))


def available_hands() -> list[str]:
    """Every hand name :func:`resolve_hand` knows: the project's, then example-robot-data's."""
    return [*PROJECT_HANDS, *sorted(example_robot_urdfs())]


def _closest(name: str, names) -> list[str]:
    """Up to three known names close to a misspelled one."""
    return difflib.get_close_matches(name, list(names), n=3, cutoff=0.6)
