"""The training stack on the native vector env reproduces the DummyVecEnv stack."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from mt_gym.rl.env_factory import NATIVE_MIN_ENVS, make_training_vec_env, native_supported  # noqa: E402
from mt_gym.rl.hyperparams import load_hyperparams  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = "AgonistAntagonist-v0"


def _both_stacks(env_kwargs, env_wrapper, seed=5):
    """The native and the DummyVecEnv training stacks of a 4-env PPO section with these env
    kwargs and wrappers, seeded alike."""
    from mt_gym.rl.hyperparams import parse_hyperparams

    section = {"n_envs": 4, "n_timesteps": 1000, "policy": "MlpPolicy",
               "env_kwargs": env_kwargs, "env_wrapper": env_wrapper}
    hp = parse_hyperparams({ENV: section}, ENV, "ppo")
    return (make_training_vec_env(hp, seed=seed, native=True),
            make_training_vec_env(hp, seed=seed, native=False))


def _step_alike(ours, ref, actions):
    """Step both stacks with ``actions``; their dones agree exactly and their observations to
    float32 round-off. Returns ours' observations and dones, and both infos."""
    o1, _, d1, i1 = ours.step(actions)
    o2, _, d2, i2 = ref.step(actions)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-9)
    return o1, d1, (i1, i2)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_native_stack_equals_dummy_stack_with_the_shipped_wrappers(algo):
    hp = load_hyperparams(ROOT / "agents" / "hyperparams" / f"{algo}.yml", ENV, algo)
    assert native_supported(hp) and hp.env_wrapper  # the shipped files use both wrappers
    hp = dataclasses.replace(hp, n_envs=5, normalize=None,
                             env_kwargs={**hp.env_kwargs, "horizon": 0.3})
    ours = make_training_vec_env(hp, seed=3, native=True)
    ref = make_training_vec_env(hp, seed=3, native=False)
    assert type(ours).__name__ == "VecMonitor" and type(ref).__name__ == "DummyVecEnv"
    assert ours.action_space == ref.action_space
    np.testing.assert_allclose(ours.reset(), ref.reset(), rtol=1e-6)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        actions = rng.uniform(-1, 1, (5,) + ref.action_space.shape).astype(np.float32)
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = ref.step(actions)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(r1, r2, rtol=1e-5, atol=1e-7)
        for a, b in zip(i1, i2, strict=True):
            assert a["reward_shaping"] == pytest.approx(b["reward_shaping"], rel=1e-9, abs=1e-12)
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "episode" in b:  # Monitor and VecMonitor report the same episode returns
                assert a["episode"]["r"] == pytest.approx(b["episode"]["r"], rel=1e-5)
                assert a["episode"]["l"] == b["episode"]["l"]
        ends += int(d1.sum())
    assert ends >= 10


def test_default_stack_is_native_only_where_it_is_faster():
    hp = load_hyperparams(ROOT / "agents" / "hyperparams" / "ppo.yml", ENV, "ppo")
    many = make_training_vec_env(dataclasses.replace(hp, n_envs=NATIVE_MIN_ENVS), seed=0)
    few = make_training_vec_env(dataclasses.replace(hp, n_envs=1), seed=0)
    assert type(many.venv).__name__ == "VecMonitor"  # under VecNormalize
    assert type(few.venv).__name__ == "DummyVecEnv"


def test_moving_starts_are_drawn_alike_on_both_stacks_and_within_their_ranges():
    """``MovingStarts`` over the residual stack: the native stack starts the same episodes from
    the same moving states as DummyVecEnv over single envs (across autoresets), about the
    stated share of them, inside the stated ranges."""
    ours, ref = _both_stacks({"horizon": 0.2},
                             [{"mt_gym.rl.wrappers.MovingStarts": {"fraction": 0.5}},
                              "mt_gym.rl.wrappers.ResidualLQR"])
    starts = [ours.reset()]
    np.testing.assert_allclose(starts[0], ref.reset(), rtol=1e-6)
    rng = np.random.default_rng(2)
    for _ in range(400):
        o1, d1, _ = _step_alike(ours, ref, rng.uniform(-1, 1, (4, 1)).astype(np.float32))
        starts.append(o1[d1])
    starts = np.concatenate(starts)
    moving = starts[np.abs(starts[:, 1]) > 0]  # a rest start has x2 = 0
    assert len(starts) >= 60 and 0.3 < len(moving) / len(starts) < 0.7
    from mt_gym.plant import PlantParams
    from mt_gym.task import observation_scale

    x = moving * observation_scale(PlantParams())
    assert np.all(np.abs(x[:, 0]) <= 0.12) and np.all(np.abs(x[:, 1]) <= 0.3)
    assert np.all((x[:, 4:] >= 0) & (x[:, 4:] <= 0.3))


def test_moving_starts_arguments_are_checked():
    import gymnasium as gym

    from mt_gym.rl.wrappers import MovingStarts

    for kwargs, field in (({"fraction": 1.5}, "fraction"), ({"speed": 0.0}, "speed")):
        with pytest.raises(ValueError, match=field):
            MovingStarts(gym.make(ENV), **kwargs)


