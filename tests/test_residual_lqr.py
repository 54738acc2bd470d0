"""The residual policy on the switched LQR (mt_gym.rl.wrappers.ResidualLQR): its map against
the LQR itself, on the single and the native vector env, and a trained residual agent that
mt_gym, plain SB3 and the zoo files rebuild alike."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import mt_gym  # noqa: F401
from mt_gym.controllers import SwitchedLQR
from mt_gym.task import observation_scale

pytest.importorskip("stable_baselines3")

from mt_gym.rl.wrappers import ResidualLQR  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = "AgonistAntagonist-v0"
RESIDUAL_FILE = ROOT / "agents" / "hyperparams" / "ppo-residual.yml"
RESIDUAL = "mt_gym.rl.wrappers.ResidualLQR"


def test_zero_residual_is_the_switched_lqr_over_a_rollout():
    lqr = SwitchedLQR()
    env = ResidualLQR(gym.make(ENV))
    obs, _ = env.reset(options={"error": 0.08})
    for _ in range(120):
        expected, _ = lqr.predict(obs)
        obs, _, terminated, _, _ = env.step(np.zeros(1, np.float32))
        np.testing.assert_allclose(env.unwrapped.last_action, expected, atol=1e-7)
        assert not terminated
    assert abs(env.unwrapped.state[0]) < 1e-3  # the LQR's own convergence, unchanged


def test_residual_map_is_the_clipped_sum_and_stays_in_bounds():
    """``w = clip(w_LQR + g clip(r, -1, 1), -1, 1)``, ``u = (max(w, 0), max(-w, 0))``, with
    the gate ``g = min(1, (|x̃1|/5 mm + |x2|/0.05 m/s)²)``, checked against the LQR's own
    signed excitation on random observations (a share of them near the target) and residuals
    (beyond the action space too: the map clips them)."""
    rng = np.random.default_rng(4)
    lqr = SwitchedLQR()
    obs = rng.uniform(-1, 1, (500, 6)).astype(np.float32)
    obs[:100, :2] *= 0.02  # within a few mm and cm/s of the target
    r = rng.uniform(-2, 2, (500, 1)).astype(np.float32)
    u = ResidualLQR.excitations(r, obs)
    w_lqr = lqr.signed_excitation(obs.astype(np.float64) * observation_scale(lqr.params))
    x = obs.astype(np.float64) * observation_scale(lqr.params)
    gate = np.minimum(1, (np.abs(x[:, 0]) / 5e-3 + np.abs(x[:, 1]) / 0.05) ** 2)
    assert np.mean(gate < 1) > 0.005  # some observations lie inside the gate
    w = np.clip(w_lqr + gate * np.clip(r[:, 0], -1, 1), -1, 1)
    np.testing.assert_allclose(u[:, 0] - u[:, 1], w, atol=1e-6)
    assert u.dtype == np.float32 and np.all((u >= 0) & (u <= 1))
    assert np.all(np.minimum(u[:, 0], u[:, 1]) == 0)  # never co-activates
    # a tracking observation's reference entries do not enter the LQR's part
    track = np.column_stack([obs, rng.uniform(-1, 1, (500, 2))])
    np.testing.assert_array_equal(ResidualLQR.excitations(r, track), u)


def test_the_gate_keeps_the_target_the_lqrs_equilibrium():
    """At the target the gate closes: any residual leaves the LQR's action there. A constant
    residual of 0.03, which added to the LQR without the gate holds the mass near
    0.03 / 7.6 m = 3.9 mm off target (the LQR's gain on x̃1 is 7.6 per metre), settles
    within the 1 mm band through the wrapper."""
    obs = np.zeros((3, 6), np.float32)
    np.testing.assert_array_equal(ResidualLQR.excitations(np.array([[-1.0], [0.3], [1.0]]), obs),
                                  np.zeros((3, 2), np.float32))
    lqr = SwitchedLQR()
    gated = ResidualLQR(gym.make(ENV))
    obs_gated, _ = gated.reset(options={"error": 0.05})
    plain = gym.make(ENV)
    obs_plain, _ = plain.reset(options={"error": 0.05})
    scale = observation_scale(lqr.params)
    for _ in range(300):
        obs_gated, _, _, _, gated_info = gated.step(np.array([0.03], np.float32))
        w = lqr.signed_excitation(obs_plain.astype(np.float64) * scale) + 0.03
        obs_plain, _, _, _, plain_info = plain.step(np.array([max(w, 0), max(-w, 0)], np.float32))
    assert abs(gated_info["state"][0]) < 1e-4
    assert abs(abs(plain_info["state"][0]) - 0.03 / abs(lqr.gain[0, 0])) < 5e-4


def test_residual_needs_the_lqr_design_period():
    with pytest.raises(ValueError, match="control_dt"):
        ResidualLQR(gym.make(ENV, control_dt=0.005))


def _assert_stacks_agree(ours, ref, steps=80):
    """Random residuals on both 4-env stacks: the same dones, observations and rewards (to
    float32 round-off) across autoresets, where the residual answers each sub-env's reset
    observation; at least 4 episode ends."""
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(steps):
        a = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        o1, r1, d1, _ = ours.step(a)
        o2, r2, d2, _ = ref.step(a)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(r1, r2, rtol=1e-5, atol=1e-7)
        ends += int(d1.sum())
    assert ends >= 4


def test_native_residual_stack_equals_the_dummy_stack():
    import dataclasses

    from mt_gym.rl.env_factory import make_training_vec_env, native_supported
    from mt_gym.rl.hyperparams import load_hyperparams

    hp = load_hyperparams(RESIDUAL_FILE, ENV, "ppo")
    assert native_supported(hp) and RESIDUAL in [n for n, _ in hp.env_wrapper]
    hp = dataclasses.replace(hp, n_envs=4, normalize=None,
                             env_kwargs={**hp.env_kwargs, "horizon": 0.3})
    ours = make_training_vec_env(hp, seed=5, native=True)
    ref = make_training_vec_env(hp, seed=5, native=False)
    np.testing.assert_allclose(ours.reset(), ref.reset(), rtol=1e-6)
    _assert_stacks_agree(ours, ref)


def test_trained_residual_agent_loads_in_mt_gym_plain_sb3_and_the_zoo_files(tmp_path):
    from stable_baselines3 import PPO

    from mt_gym.rl.loading import agent_env, load_agent
    from mt_gym.rl.training import TrainConfig, train
    from mt_gym.rl.zoo import agent_files
    from mt_gym.rl.zoo_format import load_zoo_yaml

    section = yaml.safe_load(RESIDUAL_FILE.read_text())[ENV]
    section.update(n_envs=2, n_steps=64, batch_size=64, n_epochs=1)
    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({ENV: section}))
    train(TrainConfig(algo="ppo", seed=3, n_timesteps=256, hyperparams=str(hp),
                      runs_dir=str(tmp_path / "runs"), out_dir=str(tmp_path / "agents"),
                      eval_freq=0, n_validation=1, progress=False, tensorboard=False))
    folder = tmp_path / "agents" / "ppo" / f"{ENV}_3"
    files = agent_files(folder, ENV)
    # the zoo's config.yml lists the wrapper by its dotted name, so rl-baselines3-zoo rebuilds it
    zoo_wrappers = load_zoo_yaml(files["config"])["env_wrapper"]
    assert RESIDUAL in [w if isinstance(w, str) else next(iter(w)) for w in zoo_wrappers]
    agent = load_agent(folder)
    assert agent.name == "ppo-residual-3"
    # mt_gym's loader: the policy's residual on the LQR at the env's own observation
    env = gym.make(ENV)
    obs, _ = env.reset(options={"error": -0.04})
    raw, _ = agent.model.predict(agent.normalize(obs), deterministic=True)
    u, _ = agent.predict(obs)
    np.testing.assert_allclose(u, ResidualLQR.excitations(raw, obs), atol=1e-7)
    # plain SB3 on agent_env (the zoo files' wrapper list) applies the same excitations
    model = PPO.load(files["model"], device="cpu")
    venv = agent_env(folder, cases=[[-0.04, 0, 0, 0, 0, 0]])
    sb3_obs = venv.reset()
    action, _ = model.predict(sb3_obs, deterministic=True)
    np.testing.assert_allclose(action, raw[None], atol=1e-6)
    venv.step(action)
    np.testing.assert_allclose(venv.envs[0].unwrapped.last_action, u, atol=1e-6)


# -- the tracking residual, faded out far from the target--------------------------------------------------

TRACK_FILE = ROOT / "agents" / "hyperparams" / "ppo-residual-track.yml"


def test_tracking_residual_is_the_tracking_lqr_plus_the_whole_residual():
    """``w = clip(w_track(o) + g clip(r, -1, 1), -1, 1)``: at r = 0 the excitations of
    :class:`TrackingLQR` on 8-entry observations and of the switched LQR on 6-entry ones; the
    gate ``g`` is 1 within 6 cm of the target (so the residual acts whole there), 0 beyond
    8 cm, linear between."""
    from mt_gym.controllers import TrackingLQR
    from mt_gym.rl.wrappers import ResidualTrackingLQR

    rng = np.random.default_rng(7)
    obs8 = rng.uniform(-1, 1, (400, 8))
    obs8[:, 4:6] = rng.uniform(0, 1, (400, 2))
    zero = np.zeros((400, 1))
    np.testing.assert_allclose(ResidualTrackingLQR.excitations(zero, obs8),
                               TrackingLQR().predict(obs8)[0], atol=1e-7)
    np.testing.assert_allclose(ResidualTrackingLQR.excitations(zero, obs8[:, :6]),
                               SwitchedLQR().predict(obs8[:, :6])[0], atol=1e-7)
    # the reference's feed-forward is really there: a moving target changes the action
    moving = obs8.copy()
    moving[:, 7] += 0.05
    assert not np.allclose(ResidualTrackingLQR.excitations(zero, moving),
                           ResidualTrackingLQR.excitations(zero, obs8))
    r = rng.uniform(-2, 2, (400, 1))
    u = ResidualTrackingLQR.excitations(r, obs8)
    scale = observation_scale(SwitchedLQR().params)
    w_track = TrackingLQR().signed_excitation(obs8[:, :6] * scale,
                                              np.column_stack([obs8[:, 6] * scale[0], obs8[:, 7]]))
    gate = np.clip((0.08 - np.abs(obs8[:, 0] * scale[0])) / 0.02, 0, 1)
    assert (gate == 0).any() and (gate == 1).any() and ((gate > 0) & (gate < 1)).any()
    w = np.clip(w_track + gate * np.clip(r[:, 0], -1, 1), -1, 1)
    np.testing.assert_allclose(u[:, 0] - u[:, 1], w, atol=1e-6)
    at_target = np.zeros((1, 8))
    np.testing.assert_allclose(ResidualTrackingLQR.excitations(np.array([[0.3]]), at_target),
                               [[0.3, 0.0]], atol=1e-7)


def test_the_tracking_residuals_fade_is_an_argument_that_every_path_honours():
    """``outer_error=(E_0, E_1)`` moves the fade: the map, the single-env wrapper and an agent
    given the same arguments all apply the gate formula with those errors, and at 10 cm (past
    the default's 8 cm) the residual acts, partly."""
    from stable_baselines3 import PPO

    from mt_gym.rl.loading import TrainedAgent
    from mt_gym.rl.wrappers import ResidualTrackingLQR

    wide = {"outer_error": (0.09, 0.115)}
    scale = observation_scale(SwitchedLQR().params)
    rng = np.random.default_rng(8)
    obs8 = rng.uniform(-1, 1, (400, 8))
    obs8[:, 4:6] = rng.uniform(0, 1, (400, 2))
    r = rng.uniform(-1, 1, (400, 1))
    from mt_gym.controllers import TrackingLQR

    w_track = TrackingLQR().signed_excitation(obs8[:, :6] * scale,
                                              np.column_stack([obs8[:, 6] * scale[0], obs8[:, 7]]))
    u = ResidualTrackingLQR.excitations(r, obs8, **wide)
    gate = np.clip((0.115 - np.abs(obs8[:, 0] * scale[0])) / 0.025, 0, 1)
    assert ((gate > 0) & (gate < 1)).any()
    w = np.clip(w_track + gate * r[:, 0], -1, 1)
    np.testing.assert_allclose(u[:, 0] - u[:, 1], w, atol=1e-6)

    env = ResidualTrackingLQR(gym.make("AgonistAntagonistTracking-v0"), outer_error=[0.09, 0.115])
    obs, _ = env.reset(seed=0, options={"state": np.array([0.1, 0, 0, 0, 0, 0])})
    env.step(np.array([0.5], np.float32))
    expected = ResidualTrackingLQR.excitations(np.array([0.5]), obs, **wide)
    np.testing.assert_allclose(env.unwrapped.last_action, expected, atol=1e-7)
    assert not np.allclose(expected, ResidualTrackingLQR.excitations(np.array([0.5]), obs))

    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"log_std_init": 0})
    agent = TrainedAgent(model, env_wrapper=("mt_gym.rl.wrappers.ResidualTrackingLQR",),
                         action_kwargs={"outer_error": [0.09, 0.115]})
    action, _ = model.predict(obs8.astype(np.float32), deterministic=True)
    np.testing.assert_allclose(agent.predict(obs8)[0],
                               ResidualTrackingLQR.excitations(action, obs8, **wide), atol=1e-7)


