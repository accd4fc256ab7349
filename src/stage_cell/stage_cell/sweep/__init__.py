"""Sweeps: many runs or designs of one spec on Dask (``stagecell sweep``).

- :mod:`~stage_cell.sweep.spec`: the spec file (axes, figures), checked.
- :mod:`~stage_cell.sweep.points`: the points as resolved documents, keyed by their hash.
- :mod:`~stage_cell.sweep.runner`: Dask tasks, records on disk, ``--resume``.
- :mod:`~stage_cell.sweep.report`: the Parquet table, the plots, the HTML report.
"""
