"""Files, in one place (an edge: no physics here).

* :mod:`rgflow.files.atomic`: atomic writes, temporaries of interrupted writers, processes.
* :mod:`rgflow.files.netcdf`: results as netCDF (h5netcdf), written atomically.
* :mod:`rgflow.files.checkpoints`: checkpoints of long runs, with checksums.
* :mod:`rgflow.files.provenance`: the code a result came from (version, commit).
* :mod:`rgflow.files.populations`: user populations of full ``p`` tensors (``.npy`` /
  ``.npz``).
* :mod:`rgflow.files.arrays`: why a numpy file cannot be read, in words (never numpy's pickle
  advice).

The scan's folder of task files and claims is :mod:`rgflow.scan.store`; the direct solve's
fields are :mod:`rgflow.homogenize.files`.
"""