def test_the_near_gate_leaves_the_tracking_lqr_alone_on_the_moving_target():
    """``near_gate=True`` multiplies the fade by :class:`ResidualLQR`'s gate on the tracking
    error and its rate ``x2 - ṙ``: on the target and moving with it any residual changes
    nothing (the tracking LQR's own excitation), off it by 5 mm or more it acts whole, and
    between it acts by ``(|x̃1|/δ_e + |x2 - ṙ|/δ_v)²``."""
    from mt_gym.controllers import TrackingLQR
    from mt_gym.rl.wrappers import ResidualTrackingLQR

    gate = ResidualTrackingLQR.gate_kwargs({"outer_error": (0.2, 0.25), "near_gate": True})
    scale = observation_scale(SwitchedLQR().params)
    rng = np.random.default_rng(9)
    obs8 = rng.uniform(-0.02, 0.02, (300, 8))
    obs8[:, 4:6] = rng.uniform(0, 1, (300, 2))
    rdot = rng.uniform(-0.05, 0.05, 300)
    obs8[:, 7] = rdot
    obs8[:, 1] = rdot  # the mass moves with the target
    obs8[:, 0] = rng.choice([0.0, 0.002, 0.006, -0.008], 300) / scale[0]
    r = rng.uniform(-1, 1, (300, 1))
    v = np.column_stack([obs8[:, 6] * scale[0], obs8[:, 7]])
    w_track = TrackingLQR().signed_excitation(obs8[:, :6] * scale, v)
    u = ResidualTrackingLQR.excitations(r, obs8, **gate)
    e = np.abs(obs8[:, 0] * scale[0])
    g = np.minimum(1.0, (e / ResidualTrackingLQR.GATE_ERROR) ** 2)
    np.testing.assert_allclose(u[:, 0] - u[:, 1], np.clip(w_track + g * r[:, 0], -1, 1),
                               atol=1e-6)
    on = e == 0
    assert on.any() and (e > 0.005).any() and ((g > 0) & (g < 1)).any()
    np.testing.assert_allclose(u[on, 0] - u[on, 1], np.clip(w_track[on], -1, 1), atol=1e-6)
    # not moving with the target: the rate opens the gate
    still = obs8.copy()
    still[:, 1] = 0.0
    moved = ResidualTrackingLQR.excitations(r, still, **gate)
    fast = on & (np.abs(rdot) > ResidualTrackingLQR.GATE_SPEED / 2)
    assert fast.any() and not np.allclose(moved[fast], ResidualTrackingLQR.excitations(
        np.zeros_like(r), still, **gate)[fast])
    wider = ResidualTrackingLQR.excitations(r, obs8, **ResidualTrackingLQR.gate_kwargs(
        {"outer_error": (0.2, 0.25), "near_gate": [0.02, 0.2]}))
    g = np.minimum(1.0, (e / 0.02 + np.abs(obs8[:, 1] - rdot) / 0.2) ** 2)
    np.testing.assert_allclose(wider[:, 0] - wider[:, 1], np.clip(w_track + g * r[:, 0], -1, 1),
                               atol=1e-6)
    for bad in ("yes", [0.02], [0.0, 0.2], 1):
        with pytest.raises(ValueError, match="near_gate must be false, true or two widths"):
            ResidualTrackingLQR.gate_kwargs({"near_gate": bad})


