"""Task envs: adapter conformance, determinism, goals, observation and reward terms, collisions."""

import copy
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import render_or_skip
from pettingzoo.test import parallel_api_test, parallel_seed_test

import avist_ma.envs  # noqa: F401 - registers the gymnasium ids
from avist_ma.envs import BatchedEnv, EnvConfig, observations, rewards
from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv
from avist_ma.envs.paths import PATTERNS, PathGoals, look_rotation, pattern_polyline
from avist_ma.sim.rotations import quat_to_matrix


@pytest.mark.parametrize("task", ["track", "inspect"])
@pytest.mark.parametrize("n_agents", [1, pytest.param(3, marks=pytest.mark.slow), 6])  # 3 inspecting agents: 10 s
def test_pettingzoo_api_and_seed(task, n_agents):
    cfg = EnvConfig(task=task, n_agents=n_agents)
    parallel_api_test(AvistParallelEnv(cfg), num_cycles=30)
    parallel_seed_test(lambda: AvistParallelEnv(cfg))


@pytest.mark.parametrize("task", ["track", "inspect"])
def test_same_seed_same_1000_steps(task):
    cfg = EnvConfig(task=task, n_agents=3)
    envs = [AvistParallelEnv(cfg) for _ in range(2)]
    outs = [e.reset(seed=42)[0] for e in envs]
    np.testing.assert_array_equal(np.stack(list(outs[0].values())), np.stack(list(outs[1].values())))
    rng = np.random.default_rng(0)
    for _ in range(1000):
        if not envs[0].agents:
            break
        act = {a: rng.uniform(-1, 1, 8).astype(np.float32) for a in envs[0].agents}
        r0, r1 = envs[0].step(act), envs[1].step(act)
        for a in r0[0]:
            np.testing.assert_array_equal(r0[0][a], r1[0][a])
            assert r0[1][a] == r1[1][a]
    assert envs[0].core.world.step_count[0] > 100


@pytest.mark.parametrize("env_id", ["avist_ma/Track-v0", "avist_ma/Inspect-v0"])
def test_gymnasium_check_env(env_id):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box observations are intended
        check_env(gym.make(env_id).unwrapped)


def test_rsl_rl_runner_learns_two_iterations_with_a_collision(tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    env = AvistRslRlEnv(
        EnvConfig(task="inspect", target="venus_express", n_agents=2, episode_seconds=30.0), n_envs=2, seed=0
    )
    assert env.num_envs == 4
    centre = env.core.target.parts["bus"].centroid
    env.core.world.set_agent_state(0, 0, centre, [1.0, 0, 0, 0])  # inside the bus: collides at the first step
    cfg = {
        "num_steps_per_env": 8,
        "save_interval": 50,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {
            "class_name": "PPO",
            "learning_rate": 1e-3,
            "num_learning_epochs": 1,
            "num_mini_batches": 2,
            "clip_param": 0.2,
            "gamma": 0.99,
            "lam": 0.95,
            "value_loss_coef": 1.0,
            "entropy_coef": 0.005,
            "max_grad_norm": 1.0,
            "schedule": "fixed",
            "desired_kl": 0.01,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": [32, 32],
            "activation": "elu",
            "obs_normalization": True,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0},
        },
        "critic": {"class_name": "MLPModel", "hidden_dims": [32, 32], "activation": "elu", "obs_normalization": True},
    }
    collisions = []
    step = env.step

    def spy(actions):
        out = step(actions)
        collisions.append(out[3]["log"]["/collisions"])
        # the critic group: each row's observation, then its env's global state (recomputed here from the env)
        policy, critic = out[0]["policy"].numpy(), out[0]["critic"].numpy()
        np.testing.assert_array_equal(critic[:, : policy.shape[1]], policy)
        np.testing.assert_array_equal(critic[:, policy.shape[1] :], np.repeat(env.core.state(), 2, axis=0))
        return out

    env.step = spy
    runner = OnPolicyRunner(env, copy.deepcopy(cfg), log_dir=None, device="cpu")
    runner.learn(num_learning_iterations=2)
    assert len(collisions) == 16 and collisions[0] > 0
    # the collided row respawned outside the target
    assert env.core.field.distance(env.core.world.position)[0, 0] > 0


