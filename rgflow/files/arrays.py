"""Why a numpy file cannot be read, in words for its user (an edge: no physics here).

numpy's own messages speak to programmers (one of them advises loading the file "unsafely"
with pickle, which rgflow never does: a pickle can run code); :func:`load_failure` says what
is wrong with the file instead.
"""

from __future__ import annotations

import zipfile
import zlib


def load_failure(exc: BaseException) -> str:
    """What is wrong with a file that ``numpy.load(..., allow_pickle=False)`` refused.

    Parameters
    ----------
    exc : BaseException
        The exception ``numpy.load`` (or reading an array of its archive) raised.

    Returns
    -------
    str
        A short phrase, such as ``"truncated or corrupt: not a complete archive"``; never
        numpy's advice to unpickle.

    Examples
    --------
    >>> load_failure(ValueError("This file contains pickled (object) data. If you trust ..."))
    'not a numpy .npy/.npz file of plain arrays: Python objects, or another format'
    """
    text = str(exc)
    if isinstance(exc, zipfile.BadZipFile):
        if "CRC" in text:
            return "corrupt: the archive's checksum does not match its data"
        return "truncated or corrupt: not a complete archive"
    if isinstance(exc, zlib.error):
        return "corrupt: its compressed data cannot be decompressed"
    if isinstance(exc, EOFError):
        return "truncated: it ends before its data"
    if isinstance(exc, ValueError) and ("pickle" in text or "Object arrays" in text):
        return "not a numpy .npy/.npz file of plain arrays: Python objects, or another format"
    if isinstance(exc, ValueError):
        return f"not a readable numpy array: {text.split('. ')[0].rstrip('.')}"
    if isinstance(exc, OSError):
        return f"unreadable: {exc.strerror or type(exc).__name__}"
    return f"unreadable: {type(exc).__name__}"
