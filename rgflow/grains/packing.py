"""Data model of a two-dimensional packing of rough grains: grains, contacts, loops.

A :class:`Packing` holds

* ``centroids`` ``(G, 2)``: grain centroids;
* ``contact_points`` ``(C, 2)`` and ``contact_grains`` ``(C, 2)``: each contact is a point
  touching exactly two distinct grains;
* ``loops``: the cells (voids) enclosed by the contact network, each a cyclic sequence of
  contact indices listed **counterclockwise** round the loop; two consecutive contacts of a
  loop belong to a common grain, the grain that bounds the loop between them;
* ``cell``: ``None`` for an open packing, or a ``(2, 2)`` matrix whose rows are the periodic
  lattice vectors (the packing is then a tiling of the torus and every displacement is taken
  as the minimum image).

Orientation convention (used by :mod:`rgflow.grains.constraints`).  Going counterclockwise
round a grain ``g`` its contacts come in angular order ``c_1, ..., c_z`` (angles of the contact
points seen from the centroid).  Each gap ``(c_k -> c_{k+1})`` between angularly consecutive
contacts is a *corner* of the grain, and it bounds exactly one loop.  The segment
``c_k c_{k+1}`` separates the grain from that loop, so the loop, listed counterclockwise,
passes it in the opposite sense ``c_{k+1} -> c_k``.  Hence for consecutive contacts
``(a, b)`` of a counterclockwise loop with common grain ``g``, ``a`` follows ``b`` going
counterclockwise round ``g``.  Validation checks exactly this, so "orientation consistent"
means: the loops, the angular order round every grain and the counterclockwise sense of every
loop polygon all agree.

Measured or simulated packings (:mod:`rgflow.packings`) carry more, all optional (``None`` for
the generated networks of :mod:`rgflow.grains.generators`):

* ``radii`` ``(G,)``: disk radii;
* ``normal_forces`` and ``tangential_forces`` ``(C,)``: contact forces in the frame of each
  contact.  With ``n`` the unit vector from the centroid of ``contact_grains[c, 0]`` (grain
  ``a``) to that of ``contact_grains[c, 1]`` (grain ``b``, minimum image) and ``t = e_z x n``
  (``n`` turned by +90 degrees), the force *on grain a* is ``-f_n n + f_t t`` and the force on
  ``b`` is its opposite; ``f_n > 0`` is compressive.  Both numbers are the same seen from
  either grain (``n`` and ``t`` both flip), so the order of a contact's grains does not matter;
* ``wall_grains`` ``(W,)``, ``wall_points`` ``(W, 2)``, ``wall_forces`` ``(W, 2)``: external
  forces (walls, loads) on grains, as vectors on the grain, at their points of application;
* ``grain_ids`` ``(G,)``: the grains' ids in the source (a simulation or a file), and
  ``rattler_ids``, ``rattler_centroids``, ``rattler_radii``: grains left out of the contact
  network (fewer than two contacts after iterative pruning, see :mod:`rgflow.packings`);
* ``provenance``: a flat dict of str / int / float (engine, version, protocol, seed, file,
  units, ...) that is saved with the packing.

Periodic packings must be closed: every corner of every grain bounds a loop.  In an open
packing, corners facing the outside bound no loop; such grains are *boundary* grains (see
:attr:`Packing.interior`).  Nothing is dropped silently: bad input raises
:class:`PackingError` naming the offending grain, contact or loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from rgflow.errors import PackingError

#: Relative tolerance (in units of the median contact distance) for coincident contact angles.
ANGLE_TOL: Final = 1e-12


def _finite_points(arr, name: str, what: str) -> np.ndarray:
    try:
        out = np.asarray(arr, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PackingError(f"{name}: expected a real array of shape (n, 2) ({exc})") from None
    if out.ndim != 2 or out.shape[1] != 2:
        raise PackingError(f"{name}: expected shape (n, 2), got {out.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(out), axis=1))
    if bad.size:
        raise PackingError(
            f"{name}: {what} {int(bad[0])} has non-finite coordinates {out[bad[0]].tolist()}"
            + (f" ({bad.size} {what}s in all)" if bad.size > 1 else "")
        )
    return out


@dataclass(frozen=True, eq=False)
class Packing:
    """A validated 2D packing of rough grains (see the module docstring for conventions).

    Construct with :meth:`Packing.build`, which derives the loops from the angular order of
    the contacts round each grain when they are not given.

    Attributes
    ----------
    centroids : numpy.ndarray, shape (G, 2)
        Grain centroids.
    contact_points : numpy.ndarray, shape (C, 2)
        Contact points.
    contact_grains : numpy.ndarray of int, shape (C, 2)
        The two grains touching at each contact.
    loops : tuple of numpy.ndarray of int
        Counterclockwise cyclic sequences of contact indices.
    cell : numpy.ndarray, shape (2, 2), or None
        Rows are the periodic lattice vectors; ``None`` for an open packing.
    grain_contacts : tuple of numpy.ndarray of int
        Contacts of each grain in counterclockwise angular order (derived).
    corner_loop : tuple of numpy.ndarray of int
        ``corner_loop[g][k]`` is the loop bounded by the corner ``(c_k -> c_{k+1})`` of grain
        ``g`` (``-1`` if it faces the outside of an open packing) (derived).
    interior : numpy.ndarray of bool, shape (G,)
        Grains every corner of which bounds a loop (all grains of a periodic packing).
    radii, normal_forces, tangential_forces, wall_grains, wall_points, wall_forces, grain_ids,
    rattler_ids, rattler_centroids, rattler_radii, provenance
        Optional measured data, see the module docstring (``None`` when absent).
    """

    centroids: np.ndarray
    contact_points: np.ndarray
    contact_grains: np.ndarray
    loops: tuple[np.ndarray, ...]
    cell: np.ndarray | None
    grain_contacts: tuple[np.ndarray, ...] = field(repr=False)
    corner_loop: tuple[np.ndarray, ...] = field(repr=False)
    interior: np.ndarray = field(repr=False)
    radii: np.ndarray | None = field(default=None, repr=False)
    normal_forces: np.ndarray | None = field(default=None, repr=False)
    tangential_forces: np.ndarray | None = field(default=None, repr=False)
    wall_grains: np.ndarray | None = field(default=None, repr=False)
    wall_points: np.ndarray | None = field(default=None, repr=False)
    wall_forces: np.ndarray | None = field(default=None, repr=False)
    grain_ids: np.ndarray | None = field(default=None, repr=False)
    rattler_ids: np.ndarray | None = field(default=None, repr=False)
    rattler_centroids: np.ndarray | None = field(default=None, repr=False)
    rattler_radii: np.ndarray | None = field(default=None, repr=False)
    provenance: dict | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(
        cls,
        centroids,
        contact_points,
        contact_grains,
        loops=None,
        cell=None,
        *,
        radii=None,
        normal_forces=None,
        tangential_forces=None,
        wall_grains=None,
        wall_points=None,
        wall_forces=None,
        grain_ids=None,
        rattler_ids=None,
        rattler_centroids=None,
        rattler_radii=None,
        provenance=None,
    ) -> Packing:
        """Validate raw arrays and return a :class:`Packing`.

        Parameters
        ----------
        centroids : array_like, shape (G, 2)
            Grain centroids.
        contact_points : array_like, shape (C, 2)
            Contact points.
        contact_grains : array_like of int, shape (C, 2)
            The two grains of each contact.
        loops : sequence of sequences of int, optional
            Counterclockwise loops as contact indices.  If omitted they are derived as the
            faces of the contact network embedded by the angular order of contacts round each
            grain; for an open packing the outer face(s) (clockwise) are not loops.
        cell : array_like, shape (2, 2), optional
            Periodic lattice vectors as rows.
        radii, normal_forces, tangential_forces, wall_grains, wall_points, wall_forces, \