def test_trajectories_constant_speed_closed_and_sized():
    sizes = {"circle": (10.0, 10.0), "rectangle": (8.0, 4.0), "capsule": (14.0, 4.0), "lissajous": (8.0, 8.0)}
    for pattern in PATTERNS:
        pts, length = pattern_polyline(pattern, n_points=2048)
        seg = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
        assert seg.max() / seg.mean() < 1.01 + (
            0.02 if pattern in ("rectangle", "capsule") else 0
        )  # corners cut chords
        np.testing.assert_allclose(seg.sum(), length, rtol=0.01)
        if pattern in sizes:
            np.testing.assert_allclose(np.ptp(pts, axis=0), sizes[pattern], rtol=0.01)
        if pattern == "lemniscate":
            np.testing.assert_allclose(np.ptp(pts[:, 0]), 14.0, rtol=0.01)
        if pattern == "spiral":
            np.testing.assert_allclose(np.linalg.norm(pts, axis=1).max(), 6.0, rtol=0.01)
        # goals move at constant speed: 0.25 m/s for 0.1 s steps, over a whole lap
        p3 = np.c_[pts, np.zeros(len(pts))][None, None]
        goals = PathGoals(p3, np.array([[length]]), speed=0.25)
        t = np.arange(0, length / 0.25, 0.1)
        path = np.array([goals.sample(np.array([s]))[0][0, 0] for s in t])
        step = np.linalg.norm(np.diff(path, axis=0), axis=1)
        corners = pattern in ("rectangle", "capsule")
        assert np.median(np.abs(step / 0.025 - 1)) < 0.01 and (corners or np.abs(step / 0.025 - 1).max() < 0.01)
        np.testing.assert_allclose(goals.sample(np.array([length / 0.25]))[0][0, 0], path[0], atol=1e-6)  # closed


@pytest.mark.parametrize("target", ["gateway", "venus_express"])
def test_orbits_and_patterns_stay_outside_standoff(target):
    for goal in ("orbit", "mixed", "random_walk"):
        env = BatchedEnv(EnvConfig(task="track", target=target, goal=goal, n_agents=4), n_envs=3, seed=1)
        for _ in range(50):
            env.step(np.full((3, 4, 8), -1.0))
            d = env.field.distance(env.goal_position)
            assert d.min() >= env.standoff, (goal, d.min())
        env.close()


def test_walk_goals_share_the_agents_field_query():
    """The env batches the goals' distance queries with the agents': the goals move exactly as
    a standalone random walk that queries the field itself, fed the same noise."""
    import copy

    env = BatchedEnv(EnvConfig(task="track", target="gateway", goal="random_walk", n_agents=4), n_envs=4, seed=2)
    alone = copy.deepcopy(env.goals.walk)
    drawn, draw = [], env.goals._walk_noise
    env.goals._walk_noise = lambda rngs: drawn.append(draw(rngs)) or drawn[-1]
    queried = 0
    for _ in range(200):
        env.step(np.full((4, 4, 8), -1.0))
        alone.advance(drawn[-1], env.field, env.standoff + 0.5)
        queried += int(alone._near.sum())
        np.testing.assert_array_equal(env.goals.walk.position, alone.position)
        np.testing.assert_array_equal(env.goals.walk.heading, alone.heading)
    assert queried > 0  # the field was consulted
    env.close()


def test_walk_speed_spread_spreads_episode_speeds():
    """The reference walk keeps every goal near 0.55 m/s (mean step 0.055 m per 0.1 s, smoothed);
    with a spread of 1 each episode's speed scales by U(0, 1): mean goal speeds then spread over [0, 0.55]."""
    speeds = {}
    for spread in (0.0, 1.0):
        env = BatchedEnv(EnvConfig(task="track", n_agents=2, walk_speed_spread=spread), n_envs=16, seed=0)
        v = []
        for _ in range(200):
            env.step(np.full((16, 2, 8), -1.0))
            v.append(np.linalg.norm(env.goal_velocity, axis=-1))
        speeds[spread] = np.array(v)[50:].mean(axis=(0, 2))  # per env, after the smoothing settles
        if spread:
            np.testing.assert_allclose(speeds[spread], 0.55 * env.goals._walk_speed[:, 0], rtol=0.15, atol=0.01)
        env.close()
    np.testing.assert_allclose(speeds[0.0], 0.55, rtol=0.08)
    assert speeds[1.0].min() < 0.15 and speeds[1.0].max() > 0.4
    with pytest.raises(ValueError, match="walk_speed_spread"):
        EnvConfig(walk_speed_spread=1.5)


