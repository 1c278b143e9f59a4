"""Stress-constraint tensor of each grain from its contact geometry (paper eq. 2).

Loop-force construction (Ball & Blumenfeld, PRL 88, 115505 (2002)).  Going counterclockwise
round grain ``g`` (see :mod:`rgflow.grains.packing`), every corner ``(c_k -> c_{k+1})`` bounds
one loop ``l`` and contributes

* ``r^{gl} = x_{c_{k+1}} - x_{c_k}``: the vector between the grain's two contacts that bound
  ``l``, oriented counterclockwise round the grain (equivalently clockwise round the loop);
* ``R^{gl} = rho^l - rho^g``: from the grain centroid to the loop centroid ``rho^l``.

With ``S^g = sum_l (r^{gl} R^{gl T} + R^{gl} r^{gl T})`` the constraint is

    q^g_kl = e_kp S^g_pq e_ql,       p^g_ijkl = e_ij q^g_kl      (paper eq. 2)

with ``e = [[0, 1], [-1, 0]]``; in d = 2 this is ``q = S - tr(S) I``.  Where it comes from:
the contact force on ``g`` at ``c_k`` is the difference of the loop forces of the two loops
meeting there, so torque balance on ``g`` reads ``sum_l r^{gl} x phi^l = 0``; with a smooth
loop-force field ``phi^l ~ phi + R^{gl} . grad phi`` this is one linear equation on the stress,
whose symmetric part is ``q : s = 0``.

Consequences of the convention, all checked in the tests:

* ``sum_l r^{gl} = 0`` (the grain's contact polygon closes), so ``q^g`` does not depend on
  where the grain centroid is, and is invariant under translations; under a proper rotation
  ``q -> R q R^T``.  A reflection reverses "counterclockwise" and flips the sign of ``q``.
* Each loop's ``r`` vectors also close (``sum_{g in l} r^{gl} = 0``), so summing ``S^g`` over
  the grains of a region leaves only a boundary term whose leading part is antisymmetric:
  the symmetric sum cancels.  On a periodic packing ``sum_g q^g = 0`` exactly, and on a
  lattice with two grains per cell the two grains give ``q^A = -q^B``: the paper's "equal
  results of opposite sign".  A periodic lattice symmetric under inversion through its contact
  points (bond midpoints) has ``q^A = q^B`` too, hence ``q = 0``: torque balance on one grain is
  then implied by symmetry of the stress and gives no constraint.
* The overall sign is the sign of the orientation convention; the constraint ``q : s = 0`` is
  blind to it, but spatial averages of raw ``q`` are not (the sign dilemma,
  :mod:`rgflow.grains.signs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from rgflow.errors import InputError
from rgflow.grains.packing import Packing, minimum_image, polygon_centroid

#: The 2D Levi-Civita symbol of the paper, ``e = [[0, 1], [-1, 0]]``.
LEVI_CIVITA_2D = np.array([[0.0, 1.0], [-1.0, 0.0]])

LoopCentroid = Literal["contacts", "area"]


@dataclass(frozen=True, eq=False)
class GrainConstraints:
    """Per-grain constraint tensors and the corner vectors they were built from.

    Attributes
    ----------
    q : numpy.ndarray, shape (G, 2, 2)
        Raw, signed, un-normalised symmetric constraint tensor of every grain.  NaN for
        boundary grains of an open packing (their torque balance involves the outside).
    interior : numpy.ndarray of bool, shape (G,)
        Grains whose ``q`` is defined.
    corner_grain, corner_loop : numpy.ndarray of int, shape (K,)
        Grain and loop of every corner that bounds a loop.
    r, R : numpy.ndarray, shape (K, 2)
        The corner vectors ``r^{gl}`` and ``R^{gl}``.
    loop_centroids : numpy.ndarray, shape (L, 2)
        Loop centroids ``rho^l`` (unwrapped next to each loop's first contact).
    """

    q: np.ndarray
    interior: np.ndarray
    corner_grain: np.ndarray
    corner_loop: np.ndarray
    r: np.ndarray
    R: np.ndarray
    loop_centroids: np.ndarray


def loop_centroids(packing: Packing, kind: LoopCentroid = "contacts") -> np.ndarray:
    """Centroid ``rho^l`` of every loop.

    Parameters
    ----------
    packing : Packing
    kind : {"contacts", "area"}
        ``"contacts"`` (default, as in the loop-force papers): mean of the loop's contact
        points.  ``"area"``: area centroid of its contact polygon.

    Returns
    -------
    numpy.ndarray, shape (L, 2)
    """
    if kind not in ("contacts", "area"):
        raise InputError(f"kind: expected 'contacts' or 'area', got {kind!r}")
    out = np.empty((packing.n_loops, 2))
    for ell in range(packing.n_loops):
        poly = packing.loop_polygon(ell)
        out[ell] = poly.mean(axis=0) if kind == "contacts" else polygon_centroid(poly)
    return out


def grain_constraints(
    packing: Packing, loop_centroid: LoopCentroid = "contacts"
) -> GrainConstraints:
    """Constraint tensor ``q^g`` of every grain (paper eq. 2, convention in the module doc).

    Parameters
    ----------
    packing : Packing
    loop_centroid : {"contacts", "area"}
        Definition of the loop centroid, see :func:`loop_centroids`.

    Returns
    -------
    GrainConstraints
        ``q`` of shape ``(G, 2, 2)``; ``rgflow.q_to_p(q[:, None])`` gives ``p``.
    """
    rho = loop_centroids(packing, loop_centroid)
    grains, loops, start, end = [], [], [], []
    for g, (gc, cl) in enumerate(zip(packing.grain_contacts, packing.corner_loop, strict=True)):
        nxt = np.roll(gc, -1)
        keep = cl >= 0
        grains.append(np.full(int(keep.sum()), g, dtype=np.int64))
        loops.append(cl[keep])
        start.append(gc[keep])
        end.append(nxt[keep])
    cg = np.concatenate(grains)
    cl = np.concatenate(loops)
    pts = packing.contact_points
    r = minimum_image(pts[np.concatenate(end)] - pts[np.concatenate(start)], packing.cell)
    R = minimum_image(rho[cl] - packing.centroids[cg], packing.cell)
    T = np.zeros((packing.n_grains, 2, 2))
    np.add.at(T, cg, r[:, :, None] * R[:, None, :])
    S = T + np.swapaxes(T, -1, -2)
    e = LEVI_CIVITA_2D
    q = np.einsum("kp,gpq,ql->gkl", e, S, e)
    q[~packing.interior] = np.nan
    return GrainConstraints(
        q=q,
        interior=packing.interior.copy(),
        corner_grain=cg,
        corner_loop=cl,
        r=r,
        R=R,
        loop_centroids=rho,
    )
