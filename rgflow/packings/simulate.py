"""Frictional-disk packings simulated with LAMMPS (an edge: it drives an external engine).

Protocol of :func:`simulate` (stated in every packing's provenance):

* Units: normal contact stiffness ``k_n = 1``, mean disk diameter 1, areal mass density such
  that a disk of diameter 1 has mass 1; pressure is in units of ``k_n`` (2-D: force / length),
  so ``pressure`` is the typical relative overlap.
* 2-D periodic square box, ``n_grains`` disks with radii uniform in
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
* Pressure control: chunks of ``chunk`` steps; after each the virial pressure ``P`` is read
  and the box is rescaled affinely (coordinates remapped): compressed at the strain rate
  ``compression_rate`` while ``P`` is below target, and, near it, by the feedback
  ``d ln L = (P - P_target) / (2 K)`` (``K`` an estimate of the bulk modulus, capped at the
  same rate).  The target is checked on relaxed states only (a state that looks jammed during
  compression can unjam when relaxed; the controller then compresses again).
* Stop when every non-rattler grain is in force and torque balance, ``|sum F| / <|F|>`` and
  ``|sum torque| / (<|F|> r)`` below ``force_tolerance`` (default 1 %: the *worst* grain of
  the packing; frictional packings creep by rare slips, and a 0.1 % bound on every grain
  multiplies the run time several fold), and the pressure of the balanced state is within
  ``pressure_tolerance`` (relative) of the target.  Between relaxed states the box is
  rescaled by a secant through the nearest relaxed states on either side of the target.
  Contact forces are read with ``compute pair/local``: for granular pair styles ``fx fy``
  are only the normal force on the first atom and the tangential force is in the extra
  values ``p1 p2``; both are used.
* Reproducible: the packing is a function of the parameters and ``seed`` (bit-identical
  positions, contacts and forces in fresh processes, for a given LAMMPS build and machine).
* Engine failures (an unstable run, lost atoms) raise
  :class:`rgflow.errors.EngineError` (a :class:`~rgflow.errors.NotConvergedError`) quoting
  LAMMPS's message.
* Rattlers (fewer than two contacts, iterated) and the rest of
  :func:`rgflow.packings.network.assemble_packing`'s pruning are removed from the network.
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
from rgflow.packings.stress import force_balance
from rgflow.packings.stress import pressure as lw_pressure


@dataclass(frozen=True)
class Contacts:
    """Raw contact list of the current LAMMPS state (indices into the atom arrays)."""

    pairs: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray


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
                 stiffness_ratio: float, damping: float, viscous: float, dt: float) -> None:
        self.mod = load_lammps()
        self.n = n
        self.friction = friction
        self.kt = stiffness_ratio
        self.damping = damping
        self.viscous = viscous
        self.dt = dt
        self.radii = np.asarray(radii, dtype=float)
        self.mu = 0.0
        rng = np.random.default_rng(seed)
        x = rng.uniform(0.0, box, (n, 2))
        self.lmp = None
        self._start(x, box, 0.0)

    def _start(self, x: np.ndarray, box: float, mu: float, v: np.ndarray | None = None,
               omega: np.ndarray | None = None) -> None:
        """A new LAMMPS instance: the ``n`` disks at ``x`` (by atom id), friction ``mu``."""
        n, radii = self.n, self.radii
        self.lmp = self.mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        self.mu = float(mu)
        self._commands(f"""
units lj
dimension 2
atom_style sphere
atom_modify map array
boundary p p p
comm_modify vel yes
region box block 0 {box!r} 0 {box!r} -0.5 0.5
create_box 1 box
neighbor {0.3 * float(radii.max())!r} bin
neigh_modify delay 0 every 1 check yes
timestep {self.dt!r}
fix integrate all nve/sphere disc
fix plane all enforce2d
fix drag all viscous {self.viscous!r}
pair_style granular
pair_coeff * * hooke 1.0 {self.damping!r} tangential linear_history {self.kt!r} 1.0 {self.mu!r} &
  damping mass_velocity
