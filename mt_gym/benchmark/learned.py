"""The narrow hook through which trained agents enter the benchmark.

The benchmark never loads a model itself (that needs torch and stable-baselines3, the ``rl``
extra): the command line loads the agents with :func:`mt_gym.rl.loading.load_agents` and hands
them over as objects of the :class:`ScoredAgent` protocol, which
:class:`mt_gym.rl.loading.TrainedAgent` implements. A test may hand over any object with these
attributes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

__all__ = ["SHIPPED_AGENTS", "ScoredAgent", "agent_control_dt", "agent_family", "agent_label",
           "algo_families", "plant_family", "require_agents_dir"]

#: The ``agents_dir`` that names the agents installed with mt_gym (the package data
#: ``mt_gym.agents``, the repository's ``agents/`` in a checkout): the commands' default, so
#: that they score the shipped agents from any folder.
SHIPPED_AGENTS = "shipped"


def require_agents_dir(agents_dir: str) -> None:
    """Refuse an ``--agents-dir`` that is not a folder, before any work starts ('' means
    no agents and passes)."""
    if agents_dir and not Path(agents_dir).is_dir():
        raise ValueError(f"agents_dir: no folder {agents_dir!r}; give the folder of the "
                         "{algo}/{env}_{seed}/ agents, or --agents-dir '' to score none")


#: The ``env_wrapper`` entries whose agents form a family of their own, and the family's
#: suffix: a residual on the switched LQR (:class:`mt_gym.rl.wrappers.ResidualLQR`) or on the
#: tracking LQR (:class:`mt_gym.rl.wrappers.ResidualTrackingLQR`, with the reference in its
#: observation: ``-residual-track``) is another controller than a policy that acts
#: alone, whatever algorithm trained it; so is a policy that observes its last excitations
#: (:class:`mt_gym.rl.wrappers.LastExcitation`: ``-history``, after the residual's suffix).
FAMILY_WRAPPERS = {"mt_gym.rl.wrappers.ResidualLQR": "-residual",
                   "mt_gym.rl.wrappers.ResidualTrackingLQR": "-residual-track",
                   "mt_gym.rl.wrappers.LastExcitation": "-history"}


#: Every family of trained agents, in table order: its label in the tables (at most about 30
#: characters, with :data:`RANDOMIZED_SUFFIX`'s label for the randomised plant) and what it is
#: (listed under the tables; the benchmark's and the robustness run's).
AGENT_FAMILIES = {
    "ppo": ("PPO", "PPO (stable-baselines3) on the plain observation"),
    "ppo-residual": ("PPO residual on LQR", "PPO residual on the switched LQR"),
    "ppo-residual-history": ("PPO res. on LQR, history",
                             "PPO residual on the switched LQR, last excitations observed"),
    "ppo-residual-track": ("PPO res. on tracking LQR",
                           "PPO residual on the tracking LQR, reference observed"),
    "ppo-residual-track-history": ("PPO res. tracking, hist.",
                                   "PPO residual on the tracking LQR, reference and last "
                                   "excitations observed"),
    "sac": ("SAC", "SAC (stable-baselines3) on the plain observation"),
    # exported policies (mt_gym.benchmark.exported: {family}_{seed}.npz, scored in numpy)
    "jax-ppo": ("PPO in JAX (mt_gym.jax.ppo)",
                "PPO written in JAX (`mt_gym.jax.ppo`, `baselines/jax_ppo.py`) on the JAX twin "
                "of the env, its deterministic policy exported to numpy (`MLPPolicy`), 10 ms; "
                "its seeds train together in one `jit`ted run, each given that run's wall time "
                "(compilation included) over the number of seeds"),
    "jax-ppo-residual": ("PPO in JAX, residual on LQR",
                         "PPO in JAX as `jax-ppo`, its policy a centred MLP correcting the "
                         "switched LQR (`PPOConfig.residual`: the target stays the "
                         "equilibrium), half its episodes starting moving"),
    "jax-bptt": ("gradient-trained (BPTT), JAX",
                 "a centred MLP correcting the switched LQR, trained by backpropagation "
                 "through the exact plant (`mt_gym.jax.bptt`, `baselines/jax_bptt.py`), "
                 "exported to numpy (`MLPPolicy`), 10 ms; its seeds train together in one "
                 "`jit`ted run, timed as `jax-ppo`'s"),
    "bc": ("behaviour cloning of J*",
           "an SB3 policy fitted to the optimal-control solutions from training starts of "
           "their own seed (`mt_gym.rl.imitation`, `baselines/imitation.py`; its settings in "
           "`results/imitation/README.md`), centred on the target, exported to numpy "
           "(`MLPPolicy`), 10 ms"),
    "dagger": ("DAgger from J*",
               "`bc` continued by DAgger rounds: the optimum solved from states the student "
               "visited, those labels added and the policy fitted again; its SB3 model beside "
               "the export"),
}
#: The family suffix, the definition's addition and the label's for agents of
#: ``AgonistAntagonistRandomized-v0``.
RANDOMIZED_SUFFIX = ("-rand", ", randomised plant", ", rand.")


def algo_families(algo: str) -> tuple[str, ...]:
    """Every family an agent of ``algo`` can belong to (``ppo``, ``ppo-residual``, ...)."""
    bases = [algo] + [algo + s for s in FAMILY_WRAPPERS.values() if s != "-history"]
    return (*bases, *(b + "-history" for b in bases))


def agent_family(config: Mapping[str, Any]) -> str:
    """The family of an agent from its training record: ``{algo}`` and the suffixes of the
    :data:`FAMILY_WRAPPERS` entries its ``env_wrapper`` lists, in that table's order."""
    entries = ((config.get("hyperparams") or {}).get("env_wrapper")) or []
    entries = entries if isinstance(entries, list) else [entries]
    names = {e if isinstance(e, str) else next(iter(e), "") for e in entries
             if isinstance(e, (str, dict))}
    return str(config["algo"]) + "".join(s for n, s in FAMILY_WRAPPERS.items() if n in names)


