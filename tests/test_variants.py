"""Task variants: exactness against Radau, reproducibility, ranges, vector/single agreement."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.integrate import solve_ivp

import mt_gym
from mt_gym.controllers import SwitchedLQR
from mt_gym.envs import AgonistAntagonistEnv, AgonistAntagonistVectorEnv
from mt_gym.plant import ExactStep, MusculotendonParams, PlantParams, StackedExactStep, dynamics
from mt_gym.variants import (
    Disturbance,
    Fixed,
    LogUniform,
    ParameterRandomization,
    RandomReference,
    SineReference,
    StepReference,
    Uniform,
)

from .conftest import TYPICAL, relative_deviation

P = PlantParams()
DT = 0.01
ALL_VARIANTS = dict(
    reference=RandomReference(amplitude=0.02), randomization=ParameterRandomization(),
    disturbance=Disturbance("noise", magnitude=3.0, start=0.2), observation_noise=0.01,
    observation_delay=2, reset_error=0.08,
)


def _radau_step(x, u, params, dt=DT, force=0.0):
    """One hold period of eq. (14) for ``params`` plus an external force, by Radau at rtol 1e-12.

    With ``u`` held the field is affine, ``A x + b``, read off :func:`dynamics` (checked against
    the paper's printed equations in test_dynamics) and handed to Radau with its Jacobian."""
    b = dynamics(np.zeros(6), u, params)
    b[1] += force / params.mass
    A = np.column_stack([dynamics(e, u, params) - dynamics(np.zeros(6), u, params)
                         for e in np.eye(6)])
    sol = solve_ivp(lambda t, y: A @ y + b, (0.0, dt), x, method="Radau", rtol=1e-12,
                    atol=1e-15 * TYPICAL, jac=A)
    assert sol.success
    return sol.y[:, -1]


_LQR = SwitchedLQR()


def _feedback(state):
    """The switched LQR on the true state plus some co-activation: episodes stay in range and
    both muscles are excited."""
    return np.clip(_LQR.excitation(state) + 0.02, 0.0, 1.0).astype(np.float32)


def test_stacked_step_matches_each_plants_exact_step_and_radau(rng):
    r = ParameterRandomization()
    plants = [r.sample(P, rng) for _ in range(6)]
    stacked = StackedExactStep([ExactStep(p, DT) for p in plants])
    x = np.column_stack([[rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2), rng.uniform(0, 30),
                          rng.uniform(0, 30), *rng.uniform(0, 1, 2)] for _ in plants])
    u = rng.uniform(0, 1, (2, len(plants)))
    ours = stacked.advance_columns(x, u)
    for i, p in enumerate(plants):
        assert relative_deviation(ours[:, i], ExactStep(p, DT)(x[:, i], u[:, i])) < 1e-13
        assert relative_deviation(ours[:, i], _radau_step(x[:, i], u[:, i], p)) < 1e-9
    fresh = ExactStep(PlantParams(mass=9.0), DT)
    stacked.set([2], [fresh])
    assert relative_deviation(stacked.advance_columns(x, u)[:, 2], fresh(x[:, 2], u[:, 2])) < 1e-13


