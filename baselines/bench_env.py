"""Speed benchmark of AgonistAntagonist-v0 against Gymnasium's Pendulum, CartPole and
CartPoleVectorEnv, and PPO training through the native vector env against DummyVecEnv.

    python baselines/bench_env.py --out-dir results/speed --overwrite   # as `mt-gym bench-env`;
                                          # the site's Speed page includes results/speed/speed.md
"""

from mt_gym.cli.bench_env import main

if __name__ == "__main__":
    raise SystemExit(main())
