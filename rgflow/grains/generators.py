"""Generators of periodic trivalent (z = 3) packings of rough grains.

* :func:`honeycomb_packing`: the periodic honeycomb-type lattice of the paper's Fig. 3, two
  grains (sublattices A and B) per unit cell, each touching three grains of the other
  sublattice.  All loops are hexagons.
* :func:`perturb_packing`: random displacements of grain centroids and contact points with the
  topology kept, so every loop keeps its number of sides (even for a perturbed honeycomb).
* :func:`voronoi_packing`: a disordered trivalent network from the periodic Voronoi
  tessellation of random points.  Voronoi vertices are grains, Voronoi edges are contacts
  (contact point at the edge midpoint), Voronoi cells are loops; cells with an odd number of
  sides appear.  The tessellation is periodic (3 x 3 images of the points), so there is no
  boundary to clip.

All generators return packings on a torus (``cell`` set), validated by
:meth:`rgflow.grains.packing.Packing.build`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Voronoi, cKDTree

from rgflow.errors import InputError
from rgflow.grains.packing import Packing, PackingError, minimum_image, polygon_centroid

#: Default bond vectors from an A grain to its three B neighbours: a distorted honeycomb.
#: The regular honeycomb with contacts at the bond midpoints is inversion-symmetric through
#: every contact and gives q = 0 for every grain; a 3-fold symmetric grain gives q proportional
#: to the identity (pressureless), or zero if it also has mirror lines (contacts on the bonds of
#: the regular honeycomb).  The defaults break all these symmetries.
DEFAULT_BONDS = np.array([[0.05, 1.1], [-0.95, -0.45], [0.85, -0.6]])
#: Bonds of a brick-wall honeycomb with orthogonal lattice vectors ``a1 = (1.6, 0)``,
#: ``a2 = (0, 1.7)``: the periodic cell is rectangular, as the lattice-mode grid needs.
BRICK_BONDS = np.array([[0.45, 0.5], [-1.15, 0.5], [0.45, -1.2]])
#: Default positions of the contacts along each bond, as a fraction of the bond from A.
DEFAULT_CONTACT_FRACTION = np.array([0.42, 0.55, 0.38])


def honeycomb_packing(
    n1: int,
    n2: int,
    *,
    bonds=None,
    contact_fraction=None,
    contact_offset=None,
) -> Packing:
    """Periodic honeycomb-type lattice of rough grains (paper Fig. 3), ``n1 x n2`` unit cells.

    Grain A of cell ``(i, j)`` sits at ``i a1 + j a2`` with ``a1 = d1 - d2``, ``a2 = d1 - d3``;
    grain B of the same cell at ``A + d1``.  A touches B(i, j), B(i-1, j) and B(i, j-1) along
    the bond vectors ``d1, d2, d3``; the contact on bond ``k`` is at
    ``A + t_k d_k + o_k e_z x d_k``.  Grains are numbered ``2 (i n2 + j)`` (A) and
    ``2 (i n2 + j) + 1`` (B); contacts ``3 (i n2 + j) + k``.

    Parameters
    ----------
    n1, n2 : int
        Number of unit cells along ``a1`` and ``a2`` (at least 2, so that two grains touch
        at most once).
    bonds : array_like, shape (3, 2), optional
        ``d1, d2, d3`` (:data:`DEFAULT_BONDS` if omitted).
    contact_fraction : array_like, shape (3,), optional
        ``t_k`` in (0, 1) (:data:`DEFAULT_CONTACT_FRACTION` if omitted; 0.5 = midpoints).
    contact_offset : array_like, shape (3,), optional
        Sideways offsets ``o_k`` of the contacts off the bonds, in units of the bond length
        (zero if omitted).

    Returns
    -------
    Packing
        Periodic, with ``cell`` rows ``n1 a1`` and ``n2 a2``.  Sublattice A is
        ``arange(G) % 2 == 0``.
    """
    if n1 < 2 or n2 < 2:
        raise PackingError(f"honeycomb_packing: need n1, n2 >= 2, got {n1}, {n2}")
    d = DEFAULT_BONDS if bonds is None else np.asarray(bonds, dtype=np.float64)
    t = DEFAULT_CONTACT_FRACTION if contact_fraction is None else np.asarray(contact_fraction)
    o = np.zeros(3) if contact_offset is None else np.asarray(contact_offset, dtype=np.float64)
    if d.shape != (3, 2) or t.shape != (3,) or o.shape != (3,):
        raise PackingError("honeycomb_packing: bonds (3, 2), contact_fraction (3,), offset (3,)")
    if np.any((t <= 0) | (t >= 1)):
        raise PackingError(f"contact_fraction: each t_k must be in (0, 1), got {t.tolist()}")
    a1, a2 = d[0] - d[1], d[0] - d[2]
    if abs(a1[0] * a2[1] - a1[1] * a2[0]) < 1e-12:
        raise PackingError("bonds: the lattice vectors d1 - d2 and d1 - d3 are parallel")
    perp = np.stack([-d[:, 1], d[:, 0]], axis=1)  # e_z x d_k
    cell = np.array([n1 * a1, n2 * a2])
    n_cells = n1 * n2
    centroids = np.empty((2 * n_cells, 2))
    contacts = np.empty((3 * n_cells, 2))
    contact_grains = np.empty((3 * n_cells, 2), dtype=np.int64)

    def cell_id(i: int, j: int) -> int:
        return (i % n1) * n2 + (j % n2)

    for i in range(n1):
        for j in range(n2):
            u = cell_id(i, j)
            xa = i * a1 + j * a2
            centroids[2 * u] = xa
            centroids[2 * u + 1] = xa + d[0]
            neighbours = (cell_id(i, j), cell_id(i - 1, j), cell_id(i, j - 1))
            for k in range(3):
                contacts[3 * u + k] = xa + t[k] * d[k] + o[k] * perp[k]
                contact_grains[3 * u + k] = (2 * u, 2 * neighbours[k] + 1)
    return Packing.build(centroids, contacts, contact_grains, cell=cell)


def mean_contact_spacing(packing: Packing) -> float:
    """Mean distance between angularly consecutive contacts of a grain (the length ``|r|``)."""
    total, count = 0.0, 0
    pts = packing.contact_points
    for gc in packing.grain_contacts:
        d = packing.displacement(pts[gc], pts[np.roll(gc, -1)])
        total += float(np.sum(np.hypot(d[:, 0], d[:, 1])))
        count += gc.size
    return total / count


def _disc_displacements(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    r = radius * np.sqrt(rng.uniform(size=n))
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def perturb_packing(
    packing: Packing,
    amplitude: float,
    *,
    seed: int | np.random.Generator | None = None,
    move_centroids: bool = True,
    move_contacts: bool = True,
) -> Packing:
    """Randomly displace grains and contacts, keeping the contact network and loops.

    Every grain centroid and contact point moves by an independent displacement uniform in a
    disc of radius ``amplitude`` times :func:`mean_contact_spacing` (bounded, so that no
    rare large jump scrambles the geometry).  The topology (who touches whom, and the loops
    with their numbers of sides) is unchanged, so a perturbed honeycomb keeps all its loops
    even.  Too large an amplitude scrambles the angular order round a grain or turns a loop
    clockwise; that raises :class:`PackingError` rather than changing the topology
    (``amplitude <= 0.15`` is safe for the default and brick-wall lattices).

    Parameters
    ----------
    packing : Packing
    amplitude : float
        Relative displacement radius (``>= 0``).
    seed : int or numpy.random.Generator, optional
    move_centroids, move_contacts : bool
        Which points to move.

    Returns
    -------
    Packing
    """
    if not np.isfinite(amplitude) or amplitude < 0:
        raise InputError(f"amplitude: expected a finite number >= 0, got {amplitude}")
    rng = np.random.default_rng(seed)
    radius = amplitude * mean_contact_spacing(packing)
    cen = packing.centroids + (
        _disc_displacements(rng, packing.n_grains, radius) if move_centroids else 0.0
    )
    pts = packing.contact_points + (
        _disc_displacements(rng, packing.n_contacts, radius) if move_contacts else 0.0
    )
    return Packing.build(cen, pts, packing.contact_grains, loops=packing.loops, cell=packing.cell)


# ------------------------------------------------------------------------------ Voronoi
def _periodic_voronoi_cells(points: np.ndarray, box: np.ndarray) -> list[np.ndarray]:
    """Counterclockwise Voronoi polygons (unwrapped) of ``points`` in a periodic box."""
    n = points.shape[0]
    shifts = np.array([[0, 0]] + [[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1) if i or j])
    tiled = np.concatenate([points + s * box for s in shifts])
    vor = Voronoi(tiled)
    cells = []
    for i in range(n):
        region = vor.regions[vor.point_region[i]]
        if -1 in region or len(region) < 3:  # pragma: no cover - 3x3 images make this bounded
            raise PackingError(f"voronoi: cell of point {i} is unbounded; use more points")
        verts = vor.vertices[region]
        ang = np.arctan2(verts[:, 1] - points[i, 1], verts[:, 0] - points[i, 0])
        cells.append(verts[np.argsort(ang)])
    return cells


def voronoi_points(
    n_cells: int, *, seed: int | np.random.Generator | None = None, lloyd_steps: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Random generating points in a periodic square box of unit density.

    Parameters
    ----------
    n_cells : int
        Number of points (= Voronoi cells = loops).  Box side ``sqrt(n_cells)``.
    seed : int or numpy.random.Generator, optional
    lloyd_steps : int
        Lloyd relaxation steps (move each point to its cell's centroid); 0 gives a Poisson
        Voronoi tessellation, more steps a more regular, foam-like one.

    Returns
    -------
    points : numpy.ndarray, shape (n_cells, 2)
    box : numpy.ndarray, shape (2,)
    """
    if n_cells < 8:
        raise InputError(f"n_cells: need at least 8 points, got {n_cells}")
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(n_cells))
    box = np.array([side, side])
    pts = rng.uniform(0.0, side, size=(n_cells, 2))
    for _ in range(lloyd_steps):
        cells = _periodic_voronoi_cells(pts, box)
        pts = np.mod(np.array([polygon_centroid(c) for c in cells]), box)
    return pts, box


