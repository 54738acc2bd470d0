"""Seed grids and hyperparameter searches of the training pipeline on Ray Tune (extra
``distributed``, with ``rl``): ``mt-gym sweep CONFIG.yaml``.

A sweep file (:mod:`mt_gym.sweep.config`) lists algorithms, seeds, env variants, budgets and
optionally a search space over the zoo hyperparameters. Every trial is the ordinary
``mt-gym train`` run (:func:`mt_gym.rl.training.train`) followed by the benchmark's
evaluation of the exported agent (:func:`mt_gym.benchmark.episodes.run_policy`); the trials run on
Ray, embedded on this machine by default or on a running cluster (``--address``).

``import mt_gym`` never imports this package, and no module of it imports ray at import time:
only :func:`mt_gym.sweep.runner.run_sweep` does, so the sweep file, the trials and the
aggregation can be used and tested without Ray.

Modules
-------
config     the sweep file: :class:`SweepConfig`, read with ``yaml.safe_load`` and validated
space      search-space entries -> Ray Tune samplers; sampled values -> a zoo section
trials     the trial list, the results layout, one trial (:func:`run_trial`), trial records
aggregate  records -> the benchmark table of every variant, ``sweep.md``, the README block
progress   the terminal progress line (a Ray Tune callback)
runner     Ray: start or join a cluster, run the grid or the searches, ``--resume``
cli        ``mt-gym sweep``
"""

__all__: list[str] = []  # import from its modules (Ray is imported only when a sweep runs)
