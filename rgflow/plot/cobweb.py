"""Figure 5: cobweb / return map of a scalar (default: chi of the population median) for a
one-parameter family of ensembles, with the fixed points marked.

The families of a scan are :func:`rgflow.results.scan_families`.  What the figure says of a
member comes from the data, never from a fixed phrase: its legend entry carries the verdict
the scan computed for it (:mod:`rgflow.verdicts`, read by :func:`rgflow.results.verdict_label`),
the extrapolated limit (:func:`rgflow.results.aitken_limit`) is drawn only for members whose
verdict says they settle (``SETTLED``), and map points past a member's trusted horizon (where
the N and N/4 pools disagree) are drawn hollow.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.lines import Line2D

from rgflow.errors import InputError
from rgflow.plot._style import CATEGORY_CYCLE, OKABE_ITO, new_axes, readable_log_axis, styled
from rgflow.results import aitken_limit

CLIP = 1e-12
#: Verdicts (first word of a verdict label) of members whose sequence settles: on the set
#: (stable) or at a constant distance from it (neutral); only these get an extrapolated limit.
SETTLED = ("stable", "neutral")


def _settled(verdict: str | None) -> bool:
    return verdict is not None and verdict.split(" ")[0].rstrip(":,;") in SETTLED


@styled
def plot_cobweb(
    sequences: Mapping[str, Sequence[float]],
    *,
    ax=None,
    step: int = 1,
    scale: str = "logit",
    quantity: str = "median χ",
    title: str | None = None,
    verdicts: Mapping[str, str] | None = None,
    trusted: Mapping[str, int | None] | None = None,
):
    """Return map ``x_{g+step}`` against ``x_g`` with the cobweb staircase of each sequence.

    Parameters
    ----------
    sequences : mapping label -> sequence of x_g (g = 0, 1, ...)
        One entry per member of the one-parameter family.
    step : int
        Generations per map application (2 = one x, y cycle of the alternating schedule).
    scale : {"logit", "log", "linear"}
        Axis scale (logit shows the approach to chi = 0 and chi = 1 alike).

    verdicts : mapping label -> str, optional
        The verdict of each member as the scan computed it (e.g.
        :func:`rgflow.results.verdict_label`); shown in the member's legend entry.  A member
        whose verdict starts with one of ``SETTLED`` gets its extrapolated limit (Aitken
        extrapolation of its last three terms) as a star on the diagonal (``gid =
        "fixed:<label>"``); other members get none (their sequence does not settle, or the
        verdict cannot tell).  Without ``verdicts`` every member gets the extrapolation,
        labelled as what it is, with no claim that a fixed point is reached.
    trusted : mapping label -> int, optional
        Last trusted generation of each member (``trusted_generations`` of a scan): map points
        ``(x_g, x_{g+step})`` with ``g + step`` beyond it are drawn hollow.

    The diagonal ``x_{g+step} = x_g`` is where a member whose sequence stops changing sits.
    Each sequence's points carry ``gid = "map:<label>"``.  The texts of the legend are kept as
    ``ax.rgflow_legend`` (label -> text).
    """
    if not sequences:
        raise InputError("cobweb: no sequences given")
    if step < 1:
        raise InputError(f"step: must be >= 1, got {step}")
    unknown = sorted(set(verdicts or {}) - set(sequences)) + sorted(
        set(trusted or {}) - set(sequences)
    )
    if unknown:
        raise InputError(f"cobweb: verdict or trusted horizon for unknown sequence {unknown[0]!r}")
    fig, ax = new_axes(ax, figsize=(5.6, 4.8))
    lo, hi = np.inf, -np.inf
    handles = []
    texts: dict[str, str] = {}
    starred, hollow, clipped = False, False, False
    for k, (label, seq) in enumerate(sequences.items()):
        x = np.asarray(seq, dtype=float)
        x = x[np.isfinite(x)]  # points with a shorter generation budget are NaN-padded
        if scale == "logit":
            clipped = clipped or bool(np.any((x < CLIP) | (x > 1 - CLIP)))
            x = np.clip(x, CLIP, 1 - CLIP)
        colour = CATEGORY_CYCLE[k % len(CATEGORY_CYCLE)]
        if x.size <= step:
            raise InputError(f"cobweb: sequence {label!r} has {x.size} terms, need > {step}")
        xs, ys = x[:-step], x[step:]
        verdict = None if verdicts is None else verdicts.get(label)
        text = str(label) if verdict is None else f"{label}: {verdict}"
        texts[str(label)] = text
        horizon = None if trusted is None else trusted.get(label)
        target = np.arange(step, x.size)  # generation of each point's y (NaNs are at the end)
        late = np.zeros(xs.size, bool) if horizon is None else target > horizon
        (pts,) = ax.plot(
            np.where(late, np.nan, xs),
            np.where(late, np.nan, ys),
            "o",
            ms=4.5,
            color=colour,
            mec="black",
            mew=0.4,
            zorder=3,
            label=text,
            gid=f"map:{label}",
        )
        pts.rgflow_xy = (xs, ys)  # every map point of the member, trusted or not
        if np.any(late):
            hollow = True
            ax.plot(xs[late], ys[late], "o", ms=4.5, mfc="white", mec=colour, mew=0.9,
                    zorder=3, gid=f"untrusted:{label}")  # fmt: skip
        handles.append(pts)
        # cobweb staircase of the first chain: (x0, x0) -> (x0, x1) -> (x1, x1) -> ...
        chain = x[::step]
        cx = np.repeat(chain, 2)[1:-1]
        cy = np.repeat(chain, 2)[2:]
        cx = np.concatenate([[chain[0]], cx])
        cy = np.concatenate([[chain[0]], cy])
        ax.plot(cx[: cy.size], cy, color=colour, lw=0.8, alpha=0.7, zorder=2)
        lo, hi = min(lo, np.min(x)), max(hi, np.max(x))
        if verdicts is not None and not _settled(verdict):
            continue
        star = aitken_limit(chain if horizon is None else chain[: horizon // step + 1])
        if scale == "logit":
            star = float(np.clip(star, CLIP, 1 - CLIP))
        starred = True
        ax.plot(
            [star],
            [star],
            marker="*",
            ms=12,
            color=colour,
            mec="black",
            mew=0.6,
            ls="none",
            zorder=4,
            gid=f"fixed:{label}",
        )
        lo, hi = min(lo, star), max(hi, star)
    if scale == "logit":
        pad = 0.3
        t = np.log10(np.array([lo, hi]) / (1 - np.array([lo, hi])))
        lim = 1 / (1 + 10 ** -(t + np.array([-pad, pad])))
    elif scale == "log":
        lim = np.array([lo / 1.5, hi * 1.5])
    elif scale == "linear":
        pad = 0.05 * (hi - lo + 1e-12)
        lim = np.array([lo - pad, hi + pad])
    else:
        raise InputError(f"scale: expected 'logit', 'log' or 'linear', got {scale!r}")
    diag = np.geomspace(*lim, 200) if scale != "linear" else np.linspace(*lim, 200)
    ax.plot(diag, diag, color="0.4", lw=1.0, ls="--", zorder=1)
    if scale != "linear":
        ax.set_xscale(scale)
        ax.set_yscale(scale)
    ax.set_xlim(*lim)
    ax.set_ylim(*lim)
    if scale != "linear":  # matplotlib's labels of short log / logit axes collide
        for axis in (ax.xaxis, ax.yaxis):
            readable_log_axis(axis, scale, *lim)
    ax.set_xlabel(f"{quantity} at generation g")
    ax.set_ylabel(f"{quantity} at generation g + {step}")
    handles.append(Line2D([], [], color="0.4", ls="--", label="diagonal: no change per step"))
    if starred:
        what = (
            "extrapolated limit (Aitken, last 3 terms)"
            if verdicts is None
            else f"extrapolated limit of a member whose verdict is {' or '.join(SETTLED)}"
        )
        handles.append(
            Line2D([], [], marker="*", ms=10, ls="none", color=OKABE_ITO["black"], mfc="white",
                   label=what)
        )  # fmt: skip
    if hollow:
        handles.append(
            Line2D([], [], marker="o", ms=4.5, ls="none", mfc="white", mec="black",
                   label="past the trusted horizon (N and N/4 disagree)")
        )  # fmt: skip
    if clipped:
        handles.append(
            Line2D([], [], ls="none", color="none",
                   label=f"values below {CLIP:g} (above 1 − {CLIP:g}) drawn at the axis end")
        )  # fmt: skip
    for handle in handles[len(texts) :]:
        texts[handle.get_label()] = handle.get_label()
    ax.rgflow_legend = texts
    ax.legend(handles=handles, loc="upper left", fontsize=7.5, framealpha=0.85)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    return fig, ax
