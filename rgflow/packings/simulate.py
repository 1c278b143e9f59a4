"""Frictional packings simulated with LAMMPS, disks (d = 2) and spheres (d = 3) (an edge).

Protocol of :func:`simulate` (``rgflow.packings.simulate v5``, stated in every packing's
provenance):

* Units: normal contact stiffness ``k_n = 1``, mean grain diameter 1, mass density such that
  a grain of diameter 1 has mass 1; pressure in units of ``k_n`` (d = 2: force / length,
  d = 3: ``k_n`` per unit length, force / area), so ``pressure`` is the typical relative
  overlap.
* Periodic square (cubic) box, ``n_grains`` grains with radii uniform in
  ``0.5 [1 - polydispersity, 1 + polydispersity]``, placed at random (seeded) at packing
  fraction ``initial_fraction``, first relaxed without friction until no two overlap much.
* Contacts: ``pair_style granular``, Hooke normal force with velocity damping,
  ``linear_history`` tangential spring (``k_t = stiffness_ratio k_n``) with Coulomb friction
  ``friction``; no rolling or twisting resistance.  Global viscous damping of translations.
  The frictionless push-off and the frictional run are two LAMMPS instances, each with one
  ``pair_coeff`` (the state moves from one to the other; the tangential history starts at
  zero): re-issuing ``pair_coeff`` on a live ``granular`` style makes this LAMMPS build read
  uninitialised memory (found with valgrind), which made runs of one seed differ.  The
  style is kept (not ``gran/hooke/history``) because its ``compute pair/local`` read-out is
  the one checked here, and its torque arm (``r - overlap / 2``) is the contact point the
  balance below uses.
* Pressure path (issue 33): compress past the target, then decompress down a ladder.  The
  box is compressed affinely (coordinates remapped) at the strain rate ``compression_rate``
  until the virial pressure reaches ``p_top = max(pressure, top_pressure)`` (default 1e-2,
  where the v2 protocol was reliable); then the target pressure of the run steps down a
  geometric ladder from ``p_top`` to ``pressure`` by factors of at most ``ladder_ratio``.
  At every rung the state is *held* (:func:`_hold`, protocol v4): damped dynamics under a
  Berendsen barostat (``fix press/berendsen iso``: the box dilates continuously, each step
  by at most ``(dt / Pdamp) |P - P_rung| / (d K)`` in ln L, relaxation time
  :data:`BAROSTAT_STEPS` steps, modulus :data:`BULK_ESTIMATE`) until the virial pressure is
  within the rung's tolerance (``pressure_tolerance`` at the target, 25 % on the way down)
  and every grain with two or more contacts is in force and torque balance to
  ``force_tolerance``.  Only at the rung does the next one start.  The v3 protocol held the
  box fixed and rescaled it in discrete affine steps between balanced states; near jamming
  at friction 10 each step made the fragile packing slip, and it did not reach 1e-4 (400
  disks: 3.2e-4 after 2 million steps), which the continuous barostat does in 0.4 million
  (measured: issue 33).
  Decompressing a jammed state keeps it jammed
  while the pressure falls, which compressing a loose state to a low pressure does not: at
  low pressure a state that looks jammed during compression unjams when relaxed (the
  ``v2`` protocol, compression straight to the target with a secant search, failed this way
  at p = 1e-4: issue 33).  The literature followed: a low-pressure jammed state reached by
  decompressing an over-compressed one, each step relaxed before the next, as in the
  compression-decompression protocol of O'Hern, Silbert, Liu and Nagel, PRE 68, 011306 (2003)
  (frictionless, there by energy minimisation); for frictional grains, equilibration under a
  controlled isotropic pressure by damped dynamics, judged by the force and torque balance of
  every grain, as in Agnolin and Roux, PRE 76, 061302 (2007).  Not FIRE (Bitzek et al., PRL 97,
  170201 (2006)): FIRE steers the velocities along the conservative forces, and the frictional
  forces depend on the path (tangential history), so the relaxation here is damped dynamics
  (contact damping plus a global drag on translations).
* Static, not flowing (protocol v5): a balanced state is accepted (at every rung) only if
  it passes the Maxwell count of a rigid periodic packing (:func:`maxwell_bound`, on the
  load-bearing grains of :func:`rigid_coordination`: frictionless grains with fewer than
  ``d + 1`` contacts removed too).  Force balance alone does not tell a static packing from a
  slow collapse along floppy modes under the barostat: under v4, frictionless disks (400,
  four seeds) were accepted at p <= 1e-4 below ``z_iso(N')`` by up to 0.08, which no static
  frictionless packing can be; under v5 the same runs hold on until the state re-jams, and
  sit at ``z_iso(N')`` or one contact above it (measured: issue 33).
* Stop criterion (the target rung): every grain with >= 2 contacts in force and torque
  balance, ``|sum F| / <|F|>`` and ``|sum torque| / (<|F|> r)`` below ``force_tolerance``
  (default 1 %: the *worst* grain of the packing; frictional packings creep by rare slips,
  and a 0.1 % bound on every grain multiplies the run time several fold), and the pressure of
  the balanced state (Love-Weber, the network kept) within ``pressure_tolerance`` (relative)
  of the target.  Contact forces are read with ``compute pair/local``: for granular pair
  styles ``fx fy (fz)`` are only the normal force on the first atom and the tangential force
  is in the extra values ``p1 p2 (p3)``; both are used.
* Reproducible: the packing is a function of the parameters and ``seed`` (bit-identical
  positions, contacts and forces in fresh processes, for a given LAMMPS build and machine).
* Engine failures (an unstable run, lost atoms) raise
  :class:`rgflow.errors.EngineError` (a :class:`~rgflow.errors.NotConvergedError`) quoting
  LAMMPS's message.
* Rattlers.  d = 2: fewer than two contacts, iterated, and the rest of
  :func:`rgflow.packings.network.assemble_packing`'s pruning are removed from the network.
  d = 3: fewer than three contacts, iterated (issue 33), marked in the
  :class:`rgflow.packings.spheres.SpherePacking`, which keeps every contact (module doc there).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from rgflow.checks import float_in, int_in
from rgflow.errors import EngineError, NotConvergedError
from rgflow.grains.packing import Packing
from rgflow.packings.engine import call_engine, load_lammps, read_contacts
from rgflow.packings.network import assemble_packing
from rgflow.packings.spheres import (
    SpherePacking,
    assemble_spheres,
    rattler_mask,
    sphere_balance,
    sphere_pressure,
)
from rgflow.packings.stress import force_balance
from rgflow.packings.stress import pressure as lw_pressure

#: Bulk modulus (units of k_n) the barostat assumes: the affine modulus of a packing near
#: jamming is about z phi / (pi d) k_n, 0.2-0.4 in d = 2 and 3, and relaxation lowers it; a
#: larger value makes the barostat slower (gentler), never unstable.
BULK_ESTIMATE = 0.5
#: Relaxation time of the barostat, in time steps (``Pdamp`` of ``fix press/berendsen``): a
#: step changes ln L by at most ``(dt / Pdamp) |P - P_rung| / (d K)``, so the box follows the
#: rung over about this many steps, slowly against the grains' contact time (50 steps).
BAROSTAT_STEPS = 1000
#: Pressure tolerance of the intermediate rungs of the decompression ladder.
RUNG_TOLERANCE = 0.25
PROTOCOL = "rgflow.packings.simulate v5"


@dataclass(frozen=True)
class Contacts:
    """Raw contact list of the current LAMMPS state (indices into the atom arrays).

    ``force`` is the force on ``pairs[:, 0]``; ``normal`` the unit vector from the first atom
    to the second.  In d = 2 also the scalars of :mod:`rgflow.grains.packing`.
    """

    pairs: np.ndarray
    force: np.ndarray
    normal_dir: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        return -np.einsum("ki,ki->k", self.force, self.normal_dir)

    @property
    def tangential(self) -> np.ndarray:  # d = 2 only: t = e_z x n
        n = self.normal_dir
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        return np.einsum("ki,ki->k", self.force, t)


class _Run:
    """The LAMMPS instance holding the packing being made.

    The contact model is set once per instance (one ``pair_coeff``).  Re-issuing
    ``pair_coeff`` on a live ``pair_style granular`` (to switch friction on) makes this
    LAMMPS build (22 Jul 2025, PyPI wheel) read uninitialised memory in the tangential model
    (valgrind: ``GranSubModTangentialLinearHistory::calculate_forces`` reads a value allocated
    by the second ``PairGranular::coeff``), so runs of one seed differed from process to
    process; ``pair_style none`` followed by a new ``granular`` crashes the engine.  Friction
    is therefore switched on by moving the state (positions, velocities, spins) into a new
    instance whose only ``pair_coeff`` has the friction (:meth:`set_friction`); the
    tangential history starts from zero there, as it must (it carries no force at mu = 0).
    """

    def __init__(self, n: int, radii: np.ndarray, box: float, seed: int, friction: float,
                 stiffness_ratio: float, damping: float, viscous: float, dt: float,
                 dim: int = 2) -> None:
        self.mod = load_lammps()
        self.n = n
        self.dim = int(dim)
        self.friction = friction
        self.kt = stiffness_ratio
        self.damping = damping
        self.viscous = viscous
        self.dt = dt
        self.radii = np.asarray(radii, dtype=float)
        self.mu = 0.0
        rng = np.random.default_rng(seed)
        x = rng.uniform(0.0, box, (n, self.dim))
        self.lmp = None
        self._start(x, box, 0.0)

    def _start(self, x: np.ndarray, box: float, mu: float, v: np.ndarray | None = None,
               omega: np.ndarray | None = None) -> None:
        """A new LAMMPS instance: the ``n`` grains at ``x`` (by atom id), friction ``mu``."""
        n, radii, d = self.n, self.radii, self.dim
        self.lmp = self.mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        self.mu = float(mu)
        self.baro = False
        if d == 2:
            geometry = f"""dimension 2
