"""Pointing over cells (``agent.actor.cells``): a categorical over a grid of the action box, uniform within a cell.
The density, entropy and KL are checked against hand-computed values, sampling against the cells' probabilities,
and PPO trains, checkpoints, resumes and evaluates an actor that draws from it."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from test_training import TINY

from avist_ma.agents import ppo
from avist_ma.agents.cell_distribution import CellDistribution, cell_centres
from avist_ma.envs import EnvConfig
from avist_ma.envs.factory import build_core
from avist_ma.eval.policies import policy_actions

LOOK = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=2, episode_seconds=20.0)
LOOK = replace(LOOK, inspector=replace(LOOK.inspector, action="look", map_features=False))


def two_by_two(logits) -> CellDistribution:
    dist = CellDistribution(2, cells=(2, 2))
    dist.update(torch.tensor([logits], dtype=torch.float32))
    return dist


def test_cells_are_row_major_over_the_box():
    np.testing.assert_allclose(cell_centres((2, 2)).numpy(), [[-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]])
    dist = CellDistribution(2, cells=(4, 2))
    corners = torch.tensor([[-1.0, -1.0], [1.0, 1.0], [-0.26, 0.01], [0.49, -0.99]])
    assert dist.cell_of(corners).tolist() == [0, 7, 3, 4]  # an action on the box's edge falls in its edge cell


def test_the_density_is_each_cells_probability_over_its_volume():
    dist = two_by_two([0.0, math.log(3.0), 0.0, 0.0])  # probabilities 1/6, 1/2, 1/6, 1/6; each cell 1 x 1
    points = torch.tensor([[-0.5, 0.5], [-0.9, -0.1], [0.7, 0.2]])
    for point, prob in zip(points, (0.5, 1 / 6, 1 / 6)):
        assert float(dist.log_prob(point[None])) == pytest.approx(math.log(prob), abs=1e-6)
    fine = CellDistribution(2, cells=(16, 8))
    fine.update(torch.randn(3, 128, generator=torch.Generator().manual_seed(0)))
    volume = (2 / 16) * (2 / 8)
    total = sum(fine.log_prob(c.expand(3, 2)).exp() * volume for c in fine.centres)
    np.testing.assert_allclose(total.numpy(), 1.0, rtol=1e-5)  # the density integrates to one over [-1, 1]^2


def test_entropy_kl_and_the_deterministic_action_by_hand():
    uniform = CellDistribution(2, cells=(16, 8))
    uniform.update(torch.zeros(1, 128))
    assert float(uniform.entropy) == pytest.approx(math.log(4.0), abs=1e-5)  # uniform over a 2 x 2 box, any cells
    dist = two_by_two([0.0, math.log(3.0), 0.0, 0.0])
    probs = np.array([1, 3, 1, 1]) / 6
    assert float(dist.entropy) == pytest.approx(float(-(probs * np.log(probs)).sum()), abs=1e-6)  # cell volume 1
    other = two_by_two([1.0, 0.0, -1.0, 0.5])
    q = torch.softmax(torch.tensor([1.0, 0.0, -1.0, 0.5]), -1).double().numpy()
    assert float(dist.kl_divergence(dist.params, other.params)) == pytest.approx(
        float((probs * np.log(probs / q)).sum()), abs=1e-6
    )
    assert float(dist.kl_divergence(dist.params, dist.params)) == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(dist.deterministic_output(torch.tensor([[0.0, 3.0, 0.0, 1.0]])).numpy(), [[-0.5, 0.5]])
    np.testing.assert_allclose(dist.mean.numpy(), [probs @ cell_centres((2, 2)).numpy()], rtol=1e-6)


def test_samples_fall_in_each_cell_as_often_as_its_probability_and_seeded_draws_repeat():
    logits = torch.tensor([2.0, -1.0, 0.0, 1.0, 0.5, -2.0, 0.0, 1.5])  # 4 x 2 cells
    dist = CellDistribution(2, cells=(4, 2))
    dist.update(logits.expand(200_000, 8))
    dist.generator = torch.Generator().manual_seed(5)
    draws = dist.sample()
    assert draws.shape == (200_000, 2) and float(draws.abs().max()) <= 1.0
    share = torch.bincount(dist.cell_of(draws), minlength=8).double() / len(draws)
    np.testing.assert_allclose(share.numpy(), torch.softmax(logits.double(), -1).numpy(), atol=4e-3)
    inside = draws - dist.centres[dist.cell_of(draws)]  # uniform within the cell: +-half a cell, mean zero
    assert float(inside[:, 0].abs().max()) <= 0.25 + 1e-6 and float(inside[:, 1].abs().max()) <= 0.5 + 1e-6
    np.testing.assert_allclose(inside.mean(0).numpy(), 0.0, atol=5e-3)
    dist.generator = torch.Generator().manual_seed(5)
    np.testing.assert_array_equal(dist.sample().numpy(), draws.numpy())


def test_a_cell_actor_trains_resumes_and_flies(tmp_path):
    """PPO on the look action with ``agent.actor.cells``: the head gives one logit a cell, starting near uniform;
    a resume goes on; the loaded policy's mean action is a cell's centre and its seeded draws repeat."""
    agent = {**TINY, "actor": {**TINY["actor"], "cells": [4, 2]}}
    first = ppo.train(LOOK, agent, tmp_path / "a", progress=False)
    state = ppo.read_checkpoint(first)
    head = [v for k, v in state["actor_state_dict"].items() if k.startswith("mlp.") and k.endswith(".weight")][-1]
    assert head.shape[0] == 8  # 4 x 2 cells
    second = ppo.train(LOOK, agent, tmp_path / "b", resume=first, iterations=1, progress=False)
    assert ppo.read_checkpoint(second)["iter"] == 3

    env = build_core(replace(LOOK, auto_reset=False), n_envs=2, seed=0)
    obs = env.observe()
    mean = policy_actions(ppo.load_policy(second), env, obs)
    centres = cell_centres((4, 2)).double().numpy()
    off = np.linalg.norm(mean.reshape(-1, 1, 2) - centres[None], axis=-1).min(axis=1)  # to the nearest centre
    np.testing.assert_allclose(off, 0.0, atol=1e-6)
    sampled = ppo.load_policy(second, sample_seed=3)
    draws = policy_actions(sampled, env, obs)
    sampled.reset()
    np.testing.assert_array_equal(policy_actions(sampled, env, obs), draws)
    assert np.abs(draws).max() <= 1.0 and not np.allclose(draws, mean)
    jit = torch.jit.load(str(ppo.export_policy(second, tmp_path / "export", "jit")))  # the deployed actor
    rows = torch.as_tensor(obs.reshape(-1, obs.shape[-1]), dtype=torch.float32)
    np.testing.assert_allclose(jit(rows).detach().numpy(), mean.reshape(-1, 2), atol=1e-6)
    env.close()


def test_cells_errors_name_the_key():
    for bad in ([16], [16, 0], "16,8", [16, 8.5], [True, 8]):
        with pytest.raises(ValueError, match="agent.actor.cells"):
            agent = {**TINY, "actor": {**TINY["actor"], "cells": bad}}
            cfg = ppo.train_cfg_from(agent)
            CellDistribution(2, **{k: v for k, v in cfg["actor"]["distribution_cfg"].items() if k != "class_name"})
    plain = ppo.train_cfg_from({**TINY, "actor": {**TINY["actor"], "cells": None}})["actor"]
    assert plain["distribution_cfg"] == TINY["actor"]["distribution_cfg"] and "cells" not in plain  # the Gaussian


def test_the_spatial_head_fills_the_cell_each_panorama_pixel_looks_along(tmp_path):
    """``agent.actor.spatial_head``: a pixel (r, c) of the panorama looks along (u, v) at its centre, so a change in
    that pixel alone moves the logit of the cell holding (u, v) most; PPO trains it and the loaded policy points at a
    cell's centre."""
    from avist_ma.envs.config import ImagesConfig

    cfg = replace(
        LOOK,
        images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16, field="sphere"),
        inspector=replace(LOOK.inspector, look_field="sphere"),
    )
    cnn = {"output_channels": [4], "kernel_size": 3, "stride": 2}
    agent = {**TINY, "actor": {**TINY["actor"], "cnn_cfg": cnn, "cells": [8, 4], "spatial_head": True}}
    path = ppo.train(cfg, agent, tmp_path / "a", progress=False)
    policy = ppo.load_policy(path)
    model, dist = policy.actor, policy.actor.distribution
    assert type(model).__name__ == "SpatialCNNModel"
    with torch.no_grad():  # each pixel's logit: the count of seen pixels in its 3 x 3 neighbourhood
        first, last = model.spatial[0], model.spatial[-1]
        first.weight.zero_(), first.bias.zero_(), last.weight.zero_(), last.bias.zero_()
        first.weight[0, 1] = 1.0
        last.weight[0, 0] = 1.0
        blank = torch.zeros(1, 4, 16, 16)
        for r, c in ((0, 0), (3, 13), (9, 6), (15, 15)):
            image = blank.clone()
            image[0, 1, r, c] = 1.0  # one seen pixel
            change = (model.spatial_logits(image) - model.spatial_logits(blank))[0]
            u, v = (c + 0.5) / 16 * 2 - 1, (r + 0.5) / 16 * 2 - 1
            assert int(change.argmax()) == int(dist.cell_of(torch.tensor([[u, v]])))
        # the corner pixel's neighbourhood reaches across the azimuth seam (u = -1 is u = +1) but not the pole:
        # 4 of its 9 in its own 4 x 2 block, 2 in the block behind the seam, each block the mean of 8 pixels
        image = blank.clone()
        image[0, 1, 0, 0] = 1.0
        change = model.spatial_logits(image)[0]
        seam = int(dist.cell_of(torch.tensor([[0.99, -0.99]])))
        assert float(change[0]) == pytest.approx(4 / 8) and float(change[seam]) == pytest.approx(2 / 8)
        assert float(change.sum()) == pytest.approx(6 / 8)
    env = build_core(replace(cfg, auto_reset=False), n_envs=1, seed=0)
    action = policy_actions(ppo.load_policy(path), env, env.observe())
    off = np.linalg.norm(action.reshape(-1, 1, 2) - cell_centres((8, 4)).double().numpy()[None], axis=-1).min(1)
    np.testing.assert_allclose(off, 0.0, atol=1e-6)
    env.close()
    with pytest.raises(ValueError, match="spatial_head=true needs agent.actor.cells"):
        ppo.train_cfg_from({**TINY, "actor": {**TINY["actor"], "spatial_head": True}})
    with pytest.raises(ValueError, match="agent.actor.spatial_head must be true or false"):
        ppo.train_cfg_from({**TINY, "actor": {**TINY["actor"], "cells": [8, 4], "spatial_head": "yes"}})
    with pytest.raises(ValueError, match="env.images.field=sphere"):
        ppo.train(replace(cfg, images=replace(cfg.images, field="view")), agent, tmp_path / "b", progress=False)
    with pytest.raises(ValueError, match="look_field=sphere"):  # the pixels are the look action's only on the sphere
        ppo.train(
            replace(cfg, inspector=replace(cfg.inspector, look_field="view")), agent, tmp_path / "d", progress=False
        )
    with pytest.raises(ValueError, match="must split into agent.actor.cells"):
        bad = {**agent, "actor": {**agent["actor"], "cells": [5, 4]}}
        ppo.train(cfg, bad, tmp_path / "c", progress=False)
