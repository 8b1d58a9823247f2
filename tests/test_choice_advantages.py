"""Learning at the choices (``agent.choices_only``, ``env.inspector.critic_choice``): with action=look an agent's
action counts only where its observation flags a choice, so PPO's actor loss counts only those rows, and the
critic's state shows the viewpoint each agent holds as its route sees it."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from test_training import TINY

from avist_ma.agents.choice_advantages import choice_advantages
from avist_ma.agents.ppo import AvistRunner
from avist_ma.agents.ppo_config import train_cfg_from
from avist_ma.envs import EnvConfig
from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv
from avist_ma.envs.config import InspectorConfig
from avist_ma.envs.inspector import InspectorEnv

BASE = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=3, episode_seconds=20.0)
LOOK = replace(BASE, inspector=replace(BASE.inspector, action="look", map_features=False, critic_choice=True))


def test_rows_that_do_not_choose_get_no_advantage_and_the_choices_are_normalized_among_themselves():
    advantages = torch.tensor([3.0, -1.0, 5.0, 7.0, 0.5, 2.0, -4.0, 9.0]).reshape(4, 2, 1)
    choosing = torch.tensor([[True, False], [False, True], [False, False], [True, False]])
    out = choice_advantages(advantages, choosing)
    assert out.shape == advantages.shape
    np.testing.assert_array_equal(out[~choosing].numpy(), 0.0)
    chosen = np.array([3.0, 7.0, -4.0])  # rows (0, 0), (1, 1), (3, 0)
    expected = (chosen - chosen.mean()) / chosen.std(ddof=1) * (8 / 3)  # torch's std is the sample one
    np.testing.assert_allclose(out[choosing].squeeze(-1).numpy(), expected, rtol=1e-5)
    # the surrogate's mean over all rows weighs the choices as a mean over the choices alone would
    np.testing.assert_allclose(float(out.abs().mean()), float(np.abs(expected / (8 / 3)).mean()), rtol=1e-5)
    np.testing.assert_array_equal(choice_advantages(advantages, torch.zeros(4, 2, dtype=torch.bool)).numpy(), 0.0)


def test_the_critics_state_describes_each_held_viewpoint_from_its_goal():
    env = InspectorEnv(LOOK, n_envs=2, seed=7)
    plain = InspectorEnv(replace(LOOK, inspector=replace(LOOK.inspector, critic_choice=False)), n_envs=2, seed=7)
    env.reset(), plain.reset()
    k = env.n_agents
    state, base = env.state(), plain.state()
    assert state.shape == (2, base.shape[1] + 5 * k)
    np.testing.assert_array_equal(state[:, : base.shape[1]], base)  # the same state, then the choices
    np.testing.assert_array_equal(state[:, base.shape[1] :], 0.0)  # nobody holds a viewpoint yet
    env.step(np.zeros((2, k, 2)))
    held = env.state()[:, base.shape[1] :].reshape(2, k, 5)
    target = env.choice.target
    assert (target >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(held[..., :3], axis=-1), 1.0, rtol=1e-6)  # toward the next waypoint
    straight = np.linalg.norm(env.viewpoints.points[target] - env.goal, axis=-1)
    assert (held[..., 3] >= straight - 1e-6).all()  # no route is shorter than the straight line
    assert ((held[..., 4] > 0) & (held[..., 4] <= 1)).all()  # a share of the viewpoint's view is still unseen
    env.close(), plain.close()


def test_the_critics_map_is_each_agents_nearest_unseen_patches_and_best_viewpoints():
    icfg = LOOK.inspector
    env = InspectorEnv(replace(LOOK, inspector=replace(icfg, critic_map=True)), n_envs=2, seed=7)
    plain = InspectorEnv(LOOK, n_envs=2, seed=7)
    env.reset(), plain.reset()
    k, p, v = env.n_agents, icfg.patches, icfg.viewpoints
    state, base = env.state(), plain.state()
    np.testing.assert_array_equal(state[:, : base.shape[1]], base)  # the same state, then the map
    assert state.shape == (2, base.shape[1] + k * 5 * (p + v))
    world = env.action_frame  # action frame axes in the target frame: a vector's world form is frame @ vector
    maps = state[:, base.shape[1] :].reshape(2, k, p + v, 5)
    patches = maps[:, :, :p]
    gap = env.core.patches.centres[None, None] - env.world.position[:, :, None]  # every patch is unseen at reset
    nearest = np.sort(np.linalg.norm(gap, axis=-1), axis=-1)[..., :p]
    np.testing.assert_allclose(patches[..., 3], nearest, rtol=1e-5)  # nearest first
    np.testing.assert_allclose(patches[..., 4], 1.0)
    first = gap[np.arange(2)[:, None], np.arange(k)[None], np.argmin(np.linalg.norm(gap, axis=-1), axis=-1)]
    toward = np.einsum("nkij,nkj->nki", world, patches[:, :, 0, :3])
    np.testing.assert_allclose(toward, first / np.linalg.norm(first, axis=-1, keepdims=True), atol=1e-5)
    views = maps[:, :, p:]
    best = env.viewpoints.best(env.goal, env.viewpoint_gain, v, routes=env.viewpoint_routes).reshape(2, k, v, 5)
    np.testing.assert_allclose(views[..., 3:], best[..., 3:], rtol=1e-5)  # route length and unseen share
    np.testing.assert_allclose(np.einsum("nkij,nkmj->nkmi", world, views[..., :3]), best[..., :3], atol=1e-5)
    with pytest.raises(ValueError, match="critic_map is for map_features=false"):
        InspectorConfig(critic_map=True)
    env.close(), plain.close()


def test_ppo_learns_from_the_choosing_rows_alone():
    """One iteration on the rsl-rl adapter: the stored advantages are zero on every row whose observation does not
    flag a choice, and normalized among the choosing ones."""
    env = AvistRslRlEnv(LOOK, n_envs=2, seed=0)
    runner = AvistRunner(env, train_cfg_from({**TINY, "choices_only": True}), progress=False, choices_only=True)
    assert runner.choice_column == env.core.observation_size - 1  # the flag is the observation's last entry
    runner.learn(1)
    st = runner.alg.storage
    choosing = st.observations["policy"][..., runner.choice_column] > 0.5
    assert 0 < int(choosing.sum()) < choosing.numel()  # every agent chose at its first decision, few since
    np.testing.assert_array_equal(st.advantages[~choosing].numpy(), 0.0)
    chosen = st.advantages[choosing].squeeze(-1) * (int(choosing.sum()) / choosing.numel())
    assert abs(float(chosen.mean())) < 1e-5 and abs(float(chosen.std()) - 1.0) < 1e-4
    env.close()


def test_choices_errors_name_the_key():
    with pytest.raises(ValueError, match="critic_choice is for action=viewpoint or look"):
        InspectorConfig(action="move", critic_choice=True)
    with pytest.raises(ValueError, match="agent.choices_only must be true or false"):
        train_cfg_from({**TINY, "choices_only": "yes"})
    with pytest.raises(ValueError, match="normalize_advantage_per_mini_batch"):
        train_cfg_from(
            {
                **TINY,
                "choices_only": True,
                "algorithm": {**TINY["algorithm"], "normalize_advantage_per_mini_batch": True},
            }
        )
    env = AvistRslRlEnv(BASE, n_envs=1, seed=0)  # goal moves: every action counts
    with pytest.raises(ValueError, match="agent.choices_only=true needs env.inspector.action=viewpoint or look"):
        AvistRunner(env, train_cfg_from(TINY), progress=False, choices_only=True)
    env.close()


def test_chosen_unseen_pays_a_choice_the_unseen_area_its_viewpoint_sees_when_chosen():
    cfg = replace(LOOK, inspector=replace(LOOK.inspector, reward={"coverage": 1.0, "chosen_unseen": 1.0}))
    env = InspectorEnv(cfg, n_envs=2, seed=5)
    env.reset()
    vp, tracker = env.viewpoints, env.coverage
    rng = np.random.default_rng(1)
    paid = 0
    for _ in range(12):
        choosing, seen = env.choice.choosing.copy(), tracker.seen.copy()  # as the choice sees them
        res = env.step(rng.uniform(-1, 1, (2, env.n_agents, 2)))
        term = res.info["reward_terms"]["chosen_unseen"]
        np.testing.assert_array_equal(term[~choosing], 0.0)
        for n, j in zip(*np.nonzero(choosing)):  # the chosen viewpoint's faces, by its face list
            faces = vp.faces[vp.indptr[env.choice.target[n, j]] : vp.indptr[env.choice.target[n, j] + 1]]
            unseen = (tracker.mesh.areas * tracker.reachable)[faces] * ~seen[n, faces]
            np.testing.assert_allclose(term[n, j], unseen.sum() / vp.reachable_area, rtol=1e-9, atol=1e-15)
            paid += term[n, j] > 0
    assert paid > 0  # some choice promised unseen surface
    plain = InspectorEnv(BASE, n_envs=1, seed=5)  # goal moves: nobody chooses, the term is 0
    plain.reset()
    np.testing.assert_array_equal(plain.chosen_unseen(), 0.0)
    plain.close(), env.close()
