"""Tick-label checks shared by the plot tests: what a reader sees on an axis, and overlaps."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg


def visible_tick_labels(fig, axis) -> list:
    """``(text, window extent)`` of the non-empty tick labels inside the axis view (drawn)."""
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    lo, hi = sorted(axis.get_view_interval())
    shown = []
    for tick in axis.get_major_ticks() + axis.get_minor_ticks():
        label = tick.label1
        if lo <= tick.get_loc() <= hi and label.get_visible() and label.get_text():
            shown.append((label.get_text(), label.get_window_extent(renderer)))
    return shown


def labels_apart(shown, along: str = "x") -> bool:
    """True if no two label boxes overlap along the axis direction."""
    lo, hi = ("x0", "x1") if along == "x" else ("y0", "y1")
    boxes = sorted((box for _, box in shown), key=lambda b: getattr(b, lo))
    return all(getattr(a, hi) < getattr(b, lo) for a, b in zip(boxes, boxes[1:], strict=False))