grain_ids, rattler_ids, rattler_centroids, rattler_radii : array_like, optional
            Measured data (module docstring); shapes and finiteness are checked.
        provenance : dict, optional
            Flat dict of str / int / float values.

        Returns
        -------
        Packing

        Raises
        ------
        PackingError
            Naming the grain, contact or loop: non-finite coordinates, contacts referencing
            missing grains or the same grain twice, duplicated contacts, grains with fewer
            than two contacts, open or clockwise loops, loops inconsistent with the angular
            order round a grain, corners claimed by two loops, contacts in more than two
            loops, and (periodic packings) corners bounding no loop.
        """
        cen = _finite_points(centroids, "centroids", "grain")
        pts = _finite_points(contact_points, "contact_points", "contact")
        n_grains = cen.shape[0]
        if n_grains == 0:
            raise PackingError("centroids: a packing needs at least one grain")
        cg = np.asarray(contact_grains)
        if cg.shape != (pts.shape[0], 2):
            raise PackingError(
                f"contact_grains: expected shape ({pts.shape[0]}, 2) (two grains per contact), "
                f"got {cg.shape}"
            )
        if cg.size and not np.issubdtype(cg.dtype, np.integer):
            if not np.all(np.equal(np.mod(cg, 1), 0)):
                raise PackingError("contact_grains: grain indices must be integers")
        cg = cg.astype(np.int64)
        cel = None
        if cell is not None:
            cel = _finite_points(cell, "cell", "lattice vector")
            if cel.shape != (2, 2) or abs(np.linalg.det(cel)) < 1e-300:
                raise PackingError(f"cell: expected two independent lattice vectors, got {cel}")
        _check_contacts(cg, n_grains)
        grain_contacts = _rotation_system(cen, pts, cg, cel)
        if loops is None:
            loop_list = _derive_loops(pts, cg, grain_contacts, cel)
        else:
            loop_list = [np.asarray(lp, dtype=np.int64).ravel() for lp in loops]
        corner_loop = _check_loops(pts, cg, grain_contacts, loop_list, cel)
        interior = np.array([bool(np.all(cl >= 0)) for cl in corner_loop], dtype=bool)
        if cel is not None and not np.all(interior):
            g = int(np.flatnonzero(~interior)[0])
            k = int(np.flatnonzero(corner_loop[g] < 0)[0])
            gc = grain_contacts[g]
            raise PackingError(
                f"grain {g}: the corner between contacts {int(gc[k])} and "
                f"{int(gc[(k + 1) % gc.size])} bounds no loop; a periodic packing must be closed"
            )
        for arr in (cen, pts, cg):
            arr.setflags(write=False)
        extra = _measured_fields(
            n_grains, pts.shape[0], radii=radii, normal_forces=normal_forces,
            tangential_forces=tangential_forces, wall_grains=wall_grains,
            wall_points=wall_points, wall_forces=wall_forces, grain_ids=grain_ids,
            rattler_ids=rattler_ids, rattler_centroids=rattler_centroids,
            rattler_radii=rattler_radii, provenance=provenance,
        )
        return cls(
            centroids=cen,
            contact_points=pts,
            contact_grains=cg,
            loops=tuple(loop_list),
            cell=cel,
            grain_contacts=grain_contacts,
            corner_loop=tuple(corner_loop),
            interior=interior,
            **extra,
        )

    # ------------------------------------------------------------------ basic properties
    @property
    def n_grains(self) -> int:
        """Number of grains ``G``."""
        return int(self.centroids.shape[0])

    @property
    def n_contacts(self) -> int:
        """Number of contacts ``C``."""
        return int(self.contact_points.shape[0])

    @property
    def n_loops(self) -> int:
        """Number of loops."""
        return len(self.loops)

    @property
    def periodic(self) -> bool:
        """Whether the packing tiles a torus (``cell`` is set)."""
        return self.cell is not None

    @property
    def coordination(self) -> np.ndarray:
        """Number of contacts of each grain, shape ``(G,)``."""
        return np.array([gc.size for gc in self.grain_contacts], dtype=np.int64)

    @property
    def loop_sizes(self) -> np.ndarray:
        """Number of contacts (= sides = grains) of each loop."""
        return np.array([lp.size for lp in self.loops], dtype=np.int64)

    def displacement(self, start, end) -> np.ndarray:
        """``end - start``, as the minimum image for a periodic packing."""
        return minimum_image(np.asarray(end) - np.asarray(start), self.cell)

    def loop_polygon(self, loop: int) -> np.ndarray:
        """Unwrapped counterclockwise polygon ``(n, 2)`` of a loop's contact points."""
        return _unwrap_chain(self.contact_points, self.loops[loop], self.cell)

    @property
    def mean_coordination(self) -> float:
        """Mean number of grain contacts per grain, ``2 C / G`` (rattlers are not grains here)."""
        return 2.0 * self.n_contacts / self.n_grains

    @property
    def n_rattlers(self) -> int:
        """Number of grains left out of the contact network (0 if none were recorded)."""
        return 0 if self.rattler_ids is None else int(self.rattler_ids.size)

    @property
    def has_forces(self) -> bool:
        """Whether contact forces are attached."""
        return self.normal_forces is not None

    def contact_normals(self) -> np.ndarray:
        """Unit vectors ``n`` ``(C, 2)`` from grain ``contact_grains[:, 0]`` to ``[:, 1]``.

        From the centroids (minimum image); the frame of ``normal_forces``.
        """
        a, b = self.contact_grains[:, 0], self.contact_grains[:, 1]
        d = minimum_image(self.centroids[b] - self.centroids[a], self.cell)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def contact_forces(self) -> np.ndarray:
        """Force vectors ``(C, 2)`` on grain ``contact_grains[:, 0]`` (minus that on ``[:, 1]``).

        Raises
        ------
        PackingError
            If the packing carries no contact forces.
        """
        if self.normal_forces is None or self.tangential_forces is None:
            raise PackingError("packing: carries no contact forces (normal_forces is None)")
        n = self.contact_normals()
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        return -self.normal_forces[:, None] * n + self.tangential_forces[:, None] * t

    def measured_fields(self) -> dict:
        """The optional measured data as keyword arguments of :meth:`build`."""
        return {name: getattr(self, name) for name in MEASURED_FIELDS}

    def contact_graph_edges(self) -> np.ndarray:
        """The grain pairs ``(C, 2)`` in contact (the contact network's edges)."""
        return self.contact_grains.copy()

    # ------------------------------------------------------------------ transformations
    def transformed(self, rotation=None, translation=None) -> Packing:
        """The packing moved rigidly: ``x -> rotation @ x + translation`` (cell rotated too).

        Parameters
        ----------
        rotation : array_like, shape (2, 2), optional
            A proper rotation matrix (identity if omitted).
        translation : array_like, shape (2,), optional
            A translation (zero if omitted).

        Returns
        -------
        Packing
        """
        rot = np.eye(2) if rotation is None else np.asarray(rotation, dtype=np.float64)
        if rot.shape != (2, 2) or not np.allclose(rot @ rot.T, np.eye(2), atol=1e-12):
            raise PackingError(f"rotation: expected an orthogonal 2x2 matrix, got {rot}")
        if np.linalg.det(rot) < 0:
            raise PackingError(
                "rotation: a reflection reverses the counterclockwise orientation of every "
                "loop; pass a proper rotation"
            )
        shift = np.zeros(2) if translation is None else np.asarray(translation, dtype=float)
        cell = None if self.cell is None else self.cell @ rot.T
        extra = self.measured_fields()
        # forces in the contact frame are scalars; vectors and points move with the packing
        for name in ("wall_points", "rattler_centroids"):
            if extra[name] is not None:
                extra[name] = extra[name] @ rot.T + shift
        if extra["wall_forces"] is not None:
            extra["wall_forces"] = extra["wall_forces"] @ rot.T
        return Packing.build(
            self.centroids @ rot.T + shift,
            self.contact_points @ rot.T + shift,
            self.contact_grains,
            loops=self.loops,
            cell=cell,
            **extra,
        )


