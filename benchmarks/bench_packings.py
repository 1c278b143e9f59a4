"""Time to make a balanced frictional-disk packing with LAMMPS (run by hand).

``rgflow.packings.simulate`` for a 10^4-grain packing (target: at most 5 minutes on this
machine), then the baseline in the same run: the engine alone, a fresh LAMMPS instance of the
same disks advancing the same number of time steps in one ``run`` (no pressure control, no
contact extraction, no balance checks).  Reported: the protocol's seconds, the baseline's, and
their ratio (the protocol's overhead over bare time stepping).

Usage::

    python benchmarks/bench_packings.py                 # 10^4 grains, friction 0.5, p = 1e-2
    python benchmarks/bench_packings.py --grains 2000   # a smaller one
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from _engine import engine_seconds

from rgflow.packings.simulate import simulate

TARGET_SECONDS = 300.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=10_000)
    ap.add_argument("--friction", type=float, default=0.5)
    ap.add_argument("--pressure", type=float, default=1e-2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t = time.perf_counter()
    pk = simulate(args.grains, args.friction, args.pressure, seed=args.seed,
                  max_steps=5_000_000)
    t_protocol = time.perf_counter() - t
    prov = pk.provenance
    # the same disks at the final density: a fair per-step cost of the engine
    radii = np.concatenate([pk.radii, pk.rattler_radii])
    box = float(pk.cell[0, 0])
    steps = int(prov["steps"])
    t_base = engine_seconds(args.grains, steps, args.seed, float(prov["timestep"]), radii, box,
                            args.friction)
    out = {"grains": args.grains, "friction": args.friction, "pressure": args.pressure,
           "steps": steps, "z": pk.mean_coordination, "rattlers": pk.n_rattlers,
           "protocol_s": round(t_protocol, 1), "baseline_engine_s": round(t_base, 1),
           "ratio_protocol_over_engine": round(t_protocol / t_base, 2),
           "target_s": TARGET_SECONDS, "met": bool(t_protocol <= TARGET_SECONDS),
           "engine_version": prov["engine_version"]}
    print(json.dumps(out))
    if not math.isfinite(t_protocol):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