@pytest.mark.parametrize("value", [[0.1, 0.05], [0.0, 0.08], [0.06], "far", [0.06, float("inf")]])
def test_a_bad_fade_is_refused_when_the_file_is_read(tmp_path, value):
    """A fade that is not two errors ``0 < E_0 < E_1`` is refused as the file is read (before
    any training), in one line naming the argument and its form."""
    from mt_gym.rl.hyperparams import load_hyperparams

    section = yaml.safe_load(TRACK_FILE.read_text())[ENV]
    section["env_wrapper"][-1] = {"mt_gym.rl.wrappers.ResidualTrackingLQR": {"outer_error": value}}
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({ENV: section}))
    with pytest.raises(ValueError, match=r"ResidualTrackingLQR.outer_error must be two errors "
                                         r"0 < E_0 < E_1 \[m\], e.g. \[0.06, 0.08\]"):
        load_hyperparams(path, ENV, "ppo")


def test_native_tracking_residual_stack_equals_the_dummy_stack():
    """The tracking family's whole training stack (moving target, moving starts, shaping, the
    residual), with a randomised plant, sensor noise and a per-episode delay added, on the
    native vector env equals the single-env stack in ``DummyVecEnv``, across autoresets."""
    import dataclasses

    from mt_gym.rl.env_factory import make_training_vec_env, native_supported
    from mt_gym.rl.hyperparams import load_hyperparams

    hp = load_hyperparams(TRACK_FILE, ENV, "ppo")
    assert native_supported(hp)
    # a randomised plant's error bound is smaller: starts within 9 cm keep it feasible
    hp = dataclasses.replace(hp, n_envs=4, normalize=None, env_kwargs={
        **hp.env_kwargs, "horizon": 0.3, "randomization": True, "observation_noise": 0.003,
        "observation_delay": [0, 1], "reset_error": 0.09})
    ours = make_training_vec_env(hp, seed=5, native=True)
    ref = make_training_vec_env(hp, seed=5, native=False)
    o1, o2 = ours.reset(), ref.reset()
    assert o1.shape == (4, 8)
    np.testing.assert_allclose(o1, o2, rtol=1e-6)
    _assert_stacks_agree(ours, ref)


