"""The decision-level ``own_coverage`` reward term: each agent's share of the team's new coverage, the reachable
area it saw first, checked against the tracker's first-seer map face by face."""

from dataclasses import replace

import numpy as np

from avist_ma.envs import EnvConfig
from avist_ma.envs.inspector import InspectorEnv

BASE = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=3, episode_seconds=30.0)
OWN = replace(BASE, inspector=replace(BASE.inspector, reward={"coverage": 1.0, "own_coverage": 1.0}))


def test_each_agents_own_coverage_is_the_reachable_area_it_saw_first_and_they_sum_to_the_teams():
    env = InspectorEnv(OWN, n_envs=2, seed=3)
    env.reset()
    tracker = env.coverage
    reachable_area = np.where(tracker.reachable, tracker.area, 0.0)
    first_seen = [((tracker.first_seer == j) * reachable_area).sum(axis=1) for j in range(3)]
    at_reset = np.stack(first_seen, axis=1)  # what each camera saw first at the spawn
    rng = np.random.default_rng(0)
    own_sum = np.zeros((2, 3))
    for _ in range(20):
        res = env.step(rng.uniform(-1, 1, (2, 3, env.action_size)))
        terms = res.info["reward_terms"]
        np.testing.assert_allclose(terms["own_coverage"].sum(axis=1), terms["coverage"][:, 0], atol=1e-12)
        own_sum += terms["own_coverage"]
    # by the first-seer map: the reachable faces each agent saw first since the spawn
    by_map = np.stack([((tracker.first_seer == j) * reachable_area).sum(axis=1) for j in range(3)], axis=1)
    assert (own_sum > 0.01).all(axis=0).any()  # the crafts saw new surface on the way
    np.testing.assert_allclose(own_sum * tracker.reachable_area, by_map - at_reset, rtol=1e-9, atol=1e-9)
    env.close()
