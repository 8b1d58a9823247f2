"""PPO through rsl-rl: train, save, resume, atomic checkpoints, export; the eval report; the CLI."""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from avist_ma.agents import ppo
from avist_ma.assets.targets import get_target
from avist_ma.envs import EnvConfig
from avist_ma.eval import Trajectory, evaluate, make_policy
from avist_ma.eval.metrics import compute_metrics

TINY = {
    "name": "ppo",
    "n_envs": 2,
    "iterations": 2,
    "wall_seconds": None,
    "num_steps_per_env": 8,
    "save_interval": 1,
    "reward_scale": 0.01,
    "algorithm": {
        "learning_rate": 1e-3,
        "schedule": "fixed",
        "desired_kl": 0.01,
        "num_learning_epochs": 1,
        "num_mini_batches": 2,
        "clip_param": 0.2,
        "gamma": 0.99,
        "lam": 0.95,
        "value_loss_coef": 1.0,
        "entropy_coef": 0.005,
        "max_grad_norm": 1.0,
    },
    "actor": {
        "hidden_dims": [16, 16],
        "activation": "elu",
        "obs_normalization": True,
        "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.5},
    },
    "critic": {"hidden_dims": [16, 16], "activation": "elu", "obs_normalization": True},
}
TRACK = EnvConfig(task="track", n_agents=2, morphologies=("1U", "12U"), episode_seconds=5.0)


def test_train_save_resume_continues_iterations_and_optimizer(tmp_path):
    first = ppo.train(TRACK, TINY, tmp_path / "a", progress=False)
    state = ppo.read_checkpoint(first)
    assert state["iter"] == 2 and state["infos"]["agent_steps"] == 2 * 8 * 4
    assert (tmp_path / "a" / "model_1.pt").is_file() and (tmp_path / "a" / "model_2.pt").is_file()
    assert any(p.name.startswith("events.out.tfevents") for p in (tmp_path / "a").iterdir())  # TensorBoard log

    runner = ppo.runner_for_checkpoint(first, n_envs=2)
    assert runner.current_learning_iteration == 2
    saved_opt = state["optimizer_state_dict"]["state"]
    loaded_opt = runner.alg.optimizer.state_dict()["state"]
    assert (
        saved_opt.keys() == loaded_opt.keys() and int(loaded_opt[0]["step"]) == 2 * 2
    )  # 2 iterations x 2 mini-batches
    for key in saved_opt:
        torch.testing.assert_close(loaded_opt[key]["exp_avg"], saved_opt[key]["exp_avg"])
    runner.env.close()

    second = ppo.train(TRACK, TINY, tmp_path / "b", resume=first, iterations=1, progress=False)
    state2 = ppo.read_checkpoint(second)
    assert state2["iter"] == 3 and [h["iteration"] for h in state2["infos"]["history"]] == [1, 2, 3]
    assert int(state2["optimizer_state_dict"]["state"][0]["step"]) == 3 * 2  # Adam's step count went on
    walls = [h["wall_s"] for h in state2["infos"]["history"]]
    assert walls[2] > walls[1]  # the run's wall time counts on across the resume
    assert (tmp_path / "b" / "model_3.pt").is_file()


def test_goal_speed_curriculum_ramps_with_agent_steps(tmp_path):
    """``curriculum_steps``: the difficulty before each iteration is agent-steps done / ramp
    (2 envs x 2 agents x 8 steps = 32 per iteration here, ramp 64: 0, 0.5, then 1 from the third on)."""
    ckpt = ppo.train(TRACK, {**TINY, "iterations": 4, "curriculum_steps": 64}, tmp_path, progress=False)
    history = ppo.read_checkpoint(ckpt)["infos"]["history"]
    assert [h["curriculum"] for h in history] == [0.0, 0.5, 1.0, 1.0]
    with pytest.raises(ValueError, match="curriculum_steps"):
        ppo.train_cfg_from({**TINY, "curriculum_steps": -1})


def _spawn_angles_deg(env) -> np.ndarray:
    from avist_ma.sim.rotations import quat_to_matrix

    rel = np.einsum("nkji,nkjl->nkil", quat_to_matrix(env.world.quaternion), env.goal_rotation)
    return np.degrees(np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))


