"""Point-load response of a gravity-held slab of frictional disks (LAMMPS; issue 26 item 6).

Protocol of :func:`slab_response` (stated in every result's ``protocol``):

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

import numpy as np

from rgflow.checks import float_in, int_in
from rgflow.errors import EngineError, InputError, NotConvergedError
from rgflow.packings.engine import call_engine, load_lammps, read_contacts
from rgflow.packings.slab_state import SlabResponse, SlabState, surface_grain

__all__ = ["slab_response"]  # the states and their functionals: rgflow.packings.slab_state

PROTOCOL = "rgflow.packings.slab v1"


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
        return call_engine("slab", fn, *args)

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
        pairs, d, dist, f = read_contacts(self.lmp, self.mod, x, r, (self.width, None))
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
    int_in("n_grains", n_grains, 32)
    float_in("friction", friction, 0.0, 1e4, open_low=True)
    float_in("gravity", gravity, 0.0, 0.1, open_low=True)
    float_in("polydispersity", polydispersity, 0.0, 0.5)
    float_in("force_tolerance", force_tolerance, 0.0, 0.1, open_low=True)
    int_in("seed", seed, 0)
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