def voronoi_packing(
    n_cells: int,
    *,
    seed: int | np.random.Generator | None = None,
    lloyd_steps: int = 0,
    points=None,
    box=None,
) -> Packing:
    """Disordered trivalent packing from a periodic Voronoi tessellation.

    Voronoi vertices are the grains (centroid at the vertex), Voronoi edges the contacts
    (contact point at the edge midpoint), Voronoi cells the loops.  Generic Voronoi vertices
    have exactly three edges, so z = 3; cells with 5, 7, ... sides are odd loops.

    Parameters
    ----------
    n_cells : int
        Number of generating points (ignored if ``points`` is given).
    seed : int or numpy.random.Generator, optional
    lloyd_steps : int
        Lloyd relaxation steps, see :func:`voronoi_points`.
    points : array_like, shape (n, 2), optional
        Explicit generating points inside ``[0, box)``.
    box : array_like, shape (2,), optional
        Periodic box side lengths (required with ``points``).

    Returns
    -------
    Packing
        Periodic, ``cell = diag(box)``; loop ``i`` is the cell of point ``i``.
    """
    if points is None:
        pts, box_arr = voronoi_points(n_cells, seed=seed, lloyd_steps=lloyd_steps)
    else:
        if box is None:
            raise InputError("box: required with explicit points")
        pts = np.asarray(points, dtype=np.float64)
        box_arr = np.asarray(box, dtype=np.float64)
    cells = _periodic_voronoi_cells(pts, box_arr)
    # identify the images of each Voronoi vertex (each vertex is shared by three cells)
    counts = [c.shape[0] for c in cells]
    allv = np.mod(np.concatenate(cells), box_arr)
    allv[allv >= box_arr] -= box_arr[np.nonzero(allv >= box_arr)[1]]
    tol = 1e-9 * float(np.max(box_arr))
    parent = np.arange(allv.shape[0])

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in cKDTree(allv, boxsize=box_arr).query_pairs(tol):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([find(a) for a in range(allv.shape[0])])
    uniq, grain_of = np.unique(roots, return_inverse=True)
    centroids = allv[uniq]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    contact_id: dict[tuple[int, int], int] = {}
    contact_points: list[np.ndarray] = []
    contact_grains: list[tuple[int, int]] = []
    loops = []
    for i, poly in enumerate(cells):
        gid = grain_of[offsets[i] : offsets[i + 1]]
        loop = []
        for j in range(poly.shape[0]):
            a, b = int(gid[j]), int(gid[(j + 1) % poly.shape[0]])
            key = (min(a, b), max(a, b))
            if key not in contact_id:
                contact_id[key] = len(contact_points)
                contact_points.append(
                    np.mod(0.5 * (poly[j] + poly[(j + 1) % poly.shape[0]]), box_arr)
                )
                contact_grains.append(key)
            loop.append(contact_id[key])
        loops.append(loop)
    packing = Packing.build(
        centroids,
        np.array(contact_points),
        np.array(contact_grains, dtype=np.int64),
        loops=loops,
        cell=np.diag(box_arr),
    )
    z = packing.coordination
    if np.any(z != 3):
        g = int(np.flatnonzero(z != 3)[0])
        raise PackingError(f"voronoi: grain {g} has {int(z[g])} contacts; expected trivalent")
    return packing