def plant_family(config: Mapping[str, Any], randomized: bool) -> str:
    """:func:`agent_family`, with :data:`RANDOMIZED_SUFFIX`'s suffix for an agent trained on
    the randomised plant: its family in the robustness tables (``ppo-rand``)."""
    return agent_family(config) + (RANDOMIZED_SUFFIX[0] if randomized else "")


def agent_label(config: Mapping[str, Any]) -> str:
    """``{family}-{seed}`` (``ppo-1``, ``ppo-residual-11``): an agent's name in the tables."""
    return f"{agent_family(config)}-{config['seed']}"


@runtime_checkable
class AgentFiles(Protocol):
    """What the reports read of an agent folder (:class:`mt_gym.rl.zoo.AgentInfo`).

    Attributes
    ----------
    name : str
        Label in the tables (``ppo-1``); the robustness benchmark relabels agents of the
        randomised plant ``ppo-rand-1``.
    config : mapping or None
        The agent's ``config.yml``: ``algo``, ``seed``, ``hyperparams.env_kwargs`` (the control
        period), the training budget shown in ``agents/README.md``.
    files : mapping
        ``model``, ``vecnormalize``, ``evaluations`` -> paths (they need not exist): the cache
        fingerprint and the learning curves read them.
    """

    name: str
    # read-only members: an agent's own attributes may be a dict (a settable Mapping member
    # would reject a field typed dict)
    @property
    def config(self) -> Mapping[str, Any] | None: ...
    @property
    def files(self) -> Mapping[str, Path]: ...


@runtime_checkable
class ScoredAgent(AgentFiles, Protocol):
    """An agent the benchmark can roll out: :class:`AgentFiles` with SB3's ``predict``."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]: ...


def agent_control_dt(agent: ScoredAgent) -> float:
    """The control period an agent was trained at (its config's ``env_kwargs``, else 10 ms)."""
    cfg = agent.config or {}
    return float(((cfg.get("hyperparams") or {}).get("env_kwargs") or {})
                 .get("control_dt", 0.01))


def agent_folder(agent: AgentFiles) -> Path:
    """The agent's folder (the one holding its model)."""
    return Path(agent.files["model"]).parent
