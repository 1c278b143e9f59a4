"""Point-load response of a gravity-held slab of frictional disks (LAMMPS; issue 26 item 6).

Protocol of :func:`make_slab` and :func:`load_slab` (stated in every result's ``protocol``):

* Units as :mod:`rgflow.packings.simulate`: normal stiffness ``k_n = 1``, mean disk diameter
  1, areal density ``4 / pi`` (a disk of diameter 1 has mass 1).  Gravity ``g`` (default
  ``1e-3``) along ``-y``: the weight of a unit disk is ``g`` and the hydrostatic pressure at
  depth ``D`` is about ``0.8 g D``, so the relative overlap at the floor of a 20-diameter slab
  is about 1.6 %.
* 2-D box periodic in x (width ``width``), open (LAMMPS ``f``) in y.  The floor is a rigid
  rough row of frozen disks (radii from the same distribution, touching side by side, their
  centres at heights ``r + U(0, 0.2)``): never integrated, no gravity, zero velocity; their
  mutual contacts are excluded.  The slab is free at the top.
* Mobile disks (radii uniform in ``0.5 [1 - polydispersity, 1 + polydispersity]``, mean
  rescaled to 0.5) start on a jittered loose lattice above the floor (seeded) and settle
  under gravity with the contact model of :mod:`rgflow.packings.simulate` (Hooke normal with
  velocity damping, ``linear_history`` tangential ``k_t = stiffness_ratio k_n``, Coulomb
  friction) and a global viscous drag.  One LAMMPS instance, one ``pair_coeff`` (friction is
  on from the start: no re-issued ``pair_coeff``, see :class:`rgflow.packings.simulate._Run`).
* Reference state: relaxed until every mobile disk is in force and torque balance (contact
  forces, floor forces, gravity), ``|sum F| / <|F|>`` and ``|sum torque| / (<|F|> r)`` below
  ``force_tolerance`` (default ``1e-5``; ``<|F|>`` the mean contact-force magnitude).  The
  plane-force sum rule below holds to the summed residuals of the disks above a plane: at
  ``1e-4`` that is about 5 % of a ``2 g`` load in a 1500-disk slab, at ``1e-5`` 0.4 %, at
  ``1e-6`` 0.07 % (measured, seed 102; the relaxation costs 54 000, 54 000, 56 000 steps).
* Loaded state: the same instance continues with ``fix addforce`` of ``force = (F_x, F_z)``
  on one surface disk (``F_z > 0`` pushes *down*, into the slab: the LAMMPS force is
  ``(F_x, -F_z)``), relaxed again to the same tolerance.  The surface disk is the one nearest
  the middle ``x = width / 2`` whose upward vertical line from its centre meets no other
  disk.  A near-linear response needs ``|F|`` small against the weight of a column: the
  default ``|F| = 2 g`` (two unit-disk weights) against ``~0.8 g D`` per unit width of a
  column of depth ``D``.
* Reproducible: a function of the parameters and ``seed`` (same LAMMPS build and machine).

Results (:class:`SlabState`, :class:`SlabResponse`): raw contact lists of both states, the
first moment ``S^g = sum_c (x_c - x_g) (x) F_c^g`` of every disk (its Love-Weber stress times
its area, contacts, floor and body forces (gravity, load) at the centroid, which add
nothing), the exact plane force (the total contact force the disks with centroids above a
horizontal plane receive from those below), and the response binned on columns x depth rows.
Sign of the binned response: compression positive in the frame ``(x, z)``, ``z = -y`` the
depth, as :func:`rgflow.response.point_load` (``t_zz = -dS_yy / h``, ``t_xz = +dS_yx / h``
summed over the disks of a bin of height ``h``), so each row sums to about ``(F_x, F_z)``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from rgflow.errors import EngineError, InputError, NotConvergedError
from rgflow.grains.packing import Packing
from rgflow.packings.engine import load_lammps
from rgflow.packings.network import assemble_packing

PROTOCOL = "rgflow.packings.slab v1"


@dataclass(frozen=True)
class SlabState:
    """One relaxed state of the slab (mobile disks indexed ``0..N-1``).

    Attributes
    ----------
    positions : (N, 2); radii, masses : (N,)
    pairs : (K, 2) int; forces : (K, 2), force on ``pairs[:, 0]``; points : (K, 2)
        Mobile-mobile contacts and their contact points (``x_a + n (r_a - overlap / 2)``).
    floor_grains : (M,) int; floor_points, floor_forces : (M, 2)
        Contacts with the frozen floor: the mobile disk, the contact point, the force on it.
    body_forces : (N, 2)
        Gravity plus the load, applied at the centroids.
    width : float
        Period in x.
    worst_balance : float
        Largest force or torque residual of any mobile disk (module doc).
    steps : int
    """

    positions: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    pairs: np.ndarray
    forces: np.ndarray
    points: np.ndarray
    floor_grains: np.ndarray
    floor_points: np.ndarray
    floor_forces: np.ndarray
    body_forces: np.ndarray
    width: float
    worst_balance: float
    steps: int

    @property
    def n_grains(self) -> int:
        return int(self.positions.shape[0])

    def _dx(self, d: np.ndarray) -> np.ndarray:
        d = np.array(d, dtype=float)
        d[..., 0] -= self.width * np.round(d[..., 0] / self.width)
        return d

    def first_moments(self) -> np.ndarray:
        """``S^g`` ``(N, 2, 2)`` (Love-Weber stress times disk area; tension positive)."""
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        ra = self._dx(self.points - self.positions[a])
        rb = self._dx(self.points - self.positions[b])
        S = np.zeros((self.n_grains, 2, 2))
        np.add.at(S, a, ra[:, :, None] * self.forces[:, None, :])
        np.add.at(S, b, rb[:, :, None] * (-self.forces)[:, None, :])
        w = self.floor_grains
        rw = self._dx(self.floor_points - self.positions[w])
        np.add.at(S, w, rw[:, :, None] * self.floor_forces[:, None, :])
        return S

    def residuals(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Net force ``(N, 2)``, net torque ``(N,)`` and the force scale ``<|F|>``."""
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        net = np.array(self.body_forces, dtype=float)
        np.add.at(net, a, self.forces)
        np.add.at(net, b, -self.forces)
        np.add.at(net, self.floor_grains, self.floor_forces)
        S = self.first_moments()
        torque = S[:, 0, 1] - S[:, 1, 0]
        f = np.concatenate([self.forces, self.floor_forces])
        scale = float(np.mean(np.linalg.norm(f, axis=1))) if f.size else 0.0
        return net, torque, scale

    def balance(self) -> float:
        """Worst ``|net F| / <|F|>`` or ``|net torque| / (<|F|> r)`` over the mobile disks."""
        net, torque, scale = self.residuals()
        if not scale > 0:
            return math.inf
        return float(max(np.max(np.linalg.norm(net, axis=1)),
                         np.max(np.abs(torque) / self.radii)) / scale)

    def plane_force(self, y0: float) -> np.ndarray:
        """Total contact force ``(2,)`` on the disks with centroids above ``y = y0`` from the
        disks (and floor) below it.  In static balance it is minus the body forces above."""
        up = self.positions[:, 1] > y0
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        out = np.zeros(2)
        cross_ab = up[a] & ~up[b]  # force on a (above) from b (below)
        cross_ba = up[b] & ~up[a]
        out += self.forces[cross_ab].sum(axis=0) - self.forces[cross_ba].sum(axis=0)
        out += self.floor_forces[up[self.floor_grains]].sum(axis=0)
        return out

    def packing(self, provenance: dict | None = None) -> Packing:
        """The state as an open :class:`Packing` of three periodic images side by side.

        Images ``x - width``, ``x``, ``x + width`` (``grain_ids = image * N + index``, the
        middle image is ``N..2N-1``); contacts leaving the strip are dropped; floor forces and
        body forces are wall forces (body forces at the centroid).  The middle image's disks
        are interior (every corner bounds a loop) wherever the network allows, so their grain
        constraints are defined; pruning (:func:`assemble_packing`: rattlers, bridges) is
        recorded in the provenance.  Forces: ``f_n = -F . n``, ``f_t = F . t``.
        """
        n, w = self.n_grains, self.width
        x = np.concatenate([self.positions + [k * w, 0.0] for k in (-1, 0, 1)])
        r = np.tile(self.radii, 3)
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        d = self._dx(self.positions[b] - self.positions[a])
        shift = np.round((self.positions[a, 0] + d[:, 0] - self.positions[b, 0]) / w).astype(int)
        dist = np.linalg.norm(d, axis=1)
        nrm = d / dist[:, None]
        tan = np.stack([-nrm[:, 1], nrm[:, 0]], axis=1)
        fn = -np.einsum("ki,ki->k", self.forces, nrm)
        ft = np.einsum("ki,ki->k", self.forces, tan)
        pairs, fns, fts = [], [], []
        for k in range(3):
            kb = k + shift
            ok = (kb >= 0) & (kb <= 2)
            pairs.append(np.stack([k * n + a[ok], kb[ok] * n + b[ok]], axis=1))
            fns.append(fn[ok])
            fts.append(ft[ok])
        wg, wp, wf = [], [], []
        for k in range(3):
            off = np.array([k - 1, 0.0]) * w
            wg += [k * n + self.floor_grains, k * n + np.arange(n)]
            fp = self.positions[self.floor_grains] + self._dx(
                self.floor_points - self.positions[self.floor_grains])
            wp += [fp + off, self.positions + off]
            wf += [self.floor_forces, self.body_forces]
        return assemble_packing(
            x, r, np.concatenate(pairs), np.concatenate(fns), np.concatenate(fts),
            ids=np.arange(3 * n), wall_grains=np.concatenate(wg),
            wall_points=np.concatenate(wp), wall_forces=np.concatenate(wf),
            provenance={"images": 3, "width": float(w), **(provenance or {})})


