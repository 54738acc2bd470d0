#!/usr/bin/env bash
# mt_gym.jax against gymnax 1.0.1 itself (`make test` runs this after check_wheel.sh):
# gymnax pins gymnasium<1.4 and mt_gym is on gymnasium 1.4, so gymnax gets a venv of its own
# (gymnax==1.0.1 with the gymnasium it pins and the rest of gymnax-constraints.txt, the jax
# pins of constraints-ci.txt), with this checkout on PYTHONPATH (mt_gym.jax needs numpy, scipy
# and gymnasium >= 1.0, which gymnax's dependencies bring: nothing of mt_gym is installed
# there), where check_gymnax.py runs gymnax's base class and wrappers on the env.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
PYTHON="${PYTHON:-python3}"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

grep -E '^(jax|jaxlib|ml_dtypes|opt_einsum)==' "$ROOT/constraints-ci.txt" > "$WORK/jax-pins.txt"
echo "check_gymnax: venv with gymnax==1.0.1 and $(tr '\n' ' ' < "$WORK/jax-pins.txt")"
"$PYTHON" -m venv "$WORK/gymnax"
"$WORK/gymnax/bin/python" -m pip install --quiet -c "$WORK/jax-pins.txt" \
    -c "$ROOT/tests/packaging/gymnax-constraints.txt" "gymnax==1.0.1" jax six
mkdir "$WORK/elsewhere"
cd "$WORK/elsewhere"
PYTHONPATH="$ROOT" MT_GYM_KERNEL=numpy "$WORK/gymnax/bin/python" "$ROOT/tests/packaging/check_gymnax.py"