def test_a_tracking_agent_sees_a_target_at_rest_where_there_is_no_reference():
    """An agent trained with the reference's entries (8) acting on a 6-entry observation gets
    ``r = ṙ = 0`` appended, which is the tracking task with a target at rest: the same
    excitations as on the 8-entry observation with zeros."""
    from stable_baselines3 import PPO

    from mt_gym.rl.loading import TrainedAgent

    env = gym.make("AgonistAntagonistTracking-v0")
    model = PPO("MlpPolicy", env, seed=0, device="cpu")
    agent = TrainedAgent(model, env_wrapper=("mt_gym.rl.wrappers.ResidualTrackingLQR",))
    assert agent.observation_size == 8
    obs6 = np.random.default_rng(2).uniform(-0.5, 0.5, (5, 6)).astype(np.float32)
    obs8 = np.column_stack([obs6, np.zeros((5, 2), np.float32)])
    np.testing.assert_array_equal(agent.predict(obs6)[0], agent.predict(obs8)[0])


def test_last_excitation_with_the_tracking_residual_needs_a_reference(tmp_path):
    """The tracking residual reads a reference at entries 6 and 7, where ``LastExcitation``
    puts the excitations of a 6-entry task: without a reference the file is refused, naming
    both and the fix; with one (the env's, or the registered tracking id's) it is read."""
    from mt_gym.rl.hyperparams import load_hyperparams

    section = yaml.safe_load(TRACK_FILE.read_text())[ENV]
    section["env_wrapper"] = ["mt_gym.rl.wrappers.LastExcitation",
                              "mt_gym.rl.wrappers.ResidualTrackingLQR"]
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({ENV: section}))
    load_hyperparams(path, ENV, "ppo")  # ppo-residual-track's env_kwargs have a random reference
    del section["env_kwargs"]["reference"]
    section["env_kwargs"]["reset_error"] = 0.05
    path.write_text(yaml.safe_dump({ENV: section, "AgonistAntagonistTracking-v0": section}))
    load_hyperparams(path, "AgonistAntagonistTracking-v0", "ppo")  # the id's own reference
    with pytest.raises(ValueError, match="LastExcitation with ResidualTrackingLQR needs a "
                                         "reference in env_kwargs"):
        load_hyperparams(path, ENV, "ppo")
