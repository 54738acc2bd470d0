"""Training pipeline: zoo hyperparameters, wrappers, a tiny PPO and SAC run, export, resume."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import mt_gym  # noqa: F401
from mt_gym.rl.hyperparams import load_hyperparams, make_env_kwargs, parse_hyperparams
from mt_gym.task import RewardWeights

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]
ENV = "AgonistAntagonist-v0"

TINY = {
    "ppo": {"n_envs": 2, "n_timesteps": 256, "policy": "MlpPolicy", "n_steps": 64,
            "batch_size": 64, "n_epochs": 2, "normalize": {"norm_obs": True, "norm_reward": True},
            "env_kwargs": {"reward_weights": {"error": 1.0, "velocity": 0.0, "effort": 0.01}},
            "env_wrapper": [{"mt_gym.rl.wrappers.PrecisionReward": {"band_bonus": 0.05}},
                            "mt_gym.rl.wrappers.SignedExcitation"],
            "learning_rate": "lin_3e-4", "policy_kwargs": {"net_arch": [16], "activation_fn": "tanh"}},
    "sac": {"n_envs": 1, "n_timesteps": 300, "policy": "MlpPolicy", "learning_starts": 100,
            "batch_size": 32, "buffer_size": 1000, "normalize": {"norm_obs": True,
                                                                  "norm_reward": False},
            "policy_kwargs": {"net_arch": [16]}},
}


def tiny_file(tmp_path: Path, algo: str, **changes) -> Path:
    section = {**TINY[algo], **changes}
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / f"{algo}.yml"
    path.write_text(yaml.safe_dump({ENV: section}))
    return path


def train_tiny(tmp_path: Path, algo: str, seed: int = 3, **extra):
    from mt_gym.rl.training import TrainConfig, train

    hp = tiny_file(tmp_path, algo)
    args = TrainConfig(algo=algo, seed=seed, hyperparams=str(hp), runs_dir=str(tmp_path / "runs"),
                     out_dir=str(tmp_path / "agents"), eval_freq=128, checkpoint_freq=128,
                     n_validation=1, progress=False, tensorboard=True, **extra)
    return train(args, command="test")


# -- hyperparameter files ------------------------------------------------------------------------

@pytest.mark.parametrize(("algo", "name"), [("ppo", "ppo"), ("sac", "sac"),
                                            ("ppo", "ppo-residual")])
def test_shipped_hyperparameter_files_load_and_build_the_env(algo, name):
    hp = load_hyperparams(ROOT / "agents" / "hyperparams" / f"{name}.yml", ENV, algo)
    assert hp.n_timesteps > 0 and hp.n_envs >= 1 and hp.policy == "MlpPolicy"
    kwargs = make_env_kwargs(hp.env_kwargs)
    assert isinstance(kwargs["reward_weights"], RewardWeights)
    env = gym.make(ENV, **kwargs)
    assert env.spec.max_episode_steps == kwargs["max_episode_steps"] == 300


@pytest.mark.parametrize(
    ("change", "field"),
    [({"n_envs": 0}, "n_envs"), ({"n_timesteps": 1.5}, "n_timesteps"),
     ({"normalize": {"norm_obs": True, "bogus": 1}}, "normalize"),
     ({"env_wrapper": ["os.system"]}, "env_wrapper"),
     ({"env_kwargs": {"gravity": 9.8}}, "env_kwargs"),
     ({"env_kwargs": {"reward_weights": {"error": -1.0}}}, "RewardWeights.error"),
     ({"learning_rate": "cosine"}, "learning_rate"),
     ({"policy_kwargs": {"activation_fn": "nn.Evil"}}, "activation_fn")],
)
def test_invalid_hyperparameters_raise_naming_the_field(change, field):
    with pytest.raises(ValueError, match=field):
        parse_hyperparams({ENV: {**TINY["ppo"], **change}}, ENV, "ppo")


def test_missing_env_section_and_unsafe_yaml_are_refused(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        parse_hyperparams({"CartPole-v1": TINY["ppo"]}, ENV, "ppo")
    evil = tmp_path / "evil.yml"
    evil.write_text(f"{ENV}: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ValueError, match="evil.yml: not valid YAML"):
        load_hyperparams(evil, ENV, "ppo")


# -- wrappers ------------------------------------------------------------------------------------

def test_action_wrappers_map_onto_the_plain_env_on_their_own():
    from mt_gym.rl.wrappers import SignedExcitation, SymmetricExcitation

    sym = SymmetricExcitation(gym.make(ENV))
    sym.reset(seed=0)
    sym.step(np.array([-1.0, 0.5], dtype=np.float32))
    np.testing.assert_array_equal(sym.unwrapped.last_action, [0.0, 0.75])
    assert sym.unwrapped.action_space == gym.spaces.Box(0, 1, (2,), np.float32)
    assert sym.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    signed = SignedExcitation(gym.make(ENV))
    signed.reset(seed=0)
    for w in (0.4, -0.3, 0.0, 1.0, -1.0):
        signed.step(np.array([w], dtype=np.float32))
        u = np.float32(w)
        np.testing.assert_array_equal(signed.unwrapped.last_action,
                                      np.array([max(u, 0), max(-u, 0)], np.float32))


def test_signed_excitation_keeps_the_shipped_agents_map():
    """The self-contained wrapper gives the excitations the shipped agents were scored with
    (TrainedAgent's map, float32) exactly, and those they were trained with (the former
    SignedExcitation returning 2u - 1 under RescaleAction) to float32 round-off."""
    from gymnasium.wrappers import RescaleAction

    from mt_gym.rl.wrappers import SignedExcitation

    w = np.random.default_rng(0).uniform(-1.2, 1.2, (500, 1)).astype(np.float32)
    scored = np.stack((np.clip(w[:, 0].astype(np.float64), 0, 1),
                       np.clip(-w[:, 0].astype(np.float64), 0, 1)), axis=-1).astype(np.float32)
    new = np.array([SignedExcitation(gym.make(ENV)).action(a) for a in w])
    np.testing.assert_array_equal(new, scored)
    rescale = RescaleAction(gym.make(ENV), np.full(2, -1.0, np.float32), np.ones(2, np.float32))
    trained = np.array([rescale.action((2.0 * s - 1.0).astype(np.float32)) for s in scored])
    np.testing.assert_allclose(new, trained, rtol=0, atol=1.2e-7)


def test_precision_reward_adds_the_documented_terms():
    from mt_gym.rl.wrappers import PrecisionReward

    plain, shaped = gym.make(ENV), PrecisionReward(gym.make(ENV), band=2e-3, band_bonus=0.3,
                                                   abs_weight=0.7)
    plain.reset(options={"error": 1.5e-3})
    shaped.reset(options={"error": 1.5e-3})
    e_s = plain.unwrapped.obs_scale[0]
    for u in ([0.0, 0.0], [0.05, 0.0], [0.0, 0.2]):
        _, r0, *_, info = plain.step(np.array(u, np.float32))
        _, r1, *_ = shaped.step(np.array(u, np.float32))
        e = abs(info["state"][0])
        assert r1 - r0 == pytest.approx(-0.7 * e / e_s + (0.3 if e < 2e-3 else 0.0), abs=1e-12)
    with pytest.raises(ValueError, match="band"):
        PrecisionReward(gym.make(ENV), band=0.0)


# -- training runs -------------------------------------------------------------------------------

@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_tiny_training_run_exports_a_loadable_agent(tmp_path, algo):
    from mt_gym.evaluation import rollout
    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.zoo import agent_files

    run = train_tiny(tmp_path, algo)
    assert run.name.startswith(f"{ENV}__{algo}__3__")
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    files = agent_files(tmp_path / "agents" / algo / f"{ENV}_3", ENV)
    for key in ("model", "config", "args", "command", "record", "vecnormalize",
                "vecnormalize_npz", "evaluations"):
        assert files[key].is_file(), key
    config = yaml.safe_load(files["record"].read_text())
    assert config["algo"] == algo and config["seed"] == 3
    assert config["trained_timesteps"] >= TINY[algo]["n_timesteps"]
    assert {"torch", "stable_baselines3", "gymnasium"} <= set(config["versions"])
    with np.load(files["evaluations"]) as d:
        assert d["timesteps"][-1] == config["trained_timesteps"]
        assert d["costs"].shape == d["successes"].shape == (len(d["timesteps"]), 5)
        assert np.all(np.isfinite(d["costs"]))
    agent = load_agent(files["model"].parent)
    env = gym.make(ENV)
    traj = rollout(env, agent, options={"error": 0.05})
    assert traj.actions.shape[1] == 2
    assert np.all((traj.actions >= 0) & (traj.actions <= 1))
    # the loader reproduces the policy's own map: normalised obs -> policy action -> excitation
    obs, _ = env.reset(options={"error": -0.02})
    raw, _ = agent.model.predict(agent.normalize(obs), deterministic=True)
    u, _ = agent.predict(obs)
    if "mt_gym.rl.wrappers.SignedExcitation" in agent.env_wrapper:
        expected = [max(raw[0], 0.0), max(-raw[0], 0.0)]
    else:
        expected = np.clip(raw, 0, 1)  # no action wrapper: the policy acts in [0, 1]²
    np.testing.assert_allclose(u, expected, atol=1e-6)


def test_export_final_exports_the_final_policy_validated_after_its_last_update(tmp_path):
    from mt_gym.rl.zoo import agent_files

    # eval_freq 128 = one PPO rollout: each validation falls on a rollout's last step, before
    # its update, so the final policy needs one more (at the same step count)
    run = train_tiny(tmp_path / "final", "ppo", export="final")
    files = agent_files(tmp_path / "final" / "agents" / "ppo" / f"{ENV}_3", ENV)
    assert files["model"].read_bytes() == (run / "final_model.zip").read_bytes()
    assert files["vecnormalize_npz"].read_bytes() == \
        (run / "final_vecnormalize.npz").read_bytes()
    record = yaml.safe_load(files["record"].read_text())
    with np.load(files["evaluations"]) as d:
        assert d["timesteps"].tolist() == [128, 256, 256]
        assert record["exported"] == "final"
        assert record["exported_validation"] == {
            "timesteps": 256, "success_rate": float(d["successes"][-1].mean()),
            "mean_J": float(d["costs"][-1].mean())}
    # the default exports the best validation, and records it as the exported one
    train_tiny(tmp_path / "best", "ppo")
    record = yaml.safe_load(agent_files(tmp_path / "best" / "agents" / "ppo" / f"{ENV}_3",
                                        ENV)["record"].read_text())
    best = {k: v for k, v in record["best"].items() if k != "sha256"}
    assert record["exported"] == "best on validation" and record["exported_validation"] == best


def test_same_seed_gives_the_same_policy_and_resume_continues(tmp_path):
    import torch

    from mt_gym.rl.loading import load_agent

    run_a = train_tiny(tmp_path / "a", "ppo", seed=5)
    run_b = train_tiny(tmp_path / "b", "ppo", seed=5)
    pa = load_agent(tmp_path / "a" / "agents" / "ppo" / f"{ENV}_5").model.policy.state_dict()
    pb = load_agent(tmp_path / "b" / "agents" / "ppo" / f"{ENV}_5").model.policy.state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert run_a != run_b
    # resume the first run to a larger budget: same folder, history kept and extended
    from mt_gym.rl.training import TrainConfig, train

    before = np.load(run_a / "evaluations.npz")["timesteps"].tolist()
    args = TrainConfig(algo="ppo", seed=5, hyperparams=str(tmp_path / "a" / "ppo.yml"),
                     runs_dir=str(tmp_path / "a" / "runs"), out_dir="", eval_freq=128,
                     checkpoint_freq=128, n_validation=1, progress=False, tensorboard=False,
                     n_timesteps=512, resume="latest")
    assert train(args) == run_a
    after = np.load(run_a / "evaluations.npz")["timesteps"].tolist()
    assert after[: len(before)] == before and after[-1] >= 512 > before[-1]
    config = yaml.safe_load((run_a / "config.yml").read_text())
    assert config["resumed_from_timesteps"] == before[-1]


def test_a_tracking_agent_is_validated_on_the_tracking_task(tmp_path):
    """Training on ``AgonistAntagonistTracking-v0`` validates on that task (8 observation
    entries, the reference drawn from the validation env's seed), from the validation states,
    never the benchmark's cases: the recorded costs of the last validation are those of the
    exported policy rolled out on ``gym.make("AgonistAntagonistTracking-v0")`` seeded alike."""
    from mt_gym.benchmark.cases import benchmark_cases, validation_states
    from mt_gym.benchmark.episodes import score_states
    from mt_gym.cost import BenchmarkCost
    from mt_gym.rl.callbacks import EVAL_SEED
    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.training import TrainConfig, train

    track = "AgonistAntagonistTracking-v0"
    section = {**TINY["ppo"], "env_wrapper": ["mt_gym.rl.wrappers.ResidualLQR"]}
    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({track: section}))
    run = train(TrainConfig(algo="ppo", seed=2, env_id=track, hyperparams=str(hp),
                            runs_dir=str(tmp_path / "runs"), out_dir=str(tmp_path / "agents"),
                            eval_freq=0, n_validation=2, progress=False, tensorboard=False))
    states = np.array(yaml.safe_load((run / "config.yml").read_text())["validation_states"])
    np.testing.assert_array_equal(states, validation_states(2))
    held_out = np.array([c.state for c in benchmark_cases()])
    assert not any(np.any(np.all(np.isclose(held_out, s), axis=1)) for s in states)
    agent = load_agent(tmp_path / "agents" / "ppo" / f"{track}_2", env_id=track)
    env = gym.make(track)
    assert env.observation_space.shape == (8,)
    env.reset(seed=EVAL_SEED)
    expected = score_states(agent, states, env, BenchmarkCost())
    with np.load(run / "evaluations.npz") as d:
        np.testing.assert_allclose(d["costs"][-1], expected["costs"], rtol=1e-9)
        np.testing.assert_array_equal(d["successes"][-1], expected["successes"])


def test_validation_on_the_training_plants_draws_them_from_the_validation_seed(tmp_path):
    """``validate_on="training"``: the validation set gains the far rest starts, each episode
    draws its plant as the randomised training env does, the same plants at every validation
    (the recorded costs are the exported policy's on ``make_eval_env(..., "training")`` seeded
    alike, and differ from the nominal plant's), and a resume must validate the same way."""
    from mt_gym.benchmark.cases import FAR_VALIDATION_ERRORS, validation_states
    from mt_gym.benchmark.episodes import score_states
    from mt_gym.cost import BenchmarkCost
    from mt_gym.rl.callbacks import EVAL_SEED
    from mt_gym.rl.env_factory import make_eval_env
    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.training import TrainConfig, train

    rand = "AgonistAntagonistRandomized-v0"
    section = {**TINY["ppo"], "env_wrapper": ["mt_gym.rl.wrappers.ResidualLQR"]}
    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({rand: section}))
    args = TrainConfig(algo="ppo", seed=2, env_id=rand, hyperparams=str(hp),
                       runs_dir=str(tmp_path / "runs"), out_dir=str(tmp_path / "agents"),
                       eval_freq=0, n_validation=1, validate_on="training", progress=False,
                       tensorboard=False)
    run = train(args)
    states = np.array(yaml.safe_load((run / "config.yml").read_text())["validation_states"])
    np.testing.assert_array_equal(states, validation_states(1, far=True))
    assert sorted(np.abs(states[4:10, 0])) == sorted(2 * FAR_VALIDATION_ERRORS)
    agent = load_agent(tmp_path / "agents" / "ppo" / f"{rand}_2", env_id=rand)
    scores = {}
    for plants in ("training", "nominal"):
        env = make_eval_env(section.get("env_kwargs"), rand, plants)
        env.reset(seed=EVAL_SEED)
        scores[plants] = score_states(agent, states, env, BenchmarkCost())["costs"]
    with np.load(run / "evaluations.npz") as d:
        costs = d["costs"]
    np.testing.assert_allclose(costs[-1], scores["training"], rtol=1e-9)
    assert not np.allclose(costs[-1], scores["nominal"], rtol=1e-6)
    with pytest.raises(ValueError, match="validate_on"):
        train(TrainConfig(**{**vars(args), "resume": str(run), "n_timesteps": 512,
                             "validate_on": "nominal"}))


def test_validation_runs_the_benchmark_horizon_whatever_the_training_horizon(tmp_path):
    from mt_gym.rl.training import TrainConfig, train

    # the residual policy starts as the LQR, which ends no validation episode early
    section = {**TINY["ppo"], "env_kwargs": {**TINY["ppo"]["env_kwargs"], "horizon": 0.3},
               "env_wrapper": ["mt_gym.rl.wrappers.ResidualLQR"]}
    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({ENV: section}))
    run = train(TrainConfig(algo="ppo", seed=1, hyperparams=str(hp), runs_dir=str(tmp_path),
                            out_dir="", eval_freq=0, n_validation=1, progress=False,
                            tensorboard=False))
    with np.load(run / "evaluations.npz") as d:
        lengths = d["ep_lengths"]
    assert lengths.shape == (1, 5) and np.all(lengths == 300)  # 3 s at 10 ms


