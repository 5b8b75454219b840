"""The benchmark matrix: declarative configs, isolated cells, a durable store, local or Dask executors.

Entry points: :func:`uavbench.matrix.config.load_config`, :func:`uavbench.matrix.runner.run_matrix`,
:class:`uavbench.matrix.store.Store` and :func:`uavbench.matrix.export.export`; on the command line,
``uavbench run``.
"""
