"""States of a loaded slab and its response (pure numerics; the LAMMPS driver is
:mod:`rgflow.packings.slab`).

:class:`SlabState` holds one relaxed state's raw contact lists; :class:`SlabResponse` the
reference and loaded states with the functionals of the response: every disk's change of force
moment, the exact plane force and what static balance says it must be (the sum rule), and the
response binned on columns x depth rows (arm-split or by centroid).  Sign conventions and the
protocol that produces the states are in :mod:`rgflow.packings.slab`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rgflow.errors import InputError
from rgflow.grains.packing import Packing
from rgflow.packings.network import assemble_packing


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