def test_batched_step_constants_equal_each_plants_exact_step(rng):
    # The domain randomisation builds the constants of all the plants of a reset at once
    # (StepConstants.of on plant_columns); each must be those of ExactStep for that plant.
    from mt_gym.plant.zoh import StepConstants

    r = ParameterRandomization(mass=LogUniform(0.3, 3.0), tendon_slack_length=Uniform(0.9, 1.1))
    factors = np.array([r.draw_factors(rng) for _ in range(40)])
    batch = StepConstants.of(r.plants(P, factors), DT)
    stacked = StackedExactStep([ExactStep(P, DT)] * 41)
    stacked.set_constants(np.arange(1, 41), batch)
    per_plant = StackedExactStep([ExactStep(P, DT)] + [ExactStep(r.plant(P, f), DT)
                                                        for f in factors])

    def by_mode(step):
        # The modes may come in another order (the batched eigen-decomposition is another
        # LAPACK routine): λ, e^{λh} and the map's ψ columns (6 + 4 j + i) sorted by λ_i;
        # A_d, C_φ and the rest do not depend on the order.
        constants = step.kernel_constants().T  # one row per constant, one column per plant
        lam, exp_lam, rates, affine = constants[:4], constants[4:8], constants[8:14], constants[14:]
        order = np.argsort(lam, axis=0)
        columns = np.arange(lam.shape[1])
        affine = affine.reshape(4, 14, -1).copy()
        for j in range(2):
            affine[:, 6 + 4 * j:10 + 4 * j] = affine[:, 6 + 4 * j + order, columns]
        return (lam[order, columns], exp_lam[order, columns], rates, affine.reshape(56, -1),
                step.force_response, step.mass)

    for ours, theirs in zip(by_mode(stacked), by_mode(per_plant), strict=True):
        scale = np.maximum(np.abs(theirs), np.abs(theirs).max(axis=0) * 1e-3)
        assert np.max(np.abs(ours - theirs) / scale) <= 1e-12
    x = np.column_stack([[rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2), rng.uniform(0, 30),
                          rng.uniform(0, 30), *rng.uniform(0, 1, 2)] for _ in range(41)])
    u = rng.uniform(0, 1, (2, 41))
    ours, theirs = stacked.advance_columns(x, u), per_plant.advance_columns(x, u)
    assert relative_deviation(ours.T, theirs.T) <= 1e-12


def test_factors_drawn_at_once_are_those_of_one_draw_per_factor():
    r = ParameterRandomization(viscosity=Fixed(1.5), muscles=(2, 1))
    layout = [(r.mass, None), (r.viscosity, None)] + [
        (getattr(r, name), (m, name)) for m in (2, 1) for name in
        ("max_isometric_force", "activation_time", "deactivation_time", "tendon_slack_length")]
    at_once, one_by_one = np.random.default_rng(9), np.random.default_rng(9)
    for _ in range(200):
        drawn = [dist.sample(one_by_one) for dist, _ in layout]  # the documented order
        plant = r.plant(P, r.draw_factors(at_once))
        assert plant.mass == P.mass * drawn[0] and plant.viscosity == P.viscosity * 1.5
        for (_, (m, name)), factor in zip(layout[2:], drawn[2:], strict=True):
            nominal = getattr(getattr(P, f"muscle{m}"), name)
            assert getattr(getattr(plant, f"muscle{m}"), name) == nominal * factor


def test_factors_of_many_episodes_are_those_drawn_one_episode_at_a_time():
    """``factors_from`` on a block of uniforms gives, row by row, the factors that
    ``draw_factors`` draws one episode at a time from a generator seeded alike, each the
    number ``Generator.uniform(low, high)`` draws (of the logarithm for ``LogUniform``)."""
    r = ParameterRandomization(viscosity=Fixed(1.5))
    block = r.factors_from(np.random.default_rng(4).random((50, r.draws)))
    one_at_a_time = np.random.default_rng(4)
    np.testing.assert_array_equal(block, [r.draw_factors(one_at_a_time) for _ in range(50)])
    first = np.random.default_rng(4)
    assert block[0, 0] == np.exp(first.uniform(np.log(0.5), np.log(2.5))) and block[0, 1] == 1.5


def test_random_reference_parameters_follow_their_formulas_from_the_uniforms():
    """Frequencies and phases by ``uniform``'s formula, shares the spacings of the sorted last
    ``K - 1`` numbers (so positive, summing to 1: ``|r| <= A``), one row per episode."""
    ref = RandomReference(amplitude=0.03, min_frequency=0.2, max_frequency=0.6, components=4)
    u = np.random.default_rng(2).random((300, ref.draws))
    assert ref.draws == 11
    s = ref.signals(u)
    np.testing.assert_array_equal(s.frequencies, 0.2 + (0.6 - 0.2) * u[:, :4])
    np.testing.assert_array_equal(s.phases, 2 * np.pi * u[:, 4:8])
    cuts = np.sort(u[:, 8:], axis=1)
    np.testing.assert_allclose(s.amplitudes[:, 0], 0.03 * cuts[:, 0], rtol=1e-15)
    np.testing.assert_allclose(s.amplitudes[:, -1], 0.03 * (1 - cuts[:, -1]), rtol=1e-15)
    assert (s.amplitudes >= 0).all()
    np.testing.assert_allclose(s.amplitudes.sum(axis=1), 0.03, rtol=1e-14)
    # Dirichlet(1, 1, 1, 1): each share has mean 1/4
    assert abs(s.amplitudes.mean() / 0.03 - 0.25) < 0.02
    t = np.linspace(0.0, 3.0, 300)
    offset, rate = s.offset_and_rate(t)
    np.testing.assert_array_equal(offset, s.offset(t))
    np.testing.assert_array_equal(rate, s.rate(t))
    one = ref.sample(np.random.default_rng(2))
    np.testing.assert_array_equal(one.frequencies, s.frequencies[:1])


