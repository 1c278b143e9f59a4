"""Collection order for the parallel run (``pytest -n auto --dist loadfile``): the slowest
test files first, so that they run beside the rest instead of after it.  Measured on a cold
numba cache: the fast run of every study (tests/studies/test_studies.py, 287 s of fixture)
and the scan's warm-up (tests/test_warmup.py, 94 s) had been scheduled last, leaving one
worker busy alone for several minutes at the end."""

from __future__ import annotations

SLOW_FIRST = ("tests/studies/test_studies.py", "tests/test_warmup.py")


def pytest_collection_modifyitems(session, config, items):
    def rank(item) -> int:
        path = item.nodeid.split("::", 1)[0]
        return SLOW_FIRST.index(path) if path in SLOW_FIRST else len(SLOW_FIRST)

    items.sort(key=rank)  # stable: every other file keeps its order