@dataclass(frozen=True)
class SlabResponse:
    """A slab's reference and loaded states and the binned response (module doc).

    Attributes
    ----------
    reference, loaded : SlabState
    loaded_grain : int
    force : (float, float)
        ``(F_x, F_z)``, ``F_z > 0`` downward.
    surface : float
        Height of the surface: the top ``y + r`` of the highest mobile disk.
    floor_top : float
        Top of the floor disks.
    protocol : dict
    """

    reference: SlabState
    loaded: SlabState
    loaded_grain: int
    force: tuple[float, float]
    surface: float
    floor_top: float
    protocol: dict = field(default_factory=dict)

    @property
    def load_top(self) -> float:
        """Top ``y + r`` of the loaded disk (the origin of the binned rows' depth)."""
        g = self.loaded_grain
        return float(self.reference.positions[g, 1] + self.reference.radii[g])

    def moment_change(self) -> np.ndarray:
        """``Delta S^g`` ``(N, 2, 2)``: the change of every disk's force moment (tension +)."""
        return self.loaded.first_moments() - self.reference.first_moments()

    def plane_force_change(self, depths) -> np.ndarray:
        """Change of the force the material above each plane (``z`` = depth below
        :attr:`load_top`) transmits downward, ``(len(depths), 2)`` as ``(F_x, F_z)`` (should be the
        load for planes between the loaded disk and the floor)."""
        out = []
        for z in np.atleast_1d(depths):
            y0 = self.load_top - float(z)
            d = self.loaded.plane_force(y0) - self.reference.plane_force(y0)
            out.append([-d[0], d[1]])  # the floor pushes up (+y) = carries F_z downward
        return np.array(out)

    def expected_plane_force(self, depths) -> np.ndarray:
        """What :meth:`plane_force_change` must be in static balance, ``(len(depths), 2)``:
        the load plus the change of the weight above the plane (disks whose centroids cross
        it between the states: the slab settles under the load)."""
        out = []
        for z in np.atleast_1d(depths):
            y0 = self.load_top - float(z)
            dw = np.zeros(2)
            for st, sign in ((self.loaded, 1.0), (self.reference, -1.0)):
                up = st.positions[:, 1] > y0
                dw += sign * st.body_forces[up].sum(axis=0)  # the load is a body force
            out.append([dw[0], -dw[1]])
        return np.array(out)

    def expected_row_force(self, row_height: float, n_rows: int) -> np.ndarray:
        """:meth:`expected_plane_force` averaged over the planes of each row ``(n_rows, 2)``
        (what the rows of :meth:`binned` (``method="segments"``) must sum to)."""
        h = float(row_height)
        out = np.zeros((n_rows, 2))
        for st, sign in ((self.loaded, 1.0), (self.reference, -1.0)):
            d = self.load_top - st.positions[:, 1]
            for j in range(n_rows):
                frac = np.clip(((j + 1) * h - d) / h, 0.0, 1.0)  # share of planes below it
                out[j] += sign * np.array([1.0, -1.0]) * (st.body_forces * frac[:, None]).sum(0)
        return out

    def binned(self, n_cols: int, row_height: float, n_rows: int | None = None,
               x0: float | None = None, method: str = "segments") -> tuple[np.ndarray, int]:
        """Response ``(n_rows, n_cols, 2)`` as ``(t_xz, t_zz)`` per bin and the load column.

        Columns of width ``width / n_cols`` with the loaded disk's column centred at
        ``n_cols // 2`` (the columns are shifted so); rows of ``row_height`` from the top of
        the loaded disk down (:attr:`load_top`; row 0 holds the loaded disk; default: every
        full row above the floor).  ``t = (dS_yx, -dS_yy) / row_height`` summed per bin,
        compression positive (module doc).

        ``method="segments"`` (default): each disk's moment is split along its arms (centroid
        to contact point, the arm carrying the contact force), each arm shared among the bins
        it passes through in proportion to its length in each; a row's sum is then exactly
        the row-averaged force through its horizontal planes (the sum rule holds row by row
        to the balance tolerance).  ``method="centroid"``: each disk's whole moment in the bin
        of its centroid (row sums off by the disks straddling row edges).
        """
        if method not in ("segments", "centroid"):
            raise InputError(f"method: expected 'segments' or 'centroid', got {method!r}")
        w = self.reference.width
        xl = self.reference.positions[self.loaded_grain, 0] if x0 is None else float(x0)
        cw = w / n_cols
        left = xl - (n_cols // 2 + 0.5) * cw  # x of column 0's left edge
        if n_rows is None:
            n_rows = int((self.load_top - self.floor_top) // row_height)
        geom = (left, cw, n_cols, self.load_top, float(row_height), int(n_rows))
        if method == "segments":
            m = _bin_arms(self.loaded, geom) - _bin_arms(self.reference, geom)
        else:
            m = _bin_centroids(self.loaded, geom) - _bin_centroids(self.reference, geom)
        out = np.stack([m[..., 1, 0], -m[..., 1, 1]], axis=-1) / row_height
        return out, n_cols // 2


def _bin_centroids(state: SlabState, geom) -> np.ndarray:
    left, cw, n_cols, top, h, n_rows = geom
    S = state.first_moments()
    col = np.floor((state.positions[:, 0] - left) / cw).astype(int) % n_cols
    row = np.floor((top - state.positions[:, 1]) / h).astype(int)
    ok = (row >= 0) & (row < n_rows)
    out = np.zeros((n_rows, n_cols, 2, 2))
    np.add.at(out, (row[ok], col[ok]), S[ok])
    return out


def _bin_arms(state: SlabState, geom) -> np.ndarray:
    """Moments ``r (x) F`` of every arm, shared among the bins by the arm's length in each."""
    left, cw, n_cols, top, h, n_rows = geom
    a, b = state.pairs[:, 0], state.pairs[:, 1]
    x = state.positions
    start = np.concatenate([x[a], x[b], x[state.floor_grains]])
    pts = np.concatenate([state.points, state.points, state.floor_points])
    vec = state._dx(pts - start)
    force = np.concatenate([state.forces, -state.forces, state.floor_forces])
    out = np.zeros((n_rows, n_cols, 2, 2))
    # arm coordinates in bin units: u along columns, v along rows (depth)
    u0 = (start[:, 0] - left) / cw
    v0 = (top - start[:, 1]) / h
    du = vec[:, 0] / cw
    dv = -vec[:, 1] / h
    moment = vec[:, :, None] * force[:, None, :]
    for k in range(start.shape[0]):
        ts = [0.0, 1.0]
        for p0, dp in ((u0[k], du[k]), (v0[k], dv[k])):
            if dp != 0.0:
                lo, hi = sorted((p0, p0 + dp))
                for edge in range(math.ceil(lo), math.floor(hi) + 1):
                    t = (edge - p0) / dp
                    if 0.0 < t < 1.0:
                        ts.append(t)
        ts.sort()
        for t1, t2 in zip(ts[:-1], ts[1:], strict=True):
            if t2 <= t1:
                continue
            tm = 0.5 * (t1 + t2)
            row = math.floor(v0[k] + tm * dv[k])
            if 0 <= row < n_rows:
                col = math.floor(u0[k] + tm * du[k]) % n_cols
                out[row, col] += (t2 - t1) * moment[k]
    return out


def _check(name, value, low, high):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and low < value <= high):
        raise InputError(f"{name}: expected a number in ({low}, {high}], got {value!r}")


class _Slab:
    """The LAMMPS instance of one slab (one ``pair_coeff``; module doc)."""

    def __init__(self, radii, floor_x, floor_y, floor_r, positions, width, height, friction,
                 stiffness_ratio, damping, viscous, gravity, dt):
        self.mod = load_lammps()
        self.n = radii.size
        self.m = floor_r.size
        self.width = float(width)
        self.gravity = float(gravity)
        self.lmp = self.mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        rmax = float(max(radii.max(), floor_r.max()))
        self._commands(f"""
units lj
dimension 2
atom_style sphere
atom_modify map array
boundary p f p
comm_modify vel yes
region box block 0 {width!r} {-rmax!r} {height!r} -0.5 0.5
create_box 2 box
neighbor {0.3 * rmax!r} bin
neigh_modify delay 0 every 1 check yes
timestep {dt!r}
""")
        n, m = self.n, self.m
        xy = np.concatenate([positions, np.column_stack([floor_x, floor_y])])
        ids = list(range(1, n + m + 1))
        types = [1] * n + [2] * m
        xyz = np.column_stack([xy, np.zeros(n + m)]).ravel().tolist()
        self._call(self.lmp.create_atoms, n + m, ids, types, xyz)
        if int(self.lmp.get_natoms()) != n + m:
            raise EngineError(f"slab: LAMMPS created {self.lmp.get_natoms()} of {n + m} disks")
        order = np.array(self.lmp.numpy.extract_atom("id")[: n + m], dtype=np.int64) - 1
        allr = np.concatenate([radii, floor_r])
        self.lmp.numpy.extract_atom("radius")[: n + m] = allr[order]
        self._commands(f"""
set group all density/disc {4.0 / math.pi!r}
group mobile type 1
group floor type 2
neigh_modify exclude type 2 2
pair_style granular
pair_coeff * * hooke 1.0 {damping!r} tangential linear_history {stiffness_ratio!r} 1.0 \
{friction!r} damping mass_velocity
fix integrate mobile nve/sphere disc
fix plane all enforce2d
fix drag mobile viscous {viscous!r}
fix grav mobile gravity {gravity!r} vector 0 -1 0
velocity floor set 0 0 0
compute contacts all pair/local dist fx fy p1 p2
compute partners all property/local patom1 patom2
thermo_style custom step ke
run 0
""")
        self.load = np.zeros((n, 2))

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # the lammps module raises plain Exception
            if isinstance(exc, (EngineError, InputError)):
                raise
            raise EngineError(f"slab: LAMMPS stopped: {' '.join(str(exc).split())}") from None

    def _commands(self, text: str) -> None:
        self._call(self.lmp.commands_string, text)

    def run(self, steps: int) -> None:
        self._call(self.lmp.command, f"run {int(steps)} pre no post no")

    def add_load(self, grain: int, force) -> None:
        fx, fz = (float(force[0]), float(force[1]))
        self._commands(f"""
group loaded id {grain + 1}
fix load loaded addforce {fx!r} {-fz!r} 0.0
""")
        self.load[grain] = (fx, -fz)

    def _atoms(self):
        k = self.n + self.m
        ids = np.array(self.lmp.numpy.extract_atom("id")[:k], dtype=np.int64)
        order = np.argsort(ids)
        x = np.array(self.lmp.numpy.extract_atom("x")[:k, :2])[order]
        r = np.array(self.lmp.numpy.extract_atom("radius")[:k])[order]
        mass = np.array(self.lmp.numpy.extract_atom("rmass")[:k])[order]
        return x, r, mass

    def state(self, steps: int) -> SlabState:
        self._call(self.lmp.command, "run 0 post no")
        n = self.n
        x, r, mass = self._atoms()
        loc, arr = self.mod.LMP_STYLE_LOCAL, self.mod.LMP_TYPE_ARRAY
        vals = self.lmp.numpy.extract_compute("contacts", loc, arr)
        who = self.lmp.numpy.extract_compute("partners", loc, arr)
        if vals is None or len(np.shape(vals)) != 2 or np.shape(vals)[0] == 0:
            vals, pairs = np.zeros((0, 5)), np.zeros((0, 2), np.int64)
        else:
            vals = np.array(vals)
            pairs = np.array(who, dtype=np.int64) - 1
        d = x[pairs[:, 1]] - x[pairs[:, 0]]
        d[:, 0] -= self.width * np.round(d[:, 0] / self.width)
        dist = np.linalg.norm(d, axis=1)
        touch = dist < r[pairs[:, 0]] + r[pairs[:, 1]]
        pairs, vals, d, dist = pairs[touch], vals[touch], d[touch], dist[touch]
        f = vals[:, 1:3] + vals[:, 3:5]  # force on the first atom: normal (fx fy) + p1 p2
        nrm = d / dist[:, None]
        a, b = pairs[:, 0], pairs[:, 1]
        pts = x[a] + nrm * (r[a] - 0.5 * (r[a] + r[b] - dist))[:, None]
        fa, fb = a >= n, b >= n  # floor atoms
        if np.any(fa & fb):
            keep = ~(fa & fb)
            pairs, f, pts, a, b, fa, fb = (pairs[keep], f[keep], pts[keep], a[keep], b[keep],
                                           fa[keep], fb[keep])
        mob = ~fa & ~fb
        floor_g = np.concatenate([a[fb], b[fa]])
        floor_f = np.concatenate([f[fb], -f[fa]])
        floor_p = np.concatenate([pts[fb], pts[fa]])
        pts = pts.copy()
        pts[:, 0] = np.mod(pts[:, 0], self.width)
        floor_p[:, 0] = np.mod(floor_p[:, 0], self.width)
        body = np.zeros((n, 2))
        body[:, 1] = -mass[:n] * self.gravity
        body += self.load
        st = SlabState(x[:n].copy(), r[:n].copy(), mass[:n].copy(), pairs[mob].copy(), f[mob],
                       pts[mob], floor_g, floor_p, floor_f, body, self.width, math.inf, steps)
        return SlabState(**{**st.__dict__, "worst_balance": st.balance()})

    def version(self) -> int:
        return int(self.lmp.version())

    def close(self) -> None:
        self.lmp.close()


def _relax(sim: _Slab, steps: int, chunk: int, tol: float, max_steps: int, what: str):
    worst = math.inf
    while steps < max_steps:
        sim.run(chunk)
        steps += chunk
        st = sim.state(steps)
        worst = st.worst_balance
        if worst < tol:
            return st, steps
    raise NotConvergedError(f"slab: the {what} state is not balanced within {max_steps} steps "
                            f"(worst balance {worst:.3g} > {tol}); raise max_steps")


def surface_grain(state: SlabState, x_target: float | None = None) -> int:
    """The disk nearest ``x_target`` (default the middle) whose upward vertical line from its
    centre meets no other disk (periodic in x)."""
    x, r = state.positions, state.radii
    w = state.width
    xt = 0.5 * w if x_target is None else float(x_target)
    dx = x[None, :, 0] - x[:, None, 0]
    dx -= w * np.round(dx / w)
    above = (x[None, :, 1] > x[:, None, 1]) & (np.abs(dx) < r[None, :])
    np.fill_diagonal(above, False)
    free = ~above.any(axis=1)
    dist = np.abs((x[:, 0] - xt + 0.5 * w) % w - 0.5 * w)
    dist[~free] = np.inf
    return int(np.argmin(dist))


def slab_response(
    n_grains: int,
    friction: float,
    seed: int = 0,
    force=(0.0, 2e-3),
    *,
    width: float | None = None,
    gravity: float = 1e-3,
    polydispersity: float = 0.2,
    force_tolerance: float = 1e-5,
    stiffness_ratio: float = 1.0,
    damping: float = 0.5,
    viscous: float = 0.05,
    chunk: int = 500,
    max_steps: int = 400_000,
) -> SlabResponse:
    """Settle a slab under gravity, then load one surface disk; both states relaxed.

    Parameters
    ----------
    n_grains : int
        Mobile disks (>= 32).
    friction : float
        Coulomb friction (``0 < friction <= 1e4``).
    seed : int
    force : (float, float)
        ``(F_x, F_z)`` on the surface disk, ``F_z > 0`` downward (default ``2 g``).
    width : float, optional
        Period in x (default ``2 sqrt(area)``: a slab about half as deep as wide).
    gravity, polydispersity, force_tolerance, stiffness_ratio, damping, viscous
        Module doc.
    chunk, max_steps : int
        Steps between balance checks; give up (``NotConvergedError``) after ``max_steps`` per
        state.
    """
    if int(n_grains) != n_grains or n_grains < 32:
        raise InputError(f"n_grains: expected an integer >= 32, got {n_grains!r}")
    _check("friction", friction, 0.0, 1e4)
    _check("gravity", gravity, 0.0, 0.1)
    _check("force_tolerance", force_tolerance, 0.0, 0.1)
    if int(seed) != seed or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    fx, fz = (float(force[0]), float(force[1]))
    if not (math.isfinite(fx) and math.isfinite(fz)) or (fx == 0 and fz == 0):
        raise InputError(f"force: expected a finite nonzero (F_x, F_z), got {force!r}")
    started = time.perf_counter()
    n = int(n_grains)
    rng = np.random.default_rng([int(seed), 2606])
    radii = 0.5 * rng.uniform(1.0 - polydispersity, 1.0 + polydispersity, n)
    radii *= 0.5 / radii.mean()
    area = math.pi * float(np.sum(radii**2)) / 0.8
    w = 2.0 * math.sqrt(area) if width is None else float(width)
    # floor: disks side by side filling the period
    fr = []
    while 2.0 * sum(fr) < w:
        fr.append(0.5 * rng.uniform(1.0 - polydispersity, 1.0 + polydispersity))
    fr = np.array(fr)
    fr *= w / (2.0 * fr.sum())
    fr *= 0.999  # a hair of gap: the frozen disks do not touch their neighbours
    fx_pos = np.cumsum(2.0 * fr) - fr
    fy_pos = fr + rng.uniform(0.0, 0.2, fr.size)
    floor_top = float(np.max(fy_pos + fr))
    # mobile disks on a jittered loose lattice above the floor
    a = 2.0 * float(radii.max()) * 1.05
    per_row = int(w // a)
    rows = -(-n // per_row)
    gx = (np.arange(n) % per_row + 0.5) * (w / per_row)
    gy = floor_top + a * (np.arange(n) // per_row + 0.6)
    jitter = 0.5 * (w / per_row - 2.0 * radii.max())
    pos = np.column_stack([gx + rng.uniform(-jitter, jitter, n), gy])
    pos[:, 0] = np.mod(pos[:, 0], w)
    height = floor_top + a * (rows + 2)
    m_min = float((2.0 * radii.min()) ** 2)
    dt = 0.02 * math.pi * math.sqrt(0.5 * m_min)
    sim = _Slab(radii, fx_pos, fy_pos, fr, pos, w, height, float(friction), stiffness_ratio,
                damping, viscous, gravity, dt)
    try:
        ref, steps = _relax(sim, 0, chunk, force_tolerance, max_steps, "reference")
        grain = surface_grain(ref)
        sim.add_load(grain, (fx, fz))
        loaded, steps2 = _relax(sim, 0, chunk, force_tolerance, max_steps, "loaded")
        version = sim.version()
    finally:
        sim.close()
    surface = float(np.max(ref.positions[:, 1] + ref.radii))
    protocol = {
        "protocol": PROTOCOL, "engine": "LAMMPS", "engine_version": version, "seed": int(seed),
        "n_grains": n, "friction": float(friction), "gravity": float(gravity),
        "force_x": fx, "force_z_down": fz, "width": w, "polydispersity": float(polydispersity),
        "force_tolerance": float(force_tolerance), "stiffness_ratio": float(stiffness_ratio),
        "contact_damping": float(damping), "viscous_damping": float(viscous), "timestep": dt,
        "steps_reference": int(steps), "steps_loaded": int(steps2),
        "worst_balance_reference": ref.worst_balance,
        "worst_balance_loaded": loaded.worst_balance, "floor_disks": int(fr.size),
        "surface": surface, "floor_top": floor_top,
        "load_over_unit_weight": math.hypot(fx, fz) / gravity,
        "wall_seconds": round(time.perf_counter() - started, 3),
        "units": "k_n = 1, mean diameter = 1, mass of a unit-diameter disk = 1",
    }
    return SlabResponse(ref, loaded, grain, (fx, fz), surface, floor_top, protocol)
