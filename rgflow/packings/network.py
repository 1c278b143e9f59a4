"""From disks and pairwise contact forces to a validated :class:`rgflow.grains.Packing`.

Pure numerics (no engine, no files).  :func:`assemble_packing` is the one road from raw
contact data (a simulation, a LAMMPS dump, a photoelastic solver's adjacency list, a text
pair) onto the packing type:

* contact points of disks: ``x_a + n (r_a - delta / 2)``, with ``n`` the unit vector from
  ``a`` to ``b`` and ``delta = r_a + r_b - |x_b - x_a|`` the overlap (the middle of the overlap
  region; for a gap, ``delta < 0``, the middle of the gap);
* a contact listed twice (``a b`` and ``b a``, as photoelastic solvers report each grain's
  own estimate) is merged, its forces averaged in the common frame of
  :mod:`rgflow.grains.packing`; the largest disagreement is recorded in the provenance;
* rattlers: grains with fewer than two contacts are removed, iteratively (removing one can
  leave a neighbour with one contact).  Then, so that the cells of the network are well
  defined, contacts that are bridges of the contact graph (a bridge has one and the same
  cell on both sides) are removed, and only the largest connected component is kept; the
  grains so removed are recorded with the rattlers, and the number of contacts dropped that
  carried force is in the provenance (``pruned_force_contacts``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["assemble_packing", "contacts_from_disks", "prune_network"]

from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rgflow.errors import InputError
from rgflow.grains.packing import Packing, minimum_image


def contacts_from_disks(
    positions, radii, cell=None, *, gap_tolerance: float = 0.0
) -> np.ndarray:
    """Pairs of disks that overlap or touch: ``|x_b - x_a| <= r_a + r_b + gap_tolerance``.

    Parameters
    ----------
    positions : array_like, shape (G, 2)
    radii : array_like, shape (G,)
    cell : array_like, shape (2, 2), optional
        Periodic box; must be rectangular (diagonal) for the neighbour search.
    gap_tolerance : float
        Largest gap still counted as a contact (``>= 0``), in length units.

    Returns
    -------
    numpy.ndarray of int, shape (C, 2)
        Sorted pairs ``a < b``, each once.
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    if gap_tolerance < 0:
        raise InputError(f"gap_tolerance: expected >= 0, got {gap_tolerance}")
    reach = 2.0 * float(r.max()) + gap_tolerance
    if cell is None:
        tree = cKDTree(x)
    else:
        box = np.asarray(cell, dtype=float)
        if abs(box[0, 1]) > 0 or abs(box[1, 0]) > 0:
            raise InputError("cell: contacts_from_disks needs a rectangular (diagonal) box")
        sides = np.diag(box)
        tree = cKDTree(np.mod(x, sides), boxsize=sides)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    d = minimum_image(x[pairs[:, 1]] - x[pairs[:, 0]], None if cell is None else np.asarray(cell))
    dist = np.linalg.norm(d, axis=1)
    keep = dist <= r[pairs[:, 0]] + r[pairs[:, 1]] + gap_tolerance
    out = np.sort(pairs[keep], axis=1).astype(np.int64)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def _bridges(n: int, edges: np.ndarray) -> np.ndarray:
    """Boolean mask of the bridges of an undirected multigraph-free graph (iterative Tarjan)."""
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for e, (a, b) in enumerate(edges):
        adj[a].append((b, e))
        adj[b].append((a, e))
    disc = np.full(n, -1, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    is_bridge = np.zeros(edges.shape[0], dtype=bool)
    t = 0
    for root in range(n):
        if disc[root] >= 0:
            continue
        disc[root] = low[root] = t
        t += 1
        stack = [(root, -1, 0)]
        while stack:
            v, pe, i = stack[-1]
            if i < len(adj[v]):
                stack[-1] = (v, pe, i + 1)
                w, e = adj[v][i]
                if e == pe:
                    continue
                if disc[w] < 0:
                    disc[w] = low[w] = t
                    t += 1
                    stack.append((w, e, 0))
                else:
                    low[v] = min(low[v], disc[w])
            else:
                stack.pop()
                if stack:
                    u = stack[-1][0]
                    low[u] = min(low[u], low[v])
                    if low[v] > disc[u]:
                        is_bridge[pe] = True
    return is_bridge


def _components(n: int, edges: np.ndarray) -> np.ndarray:
    m = coo_matrix((np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return connected_components(m, directed=False)[1]


def prune_network(n_grains: int, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grains and contacts kept: no grain below two contacts, no bridge, one component.

    Returns
    -------
    keep_grains : numpy.ndarray of bool, shape (G,)
    keep_contacts : numpy.ndarray of bool, shape (C,)
    """
    keep_g = np.ones(n_grains, dtype=bool)
    keep_c = np.ones(pairs.shape[0], dtype=bool)
    while True:
        changed = False
        while True:
            live = pairs[keep_c]
            deg = np.bincount(live.ravel(), minlength=n_grains)
            low = keep_g & (deg < 2)
            if not low.any():
                break
            keep_g &= ~low
            keep_c &= keep_g[pairs[:, 0]] & keep_g[pairs[:, 1]]
            changed = True
        idx = np.flatnonzero(keep_c)
        if idx.size:
            br = _bridges(n_grains, pairs[idx])
            if br.any():
                keep_c[idx[br]] = False
                continue
        if not changed:
            break
    idx = np.flatnonzero(keep_c)
    if idx.size == 0:
        return np.zeros(n_grains, dtype=bool), keep_c
    labels = _components(n_grains, pairs[idx])
    counts = np.bincount(labels[keep_g], minlength=labels.max() + 1)
    main = int(np.argmax(counts))
    keep_g &= labels == main
    keep_c &= keep_g[pairs[:, 0]] & keep_g[pairs[:, 1]]
    return keep_g, keep_c


def _merge_duplicates(pairs, f_n, f_t):
    """One row per unordered pair; forces of repeated rows averaged (frame of the sorted pair)."""
    pairs = np.asarray(pairs, dtype=np.int64)
    key = np.sort(pairs, axis=1)
    # f_n and f_t do not depend on the order of the pair (module doc of rgflow.grains.packing)
    uniq, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    disagreement = 0.0
    if f_n is None:
        return uniq, None, None, int(np.sum(counts > 1)), disagreement
    fn = np.zeros(uniq.shape[0])
    ft = np.zeros(uniq.shape[0])
    np.add.at(fn, inverse, f_n)
    np.add.at(ft, inverse, f_t)
    fn /= counts
    ft /= counts
    scale = float(np.mean(np.abs(fn))) if fn.size else 0.0
    if np.any(counts > 1) and scale > 0:
        dev = np.hypot(f_n - fn[inverse], f_t - ft[inverse])
        disagreement = float(np.max(dev) / scale)
    return uniq, fn, ft, int(np.sum(counts > 1)), disagreement


def assemble_packing(
    positions,
    radii,
    pairs,
    normal_forces=None,
    tangential_forces=None,
    *,
    cell=None,
    ids=None,
    wall_grains=None,
    wall_points=None,
    wall_forces=None,
    provenance: dict[str, Any] | None = None,
) -> Packing:
    """Validated packing of disks from pairwise contacts, rattlers removed (module doc).

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres (all disks, rattlers included).
    radii : array_like, shape (N,)
    pairs : array_like of int, shape (K, 2)
        Indices (into ``positions``) of the two disks of each contact.
    normal_forces, tangential_forces : array_like, shape (K,), optional
        Contact forces in the frame of :mod:`rgflow.grains.packing` (``f_n > 0``
        compressive; the force on ``pairs[k, 0]`` is ``-f_n n + f_t t``).
    cell : array_like, shape (2, 2), optional
        Periodic box (rows are lattice vectors); ``None`` for an open packing.
    ids : array_like of int, shape (N,), optional
        Source ids of the disks (default ``0..N-1``), kept as ``grain_ids`` / ``rattler_ids``.
    wall_grains, wall_points, wall_forces : array_like, optional
        External forces on disks (indices into ``positions``), dropped for removed grains.
    provenance : dict, optional
        Stored with the packing; pruning counts are added.

    Returns
    -------
    Packing
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    n = x.shape[0]
    if x.ndim != 2 or x.shape[1] != 2 or r.shape != (n,):
        raise InputError(f"positions, radii: expected shapes (N, 2) and (N,), got {x.shape}, "
                         f"{r.shape}")
    ids = np.arange(n, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n):
        raise InputError(f"pairs: disk indices must be in 0..{n - 1}")
    if np.any(pairs[:, 0] == pairs[:, 1]):
        k = int(np.flatnonzero(pairs[:, 0] == pairs[:, 1])[0])
        raise InputError(f"pairs: contact {k} joins disk {int(ids[pairs[k, 0]])} to itself")
    have_forces = normal_forces is not None
    fn_in = None if not have_forces else np.asarray(normal_forces, dtype=float)
    ft_in = None if not have_forces else np.asarray(tangential_forces, dtype=float)
    uniq, fn, ft, n_merged, disagreement = _merge_duplicates(pairs, fn_in, ft_in)
    keep_g, keep_c = prune_network(n, uniq)
    if keep_g.sum() < 3:
        raise InputError(f"packing: only {int(keep_g.sum())} grains remain after removing "
                         "rattlers; no contact network")
    cel = None if cell is None else np.asarray(cell, dtype=float)
    new = -np.ones(n, dtype=np.int64)
    new[keep_g] = np.arange(int(keep_g.sum()))
    cp = uniq[keep_c]
    a, b = cp[:, 0], cp[:, 1]
    d = minimum_image(x[b] - x[a], cel)
    dist = np.linalg.norm(d, axis=1)
    nrm = d / dist[:, None]
    overlap = r[a] + r[b] - dist
    points = x[a] + nrm * (r[a] - 0.5 * overlap)[:, None]
    if cel is not None:
        points = points - np.floor(points @ np.linalg.inv(cel)) @ cel
    prov = dict(provenance or {})
    dropped_force = 0
    if have_forces:
        dropped = ~keep_c
        dropped_force = int(np.sum(dropped & (np.abs(fn) > 0)))
    prov.update({
        "grains_in": int(n), "rattlers": int(n - keep_g.sum()),
        "contacts_in": int(uniq.shape[0]), "contacts_kept": int(keep_c.sum()),
        "pruned_force_contacts": dropped_force, "merged_duplicate_contacts": n_merged,
        "duplicate_force_disagreement": disagreement,
    })
    wg = wp = wf = None
    if wall_grains is not None:
        wg_in = np.asarray(wall_grains, dtype=np.int64)
        live = keep_g[wg_in]
        wg = new[wg_in[live]]
        wp = np.asarray(wall_points, dtype=float).reshape(-1, 2)[live]
        wf = np.asarray(wall_forces, dtype=float).reshape(-1, 2)[live]
        prov["wall_contacts_dropped"] = int(np.sum(~live))
    return Packing.build(
        x[keep_g], points, new[cp], cell=cel,
        radii=r[keep_g],
        normal_forces=None if not have_forces else fn[keep_c],
        tangential_forces=None if not have_forces else ft[keep_c],
        wall_grains=wg, wall_points=wp, wall_forces=wf,
        grain_ids=ids[keep_g], rattler_ids=ids[~keep_g],
        rattler_centroids=x[~keep_g], rattler_radii=r[~keep_g],
        provenance=prov,
    )