#: Names of the optional measured-data fields of :class:`Packing`.
MEASURED_FIELDS: Final = (
    "radii", "normal_forces", "tangential_forces", "wall_grains", "wall_points", "wall_forces",
    "grain_ids", "rattler_ids", "rattler_centroids", "rattler_radii", "provenance",
)


def _optional_array(value, name: str, shape: tuple, integer: bool = False) -> np.ndarray | None:
    if value is None:
        return None
    try:
        arr = np.array(value, dtype=np.int64 if integer else np.float64)
    except (TypeError, ValueError) as exc:
        raise PackingError(f"{name}: expected a {'integer' if integer else 'real'} array ({exc})"
                           ) from None
    if arr.shape != shape:
        raise PackingError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not integer:
        finite = np.isfinite(arr).reshape(shape[0], -1).all(axis=1) if arr.size else []
        bad = np.flatnonzero(~np.asarray(finite, dtype=bool))
        if bad.size:
            raise PackingError(f"{name}: entry {int(bad[0])} is not finite")
    arr.setflags(write=False)
    return arr


def _measured_fields(n_grains: int, n_contacts: int, **kw) -> dict:
    out: dict = {}
    out["radii"] = _optional_array(kw["radii"], "radii", (n_grains,))
    if out["radii"] is not None and np.any(out["radii"] <= 0):
        g = int(np.flatnonzero(out["radii"] <= 0)[0])
        raise PackingError(f"radii: grain {g} has radius {out['radii'][g]}, expected > 0")
    out["normal_forces"] = _optional_array(kw["normal_forces"], "normal_forces", (n_contacts,))
    out["tangential_forces"] = _optional_array(
        kw["tangential_forces"], "tangential_forces", (n_contacts,))
    if (out["normal_forces"] is None) != (out["tangential_forces"] is None):
        raise PackingError("normal_forces, tangential_forces: give both or neither")
    wg = kw["wall_grains"]
    n_wall = 0 if wg is None else int(np.size(wg))
    out["wall_grains"] = _optional_array(wg, "wall_grains", (n_wall,), integer=True)
    out["wall_points"] = _optional_array(kw["wall_points"], "wall_points", (n_wall, 2))
    out["wall_forces"] = _optional_array(kw["wall_forces"], "wall_forces", (n_wall, 2))
    if (wg is None) != (kw["wall_points"] is None) or (wg is None) != (kw["wall_forces"] is None):
        raise PackingError("wall_grains, wall_points, wall_forces: give all three or none")
    if out["wall_grains"] is not None and np.any(
            (out["wall_grains"] < 0) | (out["wall_grains"] >= n_grains)):
        w = int(np.flatnonzero((out["wall_grains"] < 0) | (out["wall_grains"] >= n_grains))[0])
        raise PackingError(f"wall_grains: wall contact {w} names grain "
                           f"{int(out['wall_grains'][w])}, which does not exist")
    out["grain_ids"] = _optional_array(kw["grain_ids"], "grain_ids", (n_grains,), integer=True)
    ri = kw["rattler_ids"]
    n_ratt = 0 if ri is None else int(np.size(ri))
    out["rattler_ids"] = _optional_array(ri, "rattler_ids", (n_ratt,), integer=True)
    out["rattler_centroids"] = _optional_array(
        kw["rattler_centroids"], "rattler_centroids", (n_ratt, 2))
    out["rattler_radii"] = _optional_array(kw["rattler_radii"], "rattler_radii", (n_ratt,))
    prov = kw["provenance"]
    if prov is not None:
        if not isinstance(prov, dict):
            raise PackingError("provenance: expected a dict")
        for key, value in prov.items():
            if not isinstance(key, str) or not isinstance(value, (str, int, float, bool)):
                raise PackingError(f"provenance: entry {key!r} must map a str to a str, int, "
                                   f"float or bool, got {type(value).__name__}")
        prov = dict(prov)
    out["provenance"] = prov
    return out


