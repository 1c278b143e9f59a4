"""Exact best 'even grain' sign choice: the antiferromagnetic Ising ground state of a packing.

The best sign choice ``sigma_g = +-1`` minimises the number of *frustrated contacts* (contacts
whose two grains get the same sign); the satisfied contacts form a maximum cut of the contact
graph.  On a planar network this is a minimum-weight T-join on the dual graph:

* the frustrated set ``F`` of any sign choice meets the boundary of every loop ``l`` in a
  number of contacts of the parity of ``|l|`` (going round a loop the sign must come back);
  so, read on the dual graph (loops are vertices, each contact an edge between the two loops
  it borders), ``F`` is a *T-join* with ``T`` the odd loops;
* conversely, if the loops generate the cycle space of the contact graph (a connected open
  packing with one outer face, or a sphere), every T-join is the frustrated set of some sign
  choice, which is then found by propagating signs over a spanning tree.

So the fewest frustrated contacts is the minimum-weight T-join, computed exactly by a
minimum-weight perfect matching of the odd loops on dual shortest-path distances (PyMatching's
sparse blossom, which solves exactly this problem; in an open packing the contacts bordering a
single loop lead to the outside, a free boundary).

**Torus** (periodic packings).  The loops no longer generate the cycle space: the two winding
cycles add two parity conditions, one per lattice direction.  The unconstrained minimum
T-join is then the exact minimum over the four *homology sectors* (sign choices periodic or
antiperiodic along each lattice vector), a rigorous lower bound on the periodic one.  If
propagating signs over a spanning tree from that T-join is consistent, the T-join lies in
the periodic sector and it is the exact optimum.  Otherwise the sector is repaired (below)
and the result is an upper bound; ``exact`` is then true only when it meets the lower bound.
The repair tries, for each of the three non-trivial Z2 x Z2 classes, a winding cycle ``Z`` of
that class on the dual graph, the shortest on the four-fold (Z2 x Z2) cover with cheap edges
along the T-join, and keeps the best consistent ``F = J xor Z``, polished by single-grain
flips.  Random tie-breaking of the matching (degenerate ground states are common) is tried
first, since any minimum T-join that lands in the periodic sector certifies the optimum.
Small networks (``G <= brute_force_max``) not certified that way are solved by enumeration.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pymatching
import scipy.sparse as sp
from scipy.sparse import csgraph

from rgflow.errors import InputError
from rgflow.grains.packing import Packing


@dataclass(frozen=True)
class SignGroundState:
    """The best 'even grain' sign choice found, with its certificate.

    Attributes
    ----------
    signs : numpy.ndarray of int8, shape (G,)
        ``+1`` ('even') or ``-1`` ('odd'); the lowest-numbered grain of every connected
        component of the contact graph is ``+1``.
    n_frustrated : int
        Contacts whose two grains get the same sign under ``signs``.
    lower_bound : int
        Minimum-weight T-join on the dual graph: no sign choice has fewer frustrated contacts
        (on a torus, the exact minimum over the four homology sectors).
    exact : bool
        ``n_frustrated`` is the true minimum (it meets ``lower_bound``, or was enumerated).
    method : str
        ``"bipartite"``, ``"T-join"`` (the matching is consistent: exact), ``"T-join+repair"``
        (torus sector repaired; exact only if it meets the bound) or ``"enumeration"``.
    odd_loop_bound : int
        ``ceil(n_odd / 2)``: the weaker bound (every odd loop has a frustrated contact and a
        contact borders two loops).
    """

    signs: np.ndarray
    n_frustrated: int
    lower_bound: int
    exact: bool
    method: str
    odd_loop_bound: int


# ------------------------------------------------------------------------------ helpers
def count_frustrated(packing: Packing, signs: np.ndarray) -> int:
    """Number of contacts whose two grains have the same sign."""
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    return int(np.sum(signs[a] == signs[b]))


def _contact_loops(packing: Packing) -> tuple[np.ndarray, np.ndarray]:
    """For each contact: the two loops it borders (``-1`` for the outside), and, per loop
    side, the position of the contact in that loop's list (``-1`` if none)."""
    side_loop = np.full((packing.n_contacts, 2), -1, dtype=np.int64)
    side_pos = np.full((packing.n_contacts, 2), -1, dtype=np.int64)
    filled = np.zeros(packing.n_contacts, dtype=np.int64)
    for l, lp in enumerate(packing.loops):
        for k, c in enumerate(lp):
            side_loop[c, filled[c]] = l
            side_pos[c, filled[c]] = k
            filled[c] += 1
    return side_loop, side_pos


