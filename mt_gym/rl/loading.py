"""Trained agents behind ``predict()``: load one from its zoo-layout folder
(:mod:`mt_gym.rl.zoo`) and evaluate it on the plain env like any analytic controller. A
:class:`TrainedAgent` is what the benchmark's agent hook takes
(:class:`mt_gym.benchmark.learned.ScoredAgent`).

Loading executes nothing from the agent's files: the model is read with
:func:`mt_gym.rl.safe_load.load_model` (no unpickling), the normalisation statistics from
``vecnormalize.npz`` (plain arrays) and the record with ``yaml.safe_load``. A folder that has
only the pickled ``vecnormalize.pkl`` (rl-baselines3-zoo's, which can run code when read) loads
from the shipped ``agents/`` only, or with ``trust_pickles=True`` (``--trust-pickles``); convert
such a folder once with ``python baselines/zoo_export.py FOLDER`` instead.

:func:`agent_env` builds the env an agent was trained on for plain SB3::

    env = agent_env("agents/ppo/AgonistAntagonist-v0_1")
    model = PPO.load("agents/ppo/AgonistAntagonist-v0_1/AgonistAntagonist-v0.zip")
    mean, std = evaluate_policy(model, env, n_eval_episodes=10)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..benchmark.learned import agent_label, algo_families, require_agents_dir
from ..ids import ENV_ID
from .zoo import ALGOS, agent_files, find_agent_dirs, read_record, resolve_agents_dir, shipped_agents_dir

if TYPE_CHECKING:
    from ..benchmark.robustness import RobustnessConfig

__all__ = ["TrainedAgent", "load_agent", "load_agents", "agent_env", "robustness_agents"]


def _wrappers_of(hyperparams: dict[str, Any] | None) -> tuple[tuple[str, ...], dict[str, Any]]:
    """The wrapper names of a hyperparameter section's ``env_wrapper`` (validated) and the
    arguments of its action wrapper."""
    from .hyperparams import _wrappers
    from .wrappers import action_kwargs

    wrappers = _wrappers((hyperparams or {}).get("env_wrapper"))
    return tuple(name for name, _ in wrappers), action_kwargs(wrappers)


@dataclass
class TrainedAgent:
    """An SB3 model with its observation normalisation and action rescaling, acting on the
    plain env (observations as the env gives them, actions in ``[0, 1]²``).

    Attributes
    ----------
    model : stable_baselines3 BaseAlgorithm
    obs_mean, obs_var : ndarray or None
        ``VecNormalize`` running statistics, or ``None`` without normalisation.
    clip_obs, epsilon : float
        ``VecNormalize`` settings.
    name : str
        Label used by the benchmark (``ppo-1``).
    config : dict
        The agent's training record (``mt_gym.yml``; ``None`` for a live model).
    env_wrapper : tuple of str
        The ``env_wrapper`` names it was trained with; their action wrapper
        (:func:`mt_gym.rl.wrappers.action_map`) maps the policy's actions (and, for
        :class:`~mt_gym.rl.wrappers.ResidualLQR`, the observations) to excitations.
    action_kwargs : dict
        That action wrapper's arguments in ``env_wrapper`` (as
        :func:`mt_gym.rl.wrappers.action_kwargs` reads them).
    remembers : bool
        Set from ``env_wrapper``: the policy observes the excitations it applied over the last
        step (:class:`~mt_gym.rl.wrappers.LastExcitation`), which :meth:`predict` keeps per row.
    """

    model: Any
    obs_mean: NDArray[np.float64] | None = None
    obs_var: NDArray[np.float64] | None = None
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    name: str = "agent"
    config: dict[str, Any] | None = None
    env_wrapper: tuple[str, ...] = ()
    action_kwargs: dict[str, Any] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    """the files of its folder (:func:`mt_gym.rl.zoo.agent_files`; empty for a live model)"""

    @classmethod
    def from_training(cls, model: Any, vec_normalize: Any | None, name: str = "agent",
                      env_wrapper: tuple[str, ...] = (),
                      action_kwargs: dict[str, Any] | None = None) -> TrainedAgent:
        """Wrap a live model, (a snapshot of) its ``VecNormalize`` statistics, and the
        ``env_wrapper`` names of its training env with its action wrapper's arguments."""
        names, kwargs = tuple(env_wrapper), dict(action_kwargs or {})
        if vec_normalize is None or not getattr(vec_normalize, "norm_obs", False):
            return cls(model, name=name, env_wrapper=names, action_kwargs=kwargs)
        rms = vec_normalize.obs_rms
        return cls(model, np.array(rms.mean, dtype=np.float64), np.array(rms.var, np.float64),
                   float(vec_normalize.clip_obs), float(vec_normalize.epsilon), name,
                   env_wrapper=names, action_kwargs=kwargs)

    def __post_init__(self) -> None:
        from .wrappers import action_map

        self._action_map = action_map(self.env_wrapper, self.action_kwargs)
        # LastExcitation in training: the policy also observes the excitations it applied
        # over the last step, which the agent keeps (zeros at an episode start)
        self.remembers = "mt_gym.rl.wrappers.LastExcitation" in self.env_wrapper
        self._last: NDArray[np.float32] | None = None

    @property
    def signed(self) -> bool:
        """Whether the policy acts through :class:`mt_gym.rl.wrappers.SignedExcitation`."""
        return "mt_gym.rl.wrappers.SignedExcitation" in self.env_wrapper

    def normalize(self, observation: ArrayLike) -> NDArray[np.float32]:
        """The observation as the policy saw it in training."""
        obs = np.asarray(observation, dtype=np.float64)
        if self.obs_mean is not None and self.obs_var is not None:  # set together
            obs = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                          -self.clip_obs, self.clip_obs)
        return obs.astype(np.float32)

    @property
    def observation_size(self) -> int:
        """Entries of the env observations the policy was trained on: 6, or 8 for an agent of
        the tracking task (the reference's ``(r, ṙ)`` appended); without the two last
        excitations of :class:`~mt_gym.rl.wrappers.LastExcitation`, which the agent adds."""
        return int(self.model.observation_space.shape[-1]) - (2 if self.remembers else 0)

    def fit_observation(self, observation: ArrayLike) -> NDArray[np.float64]:
        """An env observation as the policy takes it: an agent of the tracking task given a
        6-entry observation (a task without reference) gets ``r = ṙ = 0`` appended, which is
        exactly that task (a target at rest)."""
        obs = np.asarray(observation, dtype=np.float64)
        if self.observation_size == 8 and obs.shape[-1] == 6:
            obs = np.concatenate((obs, np.zeros(obs.shape[:-1] + (2,))), axis=-1)
        return obs

    def predict(self, observation: ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """Excitations in ``[0, 1]²`` for env observations (one or a batch), SB3's signature;
        observations are fitted to the policy first (:meth:`fit_observation`)."""
        obs = self.fit_observation(observation)
        if self.remembers:
            obs = np.concatenate((obs, self._last_excitations(obs, episode_start)), axis=-1)
        action, _ = self.model.predict(self.normalize(obs), deterministic=deterministic)
        u = np.asarray(self._action_map(action, obs), dtype=np.float32)
        if self.remembers:
            self._last = np.clip(u, 0.0, 1.0).reshape(-1, 2)
        return u, None

    def _last_excitations(self, obs: NDArray[np.float64], episode_start: Any
                          ) -> NDArray[np.float64]:
        """The excitations of the previous call, shaped as ``obs``'s batch; zeros for a new
        batch size and for the rows whose ``episode_start`` is true."""
        rows = int(np.prod(obs.shape[:-1], dtype=int))
        if self._last is None or len(self._last) != rows:
            self._last = np.zeros((rows, 2), np.float32)
        if episode_start is not None:
            start = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (rows,))
            self._last[start] = 0.0
        return self._last.astype(np.float64).reshape(obs.shape[:-1] + (2,))

    def signed_excitation_gradient(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``∂w/∂obs`` of the signed excitation ``w = u1 - u2`` that :meth:`predict` applies
        to one env observation, by torch autograd through the same maps: the normalisation
        (:meth:`normalize`, with its clip), the deterministic policy (PPO's Gaussian mean,
        SAC's ``tanh``-squashed mean) and the action clip to ``[-1, 1]``.

        Raises
        ------
        ValueError
            For an agent without the signed action (:attr:`signed` false).
        """
        import torch

        if not self.signed:
            raise ValueError(f"{self.name}: signed_excitation_gradient needs a signed agent "
                             "(one action w, mt_gym.rl.wrappers.SignedExcitation)")
        policy = self.model.policy
        policy.set_training_mode(False)
        obs = torch.tensor(np.asarray(observation, dtype=np.float32).reshape(1, -1),
                           requires_grad=True)
        x = obs
        if self.obs_mean is not None and self.obs_var is not None:  # set together
            mean = torch.as_tensor(self.obs_mean, dtype=torch.float32)
            std = torch.sqrt(torch.as_tensor(self.obs_var + self.epsilon, dtype=torch.float32))
            x = torch.clamp((x - mean) / std, -self.clip_obs, self.clip_obs)
        w = torch.clamp(policy._predict(x, deterministic=True)[..., 0], -1.0, 1.0)
        (grad,) = torch.autograd.grad(w.sum(), obs)
        return grad.detach().numpy()[0].astype(np.float64)


def _is_shipped(folder: Path) -> bool:
    try:
        folder.resolve().relative_to(shipped_agents_dir().resolve())
    except ValueError:
        return False
    return True


def load_agent(folder: str | Path, env_id: str = ENV_ID, name: str | None = None,
               trust_pickles: bool = False) -> TrainedAgent:
    """Load the agent stored in ``folder`` (zoo layout, :mod:`mt_gym.rl.zoo`), on the CPU,
    without executing code from its files (module docstring).

    Parameters
    ----------
    folder : str or Path
        ``agents/{algo}/{env_id}_{seed}``.
    env_id : str
    name : str, optional
        Label; defaults to ``{family}-{seed}`` from the record
        (:func:`mt_gym.benchmark.learned.agent_label`: ``ppo-1``, ``ppo-residual-11``).
    trust_pickles : bool
        Allow unpickling: ``vecnormalize.pkl`` when the folder has no ``vecnormalize.npz``,
        and SB3's own loader when the zip holds an entry :func:`~mt_gym.rl.safe_load.load_model`
        cannot rebuild. Pickles can run any code; the shipped ``agents/`` are trusted anyway.

    Raises
    ------
    ValueError
        If the folder lacks the model or its record, or the record names an unknown algorithm.
    mt_gym.rl.safe_load.UnsafeAgentError
        If loading would need unpickling and ``trust_pickles`` is off (the message says how to
        convert the folder or opt in).
    """
    from .safe_load import UnsafeAgentError, load_model, load_normalization

    folder = Path(folder)
    files = agent_files(folder, env_id)
    if not files["model"].is_file():
        raise ValueError(f"agent folder {folder}: missing model file {files['model']}")
    config = read_record(folder, env_id)
    algo = str(config.get("algo", "")).lower()
    if algo not in ALGOS:
        raise ValueError(f"agent folder {folder}: record algo {algo!r} is not one of {ALGOS}")
    trusted = trust_pickles or _is_shipped(folder)
    advice = (f"convert it once with `python baselines/zoo_export.py {folder}` if you trust "
              f"it, or pass trust_pickles=True (--trust-pickles)")
    try:
        model = load_model(files["model"], algo)
    except UnsafeAgentError as exc:
        if not trust_pickles:
            raise UnsafeAgentError(f"agent folder {folder}: {exc}; loading it would unpickle "
                                   f"code from the zip: pass trust_pickles=True "
                                   f"(--trust-pickles) if you trust it") from None
        from stable_baselines3 import PPO, SAC

        classes: dict[str, type[PPO] | type[SAC]] = {"ppo": PPO, "sac": SAC}
        model = classes[algo].load(files["model"], device="cpu")
    stats = None
    if files["vecnormalize_npz"].is_file():
        stats = load_normalization(files["vecnormalize_npz"])
    elif files["vecnormalize"].is_file():
        if not trusted:
            raise UnsafeAgentError(
                f"agent folder {folder}: its normalisation is only in {files['vecnormalize'].name}"
                f", a pickle, which can run code when read; {advice}")
        import pickle

        with open(files["vecnormalize"], "rb") as f:
            vn = pickle.load(f)  # noqa: S301 - trusted: shipped or opted in
        stats = {"obs_mean": vn.obs_rms.mean, "obs_var": vn.obs_rms.var,
                 "clip_obs": vn.clip_obs, "epsilon": vn.epsilon} if vn.norm_obs else None
    label = name if name is not None else agent_label({**config, "algo": algo,
                                                       "seed": config.get("seed", "?")})
    names, kwargs = _wrappers_of(config.get("hyperparams"))
    if stats is None:
        agent = TrainedAgent(model, name=label, env_wrapper=names, action_kwargs=kwargs)
    else:
        agent = TrainedAgent(model, np.array(stats["obs_mean"], np.float64),
                             np.array(stats["obs_var"], np.float64), float(stats["clip_obs"]),
                             float(stats["epsilon"]), label, env_wrapper=names,
                             action_kwargs=kwargs)
    agent.config = config
    agent.files = files
    return agent


def agent_env(folder: str | Path, cases: ArrayLike | None = None, env_id: str | None = None,
              score: bool = False) -> Any:
    """The env an agent was trained on, for plain SB3: ``gym.make`` of its env id with its
    ``env_kwargs`` and ``env_wrapper`` list, in a ``DummyVecEnv``, under ``VecNormalize``
    with the agent's statistics (from ``vecnormalize.npz``; ``training=False``,
    ``norm_reward=False``) when it was trained with normalisation.

    With ``score=True`` (implied by ``cases``) the reward is the benchmark's instead: the
    training task's wrappers (starts, reward shaping) are left out, the policy's own
    (:data:`~mt_gym.rl.wrappers.POLICY_WRAPPERS`: its action map, its last excitations) kept,
    and :class:`mt_gym.cost.BenchmarkCost` scores each
    step, so an episode's return is ``-J`` (:class:`mt_gym.benchmark.cost_reward.CostReward`),
    on the plain env of :func:`mt_gym.rl.env_factory.make_eval_env`: the benchmark's task for
    an agent of the regulation task; an agent trained with a reference keeps it there (its
    validation task), where the benchmark gives it ``r = ṙ = 0``.

    Parameters
    ----------
    folder : str or Path
        The agent folder, ``agents/{algo}/{env_id}_{seed}``.
    cases : array_like, optional
        Initial states ``(n, 6)``: reset ``i`` starts from ``cases[i % n]`` (the benchmark's
        cases, :func:`mt_gym.benchmark.cases.first_cases`).
    env_id : str, optional
        The env id of the folder's files; defaults to the folder name's (``{env_id}_{seed}``).
    score : bool
        Benchmark reward (see above).

    Examples
    --------
    >>> from stable_baselines3 import PPO                                    # doctest: +SKIP
    >>> from stable_baselines3.common.evaluation import evaluate_policy      # doctest: +SKIP
    >>> folder = "agents/ppo/AgonistAntagonist-v0_1"                         # doctest: +SKIP
    >>> model = PPO.load(f"{folder}/AgonistAntagonist-v0.zip")               # doctest: +SKIP
    >>> evaluate_policy(model, agent_env(folder), n_eval_episodes=5)         # doctest: +SKIP
    """
    import gymnasium as gym
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

    import mt_gym  # noqa: F401  (registers the ids)

    from .env_factory import make_eval_env
    from .hyperparams import make_env_kwargs
    from .safe_load import load_normalization
    from .wrappers import POLICY_WRAPPERS, WRAPPERS

    folder = Path(folder)
    env_id = env_id or folder.name.rsplit("_", 1)[0]
    files = agent_files(folder, env_id)
    record = read_record(folder, env_id)
    hp = record.get("hyperparams") or {}
    from .hyperparams import _wrappers

    wrappers = _wrappers(hp.get("env_wrapper"))
    score = score or cases is not None
    states = None if cases is None else np.atleast_2d(np.asarray(cases, dtype=np.float64))

    def thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        if score:
            from ..benchmark.cost_reward import CostReward

            env: gym.Env = CostReward(make_eval_env(hp.get("env_kwargs"), env_id), states)
            chosen = [(n, k) for n, k in wrappers if n in POLICY_WRAPPERS]
        else:
            env = gym.make(env_id, **make_env_kwargs(hp.get("env_kwargs") or {}))
            chosen = wrappers
        for wrapper, kwargs in chosen:
            env = WRAPPERS[wrapper](env, **kwargs)
        # Monitor rounds episode returns to 1e-6, too coarse for J (~1e-2): not when scoring
        return env if score else Monitor(env)

    venv: VecEnv = DummyVecEnv([thunk])
    if files["vecnormalize_npz"].is_file():
        stats = load_normalization(files["vecnormalize_npz"])
        if stats is not None:
            venv = VecNormalize(venv, training=False, norm_obs=True, norm_reward=False,
                                clip_obs=float(stats["clip_obs"]), epsilon=float(stats["epsilon"]))
            rms = venv.obs_rms
            assert isinstance(rms, RunningMeanStd)  # a Box observation: one set of statistics
            rms.mean, rms.var = stats["obs_mean"], stats["obs_var"]
            rms.count = float(stats["obs_count"])
    elif files["vecnormalize"].is_file():
        raise ValueError(f"agent folder {folder}: no vecnormalize.npz; convert it with "
                         f"python baselines/zoo_export.py {folder}")
    return venv


def load_agents(root: str | Path, algos: tuple[str, ...] = ALGOS, env_id: str = ENV_ID,
                threads: int | None = None, select: Callable[[str, str], bool] | None = None,
                skip_broken: bool = False, trust_pickles: bool = False) -> list[TrainedAgent]:
    """Every agent of ``algos`` for ``env_id`` found under ``root`` (zoo layout), by algorithm
    then seed: the benchmark's agent hook. ``root`` '' gives none; ``'shipped'`` (the configs'
    default, :data:`~mt_gym.benchmark.learned.SHIPPED_AGENTS`) the agents installed with mt_gym.

    Parameters
    ----------
    threads : int, optional
        torch's CPU threads, set once some agent is found.
    select : callable, optional
        ``select(algo, seed)`` (the seed as in the folder name): load only those.
    skip_broken : bool
        Warn about and skip a folder that fails to load (e.g. an agent still exporting); a
        folder refused as unsafe is never skipped silently.
    trust_pickles : bool
        As :func:`load_agent`.

    Raises
    ------
    ValueError
        If ``root`` is not a folder.
    """
    from .safe_load import UnsafeAgentError

    # as the commands resolve it: a config's default must not find nothing from Python
    root = resolve_agents_dir(str(root)) if root else ""
    require_agents_dir(root)
    folders = find_agent_dirs(root, algos, env_id) if root else []
    if select is not None:
        folders = [f for f in folders if select(f.parent.name, f.name.rsplit("_", 1)[1])]
    if folders and threads is not None:
        import torch

        torch.set_num_threads(threads)
    agents = []
    for folder in folders:
        try:
            agents.append(load_agent(folder, env_id, trust_pickles=trust_pickles))
        except (ValueError, OSError, KeyError) as exc:
            if not skip_broken or isinstance(exc, UnsafeAgentError):
                raise
            warnings.warn(f"skipping agent {folder}: {exc!r}", stacklevel=2)
    return agents


def robustness_agents(config: RobustnessConfig) -> dict[str, list[TrainedAgent]]:
    """The agents ``config`` selects for the robustness benchmark, per env id: those of the
    nominal plant and, with ``config.randomized``, those of the randomised one."""
    from ..ids import RANDOMIZED_ENV_ID

    env_ids = [ENV_ID] + ([RANDOMIZED_ENV_ID] if config.randomized else [])
    out = {}
    for env_id in env_ids:
        suffix = "-rand" if env_id == RANDOMIZED_ENV_ID else ""

        # the folder names the algorithm, the record the family (ppo, ppo-residual, ...):
        # load either, the specs are selected again by family once the record is read
        def select(algo: str, seed: str, s: str = suffix) -> bool:
            return any(config.selects(f"{fam}{s}-{seed}", fam + s) for fam in algo_families(algo))

        out[env_id] = load_agents(
            config.agents_dir, config.algos, env_id, threads=config.threads, skip_broken=True,
            trust_pickles=config.trust_pickles, select=select)
    return out
