"""Asymptotic verdicts: where a population's distance to an invariant set goes, and how sure.

Pure numerics on per-generation series (no files, no printing).  The input of
:func:`asymptotic_verdict` is ``log`` of the median distance to the tested set, one row per
replica, for the full pool ``N`` and for the finite-pool check ``N/4``.

The rules of every verdict are :data:`RULES` (written into every results file that holds
verdicts, from there).  Replica means with their intervals are :func:`replica_interval`; the
words a verdict may take are :data:`VERDICTS` and :data:`RATE_CLASSES`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy import stats as sps

from rgflow.numbers import interval, plus_minus

RATE_TOLERANCE: Final = 0.01  # per generation: below it a distance changes < 10 % in 10
MIN_WINDOW: Final = 10  # generations per fit window for an asymptotic verdict
NET_CHANGE: Final = math.log(2.0)  # a factor 2 over the trusted run counts as displacement
FAMILY_LEVEL: Final = 0.05  # family-wise level of the N vs N/4 comparison over generations
LEVEL: Final = 0.95  # confidence level of the window-slope intervals
VERDICTS: Final = ("stable", "neutral", "unstable", "transient", "pool-limited", "undecided")
#: Classes of a window's rate of log distance (see :data:`RULES`).
RATE_CLASSES: Final = ("approaching", "leaving", "flat", "undecided")

#: The verdict rules, as stated to users (results files carry this text in ``verdict_rules``).
RULES: Final = """(every verdict below is computed from the numbers by these rules):

* **Trusted horizon** ``g_trust``: the last generation before the first one at which the
  replica means at ``N`` and ``N/4`` differ by more than ``t_crit`` combined standard errors,
  ``t_crit`` the two-sided 5 % Student-t value Bonferroni-corrected over all generations
  (Welch degrees of freedom); where a check of the whole law is given (the scan gives it:
  ``rgflow.trust.TRUST_RULES``, the law check over the quantiles of chart spread and chi and
  the genealogy bound of heavy-tailed laws), the shorter of the two.  A pool's members share
  ancestors once ``2^g`` approaches ``N`` (``rgflow.pool.genealogy``), and a heavy-tailed law
  is sampled by only about ``N / 2^g`` independent draws after ``g`` generations; the N vs N/4
  check of one observable does not see that (the exact Cauchy axis law collapses in the pool
  while N and N/4 agree), the genealogy bound does.  Only generations ``<= g_trust`` enter
  the verdict.
* **Windows**: ``W`` = the largest multiple of the schedule's cycle (``d`` generations) not
  above ``g_trust / 4``.  Early window ``[0, W]``, previous ``[g_trust - 2W, g_trust - W]``,
  late ``[g_trust - W, g_trust]``.  In each, the least-squares slope of ``log distance``
  against generation per replica; replica mean, standard error and 95 % Student-t interval.
* **Rate class** of a window: *approaching* if its interval lies below ``-RATE_TOLERANCE``
  per generation, *leaving* above ``+RATE_TOLERANCE``, *flat* inside ``+-RATE_TOLERANCE``,
  else *undecided*.
* **Asymptotic**: ``W >= MIN_WINDOW`` generations and the previous and late windows have the
  same decided rate class.  A run shorter than ``4 MIN_WINDOW`` trusted generations (the old
  fixed 12-generation window among them) is never asymptotic.
* **Verdict** (asymptotic runs): *stable* if the late class is approaching; *unstable* if it is
  leaving; if it is flat, *stable* when the net change of ``log distance`` over the trusted run
  has its interval below ``-ln 2`` (approached, then settled on a floor), *unstable* when above
  ``+ln 2`` (left, then settled away from the set), else *neutral*.  *pool-limited* instead
  if the late-window slopes at ``N`` and ``N/4`` differ by more than both 3 combined standard
  errors and ``RATE_TOLERANCE``.  Not asymptotic: *pool-limited* if ``g_trust`` is shorter
  than the run (the pool cannot go further; a window past ``g_trust`` is never *stable*,
  *unstable* or *neutral*, and the account names the lattice-mode route,
  ``rgflow.trust.beyond_horizon``), else *transient*.
* **Turnover**: early and late windows both decided, of opposite sign (leaving then
  approaching, or approaching then leaving); its generation is the extremum of the
  replica-mean ``log distance`` within the trusted run.  Reported as "transient growth then
  decay" (or "decay then growth") with that generation."""


