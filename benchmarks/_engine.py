"""The baseline of the packing benchmarks: LAMMPS alone advancing the same disks."""

from __future__ import annotations

import time

import numpy as np

from rgflow.packings.simulate import _Run


def engine_seconds(n: int, steps: int, seed: int, dt: float, radii: np.ndarray, box: float,
                   friction: float) -> float:
    """Seconds for a fresh LAMMPS instance of ``n`` disks (``radii``, square periodic ``box``)
    to advance ``steps`` time steps of ``dt`` in one ``run``: no pressure control, no contact
    read-out, no balance checks (the same contact law and damping as ``simulate``'s
    defaults)."""
    run = _Run(n, radii, box, seed, friction, 1.0, 0.5, 0.2, dt)
    try:
        run.set_friction(friction)
        t = time.perf_counter()
        run.run(steps)
        return time.perf_counter() - t
    finally:
        run.close()
