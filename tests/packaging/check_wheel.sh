#!/usr/bin/env bash
# The wheel on its own, as a user gets it (`make test` runs this after pytest):
#  1. build it; install it into a clean venv with the core dependencies only; from a folder
#     outside the repository, make and step every registered id (gym.make and gym.make_vec)
#     and run `mt-gym --version`;
#  2. install it with [rl] (torch pinned by constraints-ci.txt) into a second clean venv and
#     run a tiny `mt-gym train` there, on the packaged hyperparameter file.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
PYTHON="${PYTHON:-python3}"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

"$PYTHON" -m pip wheel --quiet --no-deps "$ROOT" -w "$WORK/dist"
WHEEL="$(ls "$WORK"/dist/mt_gym-*.whl)"
mkdir "$WORK/elsewhere"
cd "$WORK/elsewhere"   # nothing of the repository is importable or readable from here

echo "check_wheel: core venv"
"$PYTHON" -m venv "$WORK/core"
"$WORK/core/bin/python" -m pip install --quiet "$WHEEL"
"$WORK/core/bin/mt-gym" --version
"$WORK/core/bin/python" - <<'PY'
import gymnasium as gym
import numpy as np

import mt_gym

assert "site-packages" in mt_gym.__file__, mt_gym.__file__
for env_id in mt_gym.ENV_IDS:
    env = gym.make(env_id)
    env.reset(seed=0)
    for _ in range(5):
        *_, info = env.step(env.action_space.sample())
    venv = gym.make_vec(env_id, num_envs=2)
    venv.reset(seed=0)
    obs, reward, *_ = venv.step(venv.action_space.sample())
    assert np.isfinite(obs).all() and np.isfinite(reward).all(), env_id
    env.close()
    venv.close()
    print(f"  {env_id}: make and make_vec step")
PY

echo "check_wheel: rl venv"
"$PYTHON" -m venv "$WORK/rl"
"$WORK/rl/bin/python" -m pip install --quiet -c "$ROOT/constraints-ci.txt" "$WHEEL[rl]"
"$WORK/rl/bin/mt-gym" train --algo sac --n-timesteps 200 --eval-freq 0 --checkpoint-freq 0 \
    --n-validation 1 --no-progress --no-tensorboard --runs-dir runs --out-dir exported
test -f exported/sac/AgonistAntagonist-v0_1/AgonistAntagonist-v0/config.yml
test -f exported/sac/AgonistAntagonist-v0_1/AgonistAntagonist-v0/vecnormalize.npz
"$WORK/rl/bin/python" -c "
from mt_gym.rl.loading import load_agent
from mt_gym.rl.zoo import shipped_agents_dir
assert 'site-packages' in str(shipped_agents_dir())
load_agent(shipped_agents_dir() / 'ppo' / 'AgonistAntagonist-v0_1')
load_agent('exported/sac/AgonistAntagonist-v0_1')
print('  packaged and newly trained agents load')"
echo "check_wheel: ok"
