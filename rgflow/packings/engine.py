"""Loading the LAMMPS Python module (an optional dependency: ``pip install 'rgflow[dem]'``).

The ``lammps`` wheel on PyPI links its shared library against ``libmpi.so.12`` and does not
ship it; the ``mpich`` wheel (the ``mpi`` extra of ``lammps``) installs that library into
``<prefix>/lib``, which the dynamic loader does not search.  :func:`load_lammps` therefore
loads it by absolute path (``RTLD_GLOBAL``) before importing ``lammps``: the loader then
resolves ``libmpi.so.12`` to the library already in memory, and nobody has to set
``LD_LIBRARY_PATH``.  An MPI library that is already findable (a system MPICH, or
``LD_LIBRARY_PATH`` set by hand) is used as it is.
"""

from __future__ import annotations

import ctypes
import importlib
import importlib.metadata
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import numpy as np

from rgflow.errors import EngineError, EngineUnavailableError, InputError

#: The soname ``liblammps.so`` of the PyPI wheel needs.
MPI_SONAME = "libmpi.so.12"
INSTALL_HINT = "install the optional extra: pip install 'rgflow[dem]' (lammps and mpich)"


def mpi_library_path() -> Path | None:
    """Absolute path of ``libmpi.so.12`` installed by the ``mpich`` wheel, or ``None``."""
    try:
        dist = importlib.metadata.distribution("mpich")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if f.name == MPI_SONAME:
            path = Path(dist.locate_file(f)).resolve()
            if path.exists():
                return path
    return None


@lru_cache(maxsize=1)
def load_lammps() -> ModuleType:
    """Import and return the ``lammps`` module, loading its MPI library first if needed.

    Raises
    ------
    EngineUnavailableError
        If ``lammps`` is not installed, or its MPI library can be found neither by the
        loader nor in the ``mpich`` wheel.
    """
    try:
        ctypes.CDLL(MPI_SONAME, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        path = mpi_library_path()
        if path is None:
            raise EngineUnavailableError(
                f"lammps: the MPI library {MPI_SONAME} it links against was not found; "
                + INSTALL_HINT
            ) from None
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    try:
        return importlib.import_module("lammps")
    except ImportError as exc:
        raise EngineUnavailableError(f"lammps: cannot import ({exc}); {INSTALL_HINT}") from None


def engine_available() -> bool:
    """Whether :func:`load_lammps` succeeds (for skipping work, never for hiding errors)."""
    try:
        load_lammps()
    except EngineUnavailableError:
        return False
    return True


def call_engine(where: str, fn, *args):
    """Call into LAMMPS; its errors (an unstable run, lost atoms) become :class:`EngineError`.

    ``where`` names the driver in the message (``"simulate"``, ``"slab"``); the lammps module
    raises plain ``Exception``, whose text (LAMMPS's own message) is quoted on one line.
    """
    try:
        return fn(*args)
    except Exception as exc:
        if isinstance(exc, (EngineError, InputError)):
            raise
        raise EngineError(f"{where}: LAMMPS stopped: {' '.join(str(exc).split())}") from None


def read_contacts(lmp, mod, x, r, period):
    """The touching pairs of the current state from ``compute pair/local`` (named
    ``contacts``: ``dist fx fy p1 p2`` in d = 2, ``dist fx fy fz p1 p2 p3`` in d = 3) and
    ``compute property/local`` (``partners``: ``patom1 patom2``), read after a ``run 0`` has
    refreshed them.

    For the granular pair styles ``fx fy (fz)`` are only the normal force on the first atom and
    the tangential force is in ``p1 p2 (p3)``: the force is their sum (checked in d = 3 against
    the per-atom forces of a three-sphere cluster, ``tests/grains/test_packings_spheres.py``).
    ``x``, ``r`` are positions and radii by atom id (id ``k + 1`` is row ``k``), ``(n, d)``;
    ``period`` is ``(L_x, L_y[, L_z])``, ``None`` for an open direction (minimum-image
    separations along periodic ones).

    Returns
    -------
    pairs : (K, 2) int
        Rows of ``x`` (the neighbour list's pairs that overlap).
    separation : (K, d)
        From the first atom to the second.
    distance : (K,)
    force : (K, d)
        On the first atom.
    """
    loc, arr = mod.LMP_STYLE_LOCAL, mod.LMP_TYPE_ARRAY
    vals = lmp.numpy.extract_compute("contacts", loc, arr)
    who = lmp.numpy.extract_compute("partners", loc, arr)
    if vals is None or len(np.shape(vals)) != 2 or np.shape(vals)[0] == 0:
        return np.zeros((0, 2), np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2))
    vals = np.array(vals)
    pairs = np.array(who, dtype=np.int64) - 1  # atom ids are 1..n
    d = x[pairs[:, 1]] - x[pairs[:, 0]]
    for axis, length in enumerate(period):
        if length is not None:
            d[:, axis] -= length * np.round(d[:, axis] / length)
    dist = np.linalg.norm(d, axis=1)
    touching = dist < r[pairs[:, 0]] + r[pairs[:, 1]]
    k = x.shape[1]  # 2 (``dist fx fy p1 p2``) or 3 (``dist fx fy fz p1 p2 p3``)
    force = vals[:, 1:1 + k] + vals[:, 1 + k:1 + 2 * k]
    return pairs[touching], d[touching], dist[touching], force[touching]
