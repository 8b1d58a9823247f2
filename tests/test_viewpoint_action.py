"""The decision level's viewpoint action (``env.inspector.action=viewpoint``): the action scores the candidate
viewpoints an agent observes, the best-scored free one is chosen where the agent has none, and its goal flies the
route there until it is reached or mostly seen."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from avist_ma.coverage.assignment import ViewpointAssignment
from avist_ma.envs import EnvConfig
from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv
from avist_ma.envs.inspector import InspectorEnv
from avist_ma.eval.policies import GreedyPolicy

BASE = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=3, episode_seconds=40.0)
CHOICE = replace(BASE, inspector=replace(BASE.inspector, action="viewpoint"))


def expected_picks(candidates: np.ndarray, held: np.ndarray, choosing: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """By hand: agents in index order take their best-scored candidate that no teammate holds after the choices
    before theirs (-1 where every candidate is gone)."""
    n, k, _ = candidates.shape
    out = held.copy()
    for e in range(n):
        for j in range(k):
            if not choosing[e, j]:
                continue
            others = {int(v) for i, v in enumerate(out[e]) if i != j and v >= 0}
            free = [(scores[e, j, c], -c, int(v)) for c, v in enumerate(candidates[e, j]) if v >= 0 and v not in others]
            out[e, j] = max(free)[2] if free else -1
    return out


def test_the_action_scores_the_observed_candidates_and_the_goal_flies_the_route_to_the_best():
    env = InspectorEnv(CHOICE, n_envs=2, seed=3)
    obs = env.reset()
    assert env.action_size == CHOICE.inspector.viewpoints == 4
    assert env.layout[-1] == ("choosing", 1) and env.choice.choosing.all()  # nobody holds a viewpoint at the start
    np.testing.assert_array_equal(obs[..., -1], 1.0)
    # the candidates are the ones observed: the first candidate's route is the action frame's x axis
    first = env.viewpoints.waypoints(env.goal, env.viewpoint_routes[1], np.maximum(env.choice.candidates[..., 0], 0))
    toward = (first - env.goal) / np.linalg.norm(first - env.goal, axis=-1, keepdims=True)
    np.testing.assert_allclose(env.action_frame[..., 0], toward, atol=1e-9)
    scores = np.random.default_rng(0).normal(size=(2, 3, 4))
    picks = expected_picks(env.choice.candidates, env.choice.target, env.choice.choosing, scores)
    start, anchor, candidates = env.goal.copy(), env.viewpoint_routes[1].copy(), env.choice.candidates.copy()
    env.step(scores)
    np.testing.assert_array_equal(env.choice.target, picks)
    slot = env.choice.chosen_slot
    assert (slot >= 0).all() and (np.take_along_axis(candidates, slot[..., None], -1)[..., 0] == picks).all()
    # from rest the goal moves straight at its route's next waypoint, max_move or the rest of the way
    waypoint = env.viewpoints.waypoints(start, anchor, picks)
    step = env.goal - start
    ahead = waypoint - start
    cos = np.sum(step * ahead, -1) / (np.linalg.norm(step, axis=-1) * np.linalg.norm(ahead, axis=-1))
    far = np.linalg.norm(ahead, axis=-1)
    assert (far > CHOICE.inspector.max_move).any()
    np.testing.assert_allclose(np.linalg.norm(step, axis=-1), np.minimum(far, CHOICE.inspector.max_move), rtol=1e-6)
    np.testing.assert_allclose(cos, 1.0, atol=1e-6)
    env.close()


def test_actions_count_only_where_an_agent_chooses_and_teammates_never_share_a_viewpoint():
    """Two envs on one seed get the same scores where any agent chooses and different ones elsewhere: they fly the
    same episode bit for bit. Every decision, no viewpoint is held twice in an env and no agent is offered one a
    teammate holds."""
    a, b = InspectorEnv(CHOICE, n_envs=2, seed=5), InspectorEnv(CHOICE, n_envs=2, seed=5)
    a.reset(), b.reset()
    rng = np.random.default_rng(1)
    ignored = choices = 0
    for _ in range(a.max_steps):
        np.testing.assert_array_equal(a.choice.choosing, b.choice.choosing)
        for e in range(2):
            held = a.choice.target[e][~a.choice.choosing[e]]
            held = held[held >= 0]
            assert len(set(held.tolist())) == len(held)
            for j in range(3):
                mates = {
                    int(v)
                    for i, v in enumerate(a.choice.target[e])
                    if i != j and v >= 0 and not a.choice.choosing[e, i]
                }
                assert not mates & set(a.choice.candidates[e, j].tolist())
        scores = rng.normal(size=(2, 3, 4))
        if a.choice.choosing.any():
            choices += int(a.choice.choosing.sum())
            a.step(scores), b.step(scores)
        else:
            ignored += 1
            a.step(scores), b.step(rng.normal(size=(2, 3, 4)))
        np.testing.assert_array_equal(a.world.position, b.world.position)
        for e in range(2):
            row = a.choice.target[e][a.choice.target[e] >= 0]
            assert len(set(row.tolist())) == len(row)
    assert ignored > 10 and choices > 6  # both kinds of decision happened
    np.testing.assert_array_equal(a.coverage.seen, b.coverage.seen)
    a.close(), b.close()


def test_a_chosen_viewpoint_is_due_again_once_reached_or_mostly_seen():
    points = np.array([[2.0, 0, 0], [4.0, 0, 0], [9.0, 0, 0]])
    assign = ViewpointAssignment(points, n_envs=1, n_agents=2, reach=0.1)
    goal = np.zeros((1, 2, 3))
    gain = np.array([[3.0, 10.0, 20.0]])
    assert assign.due(goal, gain).tolist() == [[True, True]]  # none held
    assign.choose(np.array([[True, True]]), np.array([[1, 2]]), gain)
    assert assign.target.tolist() == [[1, 2]] and assign.offered.tolist() == [[10.0, 20.0]]
    assert assign.due(goal, gain).tolist() == [[False, False]]
    assert assign.due(goal, np.array([[3.0, 2.9, 20.0]])).tolist() == [[True, False]]  # under 0.3 of 10 m^2 left
    goal[0, 1] = points[2] + [0.05, 0, 0]
    assert assign.due(goal, gain).tolist() == [[False, True]]  # reached
    assign.choose(np.array([[False, True]]), np.array([[0, -1]]), gain)  # nothing left for agent 1
    assert assign.target.tolist() == [[1, -1]] and assign.offered.tolist() == [[10.0, 20.0]]


def test_the_viewpoint_action_in_the_pettingzoo_adapter_and_its_errors():
    pz = AvistParallelEnv(replace(CHOICE, episode_seconds=6.0), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(pz, num_cycles=8)
    assert pz.action_space("cubesat_0").shape == (4,)
    pz.close()
    env = InspectorEnv(CHOICE, n_envs=1, seed=0)
    with pytest.raises(ValueError, match=r"action: expected shape \(1, 3, 4\)"):
        env.step(np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match=r"action: non-finite value nan"):
        env.step(np.full((1, 3, 4), np.nan))
    with pytest.raises(ValueError, match="this env's actions choose viewpoints"):
        GreedyPolicy()(env, env.observe())
    env.close()


def test_experiment_inspector_viewpoints_is_the_benchmarked_configuration():
    """``experiment=inspector_viewpoints`` composes to exactly ``experiment=inspector`` with the ``--set`` list that
    docs/results.md benchmarks, agent block included; the main job flies it."""
    from avist_ma.envs.config_io import env_config_from_dict
    from avist_ma.envs.factory import load_config

    chosen = load_config(["experiment=inspector_viewpoints"])
    listed = load_config(["experiment=inspector", "env.inspector.action=viewpoint", "env.inspector.greedy.cruise=0.4"])
    assert env_config_from_dict(chosen["env"]) == env_config_from_dict(listed["env"])
    assert chosen["agent"] == listed["agent"]
    main_job = env_config_from_dict(load_config(["experiment=quickstart"])["env"])
    assert main_job == replace(env_config_from_dict(chosen["env"]), target_mix=())


def test_route_speeds_are_chosen_with_the_viewpoint_and_set_the_goals_step():
    """With ``route_speeds`` the action ends with a score per speed: the best-scored one flies the chosen route, held
    until the agent chooses again; from rest (no ``max_accel`` bound) the goal's first step is that share of
    ``max_move`` (or the rest of the way)."""
    speeds = (0.25, 0.5, 1.0)
    cfg = replace(CHOICE, inspector=replace(CHOICE.inspector, route_speeds=speeds))
    env = InspectorEnv(cfg, n_envs=2, seed=3)
    env.reset()
    assert env.action_size == 4 + 3
    scores = np.zeros((2, 3, 7))
    scores[..., :4] = np.random.default_rng(1).normal(size=(2, 3, 4))
    want = np.array([[0, 1, 2], [2, 0, 1]])
    np.put_along_axis(scores[..., 4:], want[..., None], 5.0, axis=-1)
    start, anchor = env.goal.copy(), env.viewpoint_routes[1].copy()
    env.step(scores)
    np.testing.assert_array_equal(env.choice.cruise, np.take(speeds, want))
    ahead = np.linalg.norm(env.viewpoints.waypoints(start, anchor, env.choice.target) - start, axis=-1)
    step = np.linalg.norm(env.goal - start, axis=-1)
    expect = np.minimum(np.take(speeds, want) * cfg.inspector.max_move, ahead)
    free = step > 1e-9  # goals the standoff or a teammate did not move aside
    np.testing.assert_allclose(step[free], expect[free], rtol=1e-6)
    held, choosing = env.choice.cruise.copy(), env.choice.choosing.copy()  # who chooses at the next decision
    later = np.zeros((2, 3, 7))
    later[..., 4] = 5.0  # the slowest speed scored best, but only an agent that chooses again takes it
    env.step(later)
    np.testing.assert_array_equal(env.choice.cruise, np.where(choosing, 0.25, held))
    with pytest.raises(ValueError, match=r"route_speeds=\[1.5\] is invalid"):
        replace(CHOICE.inspector, route_speeds=(1.5,))
    with pytest.raises(ValueError, match="route_speeds is for action=viewpoint"):
        replace(BASE.inspector, route_speeds=(0.5,))