def test_track_goals_look_along_the_path_or_at_the_target():
    """On ``task=track`` a goal's body x runs along its path; with ``look_at_target`` the camera's boresight points
    at the target's centre instead (``look_at=centre``: the direction is plain geometry), as the inspect task's do."""
    base = dict(task="track", target="venus_express", goal="orbit", n_agents=2)
    along = BatchedEnv(EnvConfig(**base), n_envs=2, seed=0)
    looking = BatchedEnv(EnvConfig(**base, look_at_target=True, look_at="centre"), n_envs=2, seed=0)
    for _ in range(5):
        for env in (along, looking):
            env.step(np.zeros((2, 2, 8)))
    heading = along.goals.velocity / np.linalg.norm(along.goals.velocity, axis=-1, keepdims=True)
    np.testing.assert_allclose(np.einsum("nki,nki->nk", along.goal_rotation[..., :, 0], heading), 1.0, atol=1e-6)
    np.testing.assert_array_equal(looking.goal_position, along.goal_position)  # the same paths, other attitudes
    to_centre = looking.target.mesh.bounds.mean(axis=0) - looking.goal_position
    to_centre /= np.linalg.norm(to_centre, axis=-1, keepdims=True)
    _, cam_rot = looking.config.coverage.camera.pose(looking.goal_position, looking.goal_rotation)
    np.testing.assert_allclose(np.einsum("nki,nki->nk", cam_rot[..., :, 0], to_centre), 1.0, atol=1e-6)
    for env in (along, looking):
        env.close()
    with pytest.raises(ValueError, match="look_at_target"):
        EnvConfig(task="track", target="venus_express", look_at_target=True)  # a random walk has no target to face
    with pytest.raises(ValueError, match="look_at_target"):
        EnvConfig(task="track", goal="capsule", look_at_target=True)  # no target


def _spawn_check(target, n=1000):
    env = BatchedEnv(EnvConfig(task="track", target=target, goal="orbit", n_agents=6), n_envs=n, seed=3)
    status = env.checker.check(env.world.position, env.world.quaternion, env.world.morphologies)
    assert not status.collided.any()
    assert status.target_distance.min() >= env.standoff * 0.5
    pos = env.world.position
    gaps = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + np.eye(6) * 1e9
    assert gaps.min() >= env.config.min_separation
    env.close()


@pytest.mark.parametrize(
    "target", ["gateway", pytest.param("iss", marks=pytest.mark.slow), "venus_express"]
)  # the ISS's field takes most of a minute to build: the default run keeps the other two
def test_thousand_spawns_collision_free(target):
    _spawn_check(target)


def test_tracking_observation_by_hand():
    env = BatchedEnv(EnvConfig(task="track", n_agents=1), n_envs=1, seed=0)
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])  # 90 deg about z: body x = world y
    env.world.reset(
        [0],
        position=np.array([[[1.0, 2.0, 3.0]]]),
        quaternion=q[None, None],
        linear_velocity=np.array([[[1.0, 0, 0]]]),
        angular_velocity=np.array([[[0, 0, 0.5]]]),
    )
    env.sync()
    env.set_goal(0, 0, [1.0, 4.0, 3.0], np.eye(3))
    env.previous_action = np.full((1, 1, 8), 0.5)
    obs = env.observe()[0, 0]
    np.testing.assert_allclose(obs[:8], 0.5)
    np.testing.assert_allclose(obs[8:11], [0, -1, 0], atol=1e-12)  # world +x seen from a body turned 90 deg left
    np.testing.assert_allclose(obs[11:14], [0, 0, 0.5], atol=1e-12)
    np.testing.assert_allclose(obs[14:17], [2, 0, 0], atol=1e-6)  # the goal is straight ahead, 2 m
    # R_rel = R^T: columns of the world axes in the body frame
    np.testing.assert_allclose(obs[17:23], [0, -1, 0, 1, 0, 0], atol=1e-6)
    env.close()


