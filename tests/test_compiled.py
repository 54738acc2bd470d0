"""The compiled kernel against the numpy step (its reference), and the fallback without it."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

from mt_gym.controllers import SwitchedLQR
from mt_gym.envs import AgonistAntagonistEnv, AgonistAntagonistVectorEnv
from mt_gym.envs import compiled as env_compiled
from mt_gym.envs.columns import CompiledTask, NumpyTask
from mt_gym.plant import ExactStep, PlantParams, StackedExactStep, compiled, exact_step
from mt_gym.variants import ParameterRandomization

from .conftest import TYPICAL

needs_kernel = pytest.mark.skipif(compiled._module is None or env_compiled._module is None,
                                  reason="compiled kernel not built")

#: Every variant on (the tracking task's start error, so that the reference fits).
ALL_VARIANTS = dict(reset_error=0.05, reference={"kind": "random"}, randomization=True,
                    disturbance={"kind": "noise", "magnitude": 1.0}, observation_noise=0.01,
                    observation_delay=2)


def _use_numpy(monkeypatch, numpy):
    if numpy:
        monkeypatch.setenv(compiled.ENV_VAR, "numpy")
    else:
        monkeypatch.delenv(compiled.ENV_VAR, raising=False)


def _deviation(a, b):
    """Largest relative difference of two (…, 6) state arrays, entry by entry, relative to
    the larger magnitude (or the typical size of the entry, where both are smaller)."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), TYPICAL)))


@needs_kernel
def test_compiled_column_steps_match_numpy_at_every_step_of_1000(monkeypatch):
    _use_numpy(monkeypatch, False)  # the kernel itself, also when the suite runs with numpy
    # One step from the same states, along a 1000-step trajectory (the trajectories themselves
    # are compared through the envs below): the two evaluations agree to a few ulp.
    rng = np.random.default_rng(3)
    n = 257  # not a multiple of any vector width: the scalar remainder is checked too
    nominal = exact_step(PlantParams(), 0.01)
    plants = [ParameterRandomization().sample(PlantParams(), rng) for _ in range(n)]
    stacked = StackedExactStep([ExactStep(p, 0.01) for p in plants])
    for physics in (nominal, stacked):
        x = np.zeros((6, n))
        x[0] = rng.uniform(-0.1, 0.1, n)
        worst = 0.0
        for _ in range(1000):
            u = rng.uniform(0, 1, (2, n))
            y, yc = physics.advance_columns(x, u), compiled.advance_columns(physics, x, u)
            worst = max(worst, _deviation(y.T, yc.T))
            # a column that leaves the non-terminal region restarts at rest, as an autoreset
            x = y
            far = (np.abs(x[0]) > 0.135) | (np.abs(x[1]) > 5.0) | (np.abs(x[2:4]) > 500.0).any(0)
            x[:, far] = 0.0
            x[0, far] = rng.uniform(-0.1, 0.1, int(far.sum()))
        assert worst < 1e-13, (type(physics).__name__, worst)