__all__ = [
    "BRICK_BONDS",
    "DEFAULT_BONDS",
    "DEFAULT_CONTACT_FRACTION",
    "honeycomb_packing",
    "mean_contact_spacing",
    "minimum_image",
    "perturb_packing",
    "voronoi_packing",
    "voronoi_points",
]


def open_patch(packing: Packing, centre, radius: float) -> Packing:
    """An open packing cut out of a periodic one: the grains within ``radius`` of ``centre``.

    Coordinates are unwrapped round ``centre`` (``radius`` must be below half the cell width).
    Contacts between kept grains are kept; grains left with fewer than two contacts are then
    removed repeatedly (so the result is a valid packing), which is the documented meaning of
    the cut.  Loops are re-derived; the grains facing the outside are boundary grains
    (``interior`` False).

    Parameters
    ----------
    packing : Packing
        A periodic packing.
    centre : array_like, shape (2,)
    radius : float

    Returns
    -------
    Packing
        Open (``cell`` None).
    """
    if packing.cell is None:
        raise InputError("open_patch: needs a periodic packing")
    c0 = np.asarray(centre, dtype=float)
    rel = minimum_image(packing.centroids - c0, packing.cell)
    keep = np.hypot(rel[:, 0], rel[:, 1]) < radius
    cg = packing.contact_grains
    while True:
        live = keep[cg].all(axis=1)
        degree = np.bincount(cg[live].ravel(), minlength=packing.n_grains)
        drop = keep & (degree < 2)
        if not drop.any():
            break
        keep &= ~drop
    if keep.sum() < 3:
        raise InputError("open_patch: fewer than three grains survive the cut")
    new_index = np.cumsum(keep) - 1
    live_c = np.flatnonzero(live)
    cen = c0 + rel[keep]
    # each contact is unwrapped next to its first grain
    a = cg[live_c, 0]
    pts = cen[new_index[a]] + minimum_image(
        packing.contact_points[live_c] - packing.centroids[a], packing.cell
    )
    return Packing.build(cen, pts, new_index[cg[live_c]])
