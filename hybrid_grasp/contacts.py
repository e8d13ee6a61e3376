"""Point contacts as declared, and the contact-layer matrices of eqs. (2)-(4).

A :class:`Contact` is a point on any link of the hand (fingertips, middle phalanges, the palm;
several per link allowed) with its inward normal and friction coefficient. The matrices they define
at a configuration are :func:`grasp_matrix` (G_O) here and the hand Jacobian J, read from the
grasp's Pinocchio model by :class:`hybrid_grasp.grasp.Grasp`.

Conventions:
    * Contacts keep their declared order; each contributes d consecutive rows of J and columns of
      G_O (d = 2 planar: x, y; d = 3 spatial: x, y, z), in world-aligned axes.
    * f (Ld,) stacks the forces applied **by the fingers on the object** [N], world axes.
    * G_O (D, Ld): w_O = G_O f is the wrench on the object about Sigma_O's origin (world axes), and
      G_O^T v_O stacks the velocities of the object's material points at the contacts.
    * Each contact's normal points from the finger into the object (inward). It is fixed to the
      body whose smooth surface the contact lies on (``normal_on``): the finger link (the default:
      an object corner on a link) or the object (a fingertip on a face of the object), and turns
      with that body at every later configuration. The tangents complete a right-handed
      orthonormal frame (spatial: n, t1, t2), chosen at q0 and fixed to the same body
      (:func:`tangent_basis`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import validation
from .exceptions import ConfigurationError, ContactError
from .spatial import cross

DeclarationFrame = Literal["world", "link"]
DECLARATION_FRAMES: tuple[DeclarationFrame, ...] = ("world", "link")
NormalBody = Literal["link", "object"]
NORMAL_BODIES: tuple[NormalBody, ...] = ("link", "object")

#: A declared normal may differ from unit length by this much (it is then normalised), so that
#: hand-typed values such as (0.7071, 0.7071) are accepted.
UNIT_TOL = 1e-4


@dataclass(frozen=True)
class Contact:
    """A point contact, as the user declares it; validated and normalised on construction.

    Attributes:
        link: name of the hand link carrying the contact (any link, the palm included).
        point: contact point [m], in world coordinates at the initial configuration
            (``frame="world"``) or in the link's frame (``frame="link"``). 2-vectors in planar mode.
        normal: inward normal (from the finger into the object), same frame as ``point``; unit to
            within 1e-4, stored normalised.
        mu: Coulomb friction coefficient, > 0.
        frame: ``"world"`` or ``"link"``.
        name: a label for reports (default ``"C<index>"``, given by the grasp).
        normal_on: the body the normal is fixed to, ``"link"`` (default) or ``"object"`` (see the
            module docstring); either way the point is declared on the link.

    Raises:
        ContactError: naming the field (``point``, ``normal``, ``mu``, ``frame``, ``link``,
            ``name``) and what was found.
    """

    link: str
    point: Sequence[float]
    normal: Sequence[float]
    mu: float
    frame: DeclarationFrame = "world"
    name: str | None = None
    normal_on: NormalBody = "link"

    def __post_init__(self):
        try:
            if not isinstance(self.link, str) or not self.link:
                raise ConfigurationError("link", self.link, "a link name (a non-empty string)")
            point = validation.vector(self.point, "point", (2, 3), bound=validation.MAX_LENGTH,
                                      what="a finite 2- or 3-vector [m]")
            normal = validation.vector(self.normal, "normal", point.size,
                                       what=f"a finite {point.size}-vector like the point")
            mu = validation.real(self.mu, "mu", positive=True)
            validation.choice(self.frame, "frame", DECLARATION_FRAMES)
            validation.choice(self.normal_on, "normal_on", NORMAL_BODIES)
            if self.name is not None and (not isinstance(self.name, str) or not self.name):
                raise ConfigurationError("name", self.name, "a non-empty string")
        except ConfigurationError as exc:
            raise ContactError(exc.detail, field=exc.name) from exc
        norm = float(np.linalg.norm(normal))
        if norm == 0.0:
            raise ContactError(f"must be a non-zero {point.size}-vector, got {list(self.normal)}",
                               field="normal")
        if abs(norm - 1.0) > UNIT_TOL:
            raise ContactError(f"must be a unit vector (to {UNIT_TOL:g}), got {normal.tolist()} "
                               f"(norm {norm:.9g})", field="normal")
        object.__setattr__(self, "point", tuple(point.tolist()))
        object.__setattr__(self, "normal", tuple((normal / norm).tolist()))
        object.__setattr__(self, "mu", mu)


def tangent_basis(normal: np.ndarray, d: int) -> np.ndarray:
    """Unit tangents completing unit normals to right-handed frames.

    Args:
        normal: (3,) or a stack (L, 3) of unit normals.
        d: 2 (planar) or 3 (spatial).
    Returns:
        (d - 1, 3) or (L, d - 1, 3). Planar: t = z x n. Spatial: t1 is the world axis least aligned
        with n, made orthogonal to n; t2 = n x t1.
    """
    n = np.asarray(normal, float)
    if d == 2:
        t = np.stack([-n[..., 1], n[..., 0], np.zeros_like(n[..., 0])], axis=-1)
        return t[..., None, :]
    axis = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
    t1 = axis - n * np.sum(n * axis, axis=-1, keepdims=True)
    t1 = t1 / np.linalg.norm(t1, axis=-1, keepdims=True)
    return np.stack([t1, cross(n, t1)], axis=-2)


def grasp_matrix(r: np.ndarray, d: int) -> np.ndarray:
    """G_O (D, L d) of eq. (2)-(4) for contacts at r = p_C - p_O (L, 3), world axes.

    Column block i is [I; [r_i x]] (planar: [[1, 0], [0, 1], [-r_y, r_x]]). G_O is affine in r:
    G_O = G_0 + B r (a constant pattern and a constant linear map, built once per (L, d)).
    """
    L = r.shape[0]
    constant, linear = _grasp_matrix_map(L, d)
    return constant + (linear @ r.reshape(-1)).reshape(constant.shape)


@functools.cache
def _grasp_matrix_map(L: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """G_0 (D, L d) and B (D L d, 3 L) with vec(G_O) = vec(G_0) + B vec(r) (row-major)."""
    D = 3 if d == 2 else 6
    constant = np.zeros((D, L * d))
    linear = np.zeros((D, L * d, L, 3))
    for i in range(L):
        for k in range(d):
            constant[k, i * d + k] = 1.0
        if d == 2:  # moment row: -r_y f_x + r_x f_y
            linear[2, 2 * i, i, 1] = -1.0
            linear[2, 2 * i + 1, i, 0] = 1.0
            continue
        for row, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):  # (r x f)_row = r_a f_b - r_b f_a
            linear[3 + row, 3 * i + b, i, a] = 1.0
            linear[3 + row, 3 * i + a, i, b] = -1.0
    linear = linear.reshape(D * L * d, 3 * L)
    constant.setflags(write=False)
    linear.setflags(write=False)
    return constant, linear


def grasp_matrix_block(r: np.ndarray, d: int) -> np.ndarray:
    """G_Oij (D, d) of eq. (2) for one contact at r = p_C - p_O (world axes)."""
    return grasp_matrix(np.asarray(r, float).reshape(1, 3), d)