def test_delay_from_a_uniform_covers_the_range_evenly():
    from mt_gym.variants.sensing import SensorModel

    sensor = SensorModel.create(0.0, [1, 3])
    edges = np.array([0.0, 1 / 3 - 1e-12, 1 / 3 + 1e-12, 2 / 3 + 1e-12, np.nextafter(1.0, 0)])
    np.testing.assert_array_equal(sensor.delays_from(edges), [1, 1, 2, 3, 3])
    counts = np.bincount(sensor.delays_from(np.random.default_rng(0).random(30000)))
    assert counts[0] == 0 and np.all(np.abs(counts[1:] / 30000 - 1 / 3) < 0.01)


def test_noise_stream_is_seeded_once_and_runs_on_across_episodes():
    """The documented derivation: the noise generator is ``default_rng`` of one ``integers``
    draw of the seeded ``np_random``, and its draws continue over resets (the reset's own
    measurement included) until the env is seeded again."""
    sigma = 0.01
    env = AgonistAntagonistEnv(observation_noise=sigma)
    obs = [env.reset(seed=3, options={"error": 0.0})[0]]
    for _ in range(2):
        obs.append(env.step(np.zeros(2, np.float32))[0])
    obs.append(env.reset(options={"error": 0.0})[0])
    noise = np.random.default_rng(int(np.random.default_rng(3).integers(2**63)))
    # at rest at the target with no excitation the state stays 0: every reading is noise
    space = env.observation_space  # (activations below 0 are clipped to it)
    expected = np.clip(sigma * noise.standard_normal((4, 6)), space.low, space.high)
    np.testing.assert_array_equal(np.array(obs), expected.astype(np.float32))
    obs_again = env.reset(seed=3, options={"error": 0.0})[0]
    np.testing.assert_array_equal(obs_again, obs[0])


def test_stacked_step_stays_exact_where_a_mode_meets_an_activation_rate():
    # As in test_zoh: identical muscles with b = 40 1/s, and u1 = (b - c1)/c2 makes the rate of
    # activation 1 equal to the decay rate of F1 + F2, so the plain divided difference is 0/0.
    muscle = MusculotendonParams(tendon_slack_length=30 * (0.2703 / 0.1) / 40.0)
    step = ExactStep(PlantParams(muscle1=muscle, muscle2=muscle), DT)
    assert step._close_pairs, "the case must exercise the cancellation-free divided difference"
    stacked = StackedExactStep([step])
    x = np.array([[0.02], [0.0], [0.0], [0.0], [0.5], [0.2]])
    u_meet = (40.0 - muscle.c1) / muscle.c2
    for u1 in (u_meet, u_meet * (1 + 1e-9), 0.0, 1.0):
        u = np.array([[u1], [0.3]])
        ours = stacked.advance_columns(x, u)[:, 0]
        assert np.all(np.isfinite(ours))
        assert relative_deviation(ours, step(x[:, 0], u[:, 0])) < 1e-12


def test_randomised_episode_is_exact_step_by_step_against_radau():
    env = AgonistAntagonistEnv(randomization=True)
    obs, info = env.reset(seed=3)
    plant = env.plant_params
    assert plant != P
    x = info["state"]
    for _ in range(60):
        action = _feedback(x)
        obs, _, terminated, _, info = env.step(action)
        assert relative_deviation(info["state"], _radau_step(x, env.last_action, plant)) < 1e-9
        x = info["state"]
        assert not terminated


