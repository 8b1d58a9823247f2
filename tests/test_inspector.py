"""The decision level of inspection (goal=learned): spaces in every adapter, goals outside the standoff,
the centralized critic's input, determinism, the classical inspectors, clear errors."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pettingzoo.test import parallel_api_test

import avist_ma
from avist_ma.coverage.assignment import ViewpointAssignment
from avist_ma.coverage.viewpoints import Viewpoints
from avist_ma.envs import EnvConfig
from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv
from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv
from avist_ma.envs.config import InspectorConfig
from avist_ma.envs.factory import build_core
from avist_ma.envs.inspector import InspectorEnv
from avist_ma.eval.policies import GreedyPolicy, RandomPolicy
from avist_ma.safety.sdf import SDFConfig

VENUS = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=3, episode_seconds=6.0)


def in_frame(env, vectors):
    """The actions that ask for ``vectors`` [N, K, 3] in the target frame (each agent's action frame)."""
    return np.einsum("nkji,nkj->nki", env.action_frame, vectors)


def test_the_decision_level_has_the_cores_interface_and_its_own_spaces():
    env = build_core(VENUS, n_envs=2, seed=0)
    assert isinstance(env, InspectorEnv) and env.action_size == 3 and env.decision_steps == 10 and env.max_steps == 6
    obs = env.reset()
    size = (
        3 + 1 + 3 + 7 * VENUS.neighbors + 1 + 5 * VENUS.inspector.patches + 5 * VENUS.inspector.viewpoints + 2
    )  # the layout, by hand (the last 2: the delta-v left and the time)
    assert obs.shape == (2, 3, size) == (2, 3, env.observation_size) and obs.dtype == np.float32
    res = env.step(np.zeros((2, 3, 3)))
    assert res.reward.shape == (2, 3)
    assert set(res.info["reward_terms"]) == {"coverage", "delta_v", "proximity", "collision"}
    assert np.all(res.info["coverage_reachable"] > 0)  # the cameras look at the surface from the first decision
    # observations relative to each agent: vectors in its action frame (its velocity; the best viewpoint straight
    # ahead), the surface distance beyond the standoff
    frame, sl = env.action_frame, env.observation_slices
    np.testing.assert_allclose(
        res.observation[..., sl["velocity"]], np.einsum("nkji,nkj->nki", frame, env.world.linear_velocity), atol=1e-6
    )
    np.testing.assert_allclose(
        res.observation[..., sl["surface_distance"]][..., 0],
        env.core.clearance.surface_distance - env.core.standoff,
        atol=1e-5,
    )
    seen_share = res.observation[..., sl["viewpoints"]].reshape(2, 3, -1, 5)[
        ..., 4
    ]  # each viewpoint's unseen share of its own view
    assert seen_share.max() > 0 and seen_share.max() <= 1.0 + 1e-6
    mates = res.observation[..., sl["teammates"]].reshape(2, 3, -1, 7)[
        ..., :3
    ]  # teammates: never beyond teammate_range
    gap = np.linalg.norm(env.world.position[:, :, None] - env.world.position[:, None], axis=-1)
    nearest = np.sort(gap + np.diag(np.full(3, np.inf)), axis=-1)[..., :2]  # two teammates each (rows past them zero)
    np.testing.assert_allclose(
        np.linalg.norm(mates[..., :2, :], axis=-1), np.minimum(nearest, env.config.inspector.teammate_range), rtol=1e-5
    )
    assert (nearest > env.config.inspector.teammate_range).any() and (
        nearest < env.config.inspector.teammate_range
    ).any()
    ahead = res.observation[..., sl["viewpoints"]][..., :3]
    np.testing.assert_allclose(
        ahead[np.abs(ahead).sum(-1) > 0],
        np.broadcast_to([1.0, 0.0, 0.0], ahead[np.abs(ahead).sum(-1) > 0].shape),
        atol=1e-6,
    )
    # the centralized critic's input: every agent's observation, their positions and the team coverage
    state = env.state(res.observation)
    assert state.shape == (2, 3 * size + 3 * 3 + 1)
    np.testing.assert_array_equal(state[:, : 3 * size], res.observation.reshape(2, -1))
    np.testing.assert_allclose(state[:, 3 * size : -1], env.world.position.reshape(2, -1), rtol=1e-6)
    np.testing.assert_allclose(state[:, -1], res.info["coverage_reachable"], rtol=1e-6)
    env.close()


def test_every_adapter_serves_the_inspector():
    pz = AvistParallelEnv(VENUS, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(pz, num_cycles=8)
    assert pz.action_space("cubesat_0").shape == (3,) and pz.state().shape == (3 * (pz.core.observation_size + 3) + 1,)
    pz.close()
    rows = AvistRslRlEnv(VENUS, n_envs=2, seed=0)
    obs = rows.get_observations()
    assert rows.num_actions == 3 and obs["policy"].shape == (6, rows.core.observation_size)
    assert obs["critic"].shape == (6, rows.core.observation_size * 4 + 3 * 3 + 1)  # own observation + the global state
    import torch

    obs, rew, done, extras = rows.step(torch.zeros(6, 3))
    assert rew.shape == (6,) and done.shape == (6,)
    rows.close()
    gym_env = avist_ma.make(
        ["task=inspect", "target=venus_express", "env.goal=learned", "env.n_agents=1", "env.episode_seconds=3"],
        adapter="gymnasium",
    )
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(gym_env, skip_render_check=True)
    gym_env.close()


_ENVS = {}


def _inspector(target: str) -> InspectorEnv:
    """One env per target for the property test (building the coverage model is the slow part)."""
    if target not in _ENVS:
        _ENVS[target] = InspectorEnv(
            EnvConfig(task="inspect", target=target, goal="learned", n_agents=2, episode_seconds=60.0), n_envs=2, seed=0
        )
    return _ENVS[target]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.sampled_from(["venus_express", "gateway"]))
def test_goals_never_come_inside_the_standoff(seed, target):
    goals_stay_outside_the_standoff(seed, target)


@pytest.mark.slow  # the ISS's distance field takes most of a minute to build
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1))
def test_goals_never_come_inside_the_standoff_of_the_iss(seed):
    goals_stay_outside_the_standoff(seed, "iss")