def test_curriculum_slows_random_walks_and_paths():
    from avist_ma.envs import BatchedEnv

    walk = BatchedEnv(EnvConfig(task="track", n_agents=2), n_envs=2, seed=0)
    walk.set_curriculum(0.0)
    for _ in range(10):  # the walk's smoothed step decays toward zero: 0.8 per step
        walk.step(np.full((2, 2, 8), -1.0))
    before = walk.goal_position.copy()
    walk.step(np.full((2, 2, 8), -1.0))
    assert np.linalg.norm(walk.goal_position - before, axis=-1).max() <= 0.1 * 0.8**10 + 1e-12
    path = BatchedEnv(EnvConfig(task="track", n_agents=2, goal="circle", goal_speed=0.4), n_envs=1, seed=0)
    path.set_curriculum(0.5)
    before = path.goal_position.copy()
    path.step(np.full((1, 2, 8), -1.0))
    np.testing.assert_allclose(
        np.linalg.norm(path.goal_position - before, axis=-1), 0.2 * path.world.control_dt, rtol=0.02
    )
    with pytest.raises(ValueError, match="curriculum scale"):
        path.set_curriculum(1.5)
    # spawn attitudes: within scale x 180 deg of the goal's
    for scale in (0.0, 0.25):
        walk.set_curriculum(scale)
        walk.reset()
        assert _spawn_angles_deg(walk).max() <= 180 * scale + 1e-4


def test_spawn_attitude_curriculum_off_spawns_uniformly_at_any_difficulty():
    from avist_ma.envs import BatchedEnv

    cfg = EnvConfig(task="track", n_agents=4, curriculum_spawn_attitude=False)
    env = BatchedEnv(cfg, n_envs=16, seed=0)
    env.set_curriculum(0.0)
    env.reset()
    # a uniform rotation's angle has density (1 - cos a) / pi: P(a > 90 deg) = 1/2 + 1/pi ~ 0.82 of 64 draws
    assert (_spawn_angles_deg(env) > 90.0).mean() > 0.6
    with pytest.raises(ValueError, match="curriculum_spawn_attitude"):
        EnvConfig(task="track", curriculum_spawn_attitude=1)


def test_curriculum_without_goal_speeds_keeps_the_path_speed_and_ramps_the_spawns():
    from avist_ma.envs import BatchedEnv

    path = BatchedEnv(EnvConfig(task="track", n_agents=2, goal="circle", goal_speed=0.4), n_envs=4, seed=0)
    path.set_curriculum(0.125, goal_speeds=False)
    path.reset()
    assert _spawn_angles_deg(path).max() <= 22.5 + 1e-4
    before = path.goal_position.copy()
    path.step(np.full((4, 2, 8), -1.0))
    np.testing.assert_allclose(
        np.linalg.norm(path.goal_position - before, axis=-1), 0.4 * path.world.control_dt, rtol=0.02
    )
    walk = BatchedEnv(EnvConfig(task="track", n_agents=2), n_envs=2, seed=0)
    configured = walk.goals.walk.step_range
    walk.set_curriculum(0.0, goal_speeds=False)
    assert [np.asarray(a).tolist() for a in walk.goals.walk.step_range] == [np.asarray(a).tolist() for a in configured]


def test_curriculum_spawn_motion_scales_spawn_speed_and_spin():
    from avist_ma.envs import BatchedEnv

    cfg = EnvConfig(task="track", n_agents=4, spawn_speed=0.2, spawn_spin_deg=10.0)
    plain = BatchedEnv(cfg, n_envs=8, seed=0)
    plain.set_curriculum(0.0)
    plain.reset()
    assert np.abs(plain.world.linear_velocity).max() > 0.1  # off: spawns fly as configured at any difficulty
    env = BatchedEnv(EnvConfig(**{**cfg.__dict__, "curriculum_spawn_motion": True}), n_envs=8, seed=0)
    for scale in (0.0, 0.25, 1.0):
        env.set_curriculum(scale)
        env.reset()
        v = np.linalg.norm(env.world.linear_velocity, axis=-1)
        w = np.degrees(
            np.linalg.norm(env.world.angular_velocity_body, axis=-1)
        )  # norms: whichever frame the draws are in
        assert v.max() <= np.sqrt(3) * 0.2 * scale + 1e-12 and w.max() <= np.sqrt(3) * 10.0 * scale + 1e-9
        if scale > 0:  # and the range is used, not just respected: 32 draws of 3 uniform components each
            assert v.max() > 0.8 * 0.2 * scale and w.max() > 0.8 * 10.0 * scale


