"""Each craft's delta-v budget (env.fuel): counted from the thrust applied, never exceeded, the braking reserve kept
for the safety filter, observed at both levels, and clear errors for bad values."""

from dataclasses import replace

import numpy as np
import pytest

from avist_ma.assets.spacecraft import get_morphology
from avist_ma.envs import EnvConfig
from avist_ma.envs.config_io import env_config_from_dict
from avist_ma.envs.factory import build_core
from avist_ma.sim.fuel import FUEL_SCALE, FuelConfig, ration

TRACK = EnvConfig(task="track", n_agents=1, morphologies=("3U",), episode_seconds=60.0, auto_reset=False)


def test_the_budget_defaults_to_a_cubesats_to_inspect_and_unlimited_to_track():
    assert EnvConfig(task="inspect").fuel.budget == 10.0
    assert EnvConfig(task="track").fuel.budget == np.inf and not EnvConfig(task="track").fuel.limited
    # the paper's tracking observation is unchanged (the shipped pilot's input)
    assert build_core(TRACK, n_envs=1).observation_size == 23


def test_full_thrust_spends_the_budget_to_the_reserve_and_then_nothing():
    """All 8 thrusters at full thrust spend 8 P dt / m of delta-v a control step (by hand); the pilot's commands
    stop thrusting at budget - reserve exactly (the last step scaled down), and from then on the craft brakes to
    rest on its reserve, within the budget."""
    cfg = replace(TRACK, fuel=FuelConfig(budget=3.0, reserve=1.0))
    env = build_core(cfg, n_envs=2, seed=0)
    m = get_morphology("3U")
    per_step = 8 * m.max_thrust * env.world.control_dt / m.mass
    steps = int(np.ceil(2.0 / per_step))  # to spend budget - reserve = 2 m/s
    full = np.ones((2, 1, 8))
    for _ in range(steps - 1):
        env.step(full)
    assert np.all(env.world.fuel_delta_v < 2.0) and not env.dry.any()
    res = env.step(full)  # the step that would overspend is scaled down to what is left
    np.testing.assert_allclose(env.world.fuel_delta_v, 2.0, rtol=1e-12)
    assert res.info["dry"].all() and np.allclose(res.info["fuel_remaining"], 1.0)
    for _ in range(100):  # the pilot still asks for full thrust: the craft brakes to a hold on its reserve instead
        env.step(full)
    assert np.all(env.world.fuel_delta_v <= 3.0 + 1e-12)
    assert np.linalg.norm(env.world.linear_velocity, axis=-1).max() < 1e-6 and env.world.thrust_fraction.max() < 1e-3


def test_an_unlimited_budget_leaves_the_commands_alone():
    a = build_core(TRACK, n_envs=1, seed=3)
    b = build_core(replace(TRACK, fuel=FuelConfig(budget=1e9, reserve=0.0)), n_envs=1, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        act = rng.uniform(-1, 1, (1, 1, 8))
        a.step(act), b.step(act)
    np.testing.assert_array_equal(a.world.position, b.world.position)  # the same physics, bit for bit


def test_rationing_below_nothing_left_gives_zero_thrust_never_nan():
    """Over a negative allowance (a craft below its reserve) every command, the zero one too, becomes zero thrust."""
    env = build_core(TRACK, n_envs=1, seed=3)
    with np.errstate(all="raise"):
        for command in (np.zeros((1, 1, 8)), np.ones((1, 1, 8))):
            out = ration(command, env.world, np.array([[-1.0]]))
            np.testing.assert_array_equal(env.world.thrust_fraction_from_command(out), 0.0)


def test_a_dry_craft_brakes_to_a_hold_on_its_reserve():
    """A craft with nothing left but its reserve, coasting at 0.3 m/s toward the Venus Express while its pilot asks
    for full thrust, gets none of it: it brakes to rest at once (a pure force; by hand, the brake's 0.09 m/s^2 stops
    it within 0.5 m), spending between the 0.3 m/s it removes and the brake's worst 3.7 m/s per m/s of it."""
    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        n_agents=1,
        morphologies=("6U",),
        episode_seconds=20.0,
        auto_reset=False,
        fuel=FuelConfig(budget=2.0, reserve=2.0),
    )
    env = build_core(cfg, n_envs=1, seed=0)
    assert env.dry.all()
    start = np.array([0.0, 0.0, env.target.mesh.bounds[1][2] + 8.0])  # above the top face
    env.world.set_agent_state(0, 0, start, np.array([1.0, 0, 0, 0]), linear_velocity=[0, 0, -0.3])
    env.sync()
    for _ in range(int(20 / env.world.control_dt)):
        res = env.step(np.ones((1, 1, 8)))
        assert not res.terminated.any()
    assert np.linalg.norm(env.world.linear_velocity[0, 0]) < 1e-3
    assert start[2] - env.world.position[0, 0, 2] < 0.6
    assert 0.3 <= env.world.fuel_delta_v[0, 0] <= 3.7 * 0.3 + 1e-9