def test_last_excitation_is_alike_on_both_stacks_and_is_the_applied_excitation():
    """``LastExcitation`` under a random per-episode delay: the native stack's observations,
    terminal observations included, equal DummyVecEnv's over single envs across autoresets;
    the two appended entries are the excitations the env applied (zeros after a reset)."""
    ours, ref = _both_stacks({"horizon": 0.3, "observation_delay": [0, 1]},
                             ["mt_gym.rl.wrappers.LastExcitation",
                              "mt_gym.rl.wrappers.SignedExcitation"])
    o1 = ours.reset()
    np.testing.assert_allclose(o1, ref.reset(), rtol=1e-6)
    assert o1.shape == (4, 8) and not o1[:, 6:].any()
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(120):
        w = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        o1, d1, (i1, i2) = _step_alike(ours, ref, w)
        applied = np.column_stack([np.maximum(w[:, 0], 0), np.maximum(-w[:, 0], 0)])
        np.testing.assert_allclose(o1[~d1, 6:], applied[~d1], atol=1e-7)
        assert not o1[d1, 6:].any()
        for k in np.flatnonzero(d1):
            np.testing.assert_allclose(i1[k]["terminal_observation"],
                                       i2[k]["terminal_observation"], rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(i1[k]["terminal_observation"][6:], applied[k], atol=1e-7)
        ends += int(d1.sum())
    assert ends >= 4


def _acts_as_on_its_stack(agent, model, env, stack, steps=30, **reset):
    """The agent on the bare ``env`` and its model on the training ``stack``, reset alike,
    for ``steps`` steps: the stack observes the env's observation followed by the
    excitations the env applied last."""
    obs, _ = env.reset(**reset)
    stacked, _ = stack.reset(**reset)
    size = obs.shape[-1]
    for k in range(steps):
        u, _ = agent.predict(obs, episode_start=np.array([k == 0]))
        a, _ = model.predict(stacked, deterministic=True)
        obs, *_ = env.step(u)
        stacked, *_ = stack.step(a)
        np.testing.assert_allclose(stacked[:size], obs, atol=1e-6)
        np.testing.assert_allclose(stacked[size:], env.unwrapped.last_action, atol=1e-6)


def test_an_agent_with_last_excitation_feeds_back_what_it_applied():
    """:class:`TrainedAgent` of a ``LastExcitation`` policy appends its own previous
    excitations (zeros at ``episode_start``), so it acts on the env alone as the policy did
    on the training stack."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from mt_gym.rl.loading import TrainedAgent
    from mt_gym.rl.wrappers import LastExcitation, SignedExcitation

    names = ("mt_gym.rl.wrappers.LastExcitation", "mt_gym.rl.wrappers.SignedExcitation")
    stack = SignedExcitation(LastExcitation(gym.make(ENV, observation_delay=1)))
    model = PPO("MlpPolicy", stack, seed=0, device="cpu", policy_kwargs={"log_std_init": 0})
    agent = TrainedAgent(model, env_wrapper=names)
    assert agent.observation_size == 6
    _acts_as_on_its_stack(agent, model, gym.make(ENV, observation_delay=1), stack,
                          seed=1, options={"error": 0.05})


def test_the_tracking_residual_with_last_excitation_is_alike_on_both_stacks():
    """With a reference, ``LastExcitation`` appends the excitations after it (entries 8 and 9)
    and the tracking residual still reads the reference at 6 and 7: both stacks agree, and
    the last entries are the excitations applied."""
    from mt_gym.rl.wrappers import ResidualTrackingLQR

    ours, ref = _both_stacks({"horizon": 0.3, "observation_delay": [0, 1],
                              "reference": {"kind": "random", "amplitude": 0.02},
                              "reset_error": 0.05},
                             ["mt_gym.rl.wrappers.LastExcitation",
                              "mt_gym.rl.wrappers.ResidualTrackingLQR"])
    o1 = ours.reset()
    np.testing.assert_allclose(o1, ref.reset(), rtol=1e-6)
    assert o1.shape == (4, 10) and o1[:, 6:8].any() and not o1[:, 8:].any()
    rng = np.random.default_rng(4)
    for _ in range(40):
        r = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        applied = ResidualTrackingLQR.excitations(r, o1)
        o1, _, d1, _ = ours.step(r)
        o2, _, d2, _ = ref.step(r)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(o1[~d1, 8:], applied[~d1], atol=1e-6)


def test_a_tracking_agent_with_last_excitation_acts_as_on_its_training_stack():
    """:class:`TrainedAgent` of ``LastExcitation`` + ``ResidualTrackingLQR`` on a tracking
    env (10 entries: state, reference, last excitations) applies what its wrapper stack
    applies; on a 6-entry observation it sees ``r = ṙ = 0`` before its last excitations."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from mt_gym.rl.loading import TrainedAgent
    from mt_gym.rl.wrappers import LastExcitation, ResidualTrackingLQR

    names = ("mt_gym.rl.wrappers.LastExcitation", "mt_gym.rl.wrappers.ResidualTrackingLQR")
    track = "AgonistAntagonistTracking-v0"
    stack = ResidualTrackingLQR(LastExcitation(gym.make(track, observation_delay=1)))
    model = PPO("MlpPolicy", stack, seed=0, device="cpu", policy_kwargs={"log_std_init": 0})
    agent = TrainedAgent(model, env_wrapper=names)
    assert agent.observation_size == 8
    _acts_as_on_its_stack(agent, model, gym.make(track, observation_delay=1), stack, seed=2)
    obs6 = np.random.default_rng(2).uniform(-0.5, 0.5, (5, 6)).astype(np.float32)
    obs8 = np.column_stack([obs6, np.zeros((5, 2), np.float32)])
    start = np.ones(5, bool)
    np.testing.assert_array_equal(agent.predict(obs6, episode_start=start)[0],
                                  agent.predict(obs8, episode_start=start)[0])
