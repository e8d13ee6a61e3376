"""Coulomb friction cones at point contacts, eq. (9): the library's only cone implementation.

A contact force f_i (d,) splits into its normal component n_i = f_i . n (n the inward unit
normal, > 0 pushes) and tangential components t_i = (f_i . t_k) along the contact's tangents. It
lies in the friction cone when |t_i| <= mu n_i; its **friction margin** is the slack of that
inequality, mu n_i - |t_i| [N] (>= 0 inside the cone).

Two representations of the cones:

* :func:`pyramid_constraints` - linear rows C f >= l: exact in 2-D (two rows per contact,
  mu n - t >= 0 and mu n + t >= 0), an inscribed pyramid with ``facets`` faces in 3-D (facet j:
  mu cos(pi/k) n - t_j . f >= 0, t_j = cos(2 pi j/k) t1 + sin(2 pi j/k) t2), each with a safety
  factor on mu and a minimum normal force row n >= f_min. Used by the QP of the internal-force
  optimiser and as the simulator's cheap first check.
* :func:`second_order_cones` - the exact cones ||t_i|| <= mu_s n_i for a conic solver.

:func:`split_forces` and :func:`friction_margins` accept stacks (leading dimensions), so recorded
runs are evaluated in one vectorised call.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .exceptions import ShapeError


def _per_contact(f: np.ndarray, L: int, d: int) -> np.ndarray:
    """Forces (..., Ld) or (..., L, d) as (..., L, d)."""
    f = np.asarray(f, float)
    if f.shape[-2:] == (L, d) and not (f.ndim == 1):
        return f
    if f.shape[-1] == L * d:
        return f.reshape(*f.shape[:-1], L, d)
    raise ShapeError(f"contact forces must be (..., {L * d}) or (..., {L}, {d}), got {f.shape}")


def split_forces(normals: np.ndarray, tangents: np.ndarray,
                 f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normal and tangential components of contact forces.

    Args:
        normals: (..., L, 3) inward unit normals.
        tangents: (..., L, d - 1, 3) unit tangents.
        f: (..., Ld) or (..., L, d) contact forces by the fingers on the object [N].
    Returns:
        normal (..., L) [N] and tangential (..., L, d - 1) [N] components.
    """
    L, d = normals.shape[-2], tangents.shape[-2] + 1
    fc = _per_contact(f, L, d)
    normal = (normals[..., :d] * fc).sum(axis=-1)
    tangential = (tangents[..., :d] @ fc[..., None])[..., 0]
    return normal, tangential


def friction_margins(normals: np.ndarray, tangents: np.ndarray, f: np.ndarray,
                     mu: np.ndarray) -> np.ndarray:
    """Exact margins mu n - |t| (..., L) [N]: >= 0 inside the Coulomb cone (arguments as in
    :func:`split_forces`, mu (L,))."""
    normal, tangential = split_forces(normals, tangents, f)
    # |t| by hypot: no overflow of t^2 for forces beyond 1e154 N (a runaway's records)
    return np.asarray(mu, float) * normal - np.hypot.reduce(np.abs(tangential), axis=-1)


@dataclass(frozen=True)
class ConeConstraints:
    """Linear friction constraints C f >= l on stacked contact forces (Ld,).

    Rows come in equal, contiguous groups per contact: the cone faces, then the normal bound.

    Attributes:
        C: (m, Ld) rows.
        l: (m,) bounds [N].
        contact: (m,) index of the contact each row belongs to.
        is_normal_bound: (m,) True for the minimum-normal-force rows (n >= f_min).
    """

    C: np.ndarray
    l: np.ndarray
    contact: np.ndarray
    is_normal_bound: np.ndarray

    def margins_per_contact(self, f: np.ndarray, L: int) -> np.ndarray:
        """Smallest row slack (C f - l) of each contact (L,) [N]: >= 0 when its rows hold."""
        slack = self.C @ f - self.l
        return slack.reshape(L, -1).min(axis=1)


def _check(mu: np.ndarray, L: int, safety: float, d: int, facets: int) -> np.ndarray:
    mu = np.asarray(mu, float).reshape(-1)
    if mu.shape != (L,):
        raise ShapeError(f"mu must have one value per contact ({L}), got shape {mu.shape}")
    if not 0.0 < safety <= 1.0:
        raise ShapeError(f"safety factor must be in (0, 1], got {safety}")
    if d == 3 and facets < 3:
        raise ShapeError(f"a friction pyramid needs at least 3 facets, got {facets}")
    return mu


