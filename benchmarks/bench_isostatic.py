"""Time to make a near-isostatic frictional-disk packing (issue 33; run by hand).

``rgflow.packings.simulate(2000, friction, pressure=1e-4)`` in d = 2 by the decompression
protocol (target: at most 10 minutes on this machine), then the baseline in the same run: the
engine alone, a fresh LAMMPS instance of the same disks at the final density advancing
``min(steps, --baseline-steps)`` time steps in one ``run`` (no pressure control, no contact
read-out, no balance checks), scaled to the protocol's step count.  Reported: the protocol's
seconds, the baseline's (scaled), their ratio (the protocol's overhead over bare time
stepping), the pressure reached, z (rattlers removed) and the steps and seconds of every rung
of the ladder.  A run that does not finish within ``--max-seconds`` (default the target)
reports the rungs it balanced, and exits 1.  The machine is shared: the ratio is the figure
to compare across runs.

Usage::

    nice python benchmarks/bench_isostatic.py                    # 2000 disks, friction 10
    nice python benchmarks/bench_isostatic.py --grains 400 --friction 1
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from _engine import engine_seconds

from rgflow.errors import NotConvergedError
from rgflow.packings.simulate import simulate

TARGET_SECONDS = 600.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=2000)
    ap.add_argument("--friction", type=float, default=10.0)
    ap.add_argument("--pressure", type=float, default=1e-4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline-steps", type=int, default=100_000)
    ap.add_argument("--max-seconds", type=float, default=TARGET_SECONDS,
                    help="give up after this long (default the target)")
    args = ap.parse_args()
    t = time.perf_counter()
    rungs: list = []
    try:
        pk = simulate(args.grains, args.friction, args.pressure, seed=args.seed,
                      max_steps=20_000_000, max_seconds=args.max_seconds, rung_packings=rungs)
    except NotConvergedError as exc:
        # not met: say how far it got (the balanced rungs) instead of timing out silently
        print(json.dumps({"grains": args.grains, "friction": args.friction,
                          "pressure": args.pressure, "met": False,
                          "protocol_s": round(time.perf_counter() - t, 1),
                          "rungs_reached": [
                              {"pressure": r.provenance["measured_pressure"],
                               "z": r.mean_coordination, "steps": r.provenance["steps"]}
                              for r in rungs],
                          "error": str(exc)}))
        raise SystemExit(1) from None
    t_protocol = time.perf_counter() - t
    prov = pk.provenance
    radii = np.concatenate([pk.radii, pk.rattler_radii])
    box = float(pk.cell[0, 0])
    steps = int(prov["steps"])
    base_steps = min(steps, args.baseline_steps)
    t_base = engine_seconds(args.grains, base_steps, args.seed, float(prov["timestep"]),
                            radii, box, args.friction) * steps / base_steps
    out = {"grains": args.grains, "friction": args.friction, "pressure": args.pressure,
           "measured_pressure": prov["measured_pressure"], "worst_balance": prov["worst_balance"],
           "steps": steps, "z": pk.mean_coordination, "rattlers": pk.n_rattlers,
           "ladder": prov["ladder"], "rung_steps": prov["rung_steps"],
           "rung_seconds": prov["rung_seconds"],
           "protocol_s": round(t_protocol, 1), "baseline_engine_s": round(t_base, 1),
           "baseline_steps_timed": base_steps,
           "ratio_protocol_over_engine": round(t_protocol / t_base, 2),
           "target_s": TARGET_SECONDS, "met": bool(t_protocol <= TARGET_SECONDS),
           "engine_version": prov["engine_version"]}
    print(json.dumps(out))
    if not math.isfinite(t_protocol):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