def test_goal_velocity_observation():
    """With ``observe_goal_velocity`` the observation ends in the goal's velocity, body frame:
    on a capsule at 0.25 m/s its norm is the speed and it points along the path; on random
    walks it is the goal's last step over the control period."""
    env = BatchedEnv(
        EnvConfig(task="track", n_agents=2, goal="capsule", goal_speed=0.25, observe_goal_velocity=True),
        n_envs=2,
        seed=1,
    )
    assert env.observation_size == 26
    dt = env.world.control_dt
    for _ in range(5):
        before = env.goal_position.copy()
        result = env.step(np.full((2, 2, 8), -1.0))
        rotation = quat_to_matrix(env.world.quaternion)
        world_v = np.einsum("nkij,nkj->nki", rotation, result.observation[..., 23:26])  # back to the world frame
        np.testing.assert_allclose(np.linalg.norm(world_v, axis=-1), 0.25, rtol=1e-5)
        np.testing.assert_allclose(world_v, (env.goal_position - before) / dt, atol=0.25 * 0.02)  # chord vs tangent
    walk = BatchedEnv(EnvConfig(task="track", n_agents=2, observe_goal_velocity=True), n_envs=2, seed=1)
    for _ in range(5):
        before = walk.goal_position.copy()
        result = walk.step(np.full((2, 2, 8), -1.0))
        rotation = quat_to_matrix(walk.world.quaternion)
        world_v = np.einsum("nkij,nkj->nki", rotation, result.observation[..., 23:26])
        np.testing.assert_allclose(world_v, (walk.goal_position - before) / dt, atol=1e-5)
    assert (
        BatchedEnv(EnvConfig(task="track", n_agents=1), n_envs=1).observation_size == 23
    )  # off by default: the paper's 23


def _weighted(weights, action, u, u_prev, offset, rel, omega=None, **params):
    """Tracking terms through the registry, as the env computes them."""
    p = rewards.RewardParams(**params)
    omega = np.zeros(offset.shape) if omega is None else omega
    inputs = rewards.RewardInputs(
        p,
        action,
        u,
        u_prev,
        offset,
        rel,
        omega,
        np.full(offset.shape[:-1], np.inf),
        np.full(offset.shape[:-1], np.inf),
        1.0,
        np.zeros(offset.shape[:-1], bool),
    )
    return rewards.weighted_terms(weights, p, inputs)


REFERENCE = {
    "action_rate": -16.0,
    "action_magnitude": -16.0,
    "position_tracking": -2.0,
    "position_precision": 16.0,
    "orientation": 64.0,
    "calm": 128.0,
    "attitude": 0.0,
    "raw_action": -0.1,
    "angular_rate": 0.0,
}
"""The paper's weights, written here independently of configs/task/track.yaml."""


def test_reward_terms_by_hand():
    assert EnvConfig(task="track").resolved_reward == REFERENCE  # the shipped config holds the paper's weights
    offset = np.array([[[0.03, 0.04, 0.0]]])
    rel = look_rotation(np.array([[[1.0, 0.1, 0.0]]]), np.array([0, 0, 1.0]))
    u = np.array([[[0.0, 0.5, 1.0, 0, 0, 0, 0, 0]]])
    u_prev = np.zeros((1, 1, 8))
    action = np.array([[[-3.0, 0.5, 1.5, -1, -1, -1, -1, -1]]])
    out = _weighted(REFERENCE, action, u, u_prev, offset, rel)
    precision = 1 - np.tanh(0.05 / 0.1)
    orient = precision * (1 - np.tanh(np.linalg.norm(rel[0, 0] - np.eye(3)) / 0.25))
    np.testing.assert_allclose(out["position_tracking"], -2 * 0.05**2)
    np.testing.assert_allclose(out["position_precision"], 16 * precision)
    np.testing.assert_allclose(out["orientation"], 64 * orient)
    np.testing.assert_allclose(out["action_magnitude"], -16 * (0.25 + 1) / 8)
    np.testing.assert_allclose(out["action_rate"], -16 * (0.25 + 1) / 8)
    np.testing.assert_allclose(out["calm"], 128 * orient * (1 - np.tanh(np.sqrt(1.25) / 0.2)))
    np.testing.assert_allclose(out["raw_action"], -0.1 * (4 + 0.25) / 8)
    spin = _weighted(
        {**REFERENCE, "angular_rate": -0.5}, action, u, u_prev, offset, rel, np.array([[[0.3, -0.4, 1.2]]])
    )
    np.testing.assert_allclose(spin["angular_rate"], -0.5 * (0.09 + 0.16 + 1.44))
    theta = np.arctan2(0.1, 1.0)  # rel turns by atan(0.1) about z
    np.testing.assert_allclose(
        _weighted({"attitude": -4.0}, action, u, u_prev, offset, rel)["attitude"], -4.0 * (1 - np.cos(theta)) / 2
    )
    np.testing.assert_allclose(out["attitude"], 0.0)  # off in the reference
    far = _weighted(REFERENCE, action, u, u_prev, np.array([[[10.0, 0, 0]]]), rel)
    assert far["position_tracking"][0, 0] == -16.0  # saturates at d^2 = 8 m^2
    half = _weighted(REFERENCE, action, u, u_prev, offset, rel, tracking_scale=0.5)
    for name in REFERENCE:
        np.testing.assert_allclose(half[name], 0.5 * out[name])  # the scale multiplies every tracking term
    # zero thrust costs nothing in the magnitude penalty, whatever the raw action below zero
    env = BatchedEnv(EnvConfig(task="track", n_agents=2), n_envs=1, seed=0)
    res = env.step(np.array([[[-1.0] * 8, [-0.3] * 8]]))
    assert np.all(res.info["reward_terms"]["action_magnitude"] == 0.0)
    env.close()