def test_interrupted_checkpoint_write_never_replaces_a_good_one(tmp_path, monkeypatch):
    good = ppo.train(TRACK, TINY, tmp_path, iterations=1, progress=False)
    before = good.read_bytes()
    runner = ppo.runner_for_checkpoint(good, n_envs=2)

    def broken_save(obj, fh, *args, **kwargs):
        fh.write(b"partial checkpoint bytes")
        raise KeyboardInterrupt  # killed mid-write

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(KeyboardInterrupt):
        runner.save(str(good))
    assert good.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".tmp" or ".tmp" in p.name) == []
    runner.env.close()


def test_checkpoint_errors_name_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        ppo.read_checkpoint(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        ppo.read_checkpoint(bad)
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not an avist_ma checkpoint"):
        ppo.read_checkpoint(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="agent.bogus"):
        ppo.train_cfg_from({**TINY, "bogus": 1})


def test_a_checkpoint_for_another_observation_layout_is_refused_by_name(tmp_path):
    ckpt = ppo.train(TRACK, {**TINY, "iterations": 1}, tmp_path / "run", seed=0, progress=False)
    state = torch.load(ckpt, weights_only=False)
    state["infos"]["env"]["observe_goal_velocity"] = not state["infos"]["env"].get(
        "observe_goal_velocity", False
    )  # 3 values more or less
    torch.save(state, tmp_path / "other_layout.pt")
    with pytest.raises(
        ValueError,
        match=r"other_layout.pt: its actor takes \d+ observation values, the env it was trained on gives \d+ now",
    ):
        ppo.load_policy(tmp_path / "other_layout.pt")


def test_a_policy_flown_on_an_env_with_another_observation_size_is_refused_by_name(tmp_path):
    policy = ppo.load_policy(ppo.train(TRACK, {**TINY, "iterations": 1}, tmp_path / "run", seed=0, progress=False))
    with pytest.raises(ValueError, match=r"reads observations of size 23, the env gives 26"):
        policy.act(None, np.zeros((1, 2, 26), dtype=np.float32))


def test_a_sampled_policy_draws_its_gaussian_and_repeats_its_draws_after_reset(tmp_path):
    """``sample_seed``: actions are the mean action plus the actor's learned std times normal noise (standardized,
    the residuals of 3,200 draws have mean ~0 and std ~1 per action), and a reset replays the same draws."""
    ckpt = ppo.train(TRACK, TINY, tmp_path, iterations=1, progress=False)
    mean_policy, sampled = ppo.load_policy(ckpt), ppo.load_policy(ckpt, sample_seed=3)
    obs = np.random.default_rng(0).normal(size=(200, 2, 23)).astype(np.float32)
    mean, std = mean_policy.act(None, obs), sampled.std().numpy()
    assert std.shape == (8,) and (std > 0).all()
    sampled.reset()
    draws = np.stack([sampled.act(None, obs) for _ in range(8)])  # [8, 200, 2, 8]
    z = ((draws - mean) / std).reshape(-1, 8)
    assert np.abs(z.mean(axis=0)).max() < 0.1 and np.abs(z.std(axis=0) - 1.0).max() < 0.1
    sampled.reset()
    np.testing.assert_array_equal(sampled.act(None, obs), draws[0])
    np.testing.assert_array_equal(mean_policy.act(None, obs), mean)  # no sample_seed: the mean, every time


def test_exported_policy_matches_the_checkpoint_policy(tmp_path):
    ckpt = ppo.train(TRACK, TINY, tmp_path, iterations=1, progress=False)
    policy = ppo.load_policy(ckpt)
    jit = torch.jit.load(str(ppo.export_policy(ckpt, tmp_path / "export", "jit")))
    obs = np.random.default_rng(0).normal(size=(3, 2, 23)).astype(np.float32)
    expected = policy.act(None, obs).reshape(6, 8)
    got = jit(torch.as_tensor(obs.reshape(6, 23))).detach().numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)


