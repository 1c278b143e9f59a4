"""Figures of the point-load response (:mod:`rgflow.response`).

* :func:`profiles` -- smoothed ``s_zz`` profiles at several depths, one line style per field
  (e.g. microscopic, coarse-grained by the 2x1 rule, naive block average).
* :func:`second_moment` -- ``M2(z)`` of several responses.
* :func:`stress_map` -- a map of ``s_zz`` (depth downward) of one response.

All take ``ax=`` and return ``(fig, ax)``; the numbers drawn are the responses' own
(:mod:`rgflow.response.functionals`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from rgflow.errors import InputError
from rgflow.plot._style import CATEGORY_CYCLE, new_axes, styled
from rgflow.response import Response
from rgflow.response import functionals as fn


def _responses(responses) -> dict[str, Response]:
    if isinstance(responses, Response):
        return {"": responses}
    if not isinstance(responses, Mapping) or not responses:
        raise InputError("responses: expected a Response or a non-empty {label: Response} dict")
    widths = {r.width for r in responses.values()}
    if len(widths) != 1:
        raise InputError(f"responses: all need the same number of columns, got {sorted(widths)}")
    return dict(responses)


@styled
def profiles(responses, depths: Sequence[int], *, width: float = 0.0, ax=None):
    """Smoothed ``s_zz`` against ``x - x0`` at several depths.

    Parameters
    ----------
    responses : Response or dict of {label: Response}
        One line style per entry (solid, dashed, dotted, ...), one colour per depth.
    depths : sequence of int
        Planes to draw (each ``0 <= z <= H`` of every response).
    width : float
        Gaussian smoothing width in cells (0: raw).
    ax : matplotlib axes, optional

    Returns
    -------
    (fig, ax)
    """
    given = _responses(responses)
    fig, ax = new_axes(ax, figsize=(6.0, 4.0))
    styles = ["-", "--", ":", "-."]
    for n, (label, r) in enumerate(given.items()):
        smooth = fn.smoothed_profiles(r.stress, width)
        dx = fn.displacement(r.width, r.x0)
        order = np.argsort(dx)
        for c, z in enumerate(depths):
            if not 0 <= z <= r.depth:
                raise InputError(f"depths: each must be in 0..{r.depth}, got {z}")
            ax.plot(dx[order], smooth[z, order], styles[n % len(styles)],
                    color=CATEGORY_CYCLE[c % len(CATEGORY_CYCLE)], lw=1.2,
                    label=f"{label} z = {z}".strip())  # fmt: skip
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("x - x0 (cells)")
    ax.set_ylabel("s_zz" + (f" (smoothed, width {width:g})" if width else ""))
    ax.legend(fontsize=7, ncol=max(1, len(given)))
    return fig, ax


@styled
def second_moment(responses, *, ax=None):
    """``M2(z) = sum (x - x0)^2 s_zz`` against depth (meaningful before wrap-around).

    Parameters
    ----------
    responses : Response or dict of {label: Response}
    ax : matplotlib axes, optional

    Returns
    -------
    (fig, ax)
    """
    given = _responses(responses)
    fig, ax = new_axes(ax, figsize=(5.0, 4.0))
    for label, r in given.items():
        ax.plot(np.arange(r.depth + 1), fn.second_moment(r.stress, r.x0), label=label or None)
    ax.set_xlabel("depth z (cells)")
    ax.set_ylabel("M2(z)")
    if any(given):
        ax.legend(fontsize=8)
    return fig, ax


@styled
def stress_map(response: Response, *, component: str = "zz", ax=None):
    """Map of one stress component over the slab (x horizontal, depth downward).

    Parameters
    ----------
    response : Response
    component : {"zz", "xz", "xx"}
    ax : matplotlib axes, optional

    Returns
    -------
    (fig, ax)
        ``ax.rgflow_image`` is the drawn array ``(H + 1, L)``.
    """
    index = {"xx": (0, 0), "xz": (0, 1), "zz": (1, 1)}
    if component not in index:
        raise InputError(f"component: expected one of xx, xz, zz, got {component!r}")
    if not isinstance(response, Response):
        raise InputError("response: expected an rgflow.response.Response")
    image = response.stress[:, :, index[component][0], index[component][1]]
    fig, ax = new_axes(ax, figsize=(6.0, 4.0))
    top = float(np.abs(image[1:]).max()) or 1.0  # plane 0 holds the point load itself
    im = ax.imshow(image, origin="upper", interpolation="nearest", cmap="RdBu_r",
                   vmin=-top, vmax=top, aspect="auto")  # fmt: skip
    fig.colorbar(im, ax=ax, label=f"s_{component}")
    ax.set_xlabel("x (cell)")
    ax.set_ylabel("depth z (plane)")
    ax.set_title(f"{response.method}, {response.width} x {response.depth} cells", fontsize=9)
    ax.rgflow_image = image
    return fig, ax