#: Growth-rate verdicts (:func:`rate_verdict`): standard errors a rate must clear, and the
#: smallest rate that counts (one e-fold in 10^4 generations, beyond every run here).
RATE_VERDICT_Z: Final = 3.0
RATE_RESOLUTION: Final = 1e-4
#: The rule of :func:`rate_verdict`, as stated to users (results files carry it).
#: One-sided level of the rate test when the number of replicas is known: the threshold is
#: the Student-t value of ``k - 1`` degrees of freedom at this level (a fixed 3 se with 3
#: replicas would be a 10 % two-sided false alarm; this is 1 % two-sided at every k).
RATE_VERDICT_LEVEL: Final = 0.005
RATE_VERDICT_RULE: Final = (
    f"growth rate r (per generation of log median observable) with standard error se over k "
    f"replicas: z = {RATE_VERDICT_Z:g}, or with k given the one-sided {RATE_VERDICT_LEVEL:g} "
    f"Student-t value of k - 1 degrees of freedom (1 % two-sided: 9.92 for k = 3, 5.84 for "
    f"k = 4, 3.50 for k = 8); stable if r + z se < -{RATE_RESOLUTION:g}, unstable if r - z se > "
    f"+{RATE_RESOLUTION:g}, neutral otherwise; undecided if r or se is not finite; "
    f"pool-limited if the window it was fitted on reaches past the trusted horizon "
    f"(rgflow.trust.TRUST_RULES)"
)


def rate_threshold(replicas: int | None = None) -> float:
    """Standard errors a rate must clear: :data:`RATE_VERDICT_Z`, or the Student-t value of
    ``replicas - 1`` degrees of freedom at :data:`RATE_VERDICT_LEVEL`."""
    if replicas is None:
        return RATE_VERDICT_Z
    if replicas < 2:
        return math.inf
    return float(sps.t.isf(RATE_VERDICT_LEVEL, replicas - 1))


def rate_verdict(rate: float, se: float, trusted: bool = True,
                 replicas: int | None = None) -> str:
    """``stable`` / ``neutral`` / ``unstable`` (``undecided``, ``pool-limited``) of a growth
    rate and its standard error (:data:`RATE_VERDICT_RULE`): the one rule by which every
    stability statement of a perturbation reads a rate.  ``trusted`` is whether the window of
    the fit lies within the trusted horizon; ``replicas`` (the number the standard error was
    taken over) sets a Student-t threshold instead of the normal one."""
    if not trusted:
        return "pool-limited"
    if not (math.isfinite(rate) and math.isfinite(se)):
        return "undecided"
    z = rate_threshold(replicas)
    if rate + z * se < -RATE_RESOLUTION:
        return "stable"
    if rate - z * se > RATE_RESOLUTION:
        return "unstable"
    return "neutral"


#: Most replicas :func:`replicas_to_decide` looks at (the scan's upper limit of replicas).
MAX_REPLICAS: Final = 64


def replicas_to_decide(rate: float, se: float, replicas: int | None) -> int | None:
    """Fewest replicas whose Student-t threshold (:func:`rate_threshold`) a *neutral* rate
    would clear at the same standard error, if more than ``replicas``; None when more
    replicas would not decide it (the rate is within its threshold at any number up to
    :data:`MAX_REPLICAS`, or within :data:`RATE_RESOLUTION` of zero) or the verdict is not
    neutral.  The standard error of a mean shrinks as 1/sqrt(k): the count is an upper
    bound."""
    if replicas is None or rate_verdict(rate, se, replicas=replicas) != "neutral":
        return None
    margin = abs(rate) - RATE_RESOLUTION
    if not (margin > 0 and se > 0):
        return None
    for k in range(max(replicas, 1) + 1, MAX_REPLICAS + 1):
        if rate_threshold(k) * se < margin:
            return k
    return None


def rate_verdict_reason(rate: float, se: float, trusted: bool = True,
                        replicas: int | None = None) -> str:
    """The verdict of :func:`rate_verdict` in one sentence with the numbers that decided it.

    A *neutral* verdict that only the Student-t threshold of too few replicas gives (the rate
    is many standard errors from zero, yet fewer than the threshold of ``replicas - 1``
    degrees of freedom) says so and how many replicas would decide it, instead of reading
    as a rate compatible with zero."""
    verdict = rate_verdict(rate, se, trusted, replicas)
    if verdict == "pool-limited":
        return "pool-limited: the window of the fit reaches past the trusted horizon"
    if verdict == "undecided":
        return "undecided: the rate or its standard error is not finite"
    z = rate_threshold(replicas)
    over = f"over {replicas} replicas" if replicas is not None else "(normal threshold)"
    ratio = abs(rate) / se if se > 0 else math.inf
    where = (f"r = {rate:+.3g} +- {se:.2g} is {ratio:.3g} standard errors from zero; the "
             f"threshold {over} is {z:.3g}")
    if verdict == "stable":
        return f"stable: {where} and r + z se < -{RATE_RESOLUTION:g}"
    if verdict == "unstable":
        return f"unstable: {where} and r - z se > +{RATE_RESOLUTION:g}"
    more = replicas_to_decide(rate, se, replicas)
    if more is not None:
        side = "stable" if rate < 0 else "unstable"
        return (f"more replicas needed to decide: {where} (Student-t of {replicas - 1} "
                f"degree{'s' if replicas != 2 else ''} of freedom), so neutral by the rule; "
                f"{more} replicas (threshold {rate_threshold(more):.3g}) would give {side} "
                "at this standard error")
    return f"neutral: {where}: the rate is compatible with zero"


