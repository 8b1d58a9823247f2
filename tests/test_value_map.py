"""The pointing value map (avist_ma/agents/value_map.py): its pixels are the panorama's, its padding wraps in
azimuth, its recorder books each hold as the env ran it, and its fit finds a value that lies in the image."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from avist_ma.agents.value_map import (
    PointingRecorder,
    ValueMap,
    ValueMapPointer,
    action_pixels,
    fit_value_map,
    fit_value_map_returns,
    load_value_map,
    pixel_actions,
    pointing_rows,
    save_value_map,
)
from avist_ma.coverage.images import sphere_direction, sphere_pixel_directions


def test_pixel_actions_look_along_the_panorama_pixels():
    size = 32
    index = np.arange(size * size)
    action = pixel_actions(index, size, size)
    # the look action at each pixel's centre points along that pixel's panorama direction
    np.testing.assert_allclose(sphere_direction(action[:, 0], action[:, 1]), sphere_pixel_directions(size), atol=1e-12)
    row, col = action_pixels(action, size, size)
    np.testing.assert_array_equal(row * size + col, index)
    # the box's edges fall in its edge pixels
    row, col = action_pixels(np.array([[-1.0, -1.0], [1.0, 1.0]]), 8, 16)
    assert (row.tolist(), col.tolist()) == ([0, 7], [0, 15])


def test_value_map_wraps_in_azimuth_only():
    torch.manual_seed(0)
    net = ValueMap(channels=2, width=4).eval()
    x = torch.rand(1, 2, 8, 16)
    with torch.no_grad():
        rolled_in = net(torch.roll(x, 5, dims=-1))
        rolled_out = torch.roll(net(x), 5, dims=-1)
        flipped_rows = net(torch.roll(x, 3, dims=-2))
    assert rolled_in.shape == (1, 8, 16)
    torch.testing.assert_close(rolled_in, rolled_out)  # columns (azimuth) wrap around
    assert not torch.allclose(flipped_rows, torch.roll(net(x), 3, dims=-2).detach())  # rows (elevation) do not


class ScriptedEnv:
    """Two agents; agent 0 points at decisions 0, 3 and 7, agent 1 at 0 and 5; each sees 1 m^2 per decision."""

    n_envs, n_agents, step_seconds = 1, 2, 1.0

    def __init__(self) -> None:
        self.t = 0
        self.coverage = SimpleNamespace(agent_reachable_area=np.zeros((1, 2)))
        self.images = SimpleNamespace(cnn_inputs=lambda: {"camera": np.full((1, 2, 1, 2, 4), float(self.t))})
        self.choice = SimpleNamespace(choosing=self._choosing())

    def _choosing(self) -> np.ndarray:
        return np.array([[self.t in (0, 3, 7), self.t in (0, 5)]])

    def step(self) -> None:
        self.t += 1
        self.coverage.agent_reachable_area += np.array([[1.0, 2.0]])
        self.choice.choosing = self._choosing()


def test_recorder_books_each_finished_hold():
    env = ScriptedEnv()
    actions = iter(np.linspace(-0.9, 0.9, 20))
    recorder = PointingRecorder(SimpleNamespace(act=lambda env, obs: np.full((1, 2, 2), next(actions))))
    for _ in range(9):
        recorder.act(env, None)
        env.step()
    # agent 0's holds: 0 -> 3 and 3 -> 7 (the one opened at 7 is still open); agent 1's: 0 -> 5; each hold's next
    # image is the one its agent saw when it pointed again
    booked = sorted((s[0][0, 0, 0], s[2], s[3], s[4][0, 0, 0]) for s in recorder.samples)
    assert booked == [(0.0, 3.0, 3.0, 3.0), (0.0, 10.0, 5.0, 5.0), (3.0, 4.0, 4.0, 7.0)]
    images, pointed, rates = recorder.arrays(hold_offset=1.0)
    assert images.shape == (3, 1, 2, 4) and pointed.shape == (3, 2)
    np.testing.assert_allclose(sorted(rates), sorted([3.0 / 4.0, 10.0 / 6.0, 4.0 / 5.0]), rtol=1e-6)
    with pytest.raises(ValueError, match="no finished hold"):
        PointingRecorder(None).arrays(1.0)


def bright_pixel_images(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Images with one bright pixel each, and where it is."""
    images = np.zeros((n, 1, 8, 16), dtype=np.float32)
    where = rng.integers(0, 8 * 16, n)
    images[np.arange(n), 0, where // 16, where % 16] = 1.0
    return images, where


@pytest.mark.slow  # a fit of thousands of images: about 15 s on 2 cores
def test_fit_finds_the_value_the_image_shows():
    rng = np.random.default_rng(0)
    images, where = bright_pixel_images(3000, rng)
    pointed = rng.integers(0, 8 * 16, len(images))
    pointed[: len(images) // 4] = where[: len(images) // 4]  # a quarter point at the bright pixel
    rates = (pointed == where).astype(np.float32)  # only a pointing at the bright pixel pays
    net, losses = fit_value_map(images, pixel_actions(pointed, 8, 16), rates, epochs=8, seed=0, width=8)
    assert losses[-1] < 0.25 * losses[0]
    test_images, test_where = bright_pixel_images(200, rng)
    with torch.no_grad():
        best = net(torch.from_numpy(test_images)).reshape(200, -1).argmax(-1).numpy()
    assert np.mean(best == test_where) > 0.9
    again, _ = fit_value_map(images, pixel_actions(pointed, 8, 16), rates, epochs=8, seed=0, width=8)
    for a, b in zip(net.state_dict().values(), again.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)  # the same seed, the same weights


def two_step_task(n: int, rng):
    """Pointings on three kinds of image (8 x 16, one hold second each): in a "gate" image (a bright pixel in plane 0)
    pointing at the gate sees nothing but leads to a "prize" image (a bright pixel in plane 1) whose prize pixel sees
    10 m^2; pointing anywhere else in a gate image sees 1 m^2 and leads to an empty image, where nothing pays."""
    kind = rng.integers(0, 3, n)  # 0 gate, 1 prize, 2 empty
    where = rng.integers(0, 8 * 16, n)
    images = np.zeros((n, 2, 8, 16), dtype=np.float32)
    marked = kind < 2
    images[np.flatnonzero(marked), kind[marked], where[marked] // 16, where[marked] % 16] = 1.0
    pointed = np.where(rng.random(n) < 0.4, where, rng.integers(0, 8 * 16, n))
    hit = marked & (pointed == where)
    areas = np.where(kind == 0, np.where(hit, 0.0, 1.0), np.where(hit, 10.0, 0.0))
    next_images = np.zeros_like(images)
    leads = np.flatnonzero((kind == 0) & hit)
    prize = rng.integers(0, 8 * 16, len(leads))
    next_images[leads, 1, prize // 16, prize % 16] = 1.0
    return images, pixel_actions(pointed, 8, 16), areas, np.ones(n), next_images, kind, where


@pytest.mark.slow  # a fit of thousands of images: about 15 s on 2 cores
def test_return_fit_points_at_what_sets_up_the_next_pointing():
    rng = np.random.default_rng(2)
    images, actions, areas, seconds, after, _, _ = two_step_task(2400, rng)
    test = two_step_task(300, rng)
    gates = np.flatnonzero(test[5] == 0)

    def gate_share(net) -> float:
        with torch.no_grad():
            best = net(torch.from_numpy(test[0][gates])).reshape(len(gates), -1).argmax(-1).numpy()
        return float(np.mean(best == test[6][gates]))

    one_step, _ = fit_value_map(images, actions, areas, epochs=8, seed=0, width=8)
    returns, losses = fit_value_map_returns(
        images, actions, areas, seconds, after, discount=0.9, sweeps=2, epochs=8, sweep_epochs=4, seed=0, width=8
    )
    assert len(losses) == 8 + 2 * 4
    # the gate is worth 0 + 0.9 x 10 = 9 m^2 against 1 elsewhere: only the return sees it
    assert gate_share(one_step) < 0.1 and gate_share(returns) > 0.9
    few = [a[:300] for a in (images, actions, areas, seconds, after)]
    once, again = (fit_value_map_returns(*few, sweeps=1, epochs=1, sweep_epochs=1, seed=3, width=8)[0] for _ in "ab")
    for a, b in zip(once.state_dict().values(), again.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)  # the same seed, the same weights
    with pytest.raises(ValueError, match="discount"):
        fit_value_map_returns(images, actions, areas, seconds, after, discount=1.0)
    with pytest.raises(ValueError, match="next images"):
        fit_value_map_returns(images, actions, areas, seconds, after[:5])


def test_pointer_points_at_the_best_pixel_and_checks_its_input(tmp_path):
    rng = np.random.default_rng(1)
    images, where = bright_pixel_images(2, rng)
    net = ValueMap(channels=1, width=2)
    with torch.no_grad():  # a value map that is the image itself
        for p in net.parameters():
            p.zero_()
        net.near.weight[0, 0, 2, 2] = 1.0
        net.wide.weight[0, 0, 2, 2] = 1.0
        net.out.weight[0, 0] = 1.0
    env = SimpleNamespace(
        images=SimpleNamespace(cnn_inputs=lambda: {"camera": images.reshape(1, 2, 1, 8, 16)}),
        config=SimpleNamespace(images=SimpleNamespace(field="sphere")),
    )
    action = ValueMapPointer(net).act(env, None)
    row, col = action_pixels(action[0], 8, 16)
    np.testing.assert_array_equal(row * 16 + col, where)
    drawn = ValueMapPointer(net, explore=1.0, seed=3).act(env, None)
    assert np.all(np.abs(drawn) <= 1.0) and not np.allclose(drawn, action)
    with pytest.raises(ValueError, match="explore"):
        ValueMapPointer(net, explore=1.5)
    with pytest.raises(ValueError, match="image planes"):
        ValueMapPointer(ValueMap(channels=4)).act(env, None)
    # with the observation's choosing flag the map runs on the pointing agents alone; the others look ahead
    env.observation_slices = {"choosing": slice(1, 2)}
    flags = np.array([[[0.3, 0.0], [0.3, 1.0]]])  # agent 1 points, agent 0 does not
    only = ValueMapPointer(net).act(env, flags)
    np.testing.assert_array_equal(only[0, 1], action[0, 1])
    np.testing.assert_array_equal(only[0, 0], [0.0, 0.0])
    del env.observation_slices
    path = tmp_path / "value_map.pt"
    save_value_map(path, net, {"seed": 0})
    loaded, info = load_value_map(path)
    assert info == {"seed": 0}
    np.testing.assert_array_equal(ValueMapPointer(loaded).act(env, None), action)
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a value map"):
        load_value_map(tmp_path / "other.pt")


def test_the_choosing_flag_marks_the_agents_whose_look_action_counts():
    """``pointing_rows`` reads the observation's flag: it is the env's own ``choice.choosing`` at each decision, so
    a pointer that runs its map on those agents alone flies as one that runs it on all."""
    from avist_ma.cli import compose
    from avist_ma.envs.inspector import InspectorEnv

    cfg = compose(["experiment=inspector_camera", "env.target=venus_express", "env.target_mix=[]",
                   "env.episode_seconds=20", "env.n_agents=2"])[1]  # fmt: skip
    env = InspectorEnv(cfg, n_envs=2, seed=4)
    obs, rng, pointed = env.reset(), np.random.default_rng(0), 0
    for _ in range(20):
        rows = pointing_rows(env, obs)
        np.testing.assert_array_equal(rows, env.choice.choosing)
        pointed += int(rows.sum())
        obs = env.step(rng.uniform(-1, 1, (2, 2, 2))).observation
    assert 4 <= pointed < 80  # every agent points at its first decision, then only where its viewpoint is done
    env.close()