# ---------------------------------------------------------------------------- geometry helpers
def minimum_image(d: np.ndarray, cell: np.ndarray | None) -> np.ndarray:
    """Minimum-image displacement(s) ``d`` (..., 2) for the lattice ``cell`` (rows)."""
    d = np.asarray(d, dtype=np.float64)
    if cell is None:
        return d
    frac = d @ np.linalg.inv(cell)
    return d - np.round(frac) @ cell


def _unwrap_chain(points: np.ndarray, chain: np.ndarray, cell: np.ndarray | None) -> np.ndarray:
    steps = minimum_image(points[np.roll(chain, -1)] - points[chain], cell)
    return points[chain[0]] + np.concatenate([np.zeros((1, 2)), np.cumsum(steps[:-1], axis=0)])


def polygon_signed_area(poly: np.ndarray) -> float:
    """Shoelace signed area of a closed polygon ``(n, 2)`` (positive if counterclockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid(poly: np.ndarray) -> np.ndarray:
    """Area centroid of a simple closed polygon ``(n, 2)``."""
    x, y = poly[:, 0], poly[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = 0.5 * np.sum(cross)
    cx = np.sum((x + np.roll(x, -1)) * cross) / (6.0 * area)
    cy = np.sum((y + np.roll(y, -1)) * cross) / (6.0 * area)
    return np.array([cx, cy])


# ---------------------------------------------------------------------------- validation steps
def _check_contacts(cg: np.ndarray, n_grains: int) -> None:
    for c, (a, b) in enumerate(cg):
        for g in (a, b):
            if not 0 <= g < n_grains:
                raise PackingError(
                    f"contact {c}: references grain {int(g)}, which does not exist "
                    f"(grains are 0..{n_grains - 1})"
                )
        if a == b:
            raise PackingError(f"contact {c}: joins grain {int(a)} to itself")
    if cg.shape[0]:
        key = np.sort(cg, axis=1)
        order = np.lexsort((key[:, 1], key[:, 0]))
        ks = key[order]
        dup = np.flatnonzero(np.all(ks[1:] == ks[:-1], axis=1))
        if dup.size:
            c1, c2 = sorted((int(order[dup[0]]), int(order[dup[0] + 1])))
            raise PackingError(
                f"contacts {c1} and {c2}: duplicated contact between grains "
                f"{int(ks[dup[0], 0])} and {int(ks[dup[0], 1])} (two rough grains touch once)"
            )
    degree = np.bincount(cg.ravel(), minlength=n_grains)
    low = np.flatnonzero(degree < 2)
    if low.size:
        g = int(low[0])
        raise PackingError(
            f"grain {g}: has {int(degree[g])} contact(s); every grain needs at least two "
            f"({low.size} such grain(s) in all)"
        )


def _rotation_system(
    cen: np.ndarray, pts: np.ndarray, cg: np.ndarray, cell: np.ndarray | None
) -> tuple[np.ndarray, ...]:
    n_grains = cen.shape[0]
    incident: list[list[int]] = [[] for _ in range(n_grains)]
    for c, (a, b) in enumerate(cg):
        incident[a].append(c)
        incident[b].append(c)
    out = []
    for g in range(n_grains):
        cs = np.array(incident[g], dtype=np.int64)
        d = minimum_image(pts[cs] - cen[g], cell)
        dist = np.hypot(d[:, 0], d[:, 1])
        if np.any(dist == 0.0):
            c = int(cs[np.flatnonzero(dist == 0.0)[0]])
            raise PackingError(f"grain {g}: contact {c} sits exactly at the grain centroid")
        if cell is not None:
            width = abs(np.linalg.det(cell)) / np.max(np.linalg.norm(cell, axis=1))
            if np.any(dist >= 0.5 * width):
                c = int(cs[np.argmax(dist)])
                raise PackingError(
                    f"grain {g}: contact {c} is farther than half the periodic cell width; "
                    "enlarge the cell"
                )
        ang = np.arctan2(d[:, 1], d[:, 0])
        order = np.argsort(ang, kind="stable")
        sa = ang[order]
        gaps = np.diff(np.concatenate([sa, sa[:1] + 2 * np.pi]))
        if np.any(gaps <= ANGLE_TOL):
            k = int(np.flatnonzero(gaps <= ANGLE_TOL)[0])
            raise PackingError(
                f"grain {g}: contacts {int(cs[order[k]])} and "
                f"{int(cs[order[(k + 1) % cs.size]])} lie in the same direction from its "
                "centroid; the angular order round the grain is undefined"
            )
        arr = cs[order]
        arr.setflags(write=False)
        out.append(arr)
    return tuple(out)


def _other_grain(cg: np.ndarray, c: int, g: int) -> int:
    a, b = cg[c]
    return int(b) if a == g else int(a)


def _derive_loops(
    pts: np.ndarray,
    cg: np.ndarray,
    grain_contacts: tuple[np.ndarray, ...],
    cell: np.ndarray | None,
) -> list[np.ndarray]:
    """Faces of the embedded contact network, each counterclockwise (outer faces dropped)."""
    pos = [{int(c): k for k, c in enumerate(gc)} for gc in grain_contacts]
    used = [np.zeros(gc.size, dtype=bool) for gc in grain_contacts]
    loops: list[np.ndarray] = []
    for g0, gc in enumerate(grain_contacts):
        for k0 in range(gc.size):
            if used[g0][k0]:
                continue
            # corner (c_k -> c_{k+1}) of g0; the loop, counterclockwise, runs c_{k+1} -> c_k.
            start = int(gc[(k0 + 1) % gc.size])
            chain = [start]
            g, c = g0, start
            while True:
                k = (pos[g][c] - 1) % grain_contacts[g].size  # corner (pred -> c) of g
                used[g][k] = True
                nxt = int(grain_contacts[g][k])
                g = _other_grain(cg, nxt, g)
                c = nxt
                if c == start and g == g0:
                    break
                chain.append(c)
                if len(chain) > 2 * cg.shape[0] + 2:  # pragma: no cover - defensive
                    raise PackingError(f"grain {g0}: face tracing did not close")
            arr = np.array(chain, dtype=np.int64)
            if cell is None and polygon_signed_area(_unwrap_chain(pts, arr, cell)) <= 0:
                continue  # the outside of an open packing
            loops.append(arr)
    return loops


def _check_loops(
    pts: np.ndarray,
    cg: np.ndarray,
    grain_contacts: tuple[np.ndarray, ...],
    loops: list[np.ndarray],
    cell: np.ndarray | None,
) -> list[np.ndarray]:
    n_contacts = cg.shape[0]
    pos = [{int(c): k for k, c in enumerate(gc)} for gc in grain_contacts]
    corner_loop = [np.full(gc.size, -1, dtype=np.int64) for gc in grain_contacts]
    n_loops_of_contact = np.zeros(n_contacts, dtype=np.int64)
    for ell, lp in enumerate(loops):
        if lp.size < 3:
            raise PackingError(f"loop {ell}: has {lp.size} contact(s); a loop needs at least 3")
        bad = lp[(lp < 0) | (lp >= n_contacts)]
        if bad.size:
            raise PackingError(
                f"loop {ell}: references contact {int(bad[0])}, which does not exist "
                f"(contacts are 0..{n_contacts - 1})"
            )
        if np.unique(lp).size != lp.size:
            raise PackingError(f"loop {ell}: visits a contact twice ({lp.tolist()})")
        for j in range(lp.size):
            a, b = int(lp[j]), int(lp[(j + 1) % lp.size])
            common = set(cg[a].tolist()) & set(cg[b].tolist())
            if not common:
                raise PackingError(
                    f"loop {ell}: open between contacts {a} and {b} (positions {j} and "
                    f"{(j + 1) % lp.size}): they share no grain, so the loop does not close"
                )
            (g,) = common  # two common grains would be a duplicated contact
            gc = grain_contacts[g]
            kb = pos[g][b]
            if int(gc[(kb + 1) % gc.size]) != a:
                raise PackingError(
                    f"loop {ell}: orientation inconsistent at grain {g}: the loop passes it "
                    f"from contact {a} to {b}, but going counterclockwise round grain {g} "
                    f"contact {b} is not followed by {a} (loop clockwise, or not a cell of the "
                    "contact network)"
                )
            if corner_loop[g][kb] >= 0:
                raise PackingError(
                    f"grain {g}: its corner between contacts {b} and {a} is claimed by loops "
                    f"{int(corner_loop[g][kb])} and {ell}"
                )
            corner_loop[g][kb] = ell
        area = polygon_signed_area(_unwrap_chain(pts, lp, cell))
        if area <= 0:
            raise PackingError(
                f"loop {ell}: its contact polygon is clockwise or degenerate (signed area "
                f"{area:.3g}); list loops counterclockwise"
            )
        n_loops_of_contact[lp] += 1
    many = np.flatnonzero(n_loops_of_contact > 2)
    if many.size:
        raise PackingError(
            f"contact {int(many[0])}: belongs to {int(n_loops_of_contact[many[0]])} loops; "
            "a contact separates at most two"
        )
    return corner_loop