# ------------------------------------------------------------------------------ statistics
def replica_interval(values: np.ndarray, *, finite_only: bool = True
                     ) -> tuple[float, float, float, float]:
    """Mean, standard error and 95 % Student-t interval over replicas.

    The one home of the replica mean +- standard error (``se = std(ddof=1) / sqrt(n)``).
    Non-finite values are dropped, unless ``finite_only=False``: then they are kept and
    propagate (a replica that failed makes the mean non-finite).
    """
    vals = np.asarray(values, dtype=float).ravel()
    if finite_only:
        vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return (math.nan,) * 4
    mean = float(vals.mean())
    if vals.size < 2:
        return mean, math.nan, math.nan, math.nan
    se = float(vals.std(ddof=1) / math.sqrt(vals.size))
    half = float(sps.t.ppf(0.5 + LEVEL / 2, vals.size - 1)) * se
    return mean, se, mean - half, mean + half


def window_slopes(log_series: np.ndarray, start: int, end: int) -> np.ndarray:
    """Per-replica least-squares slope of ``log_series[:, start:end + 1]`` against generation.

    ``log_series`` has shape ``(replica, generation)``; non-finite entries are skipped (a
    replica with fewer than two finite points gives NaN, and so does every replica when the
    window does not exist: ``start < 0`` or ``end < start``).
    """
    series = np.atleast_2d(np.asarray(log_series, dtype=float))
    out = np.full(series.shape[0], np.nan)
    end = min(end, series.shape[1] - 1)
    if start < 0 or end < start:  # no such window (a run too short for the schedule's cycle)
        return out
    gen = np.arange(start, end + 1, dtype=float)
    for r, row in enumerate(series[:, start : end + 1]):
        ok = np.isfinite(row)
        if np.count_nonzero(ok) >= 2:
            out[r] = float(np.polyfit(gen[ok], row[ok], 1)[0])
    return out


#: A rate class read as a stability verdict (the scan's fixed-window verdict,
#: ``rgflow.scan.fit.classify``): approaching the set is stable, leaving it unstable.
INTERVAL_VIEW: Final = {"approaching": "stable", "leaving": "unstable", "flat": "neutral",
                        "undecided": "undecided"}


