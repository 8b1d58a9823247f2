"""Reaction wheels (env.world.wheels): momentum exchanged with the body and conserved, the wheels' torque and
momentum limits, the attitude controller flying the goal attitude without fuel, clear errors."""

from dataclasses import replace

import numpy as np
import pytest

from avist_ma.assets.spacecraft import get_morphology
from avist_ma.envs import EnvConfig
from avist_ma.envs.factory import build_core
from avist_ma.sim.rotations import quat_to_matrix
from avist_ma.sim.wheels import WheelConfig
from avist_ma.sim.world import WorldConfig

WHEELS = WheelConfig(enabled=True)
NO_THRUST = -np.ones((1, 1, 8))  # every thruster off under either thrust map


def principal_world(make_world, morph="6U", **cfg):
    world = make_world(team=(morph,), wheels=WHEELS, **cfg)
    inertia = get_morphology(morph).inertia
    assert np.allclose(inertia, np.diag(np.diag(inertia)))  # body axes are principal: the spins below are exact
    return world, np.diag(inertia)


def test_a_wheel_torque_about_a_principal_axis_spins_the_body_and_the_wheel_apart(make_world):
    """From rest, a constant torque tau about body z for t s: w_z = tau t / I_zz and h_z = -tau t exactly (no
    gyroscopic term about a principal axis), the total momentum zero; no fuel, no translation."""
    world, inertia = principal_world(make_world)
    torque_max, _ = world.wheel_limits
    tau = 0.5 * torque_max[0, 0]
    steps = 20
    for _ in range(steps):
        world.step(NO_THRUST, wheel_torque=[[[0.0, 0.0, tau]]])
    t = steps * world.control_dt
    np.testing.assert_allclose(world.angular_velocity_body[0, 0], [0, 0, tau * t / inertia[2]], atol=1e-12)
    np.testing.assert_allclose(world.wheel_momentum[0, 0], [0, 0, -tau * t], atol=1e-15)
    assert world.fuel_delta_v[0, 0] == 0.0 and np.allclose(world.position[0, 0], 0.0)


def test_the_wheels_hold_their_torque_and_momentum_limits(make_world):
    world, inertia = principal_world(make_world)
    torque_max, momentum_max = world.wheel_limits
    world.step(NO_THRUST, wheel_torque=[[[10.0, -10.0, 0.0]]])  # far beyond the limit
    np.testing.assert_allclose(world.wheel_torque[0, 0], [torque_max[0, 0], -torque_max[0, 0], 0.0])
    for _ in range(int(2 * momentum_max[0, 0] / torque_max[0, 0] / world.control_dt)):  # twice the time to saturate
        world.step(NO_THRUST, wheel_torque=[[[0.0, 0.0, 10.0]]])
    assert world.wheel_momentum[0, 0, 2] == pytest.approx(-momentum_max[0, 0])  # full, and no further
    assert world.wheel_torque[0, 0, 2] == pytest.approx(0.0, abs=1e-12)
    assert world.angular_velocity_body[0, 0, 2] == pytest.approx(momentum_max[0, 0] / inertia[2], rel=1e-6)


def test_body_and_wheels_together_conserve_angular_momentum(make_world):
    """A tumbling 6U whose wheels push back and forth: R (I w + h) stays put (rk4; the wheels' torque is held over
    each control step in the world frame, its gyroscopic part evaluated at the step's start: an error first order in
    the control step, 0.12 % here over 30 s)."""
    world, inertia = principal_world(make_world, integrator="rk4")
    world.reset([0], angular_velocity=[[[0.05, 0.02, -0.03]]])

    def momentum():
        body = inertia * world.angular_velocity_body[0, 0] + world.wheel_momentum[0, 0]
        return quat_to_matrix(world.quaternion)[0, 0] @ body

    start = momentum()
    torque_max = world.wheel_limits[0][0, 0]
    rng = np.random.default_rng(0)
    for _ in range(300):
        world.step(NO_THRUST, wheel_torque=rng.uniform(-0.3, 0.3, (1, 1, 3)) * torque_max)
    assert np.linalg.norm(momentum() - start) < 3e-3 * np.linalg.norm(start)
    assert np.abs(world.wheel_momentum).max() > 0.05 * world.wheel_limits[1][0, 0]  # the wheels took part


def test_the_attitude_controller_turns_the_craft_onto_its_goal_without_fuel():
    cfg = EnvConfig(
        task="track",
        n_agents=1,
        morphologies=("12U",),
        episode_seconds=120.0,
        auto_reset=False,
        spawn_speed=0.0,
        spawn_spin_deg=0.0,
        world=WorldConfig(wheels=WHEELS),
    )
    env = build_core(cfg, n_envs=1, seed=0)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    goal = quat_to_matrix(env.world.quaternion)[0, 0] @ turn
    env.set_goal(0, 0, env.world.position[0, 0], goal)
    for _ in range(int(60 / env.world.control_dt)):
        env.step(NO_THRUST)
    rel = quat_to_matrix(env.world.quaternion)[0, 0].T @ goal
    angle = np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1)))
    assert angle < 1.0 and env.world.fuel_delta_v[0, 0] == 0.0
    assert np.linalg.norm(env.world.angular_velocity_body[0, 0]) < 1e-3


def test_wheel_errors_name_what_was_wrong(make_world):
    with pytest.raises(ValueError, match=r"env\.world\.wheels\.max_alpha"):
        WheelConfig(enabled=True, max_alpha=-1.0)
    with pytest.raises(ValueError, match="wheel_torque"):
        make_world().step(NO_THRUST, wheel_torque=np.zeros((1, 1, 3)))  # a world without wheels
    with pytest.raises(ValueError, match="wheel_torque"):
        make_world(wheels=WHEELS).step(NO_THRUST, wheel_torque=np.zeros((1, 1, 2)))
    assert replace(WHEELS, enabled=False).enabled is False
