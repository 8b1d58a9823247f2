"""The classical controller: thrust allocation against an independent LP, trajectory tracking, station keeping."""

import numpy as np
import pytest
from conftest import MORPHS
from scipy.optimize import linprog

from avist_ma.envs import BatchedEnv, EnvConfig
from avist_ma.pilots.controller import ControllerConfig, ThrustAllocator, TrackingController
from avist_ma.sim.disturbances import PushConfig
from avist_ma.sim.rotations import quat_to_matrix
from avist_ma.sim.world import World, WorldConfig


def _fuel_lp(m, wrench):
    """Least total thrust producing ``wrench`` exactly with thrusts in [0, P] (scipy's LP), or None."""
    res = linprog(np.ones(8), A_eq=m.wrench_matrix, b_eq=wrench, bounds=[(0, m.max_thrust)] * 8, method="highs")
    return res.x if res.status == 0 else None


@pytest.mark.parametrize("m", MORPHS, ids=lambda m: m.name)
def test_allocation_is_exact_and_least_thrust_when_reachable(m):
    rng = np.random.default_rng(0)
    alloc = ThrustAllocator()
    truth = rng.uniform(0, m.max_thrust, (64, 8)) * (rng.random((64, 8)) < 0.6)  # reachable by construction
    wrench = truth @ m.wrench_matrix.T
    f = alloc([[m] * 64], wrench[None])[0]
    assert f.min() >= 0 and f.max() <= m.max_thrust * (1 + 1e-12)
    np.testing.assert_allclose(f @ m.wrench_matrix.T, wrench, atol=1e-9 * m.max_thrust)
    for row, w in zip(f, wrench):
        best = _fuel_lp(m, w)
        assert best is not None and row.sum() <= best.sum() + 1e-9


@pytest.mark.parametrize("m", MORPHS, ids=lambda m: m.name)
def test_allocation_out_of_reach_keeps_the_wrench_direction(m):
    rng = np.random.default_rng(1)
    wrench = rng.normal(size=(32, 6)) * np.r_[np.full(3, 10 * m.max_thrust), np.full(3, m.max_thrust)]
    f = ThrustAllocator()([[m] * 32], wrench[None])[0]
    assert f.min() >= 0 and np.isclose(f.max(axis=1), m.max_thrust).all()  # as far as the box allows
    got = f @ m.wrench_matrix.T
    cos = (got * wrench).sum(1) / np.linalg.norm(got, axis=1) / np.linalg.norm(wrench, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def _errors(env):
    d = np.linalg.norm(env.goal_position - env.world.position, axis=-1)
    rel = np.einsum("nkji,nkjl->nkil", quat_to_matrix(env.world.quaternion), env.goal_rotation)
    ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    return d, ang


def test_controller_tracks_the_capsule_for_every_morphology():
    """Capsule L = 10 m, r = 2 m at 0.25 m/s, one lap and a bit; errors averaged after a 20 s spawn transient
    (random initial attitude, velocity and spin, as in the reference reset)."""
    env = BatchedEnv(
        EnvConfig(task="track", goal="capsule", goal_speed=0.25, n_agents=4, episode_seconds=140.0, auto_reset=False),
        n_envs=2,
        seed=0,
    )
    assert [m.name for m in env.world.morphologies[0]] == ["1U", "3U", "6U", "12U"]
    ctrl = TrackingController()
    pos, ori = [], []
    for _ in range(env.max_steps - 1):
        env.step(ctrl.act(env))
        d, a = _errors(env)
        pos.append(d)
        ori.append(a)
    pos, ori = np.array(pos)[200:], np.array(ori)[200:]
    assert pos.mean(axis=0).max() <= 0.1, pos.mean(axis=0)
    assert ori.mean(axis=0).max() <= 5.0, ori.mean(axis=0)
    env.close()


def test_station_keeping_recovers_from_each_default_push_within_5_s():
    n, team = 4, ["1U", "3U", "6U", "12U"]
    world = World(n, team, WorldConfig(pushes=PushConfig(enabled=True)), seed=0)
    goal = np.array([[3.0 * j, 0.0, 0.0] for j in range(4)])[None].repeat(n, 0)
    world.reset(np.arange(n), position=goal, quaternion=np.tile([1.0, 0, 0, 0], (n, 4, 1)))
    ctrl = TrackingController()
    goal_rot = np.tile(np.eye(3), (n, 4, 1, 1))
    err, pushes = [], []
    for _ in range(900):
        pushes.append(world.push_count.copy())
        world.step(
            ctrl.command(
                world.morphologies,
                world.step_count,
                world.control_dt,
                world.position,
                world.quaternion,
                world.linear_velocity,
                world.angular_velocity_body,
                goal,
                goal_rot,
            )
        )
        err.append(np.linalg.norm(world.position - goal, axis=-1))
    err, pushes = np.array(err), np.array(pushes)
    checked = 0
    for i in range(n):
        for j in range(4):
            starts = np.flatnonzero(np.diff(pushes[:, i, j]) > 0) + 1
            ends = list(starts[1:]) + [len(err)]
            for s0, nxt in zip(starts, ends):
                if nxt - s0 <= 50:
                    continue
                assert err[s0 + 50 : nxt, i, j].max() <= 0.1, (team[j], s0, err[s0 + 50 : nxt, i, j].max())
                checked += 1
            assert err[: starts[0], i, j].max() < 1e-6  # before any push it holds exactly
    assert checked >= 4 * n * 3  # every agent was pushed several times
    world.close()


@pytest.mark.parametrize("feedforward", [True, False])
def test_a_goal_at_constant_velocity_is_tracked_exactly_or_with_the_position_loops_lag(feedforward):
    """Goal moving at v along x: fed forward, the craft sits on it; without the translation feed-forward the position
    loop alone carries it, so in steady state (wn / 2) e = v: a lag of 2 v / wn behind the goal, no thrust along x."""
    n, team, v = 1, ["1U", "3U", "6U", "12U"], 0.05
    world = World(n, team, WorldConfig(), seed=0)
    start = np.array([[3.0 * j, 0.0, 0.0] for j in range(4)])[None]
    world.reset(np.arange(n), position=start, quaternion=np.tile([1.0, 0, 0, 0], (n, 4, 1)))
    cfg = ControllerConfig(translation_feedforward=feedforward)
    ctrl, goal_rot, dt = TrackingController(cfg), np.tile(np.eye(3), (n, 4, 1, 1)), world.control_dt
    for step in range(int(60.0 / dt)):  # many time constants of the 1 s position loop
        goal, seen_from = start + np.array([v * step * dt, 0.0, 0.0]), world.position.copy()
        world.step(
            ctrl.command(
                world.morphologies,
                world.step_count,
                dt,
                world.position,
                world.quaternion,
                world.linear_velocity,
                world.angular_velocity_body,
                goal,
                goal_rot,
            )
        )
    expected = 0.0 if feedforward else 2 * v / cfg.position_bandwidth
    np.testing.assert_allclose((goal - seen_from)[..., 0], expected, atol=1e-6)  # the lag the last command saw
    np.testing.assert_allclose(world.linear_velocity, np.broadcast_to([v, 0.0, 0.0], (n, 4, 3)), atol=1e-6)
    world.close()


def test_controller_config_is_validated():
    with pytest.raises(ValueError, match="position_bandwidth"):
        ControllerConfig(position_bandwidth=0.0)
    with pytest.raises(ValueError, match="authority_fraction"):
        ControllerConfig(authority_fraction=1.5)