def test_inspect_goal_attitude_sees_the_target():
    env = BatchedEnv(EnvConfig(task="inspect", n_agents=2), n_envs=1, seed=0)
    import trimesh

    from avist_ma.sim.rotations import quat_to_matrix as q2m  # noqa: F401

    rot = env.goal_rotation[0]
    quats = []
    for r in rot:
        m = np.eye(4)
        m[:3, :3] = r
        quats.append(trimesh.transformations.quaternion_from_matrix(m))
    upd = env.coverage.update(env.goal_position, np.array(quats)[None], np.zeros(1))
    assert np.all(upd.views[0] > 0)
    env.close()


def test_collided_agent_leaves_pettingzoo_and_respawns_in_rows():
    pz = AvistParallelEnv(EnvConfig(task="inspect", target="venus_express", n_agents=2))
    pz.reset(seed=0)
    pz.core.world.set_agent_state(0, 1, pz.core.target.parts["bus"].centroid, [1.0, 0, 0, 0])
    _, rew, term, _, _ = pz.step({a: np.full(8, -1.0, dtype=np.float32) for a in pz.agents})
    assert term["cubesat_1"] and pz.agents == ["cubesat_0"]
    assert rew["cubesat_1"] <= pz.core.reward_weights["collision"]
    _, rew, _, _, infos = pz.step({"cubesat_0": np.full(8, -1.0, dtype=np.float32)})
    assert list(infos) == ["cubesat_0"]  # the agent that left gets no more rewards or infos
    assert np.isclose(sum(infos["cubesat_0"]["reward_terms"].values()), rew["cubesat_0"], rtol=1e-6)
    rows = BatchedEnv(EnvConfig(task="inspect", target="venus_express", n_agents=2), n_envs=1, seed=0)
    rows.world.set_agent_state(0, 1, rows.target.parts["bus"].centroid, [1.0, 0, 0, 0])
    res = rows.step(np.full((1, 2, 8), -1.0))
    assert res.terminated[0, 1] and rows.active.all()
    assert rows.field.distance(rows.world.position)[0, 1] > rows.standoff * 0.5
    rows.close()


def test_unseen_patch_area_kept_in_step_with_the_seen_mask():
    """The per-patch unseen area, updated from each coverage update's new faces, equals a
    recount from the tracker's seen mask, across updates and a reset of one env."""
    env = BatchedEnv(EnvConfig(task="inspect", n_agents=2, episode_seconds=4.0), n_envs=2, seed=0)
    rng = np.random.default_rng(0)
    for step in range(60):
        if step == 25:
            env.reset([1])
        env.step(rng.uniform(-1, 1, (2, 2, 8)))
        direct = np.stack(
            [
                np.bincount(
                    env.patches.face_patch,
                    weights=env.patches.face_weight * ~env.coverage.seen[i],
                    minlength=len(env.patches.centres),
                )
                for i in range(2)
            ]
        )
        np.testing.assert_allclose(env.patches.unseen_area, direct, atol=1e-9)
    assert env.coverage.seen.any()  # the cameras saw something, so the bookkeeping was exercised
    env.close()