def _components(packing: Packing) -> tuple[int, np.ndarray, sp.csr_matrix]:
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    g = packing.n_grains
    ids = np.arange(1, packing.n_contacts + 1)
    adj = sp.csr_matrix((np.r_[ids, ids], (np.r_[a, b], np.r_[b, a])), shape=(g, g))
    n_comp, labels = csgraph.connected_components(adj, directed=False)
    return n_comp, labels, adj


def _normalise(signs: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Flip whole components so that each one's lowest-numbered grain is ``+1``."""
    first = np.full(labels.max() + 1, -1, dtype=np.int64)
    for g in range(labels.size - 1, -1, -1):
        first[labels[g]] = g
    return (signs * signs[first[labels]]).astype(np.int8)


def signs_from_frustrated_set(
    packing: Packing, frustrated: np.ndarray, _cache=None
) -> tuple[np.ndarray, bool]:
    """Signs whose same-sign contacts are ``frustrated``, propagated over a spanning forest.

    Parameters
    ----------
    packing : Packing
    frustrated : numpy.ndarray of bool, shape (C,)

    Returns
    -------
    signs : numpy.ndarray of int8, shape (G,)
    consistent : bool
        Whether every contact obeys the requested relation (then ``frustrated`` is exactly
        the set of same-sign contacts).
    """
    n_comp, labels, adj = _cache if _cache is not None else _components(packing)
    sigma = np.zeros(packing.n_grains, dtype=np.int8)
    rel = np.where(frustrated, 1, -1).astype(np.int8)
    for comp in range(n_comp):
        root = int(np.flatnonzero(labels == comp)[0])
        order, pred = csgraph.breadth_first_order(adj, root, directed=False)
        # contact joining each grain to its BFS parent, read off the CSR rows
        par = pred[order[1:]]
        tree_c = np.empty(par.size, dtype=np.int64)
        for i, (p, g) in enumerate(zip(par, order[1:], strict=True)):
            row = slice(adj.indptr[p], adj.indptr[p + 1])
            tree_c[i] = adj.data[row][adj.indices[row] == g][0] - 1
        sigma[root] = 1
        for p, g, c in zip(par, order[1:], tree_c, strict=True):
            sigma[g] = sigma[p] * rel[c]
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    ok = bool(np.all((sigma[a] == sigma[b]) == frustrated))
    return sigma, ok


def greedy_descent(packing: Packing, signs: np.ndarray) -> np.ndarray:
    """Flip single grains while that lowers the number of frustrated contacts (to a local
    minimum: afterwards no grain has more same-sign than opposite-sign neighbours)."""
    sigma = np.asarray(signs, dtype=np.int8).copy()
    _, _, adj = _components(packing)
    nbrs = np.split(adj.indices, adj.indptr[1:-1])

    def gain(g: int) -> bool:
        return 2 * int(np.sum(sigma[nbrs[g]] == sigma[g])) > nbrs[g].size

    todo = [g for g in range(packing.n_grains) if gain(g)]
    while todo:
        g = todo.pop()
        if gain(g):
            sigma[g] = -sigma[g]
            todo.extend(int(h) for h in nbrs[g])
    return sigma


def brute_force_signs(packing: Packing) -> tuple[np.ndarray, int]:
    """Exhaustive best sign choice (all ``2^(G-1)`` choices with grain 0 fixed; ``G <= 24``).

    Returns
    -------
    signs : numpy.ndarray of int8, shape (G,)
    n_frustrated : int
    """
    g = packing.n_grains
    if g > 24:
        raise InputError(f"brute_force_signs: {g} grains is too many to enumerate (max 24)")
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    best, best_code = packing.n_contacts + 1, 0
    chunk = 1 << 16
    shifts = np.arange(g, dtype=np.int64)
    for start in range(0, 1 << (g - 1), chunk):
        codes = np.arange(start, min(start + chunk, 1 << (g - 1)), dtype=np.int64) << 1
        bits = (codes[:, None] >> shifts) & 1
        n = np.sum(bits[:, a] == bits[:, b], axis=1)
        i = int(np.argmin(n))
        if n[i] < best:
            best, best_code = int(n[i]), int(codes[i])
    sigma = np.where((best_code >> shifts) & 1, -1, 1).astype(np.int8)
    return sigma, best


# ------------------------------------------------------------------------------ matching
class _DualMatching:
    """Dual graph of a packing and its minimum T-join of odd loops (PyMatching)."""

    def __init__(self, packing: Packing):
        self.packing = packing
        side_loop, side_pos = _contact_loops(packing)
        self.side_loop, self.side_pos = side_loop, side_pos
        # a contact bordering the same loop twice, or no loop, is never needed in a T-join
        self.dual = (side_loop[:, 0] >= 0) & (side_loop[:, 0] != side_loop[:, 1])
        self.columns = np.flatnonzero(self.dual)
        rows, cols = [], []
        for j, c in enumerate(self.columns):
            for l in side_loop[c]:
                if l >= 0:
                    rows.append(int(l))
                    cols.append(j)
        self.H = sp.csc_matrix(
            (np.ones(len(rows), dtype=np.uint8), (rows, cols)),
            shape=(packing.n_loops, self.columns.size),
        )
        self.syndrome = (packing.loop_sizes % 2).astype(np.uint8)

    def decode(self, weights: np.ndarray | None = None) -> np.ndarray:
        """A minimum-weight T-join as a boolean mask over contacts."""
        out = np.zeros(self.packing.n_contacts, dtype=bool)
        if not self.syndrome.any():
            return out
        w = np.ones(self.columns.size) if weights is None else weights
        m = pymatching.Matching.from_check_matrix(self.H, weights=w)
        out[self.columns] = m.decode(self.syndrome).astype(bool)
        return out

    # --- torus: Z2 x Z2 winding labels of the dual edges and cover shortest paths
    @functools.cached_property
    def winding_labels(self) -> np.ndarray:
        """Per dual edge (contact), the lattice-vector crossings mod 2 going from its first
        loop's reference point to its second's (``(C, 2)``, only meaningful on ``dual``)."""
        pk = self.packing
        inv = np.linalg.inv(pk.cell)
        polys = [pk.loop_polygon(l) for l in range(pk.n_loops)]
        ref = np.array([p.mean(axis=0) for p in polys])
        shift = np.floor(ref @ inv)  # ref wrapped = ref - shift @ cell
        labels = np.zeros((pk.n_contacts, 2), dtype=np.int64)
        for c in self.columns:
            (l1, l2), (k1, k2) = self.side_loop[c], self.side_pos[c]
            p1 = polys[l1][k1] - shift[l1] @ pk.cell
            p2 = polys[l2][k2] - shift[l2] @ pk.cell
            n = np.rint((p1 - p2) @ inv).astype(np.int64)
            labels[c] = np.mod(n, 2)
        return labels

    def repair_candidates(
        self, join: np.ndarray, rng: np.random.Generator, n_sources: int = 24
    ) -> list[np.ndarray]:
        """``J xor Z`` for a short winding dual cycle ``Z`` of each non-trivial class."""
        pk = self.packing
        labels = self.winding_labels
        code = labels[:, 0] + 2 * labels[:, 1]
        cs = self.columns
        l1, l2 = self.side_loop[cs, 0], self.side_loop[cs, 1]
        w = np.where(join[cs], 1e-3, 1.0)
        n = pk.n_loops
        us, vs, ws, es = [], [], [], []
        for s in range(4):
            us.append(l1 + n * s)
            vs.append(l2 + n * (s ^ code[cs]))
            ws.append(w)
            es.append(cs)
        u, v = np.concatenate(us), np.concatenate(vs)
        wt, eid = np.concatenate(ws), np.concatenate(es)
        lo, hi = np.minimum(u, v), np.maximum(u, v)
        order = np.lexsort((wt, hi, lo))
        lo, hi, wt, eid = lo[order], hi[order], wt[order], eid[order]
        first = np.r_[True, (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])]
        lo, hi, wt, eid = lo[first], hi[first], wt[first], eid[first]
        graph = sp.csr_matrix((wt, (lo, hi)), shape=(4 * n, 4 * n))
        edge_of = {(int(x), int(y)): int(e) for x, y, e in zip(lo, hi, eid, strict=True)}
        sources = rng.choice(n, size=min(n_sources, n), replace=False)
        dist, pred = csgraph.dijkstra(
            graph, directed=False, indices=sources, return_predecessors=True
        )
        out = []
        for cls in (1, 2, 3):
            targets = sources + n * cls
            d = dist[np.arange(sources.size), targets]
            if not np.isfinite(d).any():
                continue
            i = int(np.argmin(d))
            z = np.zeros(pk.n_contacts, dtype=bool)
            node = int(targets[i])
            while node != sources[i]:
                p = int(pred[i, node])
                e = edge_of[(min(p, node), max(p, node))]
                z[e] ^= True
                node = p
            out.append(join ^ z)
        return out