def goals_stay_outside_the_standoff(seed, target):
    """Whatever the actions (full moves straight at the target included), every goal the pilot is
    given stays at least standoff + clearance from the surface."""
    env = _inspector(target)
    rng = np.random.default_rng(seed)
    need = env.core.standoff + env.config.inspector.clearance
    env.reseed(seed)
    env.reset()
    for step in range(4):
        toward = -env.core.clearance.surface_normal if step % 2 else rng.uniform(-1, 1, (2, 2, 3))
        env.step(toward)
        d, _, err = env.core.field.query(env.core.goal_position.reshape(-1, 3))
        assert np.all(d + err >= need - 1e-6), (d.min(), need)
        np.testing.assert_array_equal(env.goal, env.core.goal_position)  # the ramp ends on the decision's goal
        lo, hi = env.core.target.mesh.bounds
        zone = env.config.inspector.max_range
        assert np.all(env.goal >= lo - zone) and np.all(env.goal <= hi + zone)  # and inside the keep-in zone


def test_the_decision_level_is_deterministic_under_a_seed():
    def run(seed):
        env = InspectorEnv(VENUS, n_envs=2, seed=seed)
        out = [env.observe()]  # the first episode starts at construction
        rng = np.random.default_rng(7)
        for _ in range(4):
            res = env.step(rng.uniform(-1, 1, (2, 3, 3)))
            out += [res.observation, res.reward]
        env.reseed(seed)
        again = env.reset()
        env.close()
        return out, again

    a, a_again = run(3)
    b, _ = run(3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    np.testing.assert_array_equal(a_again, a[0])  # a reseed replays the first episode
    c, _ = run(4)
    assert not np.array_equal(a[0], c[0])


def test_viewpoint_gains_match_a_dense_count_and_the_best_come_first():
    env = build_core(VENUS, n_envs=2, seed=0)
    tracker, points = env.coverage, env.viewpoints.points
    cam_pos, cam_rot = env.config.coverage.camera.pose(points, env.core.goals.look_at_surface(points))
    vp = Viewpoints(tracker, points, cam_pos, cam_rot)  # no distance field: straight lines
    rng = np.random.default_rng(1)
    seen = rng.random(tracker.seen.shape) < 0.5
    # dense: which reachable faces each viewpoint's camera sees, counted independently of the CSR loop
    cams, faces = tracker.visibility.visible(cam_pos, cam_rot)
    sees = np.zeros((len(vp), seen.shape[1]))
    sees[cams, faces] = 1.0
    dense = (~seen * tracker.mesh.areas * tracker.reachable) @ sees.T
    gain = vp.gain(seen)
    np.testing.assert_allclose(gain, dense, rtol=1e-12, atol=1e-12)
    assert (gain > 0).any() and (gain < vp.gain(np.zeros_like(seen))).any()  # seen faces are taken off
    origin = rng.normal(0.0, 5.0, (2, 3, 3))
    best = vp.best(origin, gain, 3).reshape(2, 3, 3, 5)
    for i in range(2):
        for a in range(3):
            distance = np.linalg.norm(vp.points - origin[i, a], axis=1)
            order = np.argsort(-(gain[i] / tracker.reachable_area) / (distance + 1.0), kind="stable")[:3]
            np.testing.assert_allclose(best[i, a, :, 3], distance[order])
            np.testing.assert_allclose(best[i, a, :, :3] * best[i, a, :, 3:4], vp.points[order] - origin[i, a])
            np.testing.assert_allclose(best[i, a, :, 4], gain[i, order] / vp.view_area[order])  # of its own view
    env.close()


@pytest.mark.slow  # a distance field built for a new mesh: most of a minute
def test_starts_are_clear_of_the_target_even_where_the_push_out_has_no_room(tmp_path):
    # two 8 x 8 m plates 3.8 m apart: a start lifted off an inner face lands in the gap, where no point
    # is standoff + clearance + spawn slack (about 3 m) from both plates and the push along the gradient
    # goes back and forth; such draws must be drawn again
    plates = tmp_path / "plates.stl"
    trimesh.util.concatenate(
        [
            trimesh.creation.box(
                extents=(8.0, 8.0, 0.2), transform=trimesh.transformations.translation_matrix((0, 0, z))
            )
            for z in (-2.0, 2.0)
        ]
    ).export(plates)
    env = InspectorEnv(
        EnvConfig(task="inspect", target=str(plates), goal="learned", n_agents=2, episode_seconds=2.0), n_envs=8, seed=0
    )
    need = env.core.standoff + env.config.inspector.clearance
    for _ in range(3):
        env.reset()
        assert (env.core.field.query(env.goal)[0] >= need).all()  # every goal outside the standoff (+ clearance)
        assert (env.status.target_distance >= env.core.standoff).all()  # and every craft
        in_gap = (np.abs(env.goal[..., :2]) < 4.0).all(-1) & (np.abs(env.goal[..., 2]) < 2.0)
        assert not in_gap.any()  # so none between the plates
    env.close()


def test_routes_go_around_a_plate_that_blocks_the_straight_line(tmp_path):
    plate = tmp_path / "plate.stl"
    trimesh.creation.box(extents=(8.0, 8.0, 0.4)).export(plate)  # standoff 1 m (the loader's least)
    cfg = EnvConfig(task="inspect", target=str(plate), goal="learned", n_agents=1, episode_seconds=2.0)
    env = InspectorEnv(replace(cfg, sdf=SDFConfig(cell=0.1)), n_envs=1, seed=0)  # a coarser field builds in seconds
    vp, field, clearance = env.viewpoints, env.core.field, env.viewpoints.clearance
    assert clearance == env.core.standoff == 1.0
    origin = np.array([[[0.0, 0.0, -3.0]]])  # under the plate's centre
    above = np.flatnonzero(vp.points[:, 2] > 1.0)
    t = above[np.argmin(np.linalg.norm(vp.points[above, :2], axis=1))]  # the viewpoint above the centre
    assert not field.segments_clear(origin[0, 0], vp.points[t], clearance)  # the straight line goes through the plate
    lengths, anchor = vp.routes_from(origin)
    # any flight from under the plate to above it crosses the plane z = 0 outside the plate (|x| or |y| >= 4 m)
    edge = np.linspace(-4.0, 4.0, 801)
    crossings = np.concatenate(
        [np.stack([np.full_like(edge, c), edge, np.zeros_like(edge)], -1) for c in (-4.0, 4.0)]
        + [np.stack([edge, np.full_like(edge, c), np.zeros_like(edge)], -1) for c in (-4.0, 4.0)]
    )
    bound = (np.linalg.norm(crossings - origin[0, 0], axis=1) + np.linalg.norm(crossings - vp.points[t], axis=1)).min()
    straight = np.linalg.norm(vp.points[t] - origin[0, 0])
    assert np.isfinite(lengths[0, 0, t]) and lengths[0, 0, t] >= bound - 1e-6 > straight
    assert field.segments_clear(origin[0, 0], vp.points[anchor[0, 0]], clearance)  # it joins the graph in sight
    waypoint = vp.waypoints(origin, anchor, np.array([[t]]))[0, 0]
    assert field.segments_clear(origin[0, 0], waypoint, clearance) and not np.allclose(waypoint, vp.points[t])
    # the route itself: every hop clear, its length the sum of the hops
    route, node = [t], t
    while node != anchor[0, 0]:
        node = vp.predecessor[anchor[0, 0], node]
        route.append(node)
    hops = vp.points[route]
    assert field.segments_clear(hops[:-1], hops[1:], clearance).all()
    np.testing.assert_allclose(
        vp.route_length[anchor[0, 0], t], np.linalg.norm(np.diff(hops, axis=0), axis=1).sum(), rtol=1e-9
    )
    # in sight, a viewpoint's route length is at least the straight line
    assert (lengths[0, 0] >= np.linalg.norm(vp.points - origin[0, 0], axis=1) - 1e-9).all()
    env.close()


def test_the_viewpoint_frame_points_its_x_axis_at_the_best_viewpoint():
    env = build_core(VENUS, n_envs=2, seed=3)
    env.reset()
    toward = env.viewpoints.best(env.goal, env.viewpoint_gain, 1)[
        ..., :3
    ]  # the best viewpoint's direction, target frame
    frame = env.action_frame
    np.testing.assert_allclose(
        np.einsum("nkji,nkjl->nkil", frame, frame), np.broadcast_to(np.eye(3), frame.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(frame), 1.0, atol=1e-9)
    np.testing.assert_allclose(frame[..., :, 0], toward, atol=1e-12)
    before = env.goal.copy()
    env.step(np.broadcast_to([1.0, 0.0, 0.0], (2, 3, 3)))
    moved = env.goal - before
    along = np.einsum("nkd,nkd->nk", moved, frame[..., :, 0])
    free = np.isclose(np.linalg.norm(moved, axis=-1), env.config.inspector.max_move)  # not pushed out by the standoff
    assert free.any() and np.allclose(along[free], env.config.inspector.max_move)
    env.close()


def test_viewpoint_assignment_keeps_a_viewpoint_until_it_is_seen_or_reached_and_never_shares_one():
    """Three viewpoints on a line, two agents at the origin, hand-computed scores gain / (flight + 1)."""
    points = np.array([[2.0, 0, 0], [4.0, 0, 0], [9.0, 0, 0]])
    assign = ViewpointAssignment(points, n_envs=1, n_agents=2, reach=0.1)
    goal = np.zeros((1, 2, 3))
    flight = np.broadcast_to(np.linalg.norm(points, axis=-1), (1, 2, 3)).copy()  # 2, 4, 9 m
    gain = np.array(
        [[3.0, 10.0, 20.0]]
    )  # scores 1.0, 2.0, 2.0: agent 0 takes 1 (ties: the lower index), agent 1 then 2
    assert assign.update(goal, gain, flight).tolist() == [[1, 2]]
    gain = np.array(
        [[3.0, 4.0, 40.0]]
    )  # viewpoint 1 still offers 0.4 of its 10 m^2 (>= 0.3): kept, though 2 now scores 4.0
    assert assign.update(goal, gain, flight).tolist() == [[1, 2]]
    gain = np.array(
        [[3.0, 2.0, 40.0]]
    )  # 0.2 of it left: agent 0 takes 2 (score 4.0), so agent 1 gives 2 up for 0 (1.0 > 0.4)
    assert assign.update(goal, gain, flight).tolist() == [[2, 0]]
    goal[0, 1] = points[0] + [
        0.05,
        0,
        0,
    ]  # agent 1 reaches viewpoint 0, which offers 0.95 of its 3 m^2 (kept if not reached)
    flight[0, 1] = np.abs(points[:, 0] - goal[0, 1, 0])  # 0.05, 1.95, 6.95 m: scores 0.90, 1.02 and 2 (taken)
    gain = np.array([[0.95, 3.0, 40.0]])
    assert assign.update(goal, gain, flight).tolist() == [[2, 1]]
    assert assign.offered.tolist() == [[40.0, 3.0]]
    assert assign.update(goal, gain, flight, active=np.array([[True, False]])).tolist() == [[2, -1]]  # frozen: none
    assert assign.update(goal, np.zeros((1, 3)), flight).tolist() == [[-1, -1]]  # nothing left to see anywhere
    assign.reset([0])
    assert assign.target.tolist() == [[-1, -1]]


def test_under_a_bounded_acceleration_a_viewpoint_costs_its_turn_as_well_as_its_flight():
    """A goal flying +x at 0.5 m/s, viewpoints 10 m ahead and 10 m behind, 0.01 m/s^2: by hand, the one ahead
    costs (10 + 1) / 0.5 = 22 s, the one behind 22 s + |0.5 - (-0.5)| / 0.01 = 122 s; the one behind offers 1.5x
    the area. Per metre (unbounded) it wins; per second the one ahead does (1 / 22 > 1.5 / 122)."""
    points = np.array([[10.0, 0, 0], [-10.0, 0, 0]])
    goal, velocity = np.zeros((1, 1, 3)), np.array([[[0.5, 0, 0]]])
    flight, gain = np.full((1, 1, 2), 10.0), np.array([[1.0, 1.5]])
    bounded = ViewpointAssignment(points, n_envs=1, n_agents=1, reach=0.1, speed=0.5, accel=0.01)
    np.testing.assert_allclose(bounded.cost(goal, flight, velocity), [[[22.0, 122.0]]])
    assert bounded.update(goal, gain, flight, velocity=velocity).tolist() == [[0]]
    unbounded = ViewpointAssignment(points, n_envs=1, n_agents=1, reach=0.1, speed=0.5)
    np.testing.assert_allclose(unbounded.cost(goal, flight, velocity), [[[11.0, 11.0]]])  # flight + 1 m, as before
    assert unbounded.update(goal, gain, flight, velocity=velocity).tolist() == [[1]]
    with pytest.raises(ValueError, match="needs the goals' velocities"):
        bounded.update(goal, gain, flight)
    with pytest.raises(ValueError, match="needs a positive finite top speed"):
        ViewpointAssignment(points, n_envs=1, n_agents=1, reach=0.1, accel=0.01)


def test_greedy_holds_its_team_once_the_missions_coverage_is_seen_and_cruises_below_top_speed():
    """``greedy.coverage_goal``: every move of an env whose team has seen that share is zero (goal moves: the goal
    stops), the others' are not; ``greedy.cruise``: no move is longer than that share of ``max_move``."""
    plan = {"coverage_goal": 0.2, "cruise": 0.6}
    cfg = replace(
        VENUS,
        episode_seconds=30.0,
        auto_reset=False,
        inspector=replace(VENUS.inspector, greedy=replace(VENUS.inspector.greedy, **plan)),
    )
    env = InspectorEnv(cfg, n_envs=2, seed=4)
    obs, greedy, held, flown = env.reset(), GreedyPolicy(), 0, 0
    for _ in range(env.max_steps):
        done = env.coverage.coverage_reachable() >= plan["coverage_goal"]
        action = greedy.act(env, obs)
        norm = np.linalg.norm(action, axis=-1)
        assert (norm <= plan["cruise"] + 1e-9).all()
        assert (norm[done] == 0.0).all()
        held, flown = held + done.sum(), flown + (norm[~done] > 0).any(axis=-1).sum()
        before = env.goal.copy()
        obs = env.step(action).observation
        np.testing.assert_allclose(env.goal[done], before[done], atol=1e-9)  # held goals stay put
    assert held > 0 and flown > 0, (held, flown)  # both phases were flown
    env.close()


def test_experiment_inspector_bounded_is_the_benchmarked_configuration():
    """``experiment=inspector_bounded`` composes to exactly ``experiment=inspector`` with the ``--set`` list that
    docs/results.md benchmarks (the planner for the bound and the residual over it), agent block included."""
    from avist_ma.envs.config_io import env_config_from_dict
    from avist_ma.envs.factory import load_config

    bounded = load_config(["experiment=inspector_bounded"])
    listed = load_config(
        [
            "experiment=inspector",
            "env.inspector.max_accel=0.01",
            "env.inspector.pilot_feedforward=false",
            "env.inspector.residual=greedy",
            "env.inspector.residual_scale=0.1",
            "env.inspector.greedy.turn_cost=true",
            "env.inspector.greedy.pass_radius=2",
            "env.inspector.greedy.cruise=0.7",
            "env.inspector.greedy.coverage_goal=0.95",
        ]
    )
    assert env_config_from_dict(bounded["env"]) == env_config_from_dict(listed["env"])
    assert bounded["agent"] == listed["agent"]
    assert env_config_from_dict(bounded["env"]).inspector.greedy.coverage_goal == 0.95


def test_observed_distances_are_the_cores_own():
    """Surface (beyond the standoff), patch and viewpoint distances as the core computes them, untouched."""
    env = InspectorEnv(VENUS, n_envs=2, seed=2)
    obs, sl = env.reset(), env.observation_slices
    beyond = env.core.clearance.surface_distance - env.core.standoff
    patches = env.core.patches.nearest_open(env.world.position, env.action_frame, env.config.inspector.patches)
    best = env.viewpoints.best(
        env.goal, env.viewpoint_gain, env.config.inspector.viewpoints, routes=env.viewpoint_routes
    )
    observed = {
        "surface_distance": obs[..., sl["surface_distance"]][..., 0],
        "unseen_patches": obs[..., sl["unseen_patches"]][..., 3:],
        "viewpoints": obs[..., sl["viewpoints"]][..., 3::5],
    }
    for name, true in [
        ("surface_distance", beyond),
        ("unseen_patches", patches[..., 3:]),
        ("viewpoints", best[..., 3::5]),
    ]:
        assert (true > 2.5).any(), name  # the Venus start has distances of every size
        np.testing.assert_allclose(observed[name], true, rtol=1e-5, err_msg=name)
    env.close()


def test_a_goal_never_leads_its_craft_by_more_than_max_lead():
    """A pilot that never thrusts, so the craft coasts while every move asks for 0.5 m more: without the
    bound goals run metres ahead, with it none leads by more than max_lead (a whisker more where the
    standoff's push-out lifts it off the surface)."""

    def leads(max_lead):
        cfg = replace(VENUS, inspector=InspectorConfig(max_lead=max_lead), episode_seconds=10.0)
        env = InspectorEnv(cfg, n_envs=2, seed=1, pilot=lambda core, obs: np.zeros((core.n_envs, core.n_agents, 8)))
        env.reset()
        out = []
        for _ in range(6):
            env.step(np.broadcast_to([1.0, 0.0, 0.0], (2, 3, 3)))
            out.append(np.linalg.norm(env.goal - env.world.position, axis=-1))
        env.close()
        return np.array(out)

    assert leads(np.inf).max() > 2.0
    bounded = leads(1.2)
    assert bounded.max() <= 1.2 + 0.05 and np.isclose(bounded.max(), 1.2)


def test_the_goal_speeds_up_and_turns_at_max_accel():
    """With ``max_accel`` a full move asked from rest is reached in max_move / (max_accel T^2) decisions,
    its speed growing by max_accel * T per decision; asked back, the velocity turns at the same rate;
    the goal's attitude at each decision's end looks at the nearest surface."""
    accel = 0.1
    env = InspectorEnv(
        replace(VENUS, episode_seconds=20.0, inspector=replace(VENUS.inspector, max_accel=accel)),
        n_envs=1,
        seed=2,
    )
    env.reset()
    t, top = (
        env.config.inspector.decision_seconds,
        env.config.inspector.max_move / env.config.inspector.decision_seconds,
    )
    outward = env.core.clearance.surface_normal.copy()  # away from the surface: nothing for the standoff to push out
    speeds, velocities = [], []
    for step in range(8):
        before = env.goal.copy()
        env.step(in_frame(env, outward if step < 6 else -outward))
        velocities.append((env.goal - before) / t)
        speeds.append(np.einsum("nkd,nkd->nk", velocities[-1], outward))
        np.testing.assert_allclose(env.core.goal_rotation, env.core.goals.look_at_surface(env.goal), atol=1e-9)
    expected = np.minimum(accel * t * np.arange(1, 7), top)  # 0.1, 0.2, ... up to max_move / T
    np.testing.assert_allclose(np.stack(speeds[:6])[..., 0, :], np.repeat(expected[:, None], 3, axis=1), atol=1e-9)
    np.testing.assert_allclose(
        np.stack(speeds[6:])[..., 0, :], [[top - accel * t] * 3, [top - 2 * accel * t] * 3], atol=1e-9
    )
    change = np.linalg.norm(np.diff(np.stack(velocities), axis=0), axis=-1)
    assert change.max() <= accel * t + 1e-9
    env.close()


def test_a_velocity_change_action_coasts_and_tops_out_at_the_move_speed():
    """With ``action=velocity_change`` an action adds action * max_move / T to the goal's velocity: the zero
    action then coasts (the goal moves the same each decision), the speed stops at max_move / T, and the
    observation holds the goal's velocity in the agent's action frame."""
    cfg = replace(VENUS, episode_seconds=20.0, inspector=replace(VENUS.inspector, action="velocity_change"))
    env = InspectorEnv(cfg, n_envs=1, seed=2)
    obs = env.reset()
    assert obs.shape[-1] == env.observation_size == InspectorEnv(VENUS, n_envs=1, seed=2).observation_size + 3
    t, top = cfg.inspector.decision_seconds, cfg.inspector.max_move / cfg.inspector.decision_seconds
    outward = env.core.clearance.surface_normal.copy()  # away from the surface: nothing for the standoff to push out
    steps = []
    for action in [0.4 * outward] + [0.0 * outward] * 3 + [outward] * 3:
        before = env.goal.copy()
        obs = env.step(in_frame(env, action)).observation
        steps.append(np.einsum("nkd,nkd->nk", env.goal - before, outward)[0])
        goal_velocity = obs[..., env.observation_slices["goal_velocity"]]
        np.testing.assert_allclose(
            goal_velocity, np.einsum("nkji,nkj->nki", env.action_frame, env.goal_velocity), atol=1e-6
        )
    speed = (
        0.4 * top
    )  # 0.2 m/s from the first action, kept by the three zero actions, then + 0.5 m/s per decision up to 0.5
    np.testing.assert_allclose(np.stack(steps), np.repeat([[speed * t]] * 4 + [[top * t]] * 3, 3, axis=1), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(env.goal_velocity, axis=-1), top, atol=1e-9)
    env.close()


def test_under_max_accel_a_unit_velocity_change_is_the_bounds_whole_change():
    """With ``action=velocity_change`` and ``max_accel`` a unit action adds max_accel * T to the goal's velocity (not
    the 0.5 m/s it would add without the bound), half an action half that, and the zero action coasts."""
    accel = 0.1
    cfg = replace(
        VENUS,
        episode_seconds=20.0,
        inspector=replace(VENUS.inspector, action="velocity_change", max_accel=accel),
    )
    env = InspectorEnv(cfg, n_envs=1, seed=2)
    env.reset()
    t = cfg.inspector.decision_seconds
    assert env.velocity_step == accel * t
    outward = env.core.clearance.surface_normal.copy()
    speeds = []
    for action in [outward, outward, 0.5 * outward, 0.0 * outward]:
        before = env.goal.copy()
        env.step(in_frame(env, action))
        speeds.append(np.einsum("nkd,nkd->nk", env.goal - before, outward)[0] / t)
    np.testing.assert_allclose(np.stack(speeds), np.repeat([[0.1], [0.2], [0.25], [0.25]], 3, axis=1), atol=1e-9)
    env.close()


def test_greedy_flies_the_same_first_decision_whatever_the_action_asks():
    """From rest a velocity change is the move itself, so greedy's first goals are the same in both action modes."""
    goals = []
    for action in ("move", "velocity_change"):
        env = InspectorEnv(replace(VENUS, inspector=replace(VENUS.inspector, action=action)), n_envs=2, seed=3)
        obs = env.reset()
        start = env.goal.copy()
        env.step(GreedyPolicy()(env, obs))
        goals.append(env.goal.copy())
        env.close()
    assert np.linalg.norm(goals[0] - start, axis=-1).max() > 0.1  # the first decision did move
    np.testing.assert_allclose(goals[1], goals[0], atol=1e-9)


def test_a_zero_residual_over_greedy_flies_greedy_bit_for_bit_and_a_residual_is_scaled_and_added():
    """With ``residual=greedy`` the observation ends with greedy's action, a zero policy flies exactly what greedy flies
    on the plain env, and a residual r moves the goal as greedy's action + residual_scale x r would on the plain env."""
    cfg = replace(VENUS, inspector=replace(VENUS.inspector, action="velocity_change", max_accel=0.02))
    res_cfg = replace(cfg, inspector=replace(cfg.inspector, residual="greedy", residual_scale=0.5))
    plain, residual, greedy = (
        InspectorEnv(cfg, n_envs=2, seed=3),
        InspectorEnv(res_cfg, n_envs=2, seed=3),
        GreedyPolicy(),
    )
    obs, res_obs = plain.reset(), residual.reset()
    assert res_obs.shape[-1] == obs.shape[-1] + 3 and residual.layout[-1] == ("base_action", 3)
    for _ in range(5):
        action = greedy(plain, obs)
        np.testing.assert_array_equal(res_obs[..., -3:], action.astype(np.float32))  # greedy's action, observed
        obs, res_obs = plain.step(action).observation, residual.step(np.zeros_like(action)).observation
        np.testing.assert_array_equal(residual.goal, plain.goal)
        np.testing.assert_array_equal(residual.world.position, plain.world.position)
    np.testing.assert_array_equal(residual.coverage.seen, plain.coverage.seen)
    correction = np.random.default_rng(0).uniform(-1, 1, (2, 3, 3))
    plain.step(np.clip(greedy(plain, obs) + 0.5 * correction, -1, 1))
    residual.step(correction)
    np.testing.assert_array_equal(residual.goal, plain.goal)
    with pytest.raises(ValueError, match="the greedy planner's actions are whole actions"):
        greedy(residual, res_obs)
    plain.close(), residual.close()


def test_a_goal_flown_away_stops_at_max_range_from_the_targets_box():
    env = InspectorEnv(
        replace(VENUS, episode_seconds=40.0, inspector=replace(VENUS.inspector, max_range=6.0)),
        n_envs=1,
        seed=1,
    )
    env.reset()
    lo, hi = env.core.target.mesh.bounds[0] - 6.0, env.core.target.mesh.bounds[1] + 6.0  # the zone: 6 m around the box
    away = env.goal / np.linalg.norm(env.goal, axis=-1, keepdims=True)  # straight out from the target's centre
    for _ in range(30):  # 15 m at 0.5 m per decision, more than the zone's half-widths (7-10 m)
        env.step(in_frame(env, away))
        assert np.all(env.goal >= lo) and np.all(env.goal <= hi)
    on_face = np.isclose(env.goal, lo) | np.isclose(env.goal, hi)
    assert on_face.any(axis=-1).all()  # every goal stopped on the zone's boundary
    env.close()


class RunawayPilot:
    """Full thrust along each craft's body +x whatever its goal (pure force, zero torque): a pilot lost for good."""

    def __call__(self, env, obs):
        from avist_ma.safety.filter import brake_basis

        push = np.array(
            [[brake_basis(m)[0][0] / brake_basis(m)[0][0].max() for m in team] for team in env.world.morphologies]
        )
        return 2.0 * push - 1.0 if env.world.config.thrust_map == "affine" else push


@pytest.mark.parametrize("keep_in", [False, True])
def test_the_safety_filter_keeps_a_runaway_craft_inside_the_flight_zone(keep_in):
    """With every craft thrusting straight out (6-9 cm/s^2: 60-90 m in 40 s, on an unlimited budget) the safety
    filter's keep-in barrier holds every centre inside the zone, max_range = 6 m around the box; without it
    (safety.keep_in=false) they leave."""
    cfg = replace(
        VENUS,
        episode_seconds=40.0,
        fuel=replace(VENUS.fuel, budget=float("inf")),
        inspector=replace(VENUS.inspector, max_range=6.0),
        safety=replace(VENUS.safety, enabled=True, keep_in=keep_in),
    )
    env = InspectorEnv(cfg, n_envs=2, seed=1, pilot=RunawayPilot())
    env.reset()
    assert env.core.keep_in is env.keep_in
    lo, hi = env.core.target.mesh.bounds[0] - 6.0, env.core.target.mesh.bounds[1] + 6.0
    beyond = 0.0
    for _ in range(40):
        env.step(np.zeros((2, 3, 3)))
        beyond = max(beyond, float(np.maximum(lo - env.world.position, env.world.position - hi).max()))
    env.close()
    if keep_in:
        assert beyond <= 1e-3  # exact up to the body's turn within a control step (the brake is set at its start)
    else:
        assert beyond > 20.0


def test_greedy_next_best_view_sees_more_of_venus_express_than_random_moves():
    def coverage(policy):
        env = InspectorEnv(
            EnvConfig(
                task="inspect",
                target="venus_express",
                goal="learned",
                n_agents=2,
                episode_seconds=40.0,
                auto_reset=False,
            ),
            n_envs=1,
            seed=5,
        )
        obs = env.reset()
        for _ in range(env.max_steps):
            res = env.step(policy.act(env, obs))
            obs = res.observation
        env.close()
        return float(res.info["coverage_reachable"][0])

    greedy, random = coverage(GreedyPolicy()), coverage(RandomPolicy(0))
    assert greedy > random + 0.05, (greedy, random)


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "env.inspector.decision_seconds=0.15",
            "env.inspector.decision_seconds=0.15 is invalid; expected a whole number of control steps",
        ),
        ("env.inspector.decision_seconds=-1", "env.inspector.decision_seconds=-1.0 is invalid"),
        ("env.inspector.pilot=/nowhere/pilot.pt", "env.inspector.pilot: no pilot file at /nowhere/pilot.pt"),
        ("env.inspector.pilot=autopilot", "env.inspector.pilot='autopilot' is invalid"),
        ("env.inspector.reward.sightseeing=1", "env.inspector.reward.sightseeing is not a reward term"),
        (
            "env.inspector.action_frame=target",
            "env.inspector.action_frame='target': this setting was removed; only its former default 'viewpoint'",
        ),
        (
            "env.inspector.frame_viewpoint=assigned",
            "env.inspector.frame_viewpoint='assigned': this setting was removed",
        ),
        ("env.inspector.viewpoints=0", "env.inspector.viewpoints=0 is invalid; expected an integer >= 1"),
        ("env.inspector.observation=absolute", "env.inspector.observation='absolute': this setting was removed"),
        (
            "env.inspector.teammate_range=0",
            "env.inspector.teammate_range=0.0 is invalid; expected a positive length (m)",
        ),
        ("env.inspector.routes=false", "env.inspector.routes=False: this setting was removed"),
        ("env.inspector.distance_cap=15", "env.inspector.distance_cap=15: this setting was removed"),
        ("env.inspector.reward.raw_action=-1", "env.inspector.reward.raw_action=-1: this setting was removed"),
        (
            "env.inspector.action=thrust",
            "env.inspector.action='thrust' is invalid; expected move, velocity_change, viewpoint or look",
        ),
        ("env.inspector.max_lead=0", "env.inspector.max_lead=0.0 is invalid; expected a positive length (m) or inf"),
        ("env.inspector.max_range=0", "env.inspector.max_range=0.0 is invalid; expected a positive length (m) or inf"),
        (
            "env.inspector.max_range=4",
            "env.inspector.max_range=4.0 is invalid for target 'venus_express': its viewpoints lie "
            "standoff + clearance + viewpoint_lift = 5 m off the surface",
        ),
        (
            "env.inspector.max_accel=0",
            "env.inspector.max_accel=0.0 is invalid; expected a positive number (m/s^2) or inf",
        ),
        ("env.inspector.pilot_feedforward=2", "env.inspector.pilot_feedforward=2 is invalid; expected true or false"),
        ("env.inspector.residual=orbits", "env.inspector.residual='orbits' is invalid; expected none or greedy"),
        ("env.inspector.residual_scale=0", "env.inspector.residual_scale=0.0 is invalid; expected a positive number"),
        (
            "env.inspector.greedy.cruise=0",
            "env.inspector.greedy.cruise=0.0 is invalid; expected a share of the top speed in (0, 1]",
        ),
        (
            "env.inspector.greedy.pass_radius=-1",
            "env.inspector.greedy.pass_radius=-1.0 is invalid; expected a length >= 0 (m)",
        ),
        (
            "env.inspector.greedy.coverage_goal=1.5",
            "env.inspector.greedy.coverage_goal=1.5 is invalid; expected a share in (0, 1]",
        ),
        ("env.inspector.greedy.turn_cost=2", "env.inspector.greedy.turn_cost=2 is invalid; expected true or false"),
        ("env.task=track", "learned (the inspector's goals) needs task=inspect"),
    ],
)
def test_bad_inspector_settings_name_the_key(override, message):
    with pytest.raises((ValueError, FileNotFoundError)) as err:
        avist_ma.make(["task=inspect", "target=venus_express", "env.goal=learned", override])
    assert message in str(err.value), str(err.value)


