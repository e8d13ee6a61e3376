"""Small URDF hands for tests, written from their parts: links with a collision shape and a
light inertia, one-axis joints."""

from __future__ import annotations

#: A light link's inertial element (0.1 kg).
_INERTIAL = ('<inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" '
             'iyz="0" izz="1e-5"/></inertial>')


def link(name: str, geometry: str | None = None, *, origin: str = "",
         inertial: bool = True) -> str:
    """A link: its collision ``geometry`` (a URDF geometry element's content, e.g.
    ``<sphere radius="0.01"/>``) at ``origin`` (an origin element), a light inertia."""
    collision = (f"<collision>{origin}<geometry>{geometry}</geometry></collision>"
                 if geometry else "")
    return f'<link name="{name}">{_INERTIAL if inertial else ""}{collision}</link>'


def joint(name: str, kind: str, parent: str, child: str, axis: str = "0 0 1", *,
          origin: str = "0 0 0", limit: float = 1.0) -> str:
    """A revolute or prismatic joint with limits +-limit."""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{origin}"/><axis xyz="{axis}"/><limit lower="{-limit}" '
            f'upper="{limit}" effort="100" velocity="1"/></joint>')


def robot(name: str, *parts: str) -> str:
    """The URDF text of a robot made of links and joints."""
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"