def _recompute(traj: Trajectory) -> dict:
    """The report's headline numbers, recomputed here from the saved arrays by other means."""
    pos = np.sqrt(((traj.goal_position - traj.position) ** 2).sum(-1))
    w, x, y, z = np.moveaxis(traj.quaternion, -1, 0)
    body_x = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1)  # R[:, 0]
    body_y = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1)
    body_z = np.cross(body_x, body_y)
    trace = sum((b * traj.goal_rotation[..., :, c]).sum(-1) for c, b in enumerate((body_x, body_y, body_z)))
    ori = np.degrees(np.arccos(np.clip((trace - 1) / 2, -1, 1)))
    thrust = traj.thrust_fraction * traj.max_thrust[None, :, :, None]
    dv = thrust.sum(axis=(0, 3)) * traj.dt / traj.mass
    return {
        "pos_mean": pos.mean(axis=(0, 1)),
        "pos_max": pos.max(axis=(0, 1)),
        "pos_final": pos[-1].mean(0),
        "ori_mean": ori.mean(axis=(0, 1)),
        "dv": dv.mean(0),
        "collisions": traj.collided.sum(),
    }


@pytest.mark.slow  # 16 s with its video; test_fuel checks the fuel metrics by default
def test_eval_report_of_the_controller_has_every_file_and_consistent_metrics(tmp_path):
    cfg = EnvConfig(task="inspect", target="venus_express", n_agents=2, morphologies=("3U", "6U"), episode_seconds=20.0)
    metrics = evaluate(cfg, make_policy("controller"), tmp_path, n_envs=1, video=True)
    promised = {
        "metrics.json",
        "trajectory.npz",
        "path_orbit.png",
        "errors.png",
        "coverage.png",
        "fuel.png",
        "heatmap.png",
        "coverage.ply",
        "team_paths.png",
        "camera_frames.png",
        "video.mp4",
    }
    assert promised <= {p.name for p in tmp_path.iterdir()} and set(metrics["files"]) == promised
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    traj = Trajectory.load(tmp_path / "trajectory.npz")
    assert compute_metrics(traj) == {
        k: v
        for k, v in on_disk.items()
        if k
        not in ("files", "policy", "farthest_from_target_m", "farthest_beyond_box_along_an_axis_m", "camera_on_target")
    }
    lo, hi = get_target("venus_express").mesh.bounds
    gap = np.maximum(lo - traj.position, 0.0) + np.maximum(traj.position - hi, 0.0)  # per axis, outside the box
    assert on_disk["farthest_from_target_m"] == pytest.approx(np.sqrt((gap**2).sum(-1)).max(), rel=1e-9)
    assert on_disk["farthest_beyond_box_along_an_axis_m"] == pytest.approx(gap.max(), rel=1e-9)
    ref = _recompute(traj)
    np.testing.assert_allclose(on_disk["position_error_mean_m"]["per_agent"], ref["pos_mean"], rtol=1e-9)
    np.testing.assert_allclose(on_disk["position_error_max_m"]["per_agent"], ref["pos_max"], rtol=1e-9)
    np.testing.assert_allclose(on_disk["position_error_final_m"]["per_agent"], ref["pos_final"], rtol=1e-9)
    np.testing.assert_allclose(
        on_disk["orientation_error_mean_deg"]["per_agent"], ref["ori_mean"], rtol=1e-6, atol=1e-6
    )
    np.testing.assert_allclose(on_disk["delta_v_m_s"]["per_agent"], ref["dv"], rtol=1e-9)
    np.testing.assert_allclose(
        on_disk["delta_v_m_s"]["per_agent"], traj.fuel_delta_v.mean(0), rtol=1e-9
    )  # the world's own bookkeeping
    assert on_disk["collisions"]["total"] == ref["collisions"] == 0
    cov = on_disk["coverage"]
    assert 0 < cov["total_final"] <= cov["reachable_final"] <= 1 and np.all(np.diff(traj.coverage_reachable[:, 0]) >= 0)
    assert on_disk["min_target_distance_m"]["min"] > 0
    fuel = on_disk["fuel"]  # the inspect task's default budget, and what each craft spent of it
    assert fuel["budget_m_s"]["mean"] == 10.0 and fuel["reserve_m_s"] == 2.0 and fuel["over_budget_crafts"] == 0
    np.testing.assert_allclose(fuel["spent_m_s"]["per_agent"], traj.fuel_delta_v.mean(0), rtol=1e-9)
    spent, seen = fuel["coverage_over_delta_v"]["delta_v_m_s"], fuel["coverage_over_delta_v"]["coverage_reachable"]
    assert (
        spent[0] == 0.0
        and np.all(np.diff(spent) >= 0)
        and np.all(np.diff(seen) >= 0)
        and seen[-1] == round(cov["reachable_final"], 4)
    )