def test_a_removed_setting_at_its_former_default_still_loads():
    """A record or checkpoint written when ``env.inspector`` had more settings loads where each holds the value
    whose behaviour remains."""
    from avist_ma.envs.config_io import env_config_from_dict

    old = {"task": "inspect", "goal": "learned", "inspector": {"action_frame": "viewpoint", "routes": True}}
    old["inspector"].update({"distance_cap": float("inf"), "reward": {"coverage": 50.0, "goal_delta_v": 0.0}})
    cfg = env_config_from_dict(old)
    assert cfg.inspector.reward == {"coverage": 50.0} and cfg.resolved_decision_reward["coverage"] == 50.0


def test_bad_decisions_are_refused_with_a_clear_error():
    env = InspectorEnv(VENUS, n_envs=1, seed=0)
    with pytest.raises(ValueError, match=r"action: expected shape \(1, 3, 3\)"):
        env.step(np.zeros((1, 3, 8)))
    bad = np.zeros((1, 3, 3))
    bad[0, 1, 2] = np.nan
    with pytest.raises(ValueError, match=r"action: non-finite value nan at index \(0, 1, 2\)"):
        env.step(bad)
    env.close()


@pytest.mark.parametrize("feedforward", [False, True])
def test_the_controller_pilot_lags_a_coasting_goal_unless_it_feeds_the_goals_velocity_forward(feedforward):
    """A goal coasting away from Venus Express at 0.1 m/s (one unit velocity change outward, then zero actions): the
    controller pilot settles on it with ``pilot_feedforward``, and 2 v / bandwidth = 0.1 m behind it without (its
    position loop alone)."""
    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        goal="learned",
        n_agents=2,
        episode_seconds=60.0,
        auto_reset=False,
        inspector=InspectorConfig(
            action="velocity_change",
            max_move=0.1,
            max_range=float("inf"),
            pilot_feedforward=feedforward,
        ),
    )
    env = InspectorEnv(cfg, n_envs=1, seed=0)
    assert env.pilot.config.translation_feedforward is feedforward
    outward = env.goal / np.linalg.norm(env.goal, axis=-1, keepdims=True)  # from the target's centre, at the origin
    env.step(in_frame(env, outward))
    for _ in range(30):
        res = env.step(np.zeros((1, 2, 3)))
    np.testing.assert_allclose(env.goal_velocity, 0.1 * outward, atol=1e-12)  # nothing pushed it: it coasts
    # the lag the last control step's command saw: the craft has flown one more step since
    lag = np.sum((env.goal - env.world.position) * outward, axis=-1) + 0.1 * env.world.control_dt
    np.testing.assert_allclose(lag, 0.0 if feedforward else 2 * 0.1 / env.pilot.config.position_bandwidth, atol=2e-3)
    assert not res.terminated.any()
    env.close()