@needs_kernel
@pytest.mark.parametrize("components", [0, 1, 3, 7])
def test_compiled_reference_values_follow_numpys_formula(monkeypatch, components):
    # The kernel's one pass against the numpy evaluation of the same signals: numpy's order of
    # operations, and sin and cos of the C library, which numpy's loops also call where they
    # have no AVX-512 versions of their own (then the two agree bit for bit).
    from mt_gym.variants.reference import ReferenceSignal

    rng = np.random.default_rng(components)
    n = 301
    signal = ReferenceSignal(rng.uniform(-0.03, 0.03, n), rng.uniform(0.0, 2.0, n),
                             *rng.uniform(0.0, 1.0, (3, n, components)) * [[[0.02]], [[0.5]],
                                                                           [[6.3]]])
    t = np.concatenate((rng.uniform(0.0, 20.0, n - 1), [signal.step_time[-1]]))  # t = t_s too
    _use_numpy(monkeypatch, False)
    offset, rate = env_compiled.offset_and_rate(signal, t)
    _use_numpy(monkeypatch, True)
    offset_numpy, rate_numpy = env_compiled.offset_and_rate(signal, t)
    np.testing.assert_allclose(offset, offset_numpy, rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(rate, rate_numpy, rtol=1e-15, atol=1e-18)
    angle = (2 * np.pi) * signal.frequencies * t[:, None] + signal.phases
    if np.array_equal(np.sin(angle), [[math.sin(a) for a in row] for row in angle.tolist()]):
        assert np.array_equal(offset, offset_numpy) and np.array_equal(rate, rate_numpy)


#: Episode length of the comparisons [s]. Two evaluations of the exact step that differ by
#: round-off (~1e-15 a step) drift apart at the open loop's unstable rate (+19 1/s) for as long
#: as an episode lasts; 0.2 s bounds that growth to e^3.8 ≈ 46, and 1000 steps then hold about
#: fifty episodes per sub-env, with terminations, truncations and autoresets. The randomised
#: plants' unstable rate reaches about +41 1/s (a light mass, strong muscles): 0.1 s bounds
#: their growth to e^4.1 ≈ 60 (at 0.2 s it is e^8 ≈ 3000, and round-off alone reached 1.01e-12).
_EPISODE = 0.2
_EPISODE_VARIANTS = 0.1


def _run(env_factory, numpy, monkeypatch, steps, actions_of):
    _use_numpy(monkeypatch, numpy)
    env = env_factory()
    obs, info = env.reset(seed=11)
    states, rewards, flags = [info["state"].copy()], [], []
    observed, charges = [obs.copy()], []
    rng = np.random.default_rng(5)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(actions_of(rng, obs))
        states.append(info["state"].copy())
        rewards.append(np.copy(reward))
        flags.append((np.copy(terminated), np.copy(truncated)))
        observed.append(obs.copy())
        charges.append(np.copy(info["cost_termination"]))
    return np.array(states), np.array(rewards), flags, np.array(observed), np.array(charges)


@needs_kernel
@pytest.mark.parametrize("kwargs", [{}, ALL_VARIANTS], ids=["plain", "all-variants"])
def test_compiled_vector_env_matches_numpy_over_1000_steps_with_autoresets(monkeypatch, kwargs):
    n = 16

    def make():
        return AgonistAntagonistVectorEnv(n, horizon=_EPISODE_VARIANTS if kwargs else _EPISODE,
                                          **kwargs)

    def actions(rng, obs):
        return rng.uniform(0, 1, (n, 2)).astype(np.float32)

    runs = [_run(make, numpy, monkeypatch, 1000, actions) for numpy in (False, True)]
    (xc, rc, fc, oc, cc), (xn, rn, fn, on, cn) = runs
    assert all(np.array_equal(a, b) for pc, pn in zip(fc, fn, strict=True)
               for a, b in zip(pc, pn, strict=True))  # the same ends, so the same autoresets
    assert sum(int(t.sum()) for t, _ in fc) > 50  # many autoresets
    assert _deviation(xc, xn) < 1e-12
    np.testing.assert_allclose(rc, rn, rtol=1e-12, atol=1e-14)
    # the termination charges (the kernel's, with the plain task) exactly, and the float32
    # observations, reset ones included, to their rounding of states 1e-12 apart
    assert np.count_nonzero(cc) > 50
    np.testing.assert_array_equal(cc, cn)
    np.testing.assert_allclose(oc, on, rtol=2e-7, atol=1e-12)


@needs_kernel
@pytest.mark.parametrize("kwargs", [{}, ALL_VARIANTS], ids=["plain", "all-variants"])
def test_compiled_single_env_matches_numpy_over_1000_steps(monkeypatch, kwargs):
    def make():
        return AgonistAntagonistEnv(horizon=_EPISODE, **kwargs)

    def actions(rng, obs):
        return rng.uniform(0, 1, 2).astype(np.float32)

    def run(numpy):
        _use_numpy(monkeypatch, numpy)
        env, rng = make(), np.random.default_rng(5)
        states = [env.reset(seed=2)[1]["state"]]
        for _ in range(1000):
            _, _, terminated, _, info = env.step(actions(rng, None))
            states.append(info["state"])
            if terminated or len(states) % 20 == 0:  # the horizon, as TimeLimit would
                states.append(env.reset()[1]["state"])
        return np.array(states)

    compiled_states, numpy_states = run(False), run(True)
    assert compiled_states.shape == numpy_states.shape
    assert _deviation(compiled_states, numpy_states) < 1e-12


def _lqr_closed_loop(numpy, monkeypatch, n=8, steps=600, **kwargs):
    """Sub-env i of the vector env and the single env seeded i under the same LQR, both
    fed actions computed from their own observations, across autoresets."""
    _use_numpy(monkeypatch, numpy)
    lqr = SwitchedLQR()
    venv = AgonistAntagonistVectorEnv(n, horizon=0.5, reset_error=0.12, **kwargs)
    envs = [gym.make("AgonistAntagonist-v0", horizon=0.5, max_episode_steps=50,
                     reset_error=0.12, **kwargs) for _ in range(n)]
    obs, info = venv.reset(seed=0)
    single = [e.reset(seed=i) for i, e in enumerate(envs)]
    single_obs = np.array([o for o, _ in single])
    worst = {"obs": 0, "state": 0.0}
    done = np.zeros(n, dtype=bool)
    for _ in range(steps):
        obs_mismatch = int(np.count_nonzero(obs != single_obs))
        worst["obs"] = max(worst["obs"], obs_mismatch)
        actions = np.array([lqr.predict(o)[0] for o in obs])
        single_actions = np.array([lqr.predict(o)[0] for o in single_obs])
        obs, _, term, trunc, info = venv.step(actions)
        rows = []
        for i, e in enumerate(envs):
            if done[i]:
                rows.append(e.reset()[0])
            else:
                o, _, te, tr, inf = e.step(single_actions[i])
                rows.append(o)
                worst["state"] = max(worst["state"], _deviation(info["state"][i], inf["state"]))
                assert (term[i], trunc[i]) == (te, tr)
        single_obs = np.array(rows)
        done = term | trunc
    return worst


@needs_kernel
@pytest.mark.parametrize("kwargs", [{}, {"observation_noise": 0.01, "randomization": True}],
                         ids=["plain", "variants"])
def test_compiled_vector_env_reproduces_the_single_env_bit_for_bit_under_lqr(monkeypatch, kwargs):
    worst = _lqr_closed_loop(False, monkeypatch, **kwargs)
    assert worst == {"obs": 0, "state": 0.0}


def test_numpy_vector_env_reproduces_the_single_env_bit_for_bit_under_lqr(monkeypatch):
    # the numpy step on arrays and on floats: the kernel's operations in the kernel's order
    worst = _lqr_closed_loop(True, monkeypatch)
    assert worst == {"obs": 0, "state": 0.0}


def test_without_the_kernel_the_envs_fall_back_to_numpy_and_say_so_once(monkeypatch):
    monkeypatch.delenv(compiled.ENV_VAR, raising=False)
    monkeypatch.setattr(compiled, "_module", None)
    monkeypatch.setattr(compiled, "_import_error", ImportError("test: not built"))
    monkeypatch.setattr(compiled, "_warned", False)
    with pytest.warns(RuntimeWarning, match="compiled kernel is not built"):
        venv = AgonistAntagonistVectorEnv(4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per process: no second warning
        env = AgonistAntagonistEnv()
    assert isinstance(venv._columns.stepper, NumpyTask)
    assert isinstance(env._columns.stepper, NumpyTask)
    assert "numpy step" in compiled.status()
    obs, _ = venv.reset(seed=0)
    obs, reward, *_ = venv.step(np.full((4, 2), 0.5, dtype=np.float32))
    assert obs.shape == (4, 6) and np.all(np.isfinite(reward))
    env.reset(seed=0)
    x = env.unwrapped.state
    action = np.array([0.3, 0.0], dtype=np.float32)
    env.step(action)
    np.testing.assert_allclose(env.unwrapped.state, exact_step(PlantParams(), 0.01)(x, action),
                               rtol=1e-14, atol=1e-18)


def test_the_kernel_step_is_the_same_for_float32_and_float64_actions_and_threads(monkeypatch):
    _use_numpy(monkeypatch, False)
    out = []
    for dtype, threads in ((np.float32, 1), (np.float64, 1), (np.float32, 2)):
        venv = AgonistAntagonistVectorEnv(3000, num_threads=threads)
        venv.reset(seed=1)
        a = np.random.default_rng(0).uniform(-0.5, 1.5, (3000, 2)).astype(np.float32)
        obs, reward, term, _, info = venv.step(a.astype(dtype))
        out.append((obs, reward, term, info["state"].copy()))
    for other in out[1:]:
        for a, b in zip(out[0], other, strict=True):
            np.testing.assert_array_equal(a, b)


@needs_kernel
def test_compiled_step_is_exact_where_a_mode_rate_meets_an_activation_rate(monkeypatch):
    # A light, heavily damped mass puts a mode at -59.6 1/s, inside the activation rates'
    # range [20, 66.7] 1/s: at u1 = u* the divided difference is 0/0 and both paths switch to
    # its series form nearby (the kernel redoes those columns; the others keep their bits).
    import dataclasses

    _use_numpy(monkeypatch, False)  # the kernel itself, also when the suite runs with numpy
    plant = dataclasses.replace(PlantParams(), mass=0.35784594803763853, viscosity=100.0)
    step = ExactStep(plant, 0.01)
    assert step._close_pairs
    c1, c2, _ = step.activation_rates
    u_star = (-step.eigenvalues[1] - c1[0]) / c2[0]
    u1 = np.concatenate((np.linspace(0, 1, 101), u_star + np.array([-1e-3, -1e-9, 0, 1e-9])))
    n = u1.size
    x = np.tile(np.array([[0.05], [0.1], [3.0], [1.0], [0.2], [0.4]]), (1, n))
    u = np.vstack((u1, np.full(n, 0.3)))
    numpy_step = step.advance_columns(x, u)
    compiled_step = compiled.advance_columns(step, x, u)
    assert np.all(np.isfinite(compiled_step))
    assert _deviation(numpy_step.T, compiled_step.T) < 1e-13
    # each column alone gives the bits it has in the batch
    for i in (0, 50, n - 2, n - 1):
        alone = compiled.advance_columns(step, x[:, i:i + 1], u[:, i:i + 1])
        np.testing.assert_array_equal(alone[:, 0], compiled_step[:, i])
    # per-column constants (read in blocks of 8 columns, n = 105 ends in a partial one; the
    # redone columns read their own row) give the same bits as the one plant's
    stacked = compiled.advance_columns(StackedExactStep([step] * n), x, u)
    np.testing.assert_array_equal(stacked, compiled_step)


class _StartDraws:
    """The vector env's blocks of start errors (``BlockDraws``), ``block`` numbers each, that
    give each sub-env ``start[i]`` first: the blocks of the sub-envs in ``spent`` start spent
    (so that a restart has its block refilled first), the others unused (and never read)."""

    def __init__(self, start, spent, block=2):
        self.start = np.asarray(start, dtype=float)
        self.buffer = np.full((self.start.size, block), np.nan)
        self.used = np.where(spent, block, 0).astype(np.int64)
        self.refilled = []

    def refill_spent(self, index):
        spent = index[self.used[index] >= self.buffer.shape[1]]
        self.buffer[spent, 0] = self.start[spent]
        self.used[spent] = 0
        self.refilled.extend(spent.tolist())


@needs_kernel
def test_the_task_step_is_exact_and_the_same_alone_where_a_mode_rate_meets_an_activation_rate(
        monkeypatch):
    # The task loop of the vector env (task_block in _kernel_core.h) runs in blocks of 256
    # columns and redoes a block's columns with close rates: over several blocks, the last one
    # partial, with close columns in each and some restarts, every column gives the bits it
    # has alone (the single env) and the exact step of the numpy path.
    import dataclasses

    _use_numpy(monkeypatch, False)
    plant = dataclasses.replace(PlantParams(), mass=0.35784594803763853, viscosity=100.0)
    step = ExactStep(plant, 0.01)
    c1, c2, _ = step.activation_rates
    u_star = (-step.eigenvalues[1] - c1[0]) / c2[0]
    n = 600
    rng = np.random.default_rng(6)
    actions = rng.uniform(-0.2, 1.2, (n, 2))
    close = np.array([3, 255, 256, 300, 511, 599])  # both ends of blocks
    actions[close, 0] = u_star + np.array([0.0, 1e-9, -1e-9, 1e-3, -1e-3, 0.0])
    x = np.tile(np.array([[0.05], [0.1], [3.0], [1.0], [0.2], [0.4]]), (1, n))
    x[0] = rng.uniform(-0.1, 0.1, n)
    restart = np.zeros(n, dtype=bool)
    restart[[0, 257, 598]] = True
    start = rng.uniform(-0.1, 0.1, n)
    config = AgonistAntagonistVectorEnv(1, params=plant).config
    module = env_compiled.kernel()

    def task(columns):
        m = len(columns)
        draws = _StartDraws(start[columns], restart[columns])
        y, steps, obs, costs, *rest = CompiledTask(config, module, m).step(
            x[:, columns].copy(), np.zeros(m, dtype=np.int64),
            np.ascontiguousarray(actions[columns]), restart[columns].copy(), draws, 300)
        return (y, steps, obs.T, np.array(costs), *rest)  # the sub-envs on the last axis

    batch = task(np.arange(n))
    for i in (*close, 0, 1, 257, 598):
        for alone, together in zip(task([i]), batch, strict=True):
            np.testing.assert_array_equal(alone[..., 0], together[..., i])
    y = step.advance_columns(x, np.clip(actions, 0.0, 1.0).T)
    kept = ~restart
    assert _deviation(batch[0][:, kept].T, y[:, kept].T) < 1e-13
    np.testing.assert_array_equal(batch[0][:, restart], np.vstack((start[restart],
                                                                   np.zeros((5, 3)))))
    # a restart's observed error is its reset's, divided in double and then rounded
    scale = AgonistAntagonistVectorEnv(1, params=plant).obs_scale[0]
    np.testing.assert_array_equal(batch[2][0, restart], (start[restart] / scale).astype(np.float32))
    # only the restarts took a start error, one each, their spent blocks refilled first; with
    # blocks of one number, those are spent again after the step, and refilled at once
    for block, refills, used in ((2, 1, restart), (1, 2, np.zeros(n))):
        draws = _StartDraws(start, restart, block)
        CompiledTask(config, module, n).step(x.copy(), np.zeros(n, dtype=np.int64), actions,
                                             restart.copy(), draws, 300)
        assert draws.refilled == np.flatnonzero(restart).tolist() * refills
        np.testing.assert_array_equal(draws.used, used)


@needs_kernel
def test_the_limit_loop_of_bench_env_does_the_vector_envs_work(monkeypatch):
    # reference_loop (the "fused C loop (limit)" of mt-gym bench-env, mt_gym._speed_loop) runs
    # the env's task loop back to back in C: its steps give the bits of CompiledTask.step called
    # step by step with the same actions and blocks of start errors, autoresets and termination
    # charges included.
    speed_loop = pytest.importorskip("mt_gym._speed_loop")
    _use_numpy(monkeypatch, False)
    n, count, block = 300, 40, 64
    venv = AgonistAntagonistVectorEnv(n)
    module = env_compiled.kernel()
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.2, 1.2, (16, n, 2)).astype(np.float32)
    draws = rng.uniform(-0.1, 0.1, (n, block))
    x0 = np.zeros((6, n))
    x0[0] = rng.uniform(-0.1, 0.1, n)

    x, y, restart = x0.copy(), np.zeros((6, n)), np.zeros(n, dtype=bool)
    used, steps = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    obs = np.empty((6, n), dtype=np.float32)
    costs, reward, charge = np.empty((3, n)), np.empty(n), np.empty(n)
    terminated, truncated = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    fused = CompiledTask(venv.config, module, n)
    speed_loop.reference_loop(fused.constants, x, y, actions, restart, draws, block, used, steps,
                              venv.max_episode_steps, obs, costs, reward, charge, terminated,
                              truncated, n, count)

    blocks = _StartDraws(np.zeros(n), np.zeros(n, dtype=bool), block)
    blocks.buffer[:] = draws
    state, done, counts = x0.copy(), np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    ended = 0
    for k in range(count):
        state, counts, o, c, r, q, te, tr, done = fused.step(
            state, counts, actions[k % 16], done, blocks, venv.max_episode_steps)
        o, c = o.T, np.array(c)
        ended += int(te.sum())
    assert ended > 100 and blocks.refilled == []  # many autoresets, none past a block
    last = x if count % 2 == 0 else y  # the loop swaps its two state arrays every step
    for ours, theirs in ((last, state), (obs, o), (costs, c), (reward, r), (charge, q),
                         (terminated, te), (truncated, tr), (restart, done), (steps, counts),
                         (used, blocks.used)):
        np.testing.assert_array_equal(ours, theirs)