def rate_class(low: float, high: float, tolerance: float = RATE_TOLERANCE) -> str:
    """``approaching`` / ``leaving`` / ``flat`` / ``undecided`` for a slope interval."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return "undecided"
    if high < -tolerance:
        return "approaching"
    if low > tolerance:
        return "leaving"
    if -tolerance <= low and high <= tolerance:
        return "flat"
    return "undecided"


def trusted_horizon(log_full: np.ndarray, log_quarter: np.ndarray, comparisons: int = 1,
                    tolerance: float = 0.0) -> int:
    """Last generation up to which the ``N`` and ``N/4`` replica means agree (see rules).

    Both arrays have shape ``(replica, generation)``.  Returns the last generation index if
    they never disagree (or if the check cannot be made: fewer than two replicas).
    ``comparisons`` is the number of series compared together (the Bonferroni correction
    runs over generations times comparisons; :func:`rgflow.trust.law_horizon`).
    ``tolerance``: differences of the means below it never count (a difference of no
    consequence, however significant: ``rgflow.trust.LOG_TOLERANCE``).
    """
    full = np.atleast_2d(np.asarray(log_full, dtype=float))
    quarter = np.atleast_2d(np.asarray(log_quarter, dtype=float))
    n_gen = min(full.shape[1], quarter.shape[1])
    last = n_gen - 1
    if full.shape[0] < 2 or quarter.shape[0] < 2:
        return last
    for g in range(n_gen):
        a, b = full[:, g], quarter[:, g]
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        if a.size < 2 or b.size < 2:
            return max(g - 1, 0)
        va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
        se = math.sqrt(va + vb)
        diff = abs(float(a.mean() - b.mean()))
        if diff <= tolerance:
            continue
        if se == 0.0:
            return max(g - 1, 0)
        dof = (va + vb) ** 2 / (
            (va**2 / (a.size - 1) if va > 0 else 0.0) + (vb**2 / (b.size - 1) if vb > 0 else 0.0)
        )
        crit = float(sps.t.ppf(1.0 - FAMILY_LEVEL / (2.0 * n_gen * comparisons), max(dof, 1.0)))
        if diff > crit * se:
            return max(g - 1, 0)
    return last


def window_length(trusted: int, cycle: int) -> int:
    """Largest multiple of ``cycle`` not above ``trusted / 4`` (at least ``cycle``)."""
    return max(cycle, cycle * (trusted // (4 * cycle)))


# ------------------------------------------------------------------------------ verdict
@dataclass(frozen=True)
class WindowFit:
    """Replica statistics of the slope of ``log distance`` in one window."""

    start: int
    end: int
    mean: float
    se: float
    low: float
    high: float

    @property
    def rate_class(self) -> str:
        return rate_class(self.low, self.high)


@dataclass(frozen=True)
class Basis:
    """The number a verdict was decided by: its value, standard error and 95 % interval, and
    the comparison of :data:`RULES` that it passed or failed.

    Attributes
    ----------
    quantity : str
        What the number is, in words (``"late slope (g = 46-60)"``, ...).
    value, se, low, high : float
        The number, its standard error over replicas and its 95 % interval (NaN where the
        quantity has none, as a trusted horizon).
    rule : str
        The comparison that decided, with its threshold (``"interval below -0.01/gen"``).
    """

    quantity: str
    value: float
    se: float = math.nan
    low: float = math.nan
    high: float = math.nan
    rule: str = ""

    def describe(self) -> str:
        """``quantity value ± se, 95 % interval [low, high] (rule)``, as far as defined."""
        signed = math.isfinite(self.se)
        text = f"{self.quantity} {plus_minus(self.value, self.se, signed=signed)}"
        if math.isfinite(self.low) and math.isfinite(self.high):
            text += f", 95 % interval {interval(self.low, self.high)}"
        return text + (f" ({self.rule})" if self.rule else "")


@dataclass(frozen=True)
class AsymptoticVerdict:
    """Result of :func:`asymptotic_verdict` (every field computed by the module's rules).

    ``basis`` is the number the verdict was decided by and ``reason`` the branch of
    :data:`RULES` that gave it, in words.
    """

    verdict: str
    asymptotic: bool
    trusted_generations: int
    generations: int
    early: WindowFit
    previous: WindowFit
    late: WindowFit
    net_change: float
    net_change_low: float
    net_change_high: float
    turnover: str
    turnover_generation: float
    pool_limited_late: bool
    net_change_se: float = math.nan
    basis: Basis | None = None
    reason: str = ""

    @property
    def window(self) -> tuple[int, int]:
        """Generations of the window the verdict rests on."""
        return self.late.start, self.late.end

    def describe(self) -> str:
        """One-line account: the verdict, why (the rule's branch and the number that decided
        it), then the other numbers it rests on."""
        text = f"{self.verdict}: {self.reason}" if self.reason else self.verdict
        if self.basis is not None:
            text += f" [{self.basis.describe()}]"
        text += (
            f"; late slope {plus_minus(self.late.mean, self.late.se, signed=True)}/gen "
            f"(generations {self.late.start}-{self.late.end}), previous "
            f"{plus_minus(self.previous.mean, self.previous.se, signed=True)}, net change of "
            f"log distance {plus_minus(self.net_change, self.net_change_se, signed=True)}"
        )
        if self.turnover:
            text += f"; {self.turnover} (turnover at g = {self.turnover_generation:.0f})"
        if self.trusted_generations < self.generations:
            text += f"; pool trusted to g = {self.trusted_generations} of {self.generations}"
        if not self.asymptotic:
            text += "; not asymptotic"
        return text


def _slope_basis(fit: WindowFit, name: str, rule: str) -> Basis:
    return Basis(f"{name} (g = {fit.start}-{fit.end})", fit.mean, fit.se, fit.low, fit.high,
                 rule)


def _decide(
    asymptotic: bool,
    pool_limited_late: bool,
    trusted: int,
    last: int,
    width: int,
    previous: WindowFit,
    late: WindowFit,
    quarter_late: WindowFit | None,
    net: tuple[float, float, float, float],
) -> tuple[str, Basis, str]:
    """The verdict of :data:`RULES` with the number that decided it and the reason, one
    branch per rule (so that verdict, basis and reason cannot disagree)."""
    tol = f"{RATE_TOLERANCE:g}/gen"
    if asymptotic and not pool_limited_late:
        cls = late.rate_class
        if cls == "approaching":
            return ("stable", _slope_basis(late, "late slope", f"interval below -{tol}"),
                    "the distance to the set still shrinks at the end of the trusted run, in "
                    "the same rate class as in the window before")
        if cls == "leaving":
            return ("unstable", _slope_basis(late, "late slope", f"interval above +{tol}"),
                    "the distance to the set still grows at the end of the trusted run, in "
                    "the same rate class as in the window before")
        flat = f"the late slope is flat (interval within ±{tol})"
        mean, se, low, high = net
        bound = f"{NET_CHANGE:.2f}"

        def basis(rule: str) -> Basis:
            return Basis("net change of log distance", mean, se, low, high, rule)

        if math.isfinite(high) and high < -NET_CHANGE:
            return ("stable", basis(f"interval below -ln 2 = -{bound}"),
                    f"{flat} and the distance fell by more than a factor 2 over the trusted "
                    "run: it approached the set, then settled on a floor")
        if math.isfinite(low) and low > NET_CHANGE:
            return ("unstable", basis(f"interval above ln 2 = {bound}"),
                    f"{flat} and the distance grew by more than a factor 2 over the trusted "
                    "run: it left the set, then settled away from it")
        if math.isfinite(low) and math.isfinite(high) and -NET_CHANGE <= low <= high <= NET_CHANGE:
            return ("neutral", basis(f"interval within ±ln 2 = ±{bound}"),
                    f"{flat} and the distance changed by less than a factor 2 over the "
                    "trusted run")
        return ("neutral", basis(f"interval not clear of ±ln 2 = ±{bound}"),
                f"{flat}, and the net change is not clear of a factor 2 either way: its "
                "interval is too wide to tell a settled approach from none (more replicas "
                "narrow it)")
    if asymptotic and pool_limited_late and quarter_late is not None:
        return ("pool-limited",
                Basis(f"late slope at N minus at N/4 (g = {late.start}-{late.end})",
                      late.mean - quarter_late.mean, math.hypot(late.se, quarter_late.se),
                      rule=f"differs by more than 3 se and {tol}"),
                "the late slopes of the full pool and of the N/4 check disagree: the rate is "
                "the pool's, not the law's")
    needed = 4 * MIN_WINDOW
    short = width < MIN_WINDOW or trusted - 2 * width < 0
    if trusted < last:
        why = (f"the pool is trusted to g = {trusted} of {last} only, short of the trusted run "
               f"an asymptotic verdict needs (about {needed} generations)" if short else
               f"the pool is trusted to g = {trusted} of {last}, and within that the rate "
               "has not settled (previous and late windows differ)")
        return ("pool-limited",
                Basis("trusted horizon g", float(trusted),
                      rule=f"of {last}; an asymptotic verdict needs about {needed}"), why)
    if short:
        return ("transient",
                Basis("trusted generations", float(trusted),
                      rule=f"an asymptotic verdict needs about {needed}"),
                f"the run is too short: {trusted} generations, an asymptotic verdict needs "
                f"about {needed}")
    return ("transient",
            _slope_basis(late, "late slope", f"{late.rate_class}; previous window "
                         f"{plus_minus(previous.mean, previous.se, signed=True)}, "
                         f"{previous.rate_class}"),
            "the rate still changes: the previous and the late window have different rate "
            "classes")


def _fit(log_series: np.ndarray, start: int, end: int) -> WindowFit:
    start = max(start, 0)
    return WindowFit(start, end, *replica_interval(window_slopes(log_series, start, end)))


def asymptotic_verdict(
    log_full: np.ndarray,
    log_quarter: np.ndarray | None = None,
    cycle: int = 2,
    horizon: int | None = None,
) -> AsymptoticVerdict:
    """Verdict on a population's distance to a set, by the module's rules.

    Parameters
    ----------
    log_full : array (replica, generation)
        ``log`` of the median distance to the tested set, full pool ``N``.
    log_quarter : array (replica, generation), optional
        The same at ``N/4`` (finite-pool check); without it the pool is trusted throughout.
    cycle : int
        Generations per cycle of the joining schedule (``d`` for alternating axes).
    horizon : int, optional
        A trusted horizon set by a check of the whole law (:func:`rgflow.trust.trust_horizon`);
        the horizon used is the shorter of it and the distance check.
    """
    full = np.atleast_2d(np.asarray(log_full, dtype=float))
    last = full.shape[1] - 1
    trusted = last if log_quarter is None else trusted_horizon(full, log_quarter)
    if horizon is not None:
        trusted = max(0, min(trusted, int(horizon)))
    width = window_length(trusted, cycle)
    early = _fit(full, 0, min(width, trusted))
    late = _fit(full, trusted - width, trusted)
    previous = _fit(full, trusted - 2 * width, trusted - width)
    net = replica_interval(full[:, trusted] - full[:, 0])
    asymptotic = (
        width >= MIN_WINDOW
        and trusted - 2 * width >= 0
        and late.rate_class == previous.rate_class
        and late.rate_class != "undecided"
    )
    quarter_late = (
        None if log_quarter is None else _fit(np.atleast_2d(log_quarter), late.start, late.end)
    )
    pool_limited_late = False
    if quarter_late is not None and all(
        math.isfinite(x) for x in (late.mean, late.se, quarter_late.mean, quarter_late.se)
    ):
        gap = abs(late.mean - quarter_late.mean)
        pool_limited_late = gap > max(3.0 * math.hypot(late.se, quarter_late.se), RATE_TOLERANCE)
    verdict, basis, reason = _decide(asymptotic, pool_limited_late, trusted, last, width,
                                     previous, late, quarter_late, net)
    turnover, turnover_generation = "", math.nan
    e, lt = early.rate_class, late.rate_class
    with warnings.catch_warnings():  # all-NaN generations (a vanished distance) stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        mean_curve = np.nanmean(full[:, : trusted + 1], axis=0)
    if e == "leaving" and lt == "approaching":
        turnover = "transient growth then decay"
        turnover_generation = float(np.nanargmax(mean_curve))
    elif e == "approaching" and lt == "leaving":
        turnover = "transient decay then growth"
        turnover_generation = float(np.nanargmin(mean_curve))
    return AsymptoticVerdict(
        verdict,
        asymptotic,
        trusted,
        last,
        early,
        previous,
        late,
        net[0],
        net[2],
        net[3],
        turnover,
        turnover_generation,
        pool_limited_late,
        net[1],
        basis,
        reason,
    )


# ------------------------------------------------------------------------------ landmarks
def _unit(dim: int, pairs: list[tuple[int, float]]) -> np.ndarray:
    m = 3 if dim == 2 else 6
    row = np.zeros(m)
    for index, value in pairs:
        row[index] = value
    return row / np.linalg.norm(row)


def point_landmarks(dim: int) -> dict[str, np.ndarray]:
    """Axis-aligned special constraints, as orthonormal Mandel rows ``(c, m)``.

    d = 2 (Mandel ``xx, yy, sqrt2 xy``): ``lab_fpa`` (``q = e_xy``: admissible stresses are
    diagonal in the lab frame, FPA with principal axes along the joining normals),
    ``diagonal_fpa`` (``q ~ xx - yy``: FPA with principal axes at 45 degrees),
    ``pressureless`` (``q ~ I``), ``free_xx`` / ``free_yy`` (``s_xx = 0`` / ``s_yy = 0``).
    d = 3 (``xx, yy, zz, sqrt2 yz, sqrt2 xz, sqrt2 xy``): ``lab_fpa`` (rows yz, xz, xy: the
    admissible stresses are the diagonal ones), ``lab_shear`` (rows xx, yy, zz: only
    off-diagonal stresses, pressureless).
    """
    if dim == 2:
        s = 1.0 / math.sqrt(2.0)
        return {
            "lab_fpa": _unit(2, [(2, 1.0)])[None],
            "diagonal_fpa": _unit(2, [(0, s), (1, -s)])[None],
            "pressureless": _unit(2, [(0, s), (1, s)])[None],
            "free_xx": _unit(2, [(0, 1.0)])[None],
            "free_yy": _unit(2, [(1, 1.0)])[None],
        }
    eye = np.eye(6)
    return {"lab_fpa": eye[3:6].copy(), "lab_shear": eye[0:3].copy()}


SET_LANDMARKS: Final = ("fpa_set", "pressureless_set")

#: Physical names of the landmarks of :func:`point_landmarks` (and of ``start``) per
#: dimension: ``(short name, what the constraint says)``.
LANDMARK_MEANINGS: Final[dict[int, dict[str, tuple[str, str]]]] = {
    2: {
        "start": ("start point", "the median constraint of generation 0"),
        "lab_fpa": ("FPA along x, y", "s_xy = 0: FPA, principal axes along the joining normals"),
        "diagonal_fpa": ("FPA at 45 deg", "s_xx = s_yy: FPA, principal axes at 45 degrees"),
        "pressureless": ("pressureless point", "tr s = 0: the pressureless point q ~ I"),
        "free_xx": ("s_xx = 0", "s_xx = 0: no normal stress along x"),
        "free_yy": ("s_yy = 0", "s_yy = 0: no normal stress along y"),
    },
    3: {
        "start": ("start point", "the median constraint of generation 0"),
        "lab_fpa": ("FPA lab axes", "s_yz = s_xz = s_xy = 0: FPA, principal axes along x, y, z"),
        "lab_shear": ("pure shear", "s_xx = s_yy = s_zz = 0: only shear stresses (pressureless)"),
    },
}


def landmark_meaning(name: str, dim: int) -> tuple[str, str]:
    """``(short name, what the constraint says)`` of a landmark of dimension ``dim`` (the
    code name twice if it has no physical name)."""
    return LANDMARK_MEANINGS.get(dim, {}).get(name, (name, name))


def landmark_names(dim: int) -> tuple[str, ...]:
    """Names of every landmark of dimension ``dim``: the two sets, ``start``, the points."""
    return SET_LANDMARKS + ("start",) + tuple(point_landmarks(dim))


def median_constraint(rows: np.ndarray) -> np.ndarray:
    """Median constraint of a population: the top-``c`` eigenvectors of the entry-wise median
    projector, as orthonormal rows ``(c, m)``."""
    flat = np.asarray(rows, dtype=float).reshape(-1, *rows.shape[-2:])
    flat = flat[np.all(np.isfinite(flat), axis=(1, 2))]
    c = flat.shape[1]
    basis = np.linalg.qr(np.swapaxes(flat, 1, 2))[0]  # (n, m, c) orthonormal columns
    projector = np.einsum("nic,njc->nij", basis, basis)
    _, vectors = np.linalg.eigh(np.median(projector, axis=0))
    return vectors[:, -c:].T.copy()


def _orthonormal(flat: np.ndarray, orthonormal: bool) -> np.ndarray:
    """Members ``(n, c, m)`` with orthonormal rows (QR unless they already are)."""
    if orthonormal:
        return flat
    return np.swapaxes(np.linalg.qr(np.swapaxes(flat, 1, 2))[0], 1, 2)


def _distances(basis: np.ndarray, landmarks: list[np.ndarray]) -> np.ndarray:
    """Projector distances ``(n, L)`` of orthonormal members ``(n, c, m)`` to landmarks with
    orthonormal rows ``(k_l, m)``: ``|P - P_L|^2 = c + k - 2 |Q L^T|^2``, every landmark from
    one ``(n c, m) x (m, sum k)`` product (batched 3 x 6 products cost more in numpy)."""
    n, c, m = basis.shape
    stacked = np.concatenate(landmarks, axis=0)
    sizes = np.array([mark.shape[0] for mark in landmarks])
    products = (basis.reshape(n * c, m) @ stacked.T).reshape(n, c, -1)
    squares = np.einsum("nck,nck->nk", products, products)  # (n, sum of k)
    overlap = np.add.reduceat(squares, np.concatenate([[0], np.cumsum(sizes)[:-1]]), axis=1)
    return np.sqrt(np.maximum(c + sizes - 2.0 * overlap, 0.0))


def distances_to_point(
    rows: np.ndarray, landmark: np.ndarray, orthonormal: bool = False
) -> np.ndarray:
    """Projector distance ``|P - P_L|_F`` of every member to one landmark constraint.

    ``landmark`` must have orthonormal rows.  The members' rows are orthonormalised unless
    ``orthonormal`` says they already are (canonical rows of the engine are).
    """
    flat = np.asarray(rows, dtype=float).reshape(-1, *rows.shape[-2:])
    return _distances(_orthonormal(flat, orthonormal), [np.asarray(landmark, dtype=float)])[:, 0]


def landmark_medians(
    rows: np.ndarray, dim: int, start: np.ndarray | None, orthonormal: bool = False
) -> dict[str, float]:
    """Median distance of a population sample to each point landmark and to ``start``.

    The set distances (FPA, pressureless) come from the engine's exact statistics, not from
    here.  ``start`` is the median constraint of generation 0 (NaN if ``None``).  Members with
    a non-finite entry are left out.
    """
    flat = np.asarray(rows, dtype=float).reshape(-1, *rows.shape[-2:])
    if not np.isfinite(flat).all():
        flat = flat[np.all(np.isfinite(flat), axis=(1, 2))]
    landmarks = dict(point_landmarks(dim))
    if start is not None:
        landmarks = {"start": np.asarray(start, dtype=float), **landmarks}
    out: dict[str, float] = {"start": math.nan}
    if flat.shape[0] == 0:
        return out | {name: math.nan for name in landmarks}
    distances = _distances(_orthonormal(flat, orthonormal), list(landmarks.values()))
    for name, value in zip(landmarks, np.median(distances, axis=0), strict=True):
        out[name] = float(value)
    return out


# ------------------------------------------------------------------ named views of the rules
#: Median width (distance to the population's median constraint) below which a population is
#: one point, whatever its rate.
POINT_WIDTH: Final = 0.02
#: A law whose chi law moves by more than this many times the replica noise (KS distance
#: between generations g and g + d against KS between replicas) is still evolving.
KS_NOISE_RATIO: Final = 2.0
#: How a law's verdict reads the rate of its own width (:func:`rate_verdict` on that rate).
LAW_VIEW: Final = {
    "stable": "flows to a point",
    "neutral": "fixed law",
    "unstable": "broadens",
    "pool-limited": "pool-limited",
    "undecided": "undecided",
}
LAW_VERDICT_RULE: Final = (
    f"a law's verdict is a named view of rate_verdict applied to the growth rate of its log "
    f"median width (the perturbation of a point is its width; the median projector distance "
    f"between independent members, which needs no reference point): stable -> 'flows to a point', "
    f"unstable -> 'broadens', neutral -> 'fixed law' if |r| + z se <= {RATE_TOLERANCE:g}/gen "
    f"(the rate is held within that resolution; else 'undecided': too few replicas to tell); "
    f"pool-limited and undecided keep their names; 'a point' instead if the median width is "
    f"below {POINT_WIDTH:g}; a 'fixed law' whose chi law moves by more than "
    f"{KS_NOISE_RATIO:g}x the replica KS noise is 'still evolving'"
)


def law_verdict(width_rate: float, width_se: float, width_final: float | None = None,
                ks_over_noise: float | None = None, trusted: bool = True,
                replicas: int | None = None) -> str:
    """Where a law goes, by :data:`LAW_VERDICT_RULE`: a named view of :func:`rate_verdict`."""
    if trusted and width_final is not None and width_final < POINT_WIDTH:
        return "a point"
    view = LAW_VIEW[rate_verdict(width_rate, width_se, trusted, replicas)]
    if view == "fixed law":
        # neutral is not yet held: the interval must lie within +-RATE_TOLERANCE
        if abs(width_rate) + rate_threshold(replicas) * width_se > RATE_TOLERANCE:
            return "undecided"
        if ks_over_noise is not None and not ks_over_noise <= KS_NOISE_RATIO:
            return "still evolving"
    return view


#: Where a population sits (not how it moves): thresholds on its chi quantiles.
FPA_TOLERANCE: Final = 0.05
NARROW_TOLERANCE: Final = 0.02
LOCATIONS: Final = ("FPA", "pressureless", "narrow", "broad")
LOCATION_RULE: Final = (
    f"location from the [10 %, 50 %, 90 %] quantiles of chi: 'FPA' if q90 < fpa_tol "
    f"(default {FPA_TOLERANCE:g}), 'pressureless' if q10 > 1 - fpa_tol, 'narrow' if "
    f"q90 - q10 < narrow_tol (default {NARROW_TOLERANCE:g}), else 'broad'; a location, not a "
    f"stability verdict (that is rate_verdict's)"
)


def location_class(chi_quantiles: np.ndarray, fpa_tol: float = FPA_TOLERANCE,
                   narrow_tol: float = NARROW_TOLERANCE) -> str:
    """Where a population sits, by :data:`LOCATION_RULE` (one of :data:`LOCATIONS`)."""
    q10, _q50, q90 = (float(v) for v in chi_quantiles)
    if q90 < fpa_tol:
        return "FPA"
    if q10 > 1.0 - fpa_tol:
        return "pressureless"
    if q90 - q10 < narrow_tol:
        return "narrow"
    return "broad"


# ------------------------------------------------------------------ claims' verdict classes
#: The classes a claim of the paper can be given (studies/claims): each claim's verdict text
#: begins with one of them, and its record carries that class (:func:`claim_class`).
#: reproduced / not reproduced: the paper's statement holds / fails by the rule; corrected:
#: it is wrong, and the toolkit gives the right value; reinterpreted: the numbers hold but
#: mean something other than stated; confirmed and extended: it holds and more is true; new:
#: a finding the paper does not state; consistent / inconsistent: within / outside the
#: claimed error bar; disagreement: two routes of the toolkit disagree; undecided,
#: pool-limited, not established: the numbers cannot decide (the rule says why); open:
#: nothing measured.
CLAIM_CLASSES: Final = ("reproduced", "not reproduced", "corrected", "reinterpreted",
                        "confirmed and extended", "new", "consistent", "inconsistent",
                        "disagreement", "undecided", "pool-limited", "not established", "open")


def claim_class(verdict: str) -> tuple[str, str]:
    """``(class, detail)`` of a claim's verdict text: the longest :data:`CLAIM_CLASSES` entry
    the text begins with (followed by the end, a space or punctuation), and the rest.

    Raises ValueError if the text begins with no class of the vocabulary."""
    text = verdict.strip()
    for name in sorted(CLAIM_CLASSES, key=len, reverse=True):
        if text.startswith(name) and (len(text) == len(name) or not text[len(name)].isalnum()):
            return name, text[len(name):].lstrip(" :;,")
    raise ValueError(f"verdict {verdict[:60]!r} begins with no class of CLAIM_CLASSES")