region box block 0 {box!r} 0 {box!r} -0.5 0.5"""
            integrate = "fix integrate all nve/sphere disc\nfix plane all enforce2d"
            contacts = "dist fx fy p1 p2"
        else:
            geometry = f"""dimension 3
region box block 0 {box!r} 0 {box!r} 0 {box!r}"""
            integrate = "fix integrate all nve/sphere"
            contacts = "dist fx fy fz p1 p2 p3"
        self._commands(f"""
units lj
{geometry}
atom_style sphere
atom_modify map array
boundary p p p
comm_modify vel yes
create_box 1 box
neighbor {0.3 * float(radii.max())!r} bin
neigh_modify delay 0 every 1 check yes
timestep {self.dt!r}
{integrate}
fix drag all viscous {self.viscous!r}
pair_style granular
pair_coeff * * hooke 1.0 {self.damping!r} tangential linear_history {self.kt!r} 1.0 {self.mu!r} &
  damping mass_velocity
compute contacts all pair/local {contacts}
compute partners all property/local patom1 patom2
compute virial all pressure NULL virial
thermo_style custom step ke
""")
        ids = list(range(1, n + 1))
        pad = np.zeros((n, 3 - d))
        xyz = np.column_stack([x, pad]).ravel().tolist()
        vel = None if v is None else np.column_stack([v, pad]).ravel().tolist()
        self._call(self.lmp.create_atoms, n, ids, [1] * n, xyz, vel)
        if int(self.lmp.get_natoms()) != n:
            raise EngineError(f"simulate: LAMMPS created {self.lmp.get_natoms()} of {n} grains")
        order = np.array(self.lmp.numpy.extract_atom("id")[:n], dtype=np.int64) - 1
        self.lmp.numpy.extract_atom("radius")[:n] = radii[order]
        if d == 2:
            # areal density 4 / pi: a disk of diameter 1 has mass 1
            self._command(f"set group all density/disc {4.0 / math.pi!r}")
        else:
            # density 6 / pi: a sphere of diameter 1 has mass 1
            self._command(f"set group all density {6.0 / math.pi!r}")
        if omega is not None:
            if d == 2:
                self.lmp.numpy.extract_atom("omega")[:n, 2] = omega[order]
            else:
                self.lmp.numpy.extract_atom("omega")[:n, :] = omega[order]
        self._command("run 0")

    def _call(self, fn, *args):
        return call_engine("simulate", fn, *args)

    def _command(self, cmd: str) -> None:
        self._call(self.lmp.command, cmd)

    def _commands(self, text: str) -> None:
        self._call(self.lmp.commands_string, text)

    def set_friction(self, mu: float) -> None:
        """Continue the current state (positions, velocities, spins) with friction ``mu``."""
        if float(mu) == self.mu:
            return
        n, d = self.n, self.dim
        x, _, _ = self.state()
        ids = np.array(self.lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        order = np.argsort(ids)
        v = np.array(self.lmp.numpy.extract_atom("v")[:n, :d])[order]
        om = np.array(self.lmp.numpy.extract_atom("omega")[:n])[order]
        omega = om[:, 2] if d == 2 else om
        box = self.side()
        lo = np.array(self.lmp.extract_box()[0][:d])
        # into the new box [0, L): the periodic images of the same state, translated
        w = np.mod(x - lo, box)
        w[w >= box] -= box
        self.lmp.close()
        self._start(w, box, mu, v=v, omega=omega)

    def run(self, steps: int) -> None:
        self._command(f"run {int(steps)} pre no post no")

    def pressure(self) -> float:
        return float(self.lmp.numpy.extract_compute(
            "virial", self.mod.LMP_STYLE_GLOBAL, self.mod.LMP_TYPE_SCALAR))

    def side(self) -> float:
        return float(self.lmp.get_thermo("lx"))

    def scale_box(self, factor: float) -> None:
        axes = "x y" if self.dim == 2 else "x y z"
        spec = " ".join(f"{a} scale {factor!r}" for a in axes.split())
        self._command(f"change_box all {spec} remap")

    def barostat(self, pressure: float | None, pdamp: float = 0.0, modulus: float = 1.0) -> None:
        """Hold the box at isotropic ``pressure`` (Berendsen, relaxation time ``pdamp``,
        bulk modulus ``modulus``), coordinates remapped; ``None``: a fixed box again."""
        if self.baro:
            self._command("unfix baro")
            self.baro = False
        if pressure is not None:
            self._command(f"fix baro all press/berendsen iso {pressure!r} {pressure!r} "
                          f"{pdamp!r} modulus {modulus!r} dilate all")
            self.baro = True
        # a changed fix list needs LAMMPS's setup: later runs skip it ("pre no")
        self._command("run 0 post no")

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (by atom id order), radii, ids, of the ``n`` atoms."""
        n = self.n
        ids = np.array(self.lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        order = np.argsort(ids)
        x = np.array(self.lmp.numpy.extract_atom("x")[:n, :self.dim])[order]
        r = np.array(self.lmp.numpy.extract_atom("radius")[:n])[order]
        return x, r, ids[order]

    def contacts(self) -> Contacts:
        self._command("run 0 post no")  # refresh the local computes on the current state
        x, r, _ = self.state()
        L = self.side()
        pairs, d, dist, f = read_contacts(self.lmp, self.mod, x, r, (L,) * self.dim)
        return Contacts(pairs, f, d / dist[:, None])

    def close(self) -> None:
        self.lmp.close()


def _raw_balance(x, r, c: Contacts, L: float) -> float:
    """Worst force / torque balance of grains with >= 2 contacts, on the raw contact list.

    The measure of :func:`rgflow.packings.stress.force_balance` (d = 2) and
    :func:`rgflow.packings.spheres.sphere_balance` (d = 3), vectorised, so that the network is
    only assembled (slow in d = 2) for states that can pass.
    """
    if c.pairs.shape[0] == 0:
        return math.inf
    a, b = c.pairs[:, 0], c.pairs[:, 1]
    d = x[b] - x[a]
    d -= L * np.round(d / L)
    dist = np.linalg.norm(d, axis=1)
    n = d / dist[:, None]
    f = c.force
    arm_a = n * (r[a] - 0.5 * (r[a] + r[b] - dist))[:, None]
    arm_b = arm_a - d
    net = np.zeros_like(x)
    np.add.at(net, a, f)
    np.add.at(net, b, -f)
    if x.shape[1] == 2:
        torque = np.zeros(x.shape[0])
        np.add.at(torque, a, arm_a[:, 0] * f[:, 1] - arm_a[:, 1] * f[:, 0])
        np.add.at(torque, b, -(arm_b[:, 0] * f[:, 1] - arm_b[:, 1] * f[:, 0]))
    else:
        tq = np.zeros_like(x)
        np.add.at(tq, a, np.cross(arm_a, f))
        np.add.at(tq, b, -np.cross(arm_b, f))
        torque = np.linalg.norm(tq, axis=1)
    deg = np.bincount(c.pairs.ravel(), minlength=x.shape[0])
    scale = float(np.mean(np.linalg.norm(f, axis=1)))
    if not scale > 0:
        return math.inf
    live = deg >= 2
    if not live.any():
        return math.inf
    return float(max(np.max(np.linalg.norm(net[live], axis=1)),
                     np.max(np.abs(torque[live]) / r[live])) / scale)


@dataclass
class _Budget:
    steps: int
    max_steps: int
    checks: int = 0
    deadline: float = math.inf  # time.perf_counter() value

    @property
    def left(self) -> bool:
        return self.steps < self.max_steps and time.perf_counter() < self.deadline


def _hold(run: _Run, target: float, p_tol: float, f_tol: float, budget: _Budget, chunk: int,
          accept) -> object:
    """A balanced state at ``target`` (within ``p_tol``), from the current one (module doc).

    Damped dynamics under a Berendsen barostat (``fix press/berendsen iso``, relaxation time
    :data:`BAROSTAT_STEPS` steps, modulus :data:`BULK_ESTIMATE`) that dilates the box
    continuously towards the target pressure; every ``chunk`` steps, a state whose virial
    pressure is within ``p_tol`` of the target is checked for the force and torque balance of
    every grain with two or more contacts, and ``accept(contacts, x, r, ids, L)`` returns the
    finished result or ``None`` (a final check failed: the run goes on).  ``None`` when the
    budget is spent.
    """
    pdamp = BAROSTAT_STEPS * run.dt
    run.barostat(target, pdamp, BULK_ESTIMATE)
    try:
        while budget.left:
            run.run(chunk)
            budget.steps += chunk
            if abs(run.pressure() / target - 1.0) >= p_tol:
                continue
            c = run.contacts()
            x, r, ids = run.state()
            L = run.side()
            budget.checks += 1
            if _raw_balance(x, r, c, L) < f_tol:
                out = accept(c, x, r, ids, L)
                if out is not None:
                    return out
        return None
    finally:
        run.barostat(None)


def maxwell_bound(dim: int, frictionless: bool, grains: int) -> float:
    """The least mean coordination of a rigid periodic packing of ``grains`` non-rattlers
    (Maxwell count with one degree of freedom of the box): frictionless
    ``2d - 2(d - 1)/N'`` (``N_c = d (N' - 1) + 1``: Goodrich, Liu and Nagel, PRL 109, 095704
    (2012)); frictional (translations and rotations, ``d`` force components a contact)
    ``(d + 1) - 2(d - 1)/(d N')``."""
    if frictionless:
        return 2.0 * dim - 2.0 * (dim - 1) / grains
    return (dim + 1) - 2.0 * (dim - 1) / (dim * grains)


def rigid_coordination(pk, frictionless: bool) -> tuple[float, int]:
    """Mean coordination and count of the grains that can bear load: the packing's
    non-rattlers, and for frictionless grains also those with fewer than ``d + 1`` contacts
    removed, recursively (a frictionless grain with ``d`` contacts or fewer has no stable
    balance)."""
    dim = int(pk.dim) if hasattr(pk, "dim") else 2
    if not frictionless:
        return float(pk.mean_coordination), int(pk.n_grains)
    n = len(pk.centroids)
    pairs = np.asarray(pk.contact_grains, dtype=np.int64).reshape(-1, 2)
    start = getattr(pk, "rattlers", None)
    if start is not None:  # spheres keep every contact: the rattlers' go first
        pairs = pairs[~start[pairs[:, 0]] & ~start[pairs[:, 1]]]
    keep = ~rattler_mask(n, pairs, dim + 1)
    if start is not None:
        keep &= ~start
    live = pairs[keep[pairs[:, 0]] & keep[pairs[:, 1]]]
    grains = int(keep.sum())
    return (2.0 * len(live) / grains if grains else 0.0), grains


def ladder(pressure: float, top_pressure: float, ratio: float) -> list[float]:
    """Rungs of the decompression ladder, from ``max(pressure, top_pressure)`` down to
    ``pressure`` in equal ratios of at most ``ratio`` (module doc)."""
    top = max(pressure, top_pressure)
    if top <= pressure * (1.0 + 1e-12):
        return [pressure]
    k = max(1, math.ceil(math.log(top / pressure) / math.log(ratio) - 1e-9))
    return [pressure * (top / pressure) ** (j / k) for j in range(k, -1, -1)]


def simulate(
    n_grains: int,
    friction: float,
    pressure: float,
    polydispersity: float = 0.2,
    seed: int = 0,
    *,
    dim: int = 2,
    force_tolerance: float = 1e-2,
    pressure_tolerance: float = 0.02,
    initial_fraction: float | None = None,
    compression_rate: float = 1e-4,
    top_pressure: float = 1e-2,
    ladder_ratio: float = math.sqrt(10.0),
    stiffness_ratio: float = 1.0,
    damping: float = 0.5,
    viscous: float = 0.2,
    chunk: int = 200,
    max_steps: int = 4_000_000,
    max_seconds: float | None = None,
    rung_packings: list | None = None,
) -> Packing | SpherePacking:
    """A force-balanced periodic packing of frictional disks (d = 2) or spheres (d = 3) at a
    target pressure, reached by decompression (module doc).

    Parameters
    ----------
    n_grains : int
        Number of grains (>= 16).
    friction : float
        Coulomb friction coefficient (``0 <= friction <= 1e4``; the rough limit is large).
    pressure : float
        Target pressure in units of ``k_n`` (``0 < pressure <= 0.1``).
    polydispersity : float
        Half-width of the uniform radius distribution relative to the mean (0 .. 0.5).
    seed : int
        Seed of the initial positions and radii (non-negative).
    dim : int
        2 (disks) or 3 (spheres).
    force_tolerance : float
        Force and torque balance required of every non-rattler grain (relative, see module).
    pressure_tolerance : float
        Relative tolerance on the pressure of the balanced state.
    initial_fraction : float, optional
        Packing fraction of the random initial state (0.1 .. 0.75; default 0.6 in d = 2,
        0.4 in d = 3).
    compression_rate : float
        Largest strain rate ``|d ln L / dt|`` of the box (time unit: mass 1, ``k_n = 1``).
    top_pressure, ladder_ratio : float
        The decompression starts at ``max(pressure, top_pressure)`` (a packing well jammed
        at the default 1e-2) and steps down by factors of at most ``ladder_ratio``;
        ``top_pressure <= pressure``: no decompression (the v2 path, straight to the target).
    stiffness_ratio, damping, viscous : float
        ``k_t / k_n``; normal contact damping coefficient (``mass_velocity``); global
        viscous drag on translations.
    chunk : int
        Steps between pressure readings and balance checks.
    max_steps : int
        Give up (``NotConvergedError``) after this many steps.
    max_seconds : float, optional
        Also give up after this many seconds of wall time (checked between chunks).
    rung_packings : list, optional
        If given, the balanced packing of every intermediate rung of the ladder is appended
        to it (pressure within 25 % of the rung, ``measured_pressure`` in its provenance):
        one run gives packings over the ladder's decades of pressure.

    Returns
    -------
    Packing or SpherePacking
        Periodic, with radii, contact forces, rattlers and provenance (engine version,
        protocol, seed, steps, measured balance and pressure, the ladder and the steps and
        seconds of every rung).
    """
    int_in("dim", dim, 2, 3)
    int_in("n_grains", n_grains, 16)
    float_in("friction", friction, 0.0, 1e4)
    float_in("pressure", pressure, 0.0, 0.1, open_low=True)
    float_in("polydispersity", polydispersity, 0.0, 0.5)
    float_in("force_tolerance", force_tolerance, 0.0, 0.1, open_low=True)
    float_in("pressure_tolerance", pressure_tolerance, 0.0, 0.5, open_low=True)
    if initial_fraction is None:
        initial_fraction = 0.6 if dim == 2 else 0.4
    float_in("initial_fraction", initial_fraction, 0.1, 0.75, open_low=True)
    float_in("compression_rate", compression_rate, 0.0, 0.1, open_low=True)
    float_in("top_pressure", top_pressure, 0.0, 0.1, open_low=True)
    float_in("ladder_ratio", ladder_ratio, 1.0, 1e3, open_low=True)
    int_in("chunk", chunk, 1)
    int_in("max_steps", max_steps, 1)
    if max_seconds is not None:
        float_in("max_seconds", max_seconds, 0.0, 1e7, open_low=True)
    int_in("seed", seed, 0)
    n = int(n_grains)
    dim = int(dim)
    rng = np.random.default_rng([int(seed), 26])
    radii = 0.5 * rng.uniform(1.0 - polydispersity, 1.0 + polydispersity, n)
    radii *= 0.5 / radii.mean()
    if dim == 2:
        box = math.sqrt(math.pi * float(np.sum(radii**2)) / initial_fraction)
        m_min = float((2.0 * radii.min()) ** 2)  # mass of the smallest disk
    else:
        box = (4.0 * math.pi / 3.0 * float(np.sum(radii**3)) / initial_fraction) ** (1.0 / 3.0)
        m_min = float((2.0 * radii.min()) ** 3)  # mass of the smallest sphere
    dt = 0.02 * math.pi * math.sqrt(0.5 * m_min)  # 1/50 of the shortest Hooke contact time
    rungs = ladder(float(pressure), float(top_pressure), float(ladder_ratio))
    started = time.perf_counter()
    run = _Run(n, radii, box, seed, float(friction), stiffness_ratio, damping, viscous, dt, dim)
    record: list[dict] = []
    final: dict = {}

    def assemble(c, x, r, ids, L):
        """The packing of a balanced state, its worst balance and pressure (or None)."""
        try:
            if dim == 2:
                pk = assemble_packing(x, r, c.pairs, c.normal, c.tangential,
                                      cell=np.diag([L, L]), ids=ids)
                return pk, force_balance(pk).worst, lw_pressure(pk)
            pk = assemble_spheres(x, r, c.pairs, c.force, cell=np.diag([L, L, L]), ids=ids)
            worst = sphere_balance(pk).worst if pk.n_grains else math.inf
            return pk, worst, sphere_pressure(pk)
        except ValueError:  # no spanning network yet (PackingError, InputError)
            return None

    def rigid(pk) -> bool:
        """Whether a balanced state passes the Maxwell count (:func:`maxwell_bound`): one
        below it has floppy modes, balanced only as a slow flow under the barostat."""
        z, grains = rigid_coordination(pk, float(friction) == 0.0)
        final["hypostatic"] = final.get("hypostatic", 0) + (grains < 2 or z < maxwell_bound(
            dim, float(friction) == 0.0, grains) - 1e-12)
        return grains >= 2 and z >= maxwell_bound(dim, float(friction) == 0.0, grains) - 1e-12

    def finish(pk, extra):
        prov = dict(pk.provenance or {})
        prov.update(common)
        prov.update(extra)
        if dim == 3:
            return SpherePacking(pk.centroids, pk.radii, pk.contact_grains, pk.contact_points,
                                 pk.forces, pk.rattlers, pk.cell, pk.grain_ids, prov)
        return Packing.build(pk.centroids, pk.contact_points, pk.contact_grains, loops=pk.loops,
                             cell=pk.cell, **{**pk.measured_fields(), "provenance": prov})

    def accept_rung(c, x, r, ids, L):
        if rung_packings is not None:
            got = assemble(c, x, r, ids, L)
            if got is None or got[1] >= force_tolerance or not rigid(got[0]):
                return None
            rung_packings.append(finish(got[0], {
                "rung_pressure": float(current[0]), "measured_pressure": float(got[2]),
                "worst_balance": float(got[1]), "steps": int(budget.steps)}))
        return {"pressure": run.pressure()}

    def accept_target(c, x, r, ids, L):
        got = assemble(c, x, r, ids, L)
        if got is None:
            return None
        pk, worst, p_lw = got
        final.update(worst=worst, p_lw=p_lw)
        if worst >= force_tolerance or abs(p_lw / pressure - 1.0) >= pressure_tolerance:
            return None
        return pk if rigid(pk) else None

    common = {
        "engine": "LAMMPS", "protocol": PROTOCOL, "dim": dim,
        "seed": int(seed), "n_grains": n, "friction": float(friction),
        "target_pressure": float(pressure), "polydispersity": float(polydispersity),
        "force_tolerance": float(force_tolerance), "pressure_tolerance": float(pressure_tolerance),
        "initial_fraction": float(initial_fraction), "compression_rate": float(compression_rate),
        "ladder": " ".join(f"{p:.6g}" for p in rungs),
        "stiffness_ratio": float(stiffness_ratio), "contact_damping": float(damping),
        "viscous_damping": float(viscous), "timestep": dt,
        "units": ("k_n = 1, mean diameter = 1, mass of a unit-diameter "
                  + ("disk" if dim == 2 else "sphere") + " = 1"),
    }
    current = [rungs[0]]
    budget = _Budget(0, int(max_steps))
    if max_seconds is not None:
        budget.deadline = started + float(max_seconds)

    try:
        run.run(20 * chunk)  # frictionless push-off of the random overlaps
        run.set_friction(float(friction))
        budget.steps = 20 * chunk
        max_log = compression_rate * chunk * dt
        t0, s0 = time.perf_counter(), budget.steps
        while run.pressure() < rungs[0]:  # fast (unrelaxed) compression past the target
            if not budget.left:
                break
            run.scale_box(math.exp(-max_log))
            run.run(chunk)
            budget.steps += chunk
        record.append({"stage": "compress", "pressure": rungs[0],
                       "steps": budget.steps - s0, "seconds": round(time.perf_counter() - t0, 3)})
        pk = None
        for k, p_rung in enumerate(rungs):
            current[0] = p_rung
            t0, s0 = time.perf_counter(), budget.steps
            last = k == len(rungs) - 1
            out = _hold(run, p_rung, pressure_tolerance if last else RUNG_TOLERANCE,
                        force_tolerance, budget, chunk,
                        accept_target if last else accept_rung)
            record.append({"stage": "hold", "pressure": p_rung, "steps": budget.steps - s0,
                           "seconds": round(time.perf_counter() - t0, 3)})
            if out is None:
                raise NotConvergedError(
                    f"simulate: no balanced state at pressure {p_rung:.3g} (rung {k + 1} of "
                    f"{len(rungs)}, target {pressure}) within {budget.steps} steps and "
                    f"{time.perf_counter() - started:.0f} s (last pressure "
                    f"{run.pressure():.3g}, worst balance {final.get('worst', math.nan):.3g}); "
                    "raise max_steps (max_seconds) or force_tolerance")
            if last:
                pk = out
        version = int(run.lmp.version())
    finally:
        run.close()
    for rp in rung_packings or ():
        rp.provenance["engine_version"] = version
    return finish(pk, {
        "engine_version": version,
        # provenance holds scalars only: the ladder's cost as space-separated text (the
        # first entry of rung_steps / rung_seconds is the compression past the target)
        "rung_steps": " ".join(str(int(s["steps"])) for s in record),
        "rung_seconds": " ".join(f"{s['seconds']:.3f}" for s in record),
        "steps": int(budget.steps), "balance_checks": int(budget.checks),
        "wall_seconds": round(time.perf_counter() - started, 3),
        "measured_pressure": float(final["p_lw"]), "worst_balance": float(final["worst"]),
    })
