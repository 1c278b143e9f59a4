"""Seeds derived from a root seed and an identity, never from the order of work.

A run's seed is a function of the root seed and the run's physical identity (its parameters,
pool and replica), so adding or removing other runs never changes a run's numbers, and two
programs that name the same run (a scan and a direct-solve batch) draw the same field.
"""

from __future__ import annotations

import hashlib
import json


def derive_seed(root: int, *identity: object) -> int:
    """A 63-bit seed from ``root`` and the parts of an identity.

    The parts are joined as text with ``|``: ``derive_seed(0, key, 1, 2)`` hashes
    ``"0|key|1|2"`` with SHA-256 and keeps the first 8 bytes (little endian), less one bit.
    """
    text = "|".join(str(part) for part in (root, *identity))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1


def run_identity(
    dim: int, ensemble: str, eps: float, offset: float, n: int, schedule: str, mode: str
) -> str:
    """The physical identity of a run's parameter set, as the text its seed is derived from
    (a scan's grid point and a direct-solve batch of the same lattice field share it)."""
    fields = {"dim": dim, "ensemble": ensemble, "eps": eps, "offset": offset, "n": n,
              "schedule": schedule, "mode": mode}  # fmt: skip
    return json.dumps(fields, sort_keys=True)