def test_the_decision_level_observes_what_is_left_and_the_time():
    cfg = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=2, episode_seconds=20.0)
    env = build_core(replace(cfg, fuel=FuelConfig(budget=6.0, reserve=1.5)), n_envs=2, seed=0)
    assert env.layout[-1] == ("fuel", 2)
    for _ in range(5):
        res = env.step(np.ones((2, 2, 3)))
    fuel = res.observation[..., env.observation_slices["fuel"]]
    usable = (6.0 - 1.5 - env.world.fuel_delta_v) / FUEL_SCALE
    np.testing.assert_allclose(fuel[..., 0], np.maximum(usable, 0.0), atol=1e-6)
    np.testing.assert_allclose(fuel[..., 1], 1.0 - 5 / 20, atol=1e-6)
    state = env.state(res.observation)
    np.testing.assert_array_equal(state[:, : 2 * env.observation_size], res.observation.reshape(2, -1))
    np.testing.assert_allclose(res.info["fuel_remaining"], 6.0 - env.world.fuel_delta_v)
    # the thrust level of the inspect task observes it too
    core = build_core(replace(cfg, goal="orbit", fuel=FuelConfig(budget=6.0, reserve=1.5)), n_envs=1)
    assert core.layout[-1] == ("fuel", 2)
    np.testing.assert_allclose(core.observe()[..., -2:], [[[4.5 / FUEL_SCALE, 1.0]] * 2], atol=1e-6)


def test_drawn_budgets_lie_in_their_range_and_follow_the_seed():
    cfg = EnvConfig(task="inspect", target="venus_express", n_agents=2, fuel=FuelConfig(budget_range=(5.0, 30.0)))
    a, b = build_core(cfg, n_envs=6, seed=4), build_core(cfg, n_envs=6, seed=4)
    assert np.all((a.fuel_budget >= 5.0) & (a.fuel_budget <= 30.0)) and len(np.unique(a.fuel_budget[:, 0])) == 6
    np.testing.assert_array_equal(a.fuel_budget[:, 0], a.fuel_budget[:, 1])  # one budget per env: the team's
    np.testing.assert_array_equal(a.fuel_budget, b.fuel_budget)
    first = a.fuel_budget.copy()
    a.reset()
    assert not np.array_equal(first, a.fuel_budget)  # a new draw each episode


@pytest.mark.parametrize(
    ("fuel", "key"),
    [
        ({"budget": -1.0}, "env.fuel.budget"),
        ({"budget": float("nan")}, "env.fuel.budget"),
        ({"reserve": float("inf")}, "env.fuel.reserve"),
        ({"budget": 1.0, "reserve": 2.0}, "env.fuel.reserve"),
        ({"budget_range": [1.0, 5.0]}, "env.fuel.budget_range"),
        ({"budget_range": [8.0, 5.0]}, "env.fuel.budget_range"),
    ],
)
def test_bad_budgets_are_clear_errors_naming_the_key(fuel, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        env_config_from_dict({"task": "inspect", "fuel": fuel})


def test_a_reserve_larger_than_the_default_budget_is_refused_where_it_is_resolved():
    with pytest.raises(ValueError, match=r"env\.fuel\.reserve"):
        EnvConfig(task="inspect", fuel=FuelConfig(reserve=12.0))


def test_the_adapters_report_what_is_left_and_a_craft_that_ran_dry():
    from avist_ma.envs.adapters.gym_env import AvistGymEnv
    from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv

    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        goal="learned",
        n_agents=2,
        episode_seconds=10.0,
        fuel=FuelConfig(budget=2.2, reserve=2.0),
    )
    env = AvistParallelEnv(cfg)
    env.reset(seed=0)
    infos = {}
    for _ in range(8):
        _, _, _, _, infos = env.step({a: np.ones(3) for a in env.agents})  # full goal moves: 0.2 m/s goes fast
    assert all(info["dry"] for info in infos.values())  # ran dry mid-episode: reported, not an error
    assert all(0.0 <= info["fuel_remaining"] <= 2.0 + 1e-9 for info in infos.values())  # the reserve at most
    gym_env = AvistGymEnv(replace(cfg, n_agents=1))
    gym_env.reset(seed=0)
    info = gym_env.step(np.zeros(3))[-1]
    spent = gym_env.core.world.fuel_delta_v[0, 0]
    assert info["fuel_remaining"] == pytest.approx(2.2 - spent) and info["dry"] == bool(2.2 - spent <= 2.0)


def test_metrics_give_the_budget_the_spend_and_when_each_craft_ran_dry():
    from avist_ma.eval.metrics import compute_metrics
    from avist_ma.eval.policies import make_policy
    from avist_ma.eval.rollout import rollout

    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        n_agents=2,
        morphologies=("3U", "6U"),
        episode_seconds=10.0,
        auto_reset=False,
        fuel=FuelConfig(budget=2.3, reserve=2.0),
    )
    env = build_core(cfg, n_envs=2, seed=0)
    traj = rollout(env, make_policy("controller"))
    fuel = compute_metrics(traj)["fuel"]
    assert fuel["budget_m_s"]["mean"] == 2.3 and fuel["reserve_m_s"] == 2.0 and fuel["over_budget_crafts"] == 0
    np.testing.assert_allclose(fuel["spent_m_s"]["per_agent"], env.world.fuel_delta_v.mean(0), rtol=1e-12)
    spent = traj.fuel_spent  # [T + 1, N, K]: the world's count at every step
    for i in range(2):
        for j in range(2):
            dry = np.flatnonzero(spent[:, i, j] >= 0.3 - 1e-9)
            assert fuel["dry_at_s"][i][j] == (float(traj.time[dry[0], i]) if len(dry) else None)
    assert fuel["dry_crafts"] == sum(t is not None for row in fuel["dry_at_s"] for t in row) > 0
    curve = fuel["coverage_over_delta_v"]
    assert curve["delta_v_m_s"][0] == 0.0 and np.all(np.diff(curve["delta_v_m_s"]) >= 0)
    assert np.all(np.diff(curve["coverage_reachable"]) >= 0)