def test_randomisation_is_reproducible_by_seed_within_its_ranges_and_reported():
    dist = ParameterRandomization()
    env = gym.make("AgonistAntagonistRandomized-v0")
    draws = []
    for seed in range(200):
        _, info = env.reset(seed=seed)
        draws.append(info["params"])
        assert info["params"]["mass"] == env.unwrapped.plant_params.mass
    again = [env.reset(seed=s)[1]["params"] for s in range(3)]
    assert again == draws[:3]
    assert draws[0] != draws[1]
    factors = {k: np.array([d[k] for d in draws]) / v
               for k, v in mt_gym.variants.parameter_values(P).items()}
    for key, f in factors.items():
        name = key.split(".")[-1]
        low, high = getattr(dist, name).bounds
        assert low - 1e-12 <= f.min() and f.max() <= high + 1e-12, key
        assert f.max() - f.min() > 0.5 * (high - low), key  # the range is actually explored
    assert np.all(np.abs(factors["muscle1.max_isometric_force"]
                         - factors["muscle2.max_isometric_force"]) > 0) # muscles drawn apart
    # log-uniform mass: as many halvings as doublings around the geometric middle
    assert abs(np.mean(np.log(factors["mass"]) < np.log(np.sqrt(0.5 * 2.5))) - 0.5) < 0.1


def test_distributions_and_mismatch():
    rng = np.random.default_rng(0)
    assert Fixed(2.0).sample(rng) == 2.0
    assert 0.5 <= Uniform(0.5, 0.7).sample(rng) <= 0.7
    assert 0.5 <= LogUniform(0.5, 2.0).sample(rng) <= 2.0
    m = ParameterRandomization.mismatch(max_isometric_force=0.5, muscles=(1,))
    p = m.sample(P, rng)
    assert p.muscle1.max_isometric_force == 0.5 * P.muscle1.max_isometric_force
    assert p.muscle2 == P.muscle2 and p.mass == P.mass and p.target == P.target


@pytest.mark.parametrize("kind,magnitude", [("step", 4.0), ("noise", 3.0)])
def test_disturbance_force_enters_the_dynamics_as_documented(kind, magnitude):
    env = AgonistAntagonistEnv(disturbance=Disturbance(kind, magnitude, start=0.1, duration=0.3))
    _, info = env.reset(seed=0, options={"error": 0.03})
    x, forces = info["state"], []
    for _k in range(50):
        _, _, _, _, info = env.step(_feedback(x))
        force = info["disturbance_force"]
        forces.append(force)
        assert relative_deviation(info["state"], _radau_step(x, env.last_action, P, force=force)) \
            < 1e-9
        x = info["state"]
    forces = np.array(forces)
    assert np.all(forces[:10] == 0) and np.all(forces[40:] == 0)  # acts over [0.1, 0.4) s
    if kind == "step":
        assert np.all(forces[10:40] == magnitude)
    else:
        assert np.all(forces[10:40] != 0) and np.std(forces[10:40]) > 0.3 * magnitude


def test_impulse_is_a_velocity_jump_at_its_start():
    env = AgonistAntagonistEnv(disturbance=Disturbance("impulse", magnitude=0.5, start=0.2))
    _, info = env.reset(seed=0, options={"error": 0.02})
    x = info["state"]
    for k in range(30):
        _, _, _, _, info = env.step(_feedback(x))
        pushed = x.copy()
        if k == 20:
            assert info["disturbance_impulse"] == 0.5
            pushed[1] += 0.5 / P.mass
        else:
            assert info["disturbance_impulse"] == 0.0
        assert relative_deviation(info["state"], _radau_step(pushed, env.last_action, P)) < 1e-9
        x = info["state"]


@pytest.mark.parametrize("reference", [SineReference(0.03, 0.5, phase=0.3), StepReference(0.02, 0.155),
                                       RandomReference(0.03)])
