"""Behaviour cloning and DAgger from the optimum (``mt_gym.rl.imitation``) and the Minari dataset
of the demonstrations (``mt_gym.optimal.demonstrations``)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")
torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from mt_gym.benchmark.cases import benchmark_cases, selection_cases  # noqa: E402
from mt_gym.controllers import SwitchedLQR  # noqa: E402
from mt_gym.cost import BenchmarkCost  # noqa: E402
from mt_gym.optimal import OptimalControlProblem  # noqa: E402
from mt_gym.plant import PlantParams  # noqa: E402
from mt_gym.rl.imitation import (  # noqa: E402
    DAggerConfig,
    OptimalExpert,
    clipped_loss,
    dagger,
    demonstration_pairs,
    export_student,
    fit_student,
    make_student,
    training_starts,
)
from mt_gym.task import (  # noqa: E402
    TerminationLimits,
    is_terminated,
    observation_bounds,
    observation_scale,
    to_observation,
)


@pytest.fixture(scope="module")
def demos():
    """Two optimal solutions from training starts (one at rest, one moving)."""
    problem = OptimalControlProblem()
    return [problem.solve(x) for x in training_starts(2)]


def test_training_starts_are_valid_seeded_and_none_is_a_held_out_case():
    starts = training_starts(40)
    assert starts.shape == (40, 6)
    assert np.array_equal(starts, training_starts(40))
    assert not np.any(is_terminated(starts, PlantParams(), TerminationLimits()))
    assert np.all(starts[:20, 1:] == 0.0) and np.all(starts[20:, 1] != 0.0)
    held_out = np.array([c.state for c in benchmark_cases() + selection_cases()])
    assert not np.any(np.all(np.isclose(starts[:, None], held_out[None]), axis=-1))


def test_clipped_loss_penalises_only_the_side_of_a_bound_inside():
    target = torch.tensor([1.0, -1.0, 0.5])
    assert clipped_loss(torch.tensor([1.7, -3.0, 0.5]), target) == 0.0
    loss = clipped_loss(torch.tensor([0.8, -0.5, 0.2]), target)
    assert torch.isclose(loss, torch.tensor((0.2**2 + 0.5**2 + 0.3**2) / 3))


def test_the_exported_student_is_the_sb3_policy_centred_on_the_target(tmp_path):
    from stable_baselines3 import PPO

    rng = np.random.default_rng(0)
    high = observation_bounds(TerminationLimits())
    obs = rng.uniform(np.where(np.arange(6) >= 4, 0, -high), high, (2000, 6)).astype(np.float32)
    # a known feedback to fit: the switched LQR's signed excitation
    lqr = SwitchedLQR()
    w = lqr.predict(obs)[0] @ np.array([1.0, -1.0])
    model = make_student(seed=3)
    losses = fit_student(model, obs, w, epochs=20, seed=3)
    assert losses[-1] < 0.25 * losses[0]
    exported = export_student(model)
    model.save(tmp_path / "student.zip")
    loaded = PPO.load(tmp_path / "student.zip", device="cpu")  # plain SB3
    action, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_allclose(exported.signed_excitation(obs), action[:, 0], atol=1e-5)
    # centred: no excitation at the target at rest, so it stays the loop's equilibrium
    assert abs(exported.signed_excitation(np.zeros((1, 6)))[0]) < 1e-7


def test_the_expert_labels_the_first_period_of_an_independent_solve(demos):
    expert = OptimalExpert()
    x = demos[1].states[7]
    w, solved = expert.label(x[None])
    again = OptimalControlProblem().solve(x)
    assert solved[0] and again.success
    assert w[0] == pytest.approx(again.excitations[0, 0] - again.excitations[0, 1], abs=1e-9)
    assert expert.solves == 1


def test_demonstration_pairs_are_each_period_of_the_optimal_trajectories(demos):
    obs, w = demonstration_pairs(demos)
    n = demos[0].horizon_steps
    assert obs.shape == (2 * n, 6) and w.shape == (2 * n,)
    scale, high = observation_scale(PlantParams()), observation_bounds(TerminationLimits())
    np.testing.assert_array_equal(obs[n + 5], to_observation(demos[1].states[5], scale, high))
    assert w[n + 5] == demos[1].excitations[5, 0] - demos[1].excitations[5, 1]


def test_a_dagger_round_adds_the_experts_labels_of_visited_states(demos, tmp_path):
    config = DAggerConfig(iterations=1, episodes=1, label_steps=(0, 3), epochs=2,
                          refit_epochs=1)
    seen = []
    model, records = dagger(0, demos, OptimalExpert(cache_dir=tmp_path), config,
                            on_round=lambda k, m, r: seen.append(k))
    assert seen == [0, 1]
    assert records[0]["pairs"] == 2 * demos[0].horizon_steps
    assert records[1]["expert_solves"] == 2
    assert records[1]["pairs"] == records[0]["pairs"] + 2 - records[1]["failed_solves"]
    assert len(list(tmp_path.glob("*.npz"))) == 2  # the labels' solves, cached for a resume


def test_the_minari_dataset_holds_the_optimum_and_loads_back(demos, tmp_path):
    minari = pytest.importorskip("minari")
    from mt_gym.optimal.demonstrations import DATASET_ID, load_dataset, write_dataset

    write_dataset(demos, tmp_path, seed=0)
    dataset = load_dataset(tmp_path)
    assert dataset.total_episodes == 2 and dataset.spec.env_spec.id == "AgonistAntagonist-v0"
    cost = BenchmarkCost()
    returns = []
    for episode, result in zip(dataset.iterate_episodes(), demos, strict=True):
        assert episode.observations.shape == (301, 6) and episode.actions.shape == (300, 2)
        np.testing.assert_array_equal(episode.actions, result.excitations.astype(np.float32))
        assert episode.truncations[-1] and not episode.terminations.any()
        # the return is -J*: the reward is the benchmark's stage cost
        assert episode.rewards.sum() == pytest.approx(-result.cost, rel=1e-12)
        assert result.cost == pytest.approx(cost.evaluate(result.states, result.excitations,
                                                          0.01), rel=1e-12)
        returns.append(episode.rewards.sum())
    assert dataset.storage.metadata["ref_max_score"] == pytest.approx(np.mean(returns))
    assert dataset.storage.metadata["ref_min_score"] < np.mean(returns)
    assert minari.get_normalized_score(dataset, np.mean(returns)) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="already holds"):
        write_dataset(demos, tmp_path, seed=0, dataset_id=DATASET_ID)