def test_coverage_reward_sums_to_final_coverage():
    env = BatchedEnv(
        EnvConfig(task="inspect", target="venus_express", n_agents=3, episode_seconds=40.0), n_envs=2, seed=0
    )
    total = np.zeros((2, 3))
    for _ in range(env.max_steps - 1):
        res = env.step(np.full((2, 3, 8), -1.0))
        total += res.info["reward_terms"]["coverage"]
    final = env.coverage.coverage()
    assert final.min() > 0.0  # something was seen, so the sum is not trivially zero
    np.testing.assert_allclose(total, (env.reward_weights["coverage"] * final)[:, None].repeat(3, 1), rtol=1e-9)
    env.close()


def test_bad_input_names_the_problem():
    pz = AvistParallelEnv(EnvConfig(n_agents=2))
    pz.reset(seed=0)
    ok = np.zeros(8, dtype=np.float32)
    with pytest.raises(ValueError, match="no action for live agent"):
        pz.step({"cubesat_0": ok})
    with pytest.raises(ValueError, match="unknown agent"):
        pz.step({"cubesat_0": ok, "cubesat_1": ok, "cubesat_9": ok})
    with pytest.raises(ValueError, match="non-finite"):
        pz.step({"cubesat_0": np.full(8, np.nan), "cubesat_1": ok})
    with pytest.raises(ValueError, match="action of cubesat_1: non-finite value inf at index .3,"):
        pz.step({"cubesat_0": ok, "cubesat_1": np.r_[ok[:3], np.inf, ok[4:]]})
    with pytest.raises(ValueError, match="action of cubesat_0: expected a real"):
        pz.step({"cubesat_0": np.ones(8, dtype=bool), "cubesat_1": ok})
    with pytest.raises(ValueError, match="shape"):
        pz.step({"cubesat_0": np.zeros(7), "cubesat_1": ok})
    env = BatchedEnv(EnvConfig(n_agents=2), n_envs=2)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros((2, 3, 8)))
    for key, value in (
        ("task", "dance"),
        ("goal", "zigzag"),
        ("collision", "bounce"),
        ("n_agents", 0),
        ("episode_seconds", -1.0),
    ):
        with pytest.raises(ValueError, match=key):
            EnvConfig(**{key: value})


def test_render_returns_a_picture():
    env = AvistParallelEnv(EnvConfig(task="inspect", target="venus_express", n_agents=2), render_mode="rgb_array")
    env.reset(seed=0)
    frame = render_or_skip(env.render)
    assert frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


def test_free_space_render_shows_the_team():
    env = AvistParallelEnv(EnvConfig(task="track", n_agents=3), render_mode="rgb_array")
    env.reset(seed=1)
    frame = render_or_skip(env.render)
    overview = frame[:480]
    assert frame.dtype == np.uint8 and (overview.max(axis=2) > 30).sum() > 50  # the markers are drawn
    env.close()


def test_look_rotation_points_x_forward_with_z_nearest_up():
    rng = np.random.default_rng(0)
    forward = np.concatenate([rng.normal(size=(50, 3)), [[0.0, 0.0, 2.0], [0.0, 0.0, -1.0]]])  # the last two along up
    up = np.array([0.0, 0.0, 1.0])
    r = look_rotation(forward, up)
    assert np.allclose(r.swapaxes(-1, -2) @ r, np.eye(3), atol=1e-12) and np.allclose(np.linalg.det(r), 1.0)
    assert np.allclose(r[..., 0], forward / np.linalg.norm(forward, axis=1, keepdims=True))
    # body z is up less its component along x, normalized (world y takes up's place when x is along up)
    ref_up = np.where((np.abs(forward[:, 2]) / np.linalg.norm(forward, axis=1) > 0.999)[:, None], [0.0, 1.0, 0.0], up)
    x = r[..., 0]
    z = ref_up - (ref_up * x).sum(1, keepdims=True) * x
    assert np.allclose(r[..., 2], z / np.linalg.norm(z, axis=1, keepdims=True))


