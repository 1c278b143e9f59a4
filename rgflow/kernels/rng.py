"""Counter-based random numbers: every draw is a pure function of (seed, purpose, generation,
member, stream).

No state is carried between draws, so a result never depends on how work is split between
threads, and a resumed run draws exactly what the uninterrupted run would have drawn.  The
generator is a chain of SplitMix64 finalisers (Steele, Lea & Flood 2014), a bijective 64-bit
mixer whose output passes BigCrush when fed a counter; each coordinate is folded in with its own
odd constant and re-mixed.
"""

from __future__ import annotations

import math

import numpy as np

from rgflow._numba import jit

# purposes: independent families of streams
PURPOSE_PAIRS = 1  # the two parents of each member of a generation
PURPOSE_ENSEMBLE = 2  # the initial population
PURPOSE_SCHEDULE = 3  # per-generation joining normal
PURPOSE_REDRAW = 4  # replacement pairs for rank-changing (doubly degenerate) joins
PURPOSE_TREE = 5  # the leaves of the streamed tree route (one key per member)

_C_SEED = np.uint64(0x9E3779B97F4A7C15)
_C_PURPOSE = np.uint64(0xD1B54A32D192ED03)
_C_GEN = np.uint64(0xAEF17502108EF2D9)
_C_MEMBER = np.uint64(0xDB4F0B9175AE2165)
_C_STREAM = np.uint64(0xC2B2AE3D27D4EB4F)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0


@jit(inline="always")
def mix64(z):
    """SplitMix64 finaliser (bijective on uint64)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@jit
def _generation_key(seed, purpose, generation):
    h = mix64(np.uint64(seed) * _C_SEED + np.uint64(0x632BE59BD9B4E019))
    h = mix64(h ^ (np.uint64(purpose) * _C_PURPOSE))
    return mix64(h + np.uint64(generation) * _C_GEN)


def generation_key(seed: int, purpose: int, generation: int) -> np.uint64:
    """Key of one (seed, purpose, generation) family, folded once outside the hot loops."""
    return np.uint64(_generation_key(np.uint64(seed), np.uint64(purpose), np.uint64(generation)))


@jit(inline="always")
def draw_u64(key, member, stream):
    """64 random bits of (key, member, stream)."""
    h = mix64(key + np.uint64(member) * _C_MEMBER)
    return mix64(h ^ (np.uint64(stream) * _C_STREAM))


@jit(inline="always")
def draw_uniform(key, member, stream):
    """Uniform double in [0, 1) with 53 random bits."""
    return float(draw_u64(key, member, stream) >> _S11) * _TWO_M53


@jit(inline="always")
def draw_index(key, member, stream, n):
    """Uniform integer in [0, n) (n < 2**53; bias below 2**-53 n)."""
    j = np.int64(draw_uniform(key, member, stream) * n)
    return j if j < n else n - 1


@jit(inline="always")
def draw_normal(key, member, stream):
    """Standard normal by Box-Muller from streams ``2*stream`` and ``2*stream + 1``."""
    u1 = 1.0 - draw_uniform(key, member, 2 * stream)  # in (0, 1]
    u2 = draw_uniform(key, member, 2 * stream + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@jit(parallel=False)
def uniforms(seed, purpose, generation, members, stream):
    """Array of uniforms for members ``0..members-1`` (tests and small draws)."""
    key = _generation_key(np.uint64(seed), np.uint64(purpose), np.uint64(generation))
    out = np.empty(members)
    for i in range(members):
        out[i] = draw_uniform(key, i, stream)
    return out


@jit(parallel=False)
def normals(seed, purpose, generation, members, streams):
    """Array ``(members, streams)`` of standard normals (tests and small draws)."""
    key = _generation_key(np.uint64(seed), np.uint64(purpose), np.uint64(generation))
    out = np.empty((members, streams))
    for i in range(members):
        for s in range(streams):
            out[i, s] = draw_normal(key, i, s)
    return out
