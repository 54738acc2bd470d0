"""Reinforcement-learning baselines (extra ``rl``): training, the shipped agents and their
folders. Scoring and reporting live in :mod:`mt_gym.benchmark`, which takes the agents through
its hook (:func:`mt_gym.rl.loading.load_agents`).

``import mt_gym`` never imports this package, and only the modules that need them import
torch and stable-baselines3 (``agent`` when loading, ``training``, ``callbacks``,
``env_factory`` and ``sb3_vec_env``), so the zoo layout and the hyperparameter reader stay
light.

Modules
-------
zoo          the folder layout of runs and agents (rl-baselines3-zoo's), once
hyperparams  rl-baselines3-zoo ``hyperparams/{algo}.yml`` files, read with ``yaml.safe_load``
wrappers     the training-only wrappers (action rescaling to [-1, 1], precision shaping)
vec_wrappers vector versions of the training wrappers, for the native vector env
sb3_vec_env  the native vector env behind SB3's ``VecEnv`` interface
env_factory  the env factory of the training pipeline (wrapper stack, vector env, VecNormalize)
agent        :func:`load_agent`: a shipped agent as an object with ``predict()`` (nothing
             unpickled); :func:`agent_env`: its training env, for plain SB3
zoo_format   rl-baselines3-zoo's YAML and Python-string formats, read without running code
safe_load    SB3 model zips and normalisation statistics without unpickling
callbacks    validation on the fixed validation set, checkpoints for ``--resume``
training     :func:`mt_gym.rl.training.train` (``mt-gym train``)
"""

__all__: list[str] = []
