"""Mesh files for tests: convex point sets written as STL triangulations (ASCII, their hull)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull


def write_stl(path: Path, vertices: np.ndarray) -> Path:
    """Write the convex hull of vertices (n, 3) as an ASCII STL file; returns the path."""
    hull = ConvexHull(vertices)
    with open(path, "w") as fh:
        fh.write("solid hull\n")
        for face in hull.simplices:
            fh.write("facet normal 0 0 0\nouter loop\n")
            fh.writelines(f"vertex {float(x)!r} {float(y)!r} {float(z)!r}\n"
                          for x, y, z in vertices[face])
            fh.write("endloop\nendfacet\n")
        fh.write("endsolid hull\n")
    return path