def test_look_rotation_is_a_rotation_in_every_degenerate_case():
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, -1.0, 0], [0, 0, 0]])
    forward = np.repeat(axes, len(axes), axis=0)  # every pair of axis / zero as forward and up
    up = np.tile(axes, (len(axes), 1))
    r = look_rotation(forward, up)
    assert np.allclose(r.swapaxes(-1, -2) @ r, np.eye(3), atol=1e-12) and np.allclose(np.linalg.det(r), 1.0)
    moving = np.abs(forward).sum(1) > 0
    np.testing.assert_allclose(r[moving, :, 0], forward[moving])  # x along any nonzero forward
    np.testing.assert_allclose(
        r[~moving, :, 0], np.broadcast_to([1.0, 0, 0], (int((~moving).sum()), 3))
    )  # world x otherwise
    same = (forward == [0, 1.0, 0]).all(1) & (up == [0, 1.0, 0]).all(1)  # along y with up along y: z takes up's place
    np.testing.assert_allclose(r[same, :, 2], [[0, 0, 1.0]])


def test_component_means_are_each_terms_mean():
    from avist_ma.envs.rewards import component_means

    parts = {"a": np.array([[1.0, 2.0], [3.0, 6.0]]), "b": np.array([[-4.0, 0.0], [0.0, 0.0]])}
    assert component_means(parts) == {"a": 3.0, "b": -1.0}


def test_inspect_observation_teammates_and_unseen_patch_by_hand():
    """The teammate rows hold each mate's offset and relative velocity in the agent's body frame,
    nearest first, a 1, and zeros past the flying mates; the unseen-patch values point at the
    nearest patch centre with unseen area, in the body frame, with its distance and unseen fraction."""
    env = BatchedEnv(EnvConfig(task="inspect", n_agents=3, neighbors=2), n_envs=1, seed=0)
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])  # 90 deg about z: body x = world y
    pos = np.array([[60.0, 0, 0], [60.0, 5, 0], [57.0, 0, 0]])  # mate 2 is 3 m away, mate 1 5 m
    vel = np.array([[0.1, 0, 0], [0.1, 0.2, 0], [0.0, 0, 0.3]])
    env.world.reset(
        [0],
        position=pos[None],
        quaternion=np.tile(q, (1, 3, 1)),
        linear_velocity=vel[None],
        angular_velocity=np.zeros((1, 3, 3)),
    )
    env.sync()
    r = quat_to_matrix(q)
    mates = env.observe()[0, 0, 27:41].reshape(2, 7)
    for row, b in zip(mates, (2, 1)):
        np.testing.assert_allclose(row[:3], r.T @ (pos[b] - pos[0]), atol=1e-5)
        np.testing.assert_allclose(row[3:6], r.T @ (vel[b] - vel[0]), atol=1e-6)
        assert row[6] == 1.0
    np.testing.assert_allclose(mates[0, :3], [0, 3, 0], atol=1e-5)  # world -x is body +y after the turn
    env.active[0, 2] = False  # a frozen mate is no longer seen: the nearest flying one moves up, then zeros
    mates = env.observe()[0, 0, 27:41].reshape(2, 7)
    np.testing.assert_allclose(mates[0, :3], r.T @ (pos[1] - pos[0]), atol=1e-5)
    assert np.all(mates[1] == 0.0)
    env.active[0, 2] = True

    only = 5  # one patch left with unseen area
    env.patches.unseen_area[:] = 0.0
    env.patches.unseen_area[0, only] = 0.25 * env.patches.reachable[only]
    unseen = env.observe()[0, 0, 42:47]
    offset = env.patches.centres[only] - pos[0]
    np.testing.assert_allclose(unseen[:3], r.T @ offset / np.linalg.norm(offset), atol=1e-6)
    np.testing.assert_allclose(unseen[3:], [np.linalg.norm(offset), 0.25], rtol=1e-6)
    env.patches.unseen_area[:] = 0.0  # all seen: nothing to point at
    assert np.all(env.observe()[0, :, 42:47] == 0.0)
    env.close()


def test_quat_to_matrix_matches_scipy_for_any_leading_shape():
    from scipy.spatial.transform import Rotation

    q = np.random.default_rng(0).normal(size=(5, 3, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    expected = (
        Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]]).as_matrix().reshape(5, 3, 3, 3)
    )  # scipy: (x, y, z, w)
    np.testing.assert_allclose(quat_to_matrix(q), expected, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(q[0, 0].astype(np.float32)), expected[0, 0], atol=1e-6)
    np.testing.assert_allclose(
        observations.to_body(expected, np.ones((5, 3, 3))),
        np.einsum("...ji,...j->...i", expected, np.ones((5, 3, 3))),
        atol=1e-12,
    )