@pytest.mark.parametrize(("field", "value"), [("algo", "dqn"), ("seed", -1),
                                              ("n_timesteps", -5), ("threads", 0),
                                              ("validate_on", "randomised"),
                                              ("export", "last")])
def test_invalid_train_arguments_raise_naming_the_field(field, value):
    from mt_gym.rl.training import TrainConfig

    with pytest.raises(ValueError, match=field):
        TrainConfig(**{field: value})


def test_resume_without_a_checkpoint_is_refused(tmp_path):
    from mt_gym.rl.training import TrainConfig, train

    with pytest.raises(ValueError, match="resume"):
        train(TrainConfig(resume=str(tmp_path), progress=False))


def test_light_rl_modules_do_not_import_torch():
    code = ("import sys, mt_gym.rl, mt_gym.rl.zoo, mt_gym.rl.hyperparams, mt_gym.rl.wrappers, "
            "mt_gym.benchmark, mt_gym.cli.benchmark, mt_gym.cli.train; "
            "print(sorted({'torch', 'stable_baselines3'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_cli_lists_train_and_benchmark(capsys):
    from mt_gym.cli import main

    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "train" in out and "benchmark" in out


@pytest.mark.parametrize("control_dt", [2.225073858507203e-309, 0.007])
def test_a_period_that_does_not_divide_the_horizon_fails_naming_it(control_dt):
    # found by the hyperparameter property test (test_failure_safety.py): a subnormal period
    # overflowed horizon / control_dt (OverflowError); the file's check and the env's are one
    # function (mt_gym.envs.config.episode_steps), so they refuse the same periods
    import gymnasium as gym

    from mt_gym.rl.hyperparams import make_env_kwargs

    with pytest.raises(ValueError, match=r"^env_kwargs: .*control_dt=") as info:
        make_env_kwargs({"control_dt": control_dt})
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="control_dt="):
        gym.make("AgonistAntagonist-v0", control_dt=control_dt)