@pytest.mark.slow  # 10 s: two 600 s episodes
def test_a_decision_level_report_flies_the_scripted_orbits_beside_it(tmp_path):
    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        goal="learned",
        n_agents=2,
        morphologies=("3U", "6U"),
        episode_seconds=8.0,
    )
    metrics = evaluate(cfg, make_policy("greedy"), tmp_path / "greedy", n_envs=1, seed=4)
    orbits = evaluate(replace(cfg, goal="orbit"), make_policy("controller"), tmp_path / "orbits", n_envs=1, seed=4)
    assert metrics["baseline"]["goal"] == "orbit"
    assert metrics["baseline"]["coverage"] == orbits["coverage"]  # the same seeded episode, flown on its own
    assert {"coverage.png", "heatmap.png", "team_paths.png"} <= set(metrics["files"])


def test_the_learner_registry_finds_each_learner_and_names_the_known_ones(cli):
    from avist_ma.agents.learners import LEARNERS, get_learner

    assert set(LEARNERS) >= {"ppo", "dreamer", "td3"}
    for name in LEARNERS:
        api = get_learner(name).api()
        for fn in ("check_agent_config", "train", "wrote", "checkpoint_summary", "load_policy"):
            assert callable(getattr(api, fn)), f"{name} lacks {fn}"
        assert not api.wrote({"something": "else"})
    with pytest.raises(ValueError, match=r"no learner called 'td4'; known: \['dreamer', 'ppo', 'td3', 'value_map'\]"):
        get_learner("td4")
    res = cli("train", "agent=controller")
    assert res.returncode == 2 and "does not train" in res.stderr and "'ppo'" in res.stderr
    res = cli("train", "agent=td3", "iterations=10")  # PPO's own count beside agent_steps=
    assert res.returncode == 2 and "iterations= is for agent=ppo; td3 counts agent_steps=" in res.stderr


def test_the_console_script_runs_in_a_fresh_process():
    """The one CLI test in a subprocess: ``python -m avist_ma.cli`` starts, and a usage error exits 2, named."""
    res = subprocess.run([sys.executable, "-m", "avist_ma.cli", "--help"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "train" in res.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "avist_ma.cli", "train", "env.n_agnets=3"], capture_output=True, text=True, timeout=300
    )
    assert bad.returncode == 2 and "env.n_agnets" in bad.stderr


@pytest.mark.parametrize(
    "args, key",
    [
        (["train", "env.n_agnets=3"], "env.n_agnets"),
        (["eval", "env.goal=zigzag"], "goal"),
        (["train", "agent.foo=1"], "agent.foo"),
        (["train", "target=nowhere"], "target"),
        (["eval", "envs=two"], "envs"),
    ],
)
def test_cli_bad_override_fails_naming_the_key(args, key, cli):
    res = cli(*args)
    assert res.returncode != 0 and key in res.stderr, res.stderr


def test_cli_help_and_eval(tmp_path, cli):
    for cmd in ("train", "eval", "render", "bench", "rollout"):
        res = cli(cmd, "--help")
        assert res.returncode == 0 and res.stdout.strip(), cmd
    res = cli("eval", "policy=controller", "pattern=circle", "seconds=5", f"out={tmp_path}")
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "metrics.json").read_text())["goal"] == "circle"


def test_cli_eval_of_a_checkpoint_rebuilds_its_task(tmp_path, cli):
    cfg = EnvConfig(
        task="track", goal="circle", n_agents=2, morphologies=("1U", "12U"), episode_seconds=5.0, spawn_box=7.5
    )
    ckpt = ppo.train(cfg, TINY, tmp_path / "run", iterations=1, progress=False)
    res = cli("eval", f"checkpoint={ckpt}", "seconds=2", f"out={tmp_path / 'report'}")
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert (m["goal"], m["morphologies"], m["steps"]) == (
        "circle",
        ["1U", "12U"],
        20,
    )  # the checkpoint's task, the override's length
    assert cli("eval", f"checkpoint={tmp_path / 'nope.pt'}").returncode == 2