def test_tracking_error_is_the_moving_target_minus_the_radau_position(reference):
    env = AgonistAntagonistEnv(reference=reference, reset_error=0.05)
    obs, info = env.reset(seed=1)
    xd = P.target
    x = info["state"]
    for _k in range(40):
        r_now = info["reference_offset"]
        assert obs[6] == pytest.approx(r_now / env.obs_scale[0], rel=1e-6, abs=1e-7)
        assert obs[7] == pytest.approx(info["reference_rate"], rel=1e-6, abs=1e-7)
        obs, _, _, _, info = env.step(_feedback(x))
        # integrate the position x1 itself, then form the error against the new target
        physical = x.copy()
        physical[0] = xd + r_now - x[0]  # x1
        # in (x1, x2, ...) coordinates the first row of eq. (14) reads dx1/dt = +x2
        flip = np.diag([-1.0, 1, 1, 1, 1, 1])
        flipped = _radau_step(flip @ physical, env.last_action, P)
        expected = flip @ flipped
        expected[0] = xd + info["reference_offset"] - expected[0]
        assert relative_deviation(info["state"], expected) < 1e-9
        x = info["state"]


def test_switched_lqr_tracks_a_slow_sinusoid_within_a_tenth_of_its_amplitude():
    env = AgonistAntagonistEnv(reference=SineReference(amplitude=0.03, frequency=0.1),
                               horizon=10.0)
    lqr = _LQR
    obs, info = env.reset(seed=0, options={"error": 0.0})
    errors = []
    for _ in range(1000):
        action, _ = lqr.predict(obs[:6])  # the LQR regulates the tracking error itself
        obs, _, terminated, _, info = env.step(action)
        errors.append(info["state"][0])
        assert not terminated
    worst = np.max(np.abs(errors[100:]))  # after 1 s
    print(f"LQR tracking 30 mm at 0.1 Hz: worst |error| after 1 s = {worst * 1e3:.3f} mm")
    assert worst < 3e-3  # 10 % of the amplitude: the LQR has no feedforward of the rate


def test_observation_noise_has_the_stated_std_and_delay_shifts_by_whole_periods():
    sigma = 0.02
    env = AgonistAntagonistEnv(observation_noise=sigma)
    obs, info = env.reset(seed=0, options={"error": 0.05})
    residuals = []
    for _ in range(300):
        residuals.append(obs - info["state"] / env.obs_scale)
        obs, _, _, _, info = env.step(_feedback(info["state"]))
    residuals = np.array(residuals)[:, :4]  # activations near 0 are clipped at the bound
    assert np.all(np.abs(residuals.std(axis=0) / sigma - 1) < 0.15)
    assert np.all(np.abs(residuals.mean(axis=0)) < 4 * sigma / np.sqrt(300))

    delayed = AgonistAntagonistEnv(observation_delay=3)
    obs, info = delayed.reset(seed=0, options={"error": 0.05})
    clean = [np.float32(info["state"] / delayed.obs_scale)]
    for k in range(20):
        obs, _, _, _, info = delayed.step(_feedback(info["state"]))
        clean.append(np.float32(info["state"] / delayed.obs_scale))
        np.testing.assert_array_equal(obs, clean[max(k + 1 - 3, 0)])


def test_delay_range_draws_each_episodes_delay_and_shifts_by_it():
    """``observation_delay=[0, 3]``: every delay of the range occurs, each episode observes its
    own delay's measurement (checked as above), and sub-env i of the vector env draws the
    delays of the single env seeded alike (the draw comes after the other reset draws, so the
    start states are those of a fixed delay)."""
    env = AgonistAntagonistEnv(observation_delay=[0, 3], reset_error=0.08)
    fixed = AgonistAntagonistEnv(observation_delay=3, reset_error=0.08)
    seen = []
    for seed in range(16):
        obs, info = env.reset(seed=seed)
        np.testing.assert_array_equal(info["state"], fixed.reset(seed=seed)[1]["state"])
        d = int(np.asarray(info["observation_delay"]).item())
        seen.append(d)
        clean = [np.float32(info["state"] / env.obs_scale)]
        for k in range(6):
            obs, _, _, _, info = env.step(_feedback(info["state"]))
            clean.append(np.float32(info["state"] / env.obs_scale))
            np.testing.assert_array_equal(obs, clean[max(k + 1 - d, 0)])
    assert set(seen) == {0, 1, 2, 3}
    venv = AgonistAntagonistVectorEnv(4, observation_delay=[0, 3], reset_error=0.08)
    _, vinfo = venv.reset(seed=5)
    singles = [int(np.asarray(env.reset(seed=5 + i)[1]["observation_delay"]).item())
               for i in range(4)]
    np.testing.assert_array_equal(vinfo["observation_delay"], singles)