def exact_signs(
    packing: Packing,
    *,
    tie_breaks: int = 8,
    brute_force_max: int = 20,
    seed: int | np.random.Generator | None = 0,
) -> SignGroundState:
    """Best 'even grain' sign choice (fewest frustrated contacts), exact where certified.

    Exact on every open packing whose loops generate the cycles of its contact network (a
    connected patch with a single outer boundary, as :func:`rgflow.grains.open_patch` cuts),
    on all bipartite networks, and on a torus whenever a minimum T-join falls in the periodic
    homology sector; otherwise (torus) an upper bound with the rigorous four-sector lower
    bound, both reported.  See the module docstring.

    Parameters
    ----------
    packing : Packing
    tie_breaks : int
        Randomly tie-broken re-matchings tried on a torus before repairing the sector.
    brute_force_max : int
        Networks with at most this many grains that are not certified otherwise are
        enumerated (``0`` disables it).
    seed : int or numpy.random.Generator, optional
        Tie-breaking and repair sources.

    Returns
    -------
    SignGroundState
    """
    rng = np.random.default_rng(seed)
    cache = _components(packing)
    n_odd = int(np.sum(packing.loop_sizes % 2))
    odd_bound = (n_odd + 1) // 2
    dm = _DualMatching(packing)
    join = dm.decode()
    lb = int(join.sum())
    sigma, ok = signs_from_frustrated_set(packing, join, cache)
    method = "bipartite" if n_odd == 0 else "T-join"
    joins = [join]
    if not ok and packing.cell is not None:
        # a minimum T-join in another homology sector: try tie-broken minimum T-joins first
        for _ in range(tie_breaks):
            w = 1.0 + rng.uniform(0.0, 0.5 / max(lb, 1), size=dm.columns.size)
            j2 = dm.decode(w)
            if int(j2.sum()) != lb:
                continue
            s2, ok2 = signs_from_frustrated_set(packing, j2, cache)
            if ok2:
                sigma, ok = s2, True
                break
            joins.append(j2)
    if not ok:
        method = "T-join+repair"
        best = greedy_descent(packing, sigma)
        cands = []
        if packing.cell is not None:
            for j2 in joins:
                cands.extend(dm.repair_candidates(j2, rng))
        for f in cands:
            s2, ok2 = signs_from_frustrated_set(packing, f, cache)
            if ok2:
                s2 = greedy_descent(packing, s2)
                if count_frustrated(packing, s2) < count_frustrated(packing, best):
                    best = s2
        sigma = best
    n_frus = count_frustrated(packing, sigma)
    exact = n_frus == lb
    if not exact and packing.n_grains <= brute_force_max:
        sigma, n_frus = brute_force_signs(packing)
        exact, method = True, "enumeration"
    return SignGroundState(
        signs=_normalise(sigma, cache[1]),
        n_frustrated=n_frus,
        lower_bound=lb,
        exact=exact,
        method=method,
        odd_loop_bound=odd_bound,
    )