def test_nan_from_the_env_stops_training_with_a_clear_error(tmp_path):
    """rsl-rl's own NaN check runs in our loop: a poisoned observation stops training, names the
    observation group, and leaves no final checkpoint behind."""
    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    env = AvistRslRlEnv(TRACK, n_envs=2, seed=0, reward_scale=0.01)
    real, calls = env.step, []

    def poisoned(actions):
        obs, rewards, dones, extras = real(actions)
        calls.append(1)
        if len(calls) == 5:
            obs["policy"][0, 3] = float("nan")
        return obs, rewards, dones, extras

    env.step = poisoned
    runner = ppo.AvistRunner(env, ppo.train_cfg_from(TINY), log_dir=str(tmp_path), progress=False)
    with pytest.raises(ValueError, match="observation group 'policy'.*NaN"):
        runner.learn(3)
    assert len(calls) == 5 and not (tmp_path / "checkpoint.pt").exists()
    env.close()


def test_a_signal_stops_training_after_an_iteration_with_a_checkpoint_that_resumes(tmp_path):
    import os
    import signal

    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    env = AvistRslRlEnv(TRACK, n_envs=2, seed=0, reward_scale=0.01)
    real, calls = env.step, []

    def step(actions):  # SIGTERM in the middle of the second iteration's rollout (8 steps each)
        calls.append(1)
        if len(calls) == 11:
            os.kill(os.getpid(), signal.SIGTERM)
        return real(actions)

    env.step = step
    runner = ppo.AvistRunner(env, ppo.train_cfg_from(TINY), log_dir=str(tmp_path), progress=False)
    handler = signal.getsignal(signal.SIGTERM)
    with pytest.raises(
        KeyboardInterrupt, match="SIGTERM at 64 agent-steps"
    ):  # without the handler: mid-rollout, no checkpoint
        runner.learn(100)
    assert signal.getsignal(signal.SIGTERM) is handler  # the caller's handler is back
    assert len(calls) == 16  # the iteration it came in finished: rollout and update
    state = ppo.read_checkpoint(tmp_path / "checkpoint.pt")
    assert state["iter"] == 2 and state["infos"]["agent_steps"] == 2 * 8 * 4
    resumed = ppo.runner_for_checkpoint(tmp_path / "checkpoint.pt", n_envs=2)
    for a, b in zip(runner.alg.get_policy().parameters(), resumed.alg.get_policy().parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)  # the update of the stopped iteration is in the checkpoint
    env.close(), resumed.env.close()


def test_a_huge_finite_action_keeps_rewards_and_observations_finite():
    """Actions are clipped to env.action_clip before any cost reads them: 1e300 cannot overflow a reward."""
    from avist_ma.envs import BatchedEnv

    for cfg in (TRACK, EnvConfig(task="inspect", target="venus_express", n_agents=2, goal="circle")):
        env = BatchedEnv(cfg, n_envs=2, seed=0)
        huge = np.full((2, cfg.n_agents, 8), 1e300)
        huge[0, 0] = -1e300
        res = env.step(huge)
        assert np.isfinite(res.reward).all() and np.isfinite(res.observation).all()
        assert all(np.isfinite(v).all() for v in res.info["reward_terms"].values())
        np.testing.assert_allclose(res.observation[..., :8], np.clip(huge, -10.0, 10.0))  # the clipped action, observed
        # the excess beyond [-1, 1] of a clipped action: (10 - 1)^2 per thruster, by hand
        scale = env.reward_params.tracking_scale
        np.testing.assert_allclose(
            res.info["reward_terms"]["raw_action"], scale * env.reward_weights["raw_action"] * 81.0
        )
        env.close()


def test_a_run_stopped_by_a_signal_ends_with_one_line_naming_its_checkpoint(tmp_path, cli, monkeypatch):
    """Ctrl-C or SIGTERM during ``avist-ma train``: the learner has written its checkpoint and raised
    TrainingStopped; the CLI says where the checkpoint is, on one line, and exits 130 (no traceback)."""
    from avist_ma.agents import ppo
    from avist_ma.agents.training import TrainingStopped

    def stopped(env_config, agent, run_dir, **kwargs):
        raise TrainingStopped("SIGTERM", 4096, Path(run_dir) / "checkpoint.pt")

    monkeypatch.setattr(ppo, "train", stopped)
    res = cli("train", "agent=ppo", "task=track", f"run_dir={tmp_path / 'run'}")
    assert res.returncode == 130 and "Traceback" not in res.stderr + res.stdout
    last = res.stdout.strip().splitlines()[-1]
    assert last == (
        f"avist-ma train: training stopped by SIGTERM at 4,096 agent-steps; {tmp_path / 'run' / 'checkpoint.pt'} "
        f"holds it: resume from there"
    )
