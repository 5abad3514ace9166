"""Studies over many problems: ``hatopt sweep`` (design-question sweeps on Dask distributed).

``axes`` reads and checks a sweep file and makes its variants, ``store`` keeps one result per
variant (keyed by a hash of the resolved problem) and the table, ``sweep`` is the engine (the
worker's job and the client's loop), ``sweep_plots`` draws the answers. See ``docs/sweeps.md``.
"""