compute contacts all pair/local dist fx fy p1 p2
compute partners all property/local patom1 patom2
compute virial all pressure NULL virial
thermo_style custom step ke
""")
        ids = list(range(1, n + 1))
        xyz = np.column_stack([x, np.zeros(n)]).ravel().tolist()
        vel = None if v is None else np.column_stack([v, np.zeros(n)]).ravel().tolist()
        self._call(self.lmp.create_atoms, n, ids, [1] * n, xyz, vel)
        if int(self.lmp.get_natoms()) != n:
            raise EngineError(f"simulate: LAMMPS created {self.lmp.get_natoms()} of {n} disks")
        order = np.array(self.lmp.numpy.extract_atom("id")[:n], dtype=np.int64) - 1
        self.lmp.numpy.extract_atom("radius")[:n] = radii[order]
        # areal density 4 / pi: a disk of diameter 1 has mass 1
        self._command(f"set group all density/disc {4.0 / math.pi!r}")
        if omega is not None:
            self.lmp.numpy.extract_atom("omega")[:n, 2] = omega[order]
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
        n = self.n
        x, _, _ = self.state()
        ids = np.array(self.lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        order = np.argsort(ids)
        v = np.array(self.lmp.numpy.extract_atom("v")[:n, :2])[order]
        omega = np.array(self.lmp.numpy.extract_atom("omega")[:n, 2])[order]
        box = self.side()
        lo = np.array(self.lmp.extract_box()[0][:2])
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
        self._command(f"change_box all x scale {factor!r} y scale {factor!r} remap")

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (by atom id order), radii, ids, of the ``n`` atoms."""
        n = self.n
        ids = np.array(self.lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
        order = np.argsort(ids)
        x = np.array(self.lmp.numpy.extract_atom("x")[:n, :2])[order]
        r = np.array(self.lmp.numpy.extract_atom("radius")[:n])[order]
        return x, r, ids[order]

    def contacts(self) -> Contacts:
        self._command("run 0 post no")  # refresh the local computes on the current state
        x, r, _ = self.state()
        L = self.side()
        pairs, d, dist, f = read_contacts(self.lmp, self.mod, x, r, (L, L))
        n = d / dist[:, None]  # from the first atom to the second
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        return Contacts(pairs, -np.einsum("ki,ki->k", f, n), np.einsum("ki,ki->k", f, t))

    def close(self) -> None:
        self.lmp.close()


def _raw_balance(x, r, c: Contacts, L: float) -> float:
    """Worst force / torque balance of grains with >= 2 contacts, on the raw contact list.

    The same measure as :func:`rgflow.packings.stress.force_balance`, vectorised, so that the
    network is only assembled (slow) for states that can pass.
    """
    a, b = c.pairs[:, 0], c.pairs[:, 1]
    d = x[b] - x[a]
    d -= L * np.round(d / L)
    dist = np.linalg.norm(d, axis=1)
    n = d / dist[:, None]
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    f = -c.normal[:, None] * n + c.tangential[:, None] * t
    arm_a = n * (r[a] - 0.5 * (r[a] + r[b] - dist))[:, None]
    arm_b = arm_a - d
    net = np.zeros_like(x)
    np.add.at(net, a, f)
    np.add.at(net, b, -f)
    torque = np.zeros(x.shape[0])
    np.add.at(torque, a, arm_a[:, 0] * f[:, 1] - arm_a[:, 1] * f[:, 0])
    np.add.at(torque, b, -(arm_b[:, 0] * f[:, 1] - arm_b[:, 1] * f[:, 0]))
    deg = np.bincount(c.pairs.ravel(), minlength=x.shape[0])
    scale = float(np.mean(np.linalg.norm(f, axis=1)))
    if not scale > 0:
        return math.inf
    live = deg >= 2
    return float(max(np.max(np.linalg.norm(net[live], axis=1)),
                     np.max(np.abs(torque[live]) / r[live])) / scale)


def simulate(
    n_grains: int,
    friction: float,
    pressure: float,
    polydispersity: float = 0.2,
    seed: int = 0,
    *,
    force_tolerance: float = 1e-2,
    pressure_tolerance: float = 0.02,
    initial_fraction: float = 0.6,
    compression_rate: float = 1e-4,
    stiffness_ratio: float = 1.0,
    damping: float = 0.5,
    viscous: float = 0.2,
    chunk: int = 200,
    max_steps: int = 2_000_000,
) -> Packing:
    """A force-balanced periodic packing of frictional disks at a target pressure (module doc).

    Parameters
    ----------
    n_grains : int
        Number of disks (>= 16).
    friction : float
        Coulomb friction coefficient (``0 <= friction <= 1e4``; the rough limit is large).
    pressure : float
        Target pressure in units of ``k_n`` (``0 < pressure <= 0.1``).
    polydispersity : float
        Half-width of the uniform radius distribution relative to the mean (0 .. 0.5).
    seed : int
        Seed of the initial positions and radii (non-negative).
    force_tolerance : float
        Force and torque balance required of every non-rattler grain (relative, see module).
    pressure_tolerance : float
        Relative tolerance on the pressure of the balanced state.
    initial_fraction : float
        Packing fraction of the random initial state (0.1 .. 0.75).
    compression_rate : float
        Compression strain rate ``-d ln L / dt`` far from the target (time unit: mass 1,
        ``k_n = 1``).
    stiffness_ratio, damping, viscous : float
        ``k_t / k_n``; normal contact damping coefficient (``mass_velocity``); global
        viscous drag on translations.
    chunk : int
        Steps between pressure readings.
    max_steps : int
        Give up (``NotConvergedError``) after this many steps.

    Returns
    -------
    Packing
        Periodic, with radii, contact forces, rattlers and provenance (engine version,
        protocol, seed, steps, measured balance and pressure).
    """
    int_in("n_grains", n_grains, 16)
    float_in("friction", friction, 0.0, 1e4)
    float_in("pressure", pressure, 0.0, 0.1, open_low=True)
    float_in("polydispersity", polydispersity, 0.0, 0.5)
    float_in("force_tolerance", force_tolerance, 0.0, 0.1, open_low=True)
    float_in("pressure_tolerance", pressure_tolerance, 0.0, 0.5, open_low=True)
    float_in("initial_fraction", initial_fraction, 0.1, 0.75, open_low=True)
    float_in("compression_rate", compression_rate, 0.0, 0.1, open_low=True)
    int_in("seed", seed, 0)
    n = int(n_grains)
    rng = np.random.default_rng([int(seed), 26])
    radii = 0.5 * rng.uniform(1.0 - polydispersity, 1.0 + polydispersity, n)
    radii *= 0.5 / radii.mean()
    box = math.sqrt(math.pi * float(np.sum(radii**2)) / initial_fraction)
    m_min = float((2.0 * radii.min()) ** 2)  # mass of the smallest disk
    dt = 0.02 * math.pi * math.sqrt(0.5 * m_min)  # 1/50 of the shortest Hooke contact time
    started = time.perf_counter()
    run = _Run(n, radii, box, seed, float(friction), stiffness_ratio, damping, viscous, dt)
    try:
        # frictionless push-off of the random overlaps
        run.run(20 * chunk)
        run.set_friction(float(friction))
        steps = 20 * chunk
        bulk = 0.05  # effective (relaxed) bulk-modulus estimate in k_n, refined by secants
        max_log = compression_rate * chunk * dt
        below = above = None  # relaxed states (box side, pressure) either side of target
        phase = "compress"
        p_lw = worst = math.nan
        pk = None
        relaxations = 0
        while True:
            if steps >= max_steps:
                raise NotConvergedError(
                    f"simulate: no balanced state at pressure {pressure} within {max_steps} "
                    f"steps (last pressure {run.pressure():.3g}, worst balance {worst:.3g}); "
                    "raise max_steps or force_tolerance")
            if phase == "compress":  # fast, until the (unrelaxed) pressure reaches the target
                if run.pressure() >= pressure:
                    phase, below, above = "relax", None, None
                    continue
                run.scale_box(math.exp(-max_log))
                run.run(chunk)
                steps += chunk
                continue
            run.run(chunk)  # relax at fixed box
            steps += chunk
            if run.pressure() < 1e-3 * pressure:
                phase = "compress"  # unjammed while relaxing: compress again
                continue
            c = run.contacts()
            x, r, ids = run.state()
            L = run.side()
            if c.pairs.shape[0] == 0 or _raw_balance(x, r, c, L) >= force_tolerance:
                continue  # cheap check on the raw contact list before building the network
            try:
                pk = assemble_packing(x, r, c.pairs, c.normal, c.tangential,
                                      cell=np.diag([L, L]), ids=ids)
                worst = force_balance(pk).worst
            except ValueError:  # no spanning network yet (PackingError, InputError)
                pk, worst = None, math.inf
            if pk is None or worst >= force_tolerance:
                continue
            relaxations += 1
            p_lw = lw_pressure(pk)
            if abs(p_lw / pressure - 1.0) < pressure_tolerance:
                break
            # bracket the target between relaxed states (the response is plastic: secants
            # through the two nearest relaxed states on either side, never extrapolated far)
            if p_lw < pressure:
                below = (L, p_lw)
                if above is not None and above[0] >= L:
                    above = None  # the packing crept: that state is gone
            else:
                above = (L, p_lw)
                if below is not None and below[0] <= L:
                    below = None
            if (below is not None and above is not None
                    and abs(math.log(above[0] / below[0])) < 1e-6):
                # the bracket has closed on a side whose relaxed pressure is far from the
                # state recorded there: that state crept away, drop it (else the secant
                # stalls at zero step: seen at friction 100, 250 grains)
                if p_lw < pressure:
                    above = None
                else:
                    below = None
            if below is not None and above is not None:
                w = (pressure - below[1]) / (above[1] - below[1])
                target_log = math.log(below[0]) + w * (math.log(above[0]) - math.log(below[0]))
                dlog = target_log - math.log(L)
            else:
                dlog = float(np.clip((p_lw - pressure) / (2.0 * bulk), -0.003, 0.003))
            run.scale_box(math.exp(dlog))
        version = int(run.lmp.version())
    finally:
        run.close()
    prov = dict(pk.provenance or {})
    prov.update({
        "engine": "LAMMPS", "engine_version": version, "protocol": "rgflow.packings.simulate v2",
        "seed": int(seed), "n_grains": n, "friction": float(friction),
        "target_pressure": float(pressure), "polydispersity": float(polydispersity),
        "force_tolerance": float(force_tolerance), "pressure_tolerance": float(pressure_tolerance),
        "initial_fraction": float(initial_fraction), "compression_rate": float(compression_rate),
        "stiffness_ratio": float(stiffness_ratio), "contact_damping": float(damping),
        "viscous_damping": float(viscous), "timestep": dt, "steps": int(steps),
        "wall_seconds": round(time.perf_counter() - started, 3),
        "measured_pressure": float(p_lw), "relaxations": relaxations, "worst_balance": float(worst),
        "units": "k_n = 1, mean diameter = 1, mass of a unit-diameter disk = 1",
    })
    return Packing.build(pk.centroids, pk.contact_points, pk.contact_grains, loops=pk.loops,
                         cell=pk.cell, **{**pk.measured_fields(), "provenance": prov})
