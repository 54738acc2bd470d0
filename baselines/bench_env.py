"""Speed benchmark of AgonistAntagonist-v0 against Gymnasium's Pendulum, CartPole and
CartPoleVectorEnv, and PPO training through the native vector env against DummyVecEnv.

    python baselines/bench_env.py --update-readme README.md      # same as `mt-gym bench-env`
"""

from mt_gym.cli.bench_env import main

if __name__ == "__main__":
    raise SystemExit(main())