@pytest.mark.parametrize("rest_fraction", [0.0, 0.5])
def test_vector_env_sub_envs_reproduce_single_envs_with_every_variant(rest_fraction):
    n, steps, seed = 3, 320, 11
    kwargs = {**ALL_VARIANTS,
              "reference": RandomReference(amplitude=0.02, rest_fraction=rest_fraction)}
    venv = AgonistAntagonistVectorEnv(n, **kwargs)
    singles = [AgonistAntagonistEnv(**kwargs) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.array(sobs))
    rng = np.random.default_rng(0)
    pending = [False] * n
    ends = 0
    for _ in range(steps):
        actions = rng.uniform(0, 0.05, (n, 2)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP autoreset: the vector env resets this sub-env now
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
                pending[i] = False
            else:
                obs, rew, term, _, info = env.step(actions[i])
                trunc = env._elapsed_steps >= venv.max_episode_steps
                pending[i] = term or trunc
                ends += term or trunc
            np.testing.assert_array_equal(vobs[i], obs)
            assert vrew[i] == pytest.approx(rew, rel=1e-12, abs=1e-12)
            assert (vterm[i], vtrunc[i]) == (term, trunc)
            np.testing.assert_allclose(vinfo["state"][i], info["state"], rtol=1e-12, atol=1e-15)
            assert vinfo["params"]["mass"][i] == info["params"]["mass"]
            assert vinfo["disturbance_force"][i] == info["disturbance_force"]
            assert vinfo["reference_offset"][i] == info["reference_offset"]
    assert ends >= n, "the run must cross episode ends"


def test_a_pickled_or_copied_variant_vector_env_runs_on_as_the_original():
    # Every array the batch keeps (plants' constants, parameter values, the sensor ring, the
    # noise streams) must survive pickling and copying as its own, not as a stale copy.
    import copy
    import pickle

    n = 16
    venv = AgonistAntagonistVectorEnv(n, **ALL_VARIANTS)
    venv.reset(seed=3)
    actions = np.random.default_rng(1).uniform(0, 1, (60, n, 2)).astype(np.float32)
    for a in actions[:20]:
        venv.step(a)
    clones = [pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)]
    resets = 0
    for a in actions[20:]:
        expected = venv.step(a)
        resets += int(venv.prev_done.sum())
        for clone in clones:
            got = clone.step(a)
            for x, y in zip(expected[:4], got[:4], strict=True):
                np.testing.assert_array_equal(x, y)
            for key, values in expected[4]["params"].items():
                np.testing.assert_array_equal(values, got[4]["params"][key])
    assert resets > 0  # new plants after the copy


def test_registered_variants_pass_the_checkers_and_vectorise():
    for env_id in ("AgonistAntagonistTracking-v0", "AgonistAntagonistRandomized-v0"):
        env = gym.make(env_id)
        check_env(env.unwrapped, skip_render_check=True)
        venv = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
        obs, _ = venv.reset(seed=0)
        assert obs.shape == (4,) + env.observation_space.shape
        assert venv.single_observation_space == env.observation_space
    assert gym.make("AgonistAntagonistTracking-v0").observation_space.shape == (8,)