def pyramid_constraints(normals: np.ndarray, tangents: np.ndarray, mu: np.ndarray, *,
                        safety: float = 1.0, min_normal_force: float = 0.0,
                        facets: int = 8) -> ConeConstraints:
    """Linearised friction cones (see the module docstring).

    Args:
        normals: (L, 3) inward unit normals (world axes).
        tangents: (L, d - 1, 3) unit tangents (world axes).
        mu: (L,) friction coefficients.
        safety: the cones use safety * mu, in (0, 1].
        min_normal_force: lower bound of every normal force [N].
        facets: faces of the inscribed pyramid in 3-D (2-D cones are exact: two rows).
    Returns:
        k + 1 rows per contact, contact after contact (k = 2 in 2-D, ``facets`` in 3-D): the k
        cone faces (bound 0), then n . f_i >= min_normal_force.
    """
    L = normals.shape[0]
    d = tangents.shape[1] + 1
    mu = _check(mu, L, safety, d, facets)
    n = normals[:, :d]  # (L, d)
    k = 2 if d == 2 else facets
    rows = k + 1
    blocks = np.empty((L, rows, d))  # per contact: k cone faces, then the normal row
    if d == 2:
        t = tangents[:, 0, :2]
        slope = (safety * mu)[:, None] * n
        blocks[:, 0] = slope - t
        blocks[:, 1] = slope + t
    else:
        angles = 2.0 * np.pi * np.arange(facets) / facets
        directions = (np.cos(angles)[None, :, None] * tangents[:, None, 0, :]
                      + np.sin(angles)[None, :, None] * tangents[:, None, 1, :])
        slope = safety * mu * np.cos(np.pi / facets)
        blocks[:, :k] = slope[:, None, None] * n[:, None, :] - directions
    blocks[:, k] = n
    C = np.zeros((L, rows, L, d))
    index = np.arange(L)
    C[index, :, index, :] = blocks  # block-diagonal: contact i's rows touch its own d columns
    contact, is_normal, bounds = _row_layout(L, rows)
    return ConeConstraints(C.reshape(L * rows, L * d), bounds * min_normal_force, contact,
                           is_normal)


@functools.cache
def _row_layout(L: int, rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of a cone matrix with ``rows`` rows per contact: its contact, whether it is the
    normal-force row (the last of each group), and the bound per unit minimum normal force."""
    contact = np.arange(L * rows) // rows
    is_normal = np.zeros(L * rows, dtype=bool)
    is_normal[rows - 1::rows] = True
    for a in (contact, is_normal):
        a.setflags(write=False)
    return contact, is_normal, is_normal.astype(float)


@dataclass(frozen=True)
class SecondOrderCones:
    """Exact friction cones ||T_i f_i|| <= mu_s,i (N_i f_i) and N_i f_i >= f_min, per contact.

    Attributes:
        normal_rows: (L, Ld) row i picks contact i's normal force n_i.
        tangent_rows: (L, d - 1, Ld) rows picking its tangential components.
        mu: (L,) the safety-scaled coefficients mu_s = safety * mu.
        min_normal_force: [N].
    """

    normal_rows: np.ndarray
    tangent_rows: np.ndarray
    mu: np.ndarray
    min_normal_force: float

    def margins(self, f: np.ndarray) -> np.ndarray:
        """mu_s n_i - |t_i| (L,) [N] (without the normal bound)."""
        return self.mu * (self.normal_rows @ f) - np.linalg.norm(self.tangent_rows @ f, axis=1)

    def margins_per_contact(self, f: np.ndarray, L: int) -> np.ndarray:
        """Smallest slack of each contact's cone and normal bound (L,) [N], as for
        :class:`ConeConstraints`."""
        return np.minimum(self.margins(f), self.normal_rows @ f - self.min_normal_force)


def second_order_cones(normals: np.ndarray, tangents: np.ndarray, mu: np.ndarray, *,
                       safety: float = 1.0, min_normal_force: float = 0.0) -> SecondOrderCones:
    """The exact cones of the contacts (arguments as in :func:`pyramid_constraints`)."""
    L = normals.shape[0]
    d = tangents.shape[1] + 1
    mu = _check(mu, L, safety, d, 3)
    normal_rows = np.zeros((L, L * d))
    tangent_rows = np.zeros((L, d - 1, L * d))
    for i in range(L):
        normal_rows[i, i * d:(i + 1) * d] = normals[i, :d]
        tangent_rows[i, :, i * d:(i + 1) * d] = tangents[i, :, :d]
    return SecondOrderCones(normal_rows, tangent_rows, safety * mu, float(min_normal_force))