def test_teammates_goals_are_pushed_apart_to_their_separation_each_by_half_the_shortfall():
    """In free space (10 m beyond Venus Express's box, the flight zone 15 m) two goals 0.5 m apart end exactly their
    separation apart (bounding spheres + the filter's margin + clearance), about the same midpoint; a third far away
    stays; in a decision two agents asked to the same goal end apart and outside the standoff."""
    env = InspectorEnv(VENUS, n_envs=1, seed=0)
    far = env.target.mesh.bounds[1] + np.array([10.0, 0.0, 0.0])
    goals = np.array([[far, far + [0.0, 0.5, 0.0], far + [0.0, 0.0, 4.0 + env.goal_separation.max()]]])
    apart = env.keep_apart(goals.copy())
    sep = env.goal_separation[0, 0, 1]
    radii = [m.circumradius for m in env.world.morphologies[0][:2]]
    assert sep == pytest.approx(sum(radii) + VENUS.safety.margin + VENUS.inspector.clearance)
    np.testing.assert_allclose(np.linalg.norm(apart[0, 0] - apart[0, 1]), sep, rtol=1e-12)
    np.testing.assert_allclose(apart[0, :2].mean(axis=0), goals[0, :2].mean(axis=0), atol=1e-12)
    np.testing.assert_array_equal(apart[0, 2], goals[0, 2])

    env.goal[0, 1] = env.goal[
        0, 0
    ]  # the next decision starts both goals at one point; the zero action holds them there
    env.step(np.zeros((1, 3, 3)))
    gap = np.linalg.norm(env.goal[0, 0] - env.goal[0, 1])
    assert gap >= 0.9 * env.goal_separation[0, 0, 1], (gap, env.goal_separation[0, 0, 1])
    assert (
        env.core.field.distance(env.goal.reshape(-1, 3)) >= env.core.standoff + VENUS.inspector.clearance - 1e-2
    ).all()
    env.close()