@pytest.mark.parametrize("kwargs,field", [
    (dict(reference=SineReference(amplitude=0.1)), "reference max offset"),
    (dict(reference={"kind": "square"}), "reference kind"),
    (dict(reference={"kind": "sine", "amplitud": 0.1}), "reference"),
    (dict(randomization={"mass": {"normal": [1, 2]}}), "randomization.mass"),
    (dict(randomization={"weight": None}), "unknown field"),
    (dict(randomization=ParameterRandomization(activation_time=Uniform(1.0, 4.0))),
     "activation_time"),
    (dict(disturbance={"kind": "kick", "magnitude": 1.0}), "Disturbance.kind"),
    (dict(disturbance=dict(kind="noise", magnitude=-1.0)), "Disturbance.magnitude"),
    (dict(observation_noise=-0.1), "observation_noise"),
    (dict(observation_noise=(0.1, 0.1)), "observation_noise"),
    (dict(observation_delay=-1), "observation_delay"),
    (dict(observation_delay=1.5), "observation_delay"),
    (dict(observation_delay=[3, 1]), "observation_delay"),
    (dict(observation_delay=[0, 1, 2]), "observation_delay"),
])
def test_invalid_variant_settings_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        AgonistAntagonistEnv(**kwargs)


def test_variant_reset_mask_and_explicit_states_in_the_vector_env():
    venv = AgonistAntagonistVectorEnv(4, randomization=True, observation_noise=0.01)
    venv.reset(seed=0)
    before = venv.plant_params
    x_before = venv.state
    mask = np.array([True, False, True, False])
    _, info = venv.reset(options={"reset_mask": mask})
    after = venv.plant_params
    assert after[1] == before[1] and after[3] == before[3]
    assert after[0] != before[0] and after[2] != before[2]
    np.testing.assert_array_equal(venv.state[~mask], x_before[~mask])
    venv.reset(options={"error": 0.04})
    assert np.all(venv.state[:, 0] == 0.04)


def test_rendering_a_tracking_env_draws_the_moving_target():
    pytest.importorskip("pygame")
    from mt_gym.envs.rendering import MARGIN, TARGET_COLOUR, WIDTH

    env = AgonistAntagonistEnv(render_mode="rgb_array", reference=StepReference(0.05, 0.02),
                               reset_error=0.05)
    env.reset(seed=0, options={"error": 0.0})

    def target_column():
        frame = env.render()
        return np.flatnonzero(np.all(frame == TARGET_COLOUR, axis=-1).any(axis=0)).mean()

    before = target_column()
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
    shift_px = (target_column() - before) * P.length / (WIDTH - 2 * MARGIN)
    assert shift_px == pytest.approx(0.05, abs=2 * P.length / (WIDTH - 2 * MARGIN))


def test_error_bound_is_the_narrowest_over_all_drawable_tendon_slack_lengths():
    r = ParameterRandomization(tendon_slack_length=Uniform(0.5, 1.5))
    grid = np.linspace(0.5, 1.5, 21)
    brute = min(
        PlantParams(muscle1=replace(P.muscle1, tendon_slack_length=f1 * P.muscle1.tendon_slack_length),
                    muscle2=replace(P.muscle2, tendon_slack_length=f2 * P.muscle2.tendon_slack_length),
                    length=P.length, target=P.target).error_bound
        for f1 in grid for f2 in grid)
    assert r.error_bound(P) == pytest.approx(brute, rel=1e-12)
    assert len(r.tendon_corners(P)) == 4
    one = ParameterRandomization.mismatch(tendon_slack_length=1.5, muscles=(1,))
    assert len(one.tendon_corners(P)) == 1
    assert one.tendon_corners(P)[0].muscle2 == P.muscle2


def test_a_share_of_random_references_stays_at_rest():
    """``rest_fraction``: about that share of the episodes keep ``r ≡ 0`` (both reference
    entries zero at every step), the others move; 0 keeps every target moving."""
    env = AgonistAntagonistEnv(reference=RandomReference(amplitude=0.02, rest_fraction=0.3))
    still = 0
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        rest = not obs[6:].any()
        for _ in range(20):
            obs, *_ = env.step(np.zeros(2, np.float32))
            assert (not obs[6:].any()) == rest
        still += rest
    assert 0.2 < still / 200 < 0.4
    moving = AgonistAntagonistEnv(reference=RandomReference(amplitude=0.02))
    assert all(moving.reset(seed=s)[0][7] != 0 for s in range(50))
    with pytest.raises(ValueError, match="rest_fraction"):
        RandomReference(rest_fraction=1.0)
