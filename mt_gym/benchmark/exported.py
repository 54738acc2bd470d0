"""Exported policies as scored agents: the hook through which controllers trained outside
stable-baselines3 (the JAX-trained PPO and the controller trained by backpropagation through
the plant, ``results/jax/``) enter ``mt-gym benchmark``, ``mt-gym robustness`` and
``mt-gym certify``.

An exported policy is an ``.npz`` of :class:`mt_gym.controllers.MLPPolicy` weights named
``{family}_{seed}.npz`` (``jax-ppo_0.npz``), read without pickle and evaluated in numpy: no JAX
or torch is needed to score it. The ``summary.json`` beside it (the training script's) gives
its training wall time. :func:`load_policies` turns file patterns into
:class:`ExportedPolicy` objects, each a :class:`~mt_gym.benchmark.learned.ScoredAgent`:
the three commands take them as they take the zoo agents, named ``{family}-{seed}``
(``jax-ppo-0``).
"""

from __future__ import annotations

import glob
import json
from pathlib import Path
from typing import Any

from ..controllers.mlp import MLPPolicy

__all__ = ["COMMITTED_POLICIES", "EXPORTED_FAMILIES", "ExportedPolicy", "load_policies"]

#: The commands' default ``--policies``: the committed exported policies, relative to the
#: working directory (the repository's root; from another folder they match nothing and the
#: command says so).
COMMITTED_POLICIES = ("results/jax/ppo/*.npz", "results/jax/ppo_residual/*.npz",
                      "results/jax/bptt/*.npz", "results/imitation/bc/*.npz",
                      "results/imitation/dagger/*.npz")

#: Every family an exported policy can belong to (its file name's ``{family}``); their labels
#: and definitions are in :data:`mt_gym.benchmark.learned.AGENT_FAMILIES` with the agents'.
EXPORTED_FAMILIES = ("jax-ppo", "jax-ppo-residual", "jax-bptt", "bc", "dagger")


class ExportedPolicy(MLPPolicy):
    """An :class:`MLPPolicy` from an exported ``.npz``, with what the benchmarks read of an
    agent (:class:`~mt_gym.benchmark.learned.ScoredAgent`).

    Attributes
    ----------
    name : str
        ``{family}-{seed}`` (``jax-ppo-0``).
    config : dict
        A record in the zoo agents' keys: ``algo`` (the family), ``seed``, ``wall_time_s`` (the
        training run's wall time over the seeds it trained together, from the ``summary.json``
        beside the file; absent without one),
        ``hyperparams.env_kwargs.control_dt``, ``exported`` (the file).
    files : dict
        ``model`` (and ``vecnormalize``: the normalisation is in the same file) -> the
        ``.npz``; ``evaluations`` -> a path that does not exist (no learning curve).
    """

    name: str
    config: dict[str, Any]
    files: dict[str, Path]

    @classmethod
    def from_file(cls, path: str | Path) -> ExportedPolicy:
        """The policy of ``{family}_{seed}.npz`` (module docstring).

        Raises
        ------
        ValueError
            If the name is not ``{family}_{seed}.npz`` with a family of
            :data:`EXPORTED_FAMILIES`.
        """
        path = Path(path)
        family, _, seed = path.stem.rpartition("_")
        if path.suffix != ".npz" or family not in EXPORTED_FAMILIES or not seed.isdigit():
            raise ValueError(f"policies: {str(path)!r} is not {{family}}_{{seed}}.npz with a "
                             f"family of {list(EXPORTED_FAMILIES)}")
        policy = cls.load(path)
        assert isinstance(policy, ExportedPolicy)
        policy.name = f"{family}-{int(seed)}"
        policy.config = {"algo": family, "seed": int(seed), "exported": str(path),
                         "hyperparams": {"env_kwargs": {"control_dt": policy.control_dt}}}
        summary = path.parent / "summary.json"
        if summary.is_file():
            record = json.loads(summary.read_text(encoding="utf-8"))
            # seeds trained together in one run share its time: each is given its part
            seeds = record.get("seeds", 1)
            seeds = seeds if isinstance(seeds, int) and seeds > 0 else 1
            for key, name in (("wall_s", "wall_time_s"), ("compile_s", "compile_s")):
                if isinstance(record.get(key), (int, float)):
                    policy.config[name] = float(record[key]) / seeds
        policy.files = {"model": path, "vecnormalize": path,
                        "evaluations": path.with_name(path.stem + ".evaluations.npz")}
        return policy


def load_policies(patterns: tuple[str, ...] | list[str]) -> list[ExportedPolicy]:
    """The exported policies that ``patterns`` (files or glob patterns) match, by family (in
    :data:`EXPORTED_FAMILIES`' order) then seed; a pattern that matches nothing adds none.

    Raises
    ------
    ValueError
        For a matched file that is no exported policy (:meth:`ExportedPolicy.from_file`).
    """
    paths = sorted({Path(p) for pattern in patterns
                    for p in (glob.glob(pattern) or ([pattern] if Path(pattern).is_file() else []))})
    policies = [ExportedPolicy.from_file(p) for p in paths]
    order = {f: i for i, f in enumerate(EXPORTED_FAMILIES)}
    policies.sort(key=lambda p: (order[p.config["algo"]], p.config["seed"]))
    names = [p.name for p in policies]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"policies: {duplicates} matched more than once (two files of one "
                         "family and seed)")
    return policies