def test_the_shipped_pilot_loads_and_tracks_the_capsule():
    """The PPO pilot in avist_ma/pilots/ (TorchScript, no network) flies the capsule with the mixed team
    within the error avist_ma/pilots/README.md states (0.15 m after the 20 s spawn transient)."""
    from avist_ma.envs import BatchedEnv
    from avist_ma.pilots import make_pilot

    pilot = make_pilot("default")
    cfg = EnvConfig(
        task="track",
        goal="capsule",
        goal_speed=0.25,
        n_agents=4,
        observe_goal_velocity=True,
        auto_reset=False,
        episode_seconds=40.0,
    )
    env = BatchedEnv(cfg, n_envs=2, seed=1000)
    obs, errors = env.observe(), []
    for step in range(env.max_steps):
        res = env.step(pilot(env, obs))
        obs = res.observation
        if (step + 1) * env.step_seconds > 20.0:
            errors.append(res.info["goal_distance"])
    env.close()
    assert np.mean(errors) < 0.15, np.mean(errors)
    assert np.max(np.mean(errors, axis=0)) < 0.3  # every agent, not only on average


def test_the_shipped_pilot_flies_the_inspector():
    env = InspectorEnv(
        EnvConfig(
            task="inspect",
            target="venus_express",
            goal="learned",
            n_agents=2,
            episode_seconds=20.0,
            inspector=InspectorConfig(pilot="default"),
        ),
        n_envs=1,
        seed=2,
    )
    for _ in range(env.max_steps):
        res = env.step(np.zeros((1, 2, 3)))  # hold station at the spawn goals
    assert not res.terminated.any() and np.all(res.info["goal_distance"] < 0.5)
    env.close()


def test_the_safety_filter_is_on_by_default_at_the_decision_level_only():
    """``env.safety.enabled`` unset: on under ``env.goal=learned`` (a pilot flies goals it can overshoot), off at the
    thrust level; set, it is what it says."""
    decision = avist_ma.make(["task=inspect", "target=venus_express", "env.goal=learned"])
    orbit = avist_ma.make(["task=inspect", "target=venus_express"])
    off = avist_ma.make(["task=inspect", "target=venus_express", "env.goal=learned", "env.safety.enabled=false"])
    assert decision.core.safety.config.enabled and not orbit.safety.config.enabled
    assert not off.core.safety.config.enabled
    for env in (decision, orbit, off):
        env.close()
