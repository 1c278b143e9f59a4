"""Fixtures of the plot tests: Agg backend, a small scan result file built from run_pool."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from tests.plot.scan_builder import build_scan  # noqa: E402


@pytest.fixture(scope="session")
def scan_ds():
    """In-memory scan result: d = 2 near_fpa (two eps), near_pressureless, d = 3 near_fpa."""
    return build_scan()


@pytest.fixture(scope="session")
def scan_file(scan_ds, tmp_path_factory):
    """The same scan written to netCDF with h5netcdf, as the scan CLI does."""
    path = tmp_path_factory.mktemp("scan") / "scan.nc"
    scan_ds.to_netcdf(path, engine="h5netcdf")
    return path
