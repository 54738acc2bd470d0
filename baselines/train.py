"""Train PPO or SAC on ``AgonistAntagonist-v0`` and export the agent in the zoo layout.

A thin CleanRL-style script over :mod:`mt_gym.rl.training` (the same code as ``mt-gym train``):
the typed :class:`Args` below are the command-line flags; the pipeline, step by step::

    hyperparameters  agents/hyperparams/{algo}.yml, section AgonistAntagonist-v0 (yaml.safe_load)
    env stack        gym.make(env_id, **env_kwargs) -> the env_wrapper list (nothing implicit)
                     -> Monitor, n_envs copies in a DummyVecEnv (seeds seed + i), VecNormalize
    seeds            random, numpy, torch (SB3 set_random_seed), the algorithm, the envs
    logging          TensorBoard under runs/{env}__{algo}__{seed}__{time}/tb, a progress bar
    validation       every --eval-freq steps on the fixed validation set (benchmark cost J,
                     success), evaluations.npz, best_model.zip
    checkpoints      every --checkpoint-freq steps; --resume RUN_DIR (or latest) continues
    export           the best policy on validation -> agents/{algo}/{env}_{seed}/

Examples::

    python baselines/train.py --algo ppo --seed 1
    python baselines/train.py --algo sac --seed 2 --n-timesteps 100000
    python baselines/train.py --algo sac --seed 2 --resume latest
"""

from __future__ import annotations

import sys

from mt_gym.cli.train import main
from mt_gym.rl.training import TrainConfig as Args

__all__ = ["Args", "main"]

if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
