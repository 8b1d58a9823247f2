"""Batched MuJoCo world: dynamics against hand computation, conservation, CW, bookkeeping."""

import numpy as np
import pytest
from conftest import MORPHS, pure_wrench_command

from avist_ma.sim.orbit import ISS_MEAN_MOTION, OrbitConfig
from avist_ma.sim.rotations import rotate, turn_toward


def _single_thruster_accels(world, env, agent, m):
    """Measured (linear, angular) acceleration of each thruster alone from rest, [8, 3] each."""
    lin, ang = np.zeros((8, 3)), np.zeros((8, 3))
    dt = world.config.physics_dt
    for i in range(8):
        world.reset(np.arange(world.n_envs))
        cmd = np.full((world.n_envs, world.n_agents, 8), -1.0)
        cmd[env, agent, i] = 1.0
        world.step(cmd)
        # one substep from rest: v = a dt and w = alpha dt exactly (no gyroscopic term at rest)
        lin[i] = world.linear_velocity[env, agent] / dt
        ang[i] = world.angular_velocity_body[env, agent] / dt
    return lin, ang


def _hand_accels(m):
    forces = m.max_thrust * m.thruster_directions
    torques = np.cross(m.thruster_positions, forces)  # tau = r x (P d), r from the centre of mass
    return forces / m.mass, np.linalg.solve(m.inertia, torques.T).T


@pytest.mark.parametrize("m", MORPHS, ids=lambda m: m.name)
def test_each_thruster_alone_matches_hand_wrench(make_world, m):
    world = make_world(team=[m], decimation=1)
    lin, ang = _single_thruster_accels(world, 0, 0, m)
    lin_ref, ang_ref = _hand_accels(m)
    np.testing.assert_allclose(lin, lin_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ang, ang_ref, rtol=1e-9, atol=1e-12)


def test_morphology_change_at_reset_uses_new_mass_and_inertia(make_world):
    world = make_world(n_envs=2, team=["1U", "3U"], decimation=1)
    new = MORPHS[3]  # 12U, 15x the 1U's mass
    world.reset([1], morphologies=[[new, "6U"]])
    assert world.morphologies[0][0].name == "1U"
    lin, ang = _single_thruster_accels(world, 1, 0, new)
    lin_ref, ang_ref = _hand_accels(new)
    np.testing.assert_allclose(lin, lin_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ang, ang_ref, rtol=1e-9, atol=1e-12)
    lin, ang = _single_thruster_accels(world, 1, 1, MORPHS[2])
    np.testing.assert_allclose(lin, _hand_accels(MORPHS[2])[0], rtol=1e-9, atol=1e-12)
    # the env that was not changed keeps its 1U
    lin, _ = _single_thruster_accels(world, 0, 0, MORPHS[0])
    np.testing.assert_allclose(lin, _hand_accels(MORPHS[0])[0], rtol=1e-9, atol=1e-12)


def _tumble(make_world, integrator, physics_dt, omega0, seconds=100.0):
    world = make_world(team=["6U"], integrator=integrator, physics_dt=physics_dt)
    inertia = world.morphologies[0][0].inertia
    world.reset([0], angular_velocity=np.array([[omega0]]))

    def momentum_energy():
        q, w = world.quaternion[0, 0], world.angular_velocity_body[0, 0]
        return rotate(q, inertia @ w), 0.5 * w @ inertia @ w

    l0, e0 = momentum_energy()
    zero = np.zeros((1, 1, 8))
    for _ in range(int(round(seconds / world.control_dt))):
        world.step(zero)
    l1, e1 = momentum_energy()
    return np.linalg.norm(l1 - l0) / np.linalg.norm(l0), (e1 - e0) / e0


def test_torque_free_tumbling_conserves_momentum_and_energy(make_world):
    """implicitfast (the default), 40 Hz, 1000 control steps = 100 s, 6U (three distinct inertias).

    Tolerance: 2% of |L| and 5% of E. MuJoCo's first-order integrators treat the gyroscopic
    term explicitly, so the drift is first order in the step: halving the step must halve it.
    RK4 must conserve both to 1e-8.
    """
    omega0 = [0.3, 0.1, -0.2]
    dl, de = _tumble(make_world, "implicitfast", 0.025, omega0)
    assert dl < 0.02 and abs(de) < 0.05
    dl_half, de_half = _tumble(make_world, "implicitfast", 0.0125, omega0)
    assert 1.6 < dl / dl_half < 2.4 and 1.6 < de / de_half < 2.4
    dl_rk4, de_rk4 = _tumble(make_world, "rk4", 0.025, omega0)
    assert dl_rk4 < 1e-8 and abs(de_rk4) < 1e-8


def test_fast_tumble_stays_bounded(make_world):
    """At 7 rad/s the default integrator may lose energy but must never gain it."""
    _, de = _tumble(make_world, "implicitfast", 0.025, [5.0, 3.0, -4.0], seconds=30.0)
    assert de <= 1e-12


@pytest.mark.parametrize("m", MORPHS, ids=lambda m: m.name)
def test_constant_pure_force_from_rest(make_world, m):
    """Pure +x force F from rest: semi-implicit Euler gives x_n = a h^2 n (n + 1) / 2 after n
    substeps of h; the continuous a t^2 / 2 differs from it by exactly a h t / 2."""
    world = make_world(team=[m])
    force = 0.5 * m.max_thrust
    u = pure_wrench_command(m, [force, 0, 0, 0, 0, 0])
    start = world.position[0, 0]
    steps = 50
    for _ in range(steps):
        world.step(u[None, None])
    a, h = force / m.mass, world.config.physics_dt
    n = steps * world.config.decimation
    t = n * h
    x = world.position[0, 0] - start
    np.testing.assert_allclose(x[0], a * h * h * n * (n + 1) / 2, rtol=1e-9)
    assert abs(x[0] - a * t * t / 2) <= a * h * t / 2 * (1 + 1e-9)
    np.testing.assert_allclose(x[1:], 0.0, atol=1e-9)
    np.testing.assert_allclose(world.angular_velocity[0, 0], 0.0, atol=1e-9)
    # bookkeeping: a pure-force burn from rest has net delta-v equal to the speed reached
    np.testing.assert_allclose(world.net_delta_v[0, 0], np.linalg.norm(world.linear_velocity[0, 0]), rtol=1e-9)
    fuel = (u * m.max_thrust).sum() * t / m.mass
    np.testing.assert_allclose(world.fuel_delta_v[0, 0], fuel, rtol=1e-12)
    np.testing.assert_allclose(world.thruster_on_time[0, 0], np.where(u > 0, t, 0.0), rtol=1e-12)


def _cw_closed_form(x0, v0, n, t):
    c, s = np.cos(n * t), np.sin(n * t)
    return np.array(
        [
            (4 - 3 * c) * x0[0] + s / n * v0[0] + 2 / n * (1 - c) * v0[1],
            6 * (s - n * t) * x0[0] + x0[1] - 2 / n * (1 - c) * v0[0] + (4 * s - 3 * n * t) / n * v0[1],
            x0[2] * c + v0[2] / n * s,
        ]
    )


def test_clohessy_wiltshire_matches_closed_form(make_world):
    n = ISS_MEAN_MOTION
    world = make_world(team=["3U"], orbit=OrbitConfig(enabled=True, mean_motion=n))
    x0, v0 = np.array([10.0, -5.0, 3.0]), np.array([0.01, -0.02, 0.005])
    world.reset([0], position=x0[None, None], linear_velocity=v0[None, None])
    steps = int(round(0.1 * 2 * np.pi / n / world.control_dt))
    for _ in range(steps):
        world.step(np.zeros((1, 1, 8)))
    t = world.time[0]
    expected = _cw_closed_form(x0, v0, n, t)
    # Tolerance from the two approximations. With a_max the largest CW acceleration along the
    # exact path: (1) the force is held over each control step T, so the velocity-coupled
    # term 2 n v lags by up to a_max T / 2 in v: acceleration error <= n a_max T, position
    # error <= n a_max T t^2 / 2; (2) the first-order integrator's velocity bias a_max h / 2
    # gives a position error <= a_max h t / 2.
    ts = np.linspace(0.0, t, 2001)
    path = np.array([_cw_closed_form(x0, v0, n, s) for s in ts])
    vel = np.gradient(path, ts, axis=0)
    a_max = np.max(
        np.linalg.norm(
            np.c_[3 * n * n * path[:, 0] + 2 * n * vel[:, 1], -2 * n * vel[:, 0], -n * n * path[:, 2]], axis=1
        )
    )
    tol = n * a_max * world.control_dt * t * t / 2 + a_max * world.config.physics_dt * t / 2
    error = np.linalg.norm(world.position[0, 0] - expected)
    assert error < tol, (error, tol)
    assert np.linalg.norm(expected - x0) > 1000 * tol  # the test spans real CW motion
    # without CW the same start drifts in a straight line, far outside the tolerance
    assert np.linalg.norm(x0 + v0 * t - expected) > 100 * tol


def test_thrust_map_and_faults(make_world):
    m = MORPHS[1]
    world = make_world(team=[m], decimation=1)
    world.step(np.array([[[-0.5, 0.0, 0.25, 0.5, 1.0, 2.0, -3.0, 1]]]))
    np.testing.assert_allclose(world.thrust_fraction[0, 0], [0, 0, 0.25, 0.5, 1, 1, 0, 1])
    affine = make_world(team=[m], thrust_map="affine")
    affine.step(np.array([[[-1.0, 0.0, 1.0, 0.5, -3, 3, 0, 0]]]))
    np.testing.assert_allclose(affine.thrust_fraction[0, 0], [0, 0.5, 1, 0.75, 0, 1, 0.5, 0.5])

    lin_ref, _ = _hand_accels(m)
    for efficiency in (0.0, 0.5):
        world.reset([0])
        world.set_thruster_fault(0, 0, 3, efficiency)
        cmd = np.full((1, 1, 8), -1.0)
        cmd[0, 0, 3] = 1.0
        world.step(cmd)
        np.testing.assert_allclose(
            world.linear_velocity[0, 0] / world.config.physics_dt, efficiency * lin_ref[3], atol=1e-12
        )
        assert world.thrust_fraction[0, 0, 3] == efficiency


def test_random_faults_after_onset(make_world):
    from avist_ma.sim.disturbances import FaultConfig

    world = make_world(
        n_envs=4, team=["1U", "6U"], faults=FaultConfig(probability=1.0, stuck_off_probability=1.0, onset=(1.0, 2.0))
    )
    ones = np.ones((4, 2, 8))
    world.step(ones)
    assert np.all(world.thrust_fraction == 1.0)  # before onset (>= 1 s) all thrusters work
    for _ in range(20):
        world.step(ones)
    assert np.all(world.thrust_fraction == 0.0)  # after 2 s every thruster is stuck off
    assert np.all((world.fault_onset_step >= 10) & (world.fault_onset_step <= 20))


def test_pushes_deliver_their_impulse(make_world):
    from avist_ma.sim.disturbances import PushConfig

    pushes = PushConfig(enabled=True, interval=(2.0, 4.0), max_force=2.0, max_torque=0.0, duration=0.3)
    world = make_world(n_envs=3, team=["6U", "12U"], pushes=pushes)
    steps = 600  # 60 s
    for _ in range(steps):
        world.step(np.full((3, 2, 8), -1.0))
    # linear momentum of each agent equals the push impulse it received (no thrust, no torque)
    momentum = world.linear_velocity * world.mass[..., None]
    np.testing.assert_allclose(momentum, world.disturbance_impulse[..., :3], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(world.angular_velocity, 0.0, atol=1e-12)
    # a push every 2.3-4.3 s (gap + duration) within 60 s
    assert np.all(world.push_count >= 60 // 4.3) and np.all(world.push_count <= 60 // 2.3 + 1)
    assert np.all(np.abs(world.disturbance_impulse[..., :3]) <= 2.0 * 0.3 * world.push_count[..., None] + 1e-12)


def test_reset_chosen_envs_to_given_states(make_world):
    world = make_world(n_envs=3, team=["1U", "3U"])
    for _ in range(5):
        world.step(np.ones((3, 2, 8)))
    before = world.get_state()
    pos = np.arange(6.0).reshape(1, 2, 3)
    quat = np.array([[[0.0, 0.0, 0.0, 2.0], [1.0, 0.0, 0.0, 0.0]]])
    vel = np.full((1, 2, 3), 0.1)
    omega = np.array([[[0.0, 0.0, 0.2], [0.1, 0.0, 0.0]]])
    world.reset([1], position=pos, quaternion=quat, linear_velocity=vel, angular_velocity=omega)
    np.testing.assert_array_equal(world.get_state()[[0, 2]], before[[0, 2]])
    np.testing.assert_allclose(world.position[1], pos[0])
    np.testing.assert_allclose(world.quaternion[1, 0], [0, 0, 0, 1])
    np.testing.assert_allclose(world.linear_velocity_body[1, 0], [-0.1, -0.1, 0.1], atol=1e-15)  # 180 deg about z
    np.testing.assert_allclose(world.angular_velocity[1], omega[0], atol=1e-15)
    np.testing.assert_allclose(world.angular_velocity_body[1, 0], [0, 0, 0.2], atol=1e-15)
    assert world.time[1] == 0.0 and world.step_count[1] == 0 and world.fuel_delta_v[1].sum() == 0.0
    assert world.time[0] > 0.0


def _rollout_states(world, commands):
    out = []
    for c in commands:
        world.step(c)
        out.append(world.get_state())
    return np.array(out)


def test_same_seed_bit_identical_and_env_i_of_batch_equals_standalone(make_world):
    from avist_ma.sim.disturbances import FaultConfig, PushConfig

    cfg = dict(
        pushes=PushConfig(enabled=True, interval=(0.5, 3.0)), faults=FaultConfig(probability=0.3, onset=(0.0, 20.0))
    )
    team = ["1U", "3U", "6U", "12U"]
    rng = np.random.default_rng(123)
    commands = rng.uniform(-1, 1, size=(500, 8, 4, 8)) * 0.3
    a = _rollout_states(make_world(n_envs=8, team=team, seed=7, **cfg), commands)
    b_world = make_world(n_envs=8, team=team, seed=7, n_threads=1, **cfg)
    b = _rollout_states(b_world, commands)
    np.testing.assert_array_equal(a, b)
    assert b_world.push_count.min() > 0 and (b_world.fault_efficiency < 1).any()

    seeds = np.random.SeedSequence(7).spawn(8)
    for i in (0, 5):
        single = make_world(n_envs=1, team=team, seed=[seeds[i]], **cfg)
        s = _rollout_states(single, commands[:, i : i + 1])
        np.testing.assert_array_equal(s[:, 0], a[:, i])
    other = _rollout_states(make_world(n_envs=8, team=team, seed=8, **cfg), commands)
    assert not np.array_equal(other, a)


@pytest.mark.parametrize(
    "command, message",
    [
        (np.full((2, 1, 8), np.nan), "non-finite"),
        (np.full((2, 1, 8), np.inf), "non-finite"),
        (np.zeros((2, 1, 7)), "shape"),
        (np.zeros((1, 8)), "shape"),
        (np.zeros((2, 1, 8), dtype=complex), "dtype"),
        (np.array([[["a"] * 8]] * 2), "dtype"),
        (np.zeros((2, 1, 8), dtype=bool), "dtype"),
        ([[[None] * 8]] * 2, "dtype"),
    ],
)
def test_bad_thrust_command_raises(make_world, command, message):
    world = make_world(n_envs=2)
    with pytest.raises(ValueError, match=message):
        world.step(command)


def test_integer_and_float32_commands_accepted(make_world):
    world = make_world(n_envs=2)
    world.step(np.ones((2, 1, 8), dtype=np.int32))
    world.step(np.ones((2, 1, 8), dtype=np.float32))
    assert np.all(world.thrust_fraction == 1.0)


@pytest.mark.parametrize(
    "cfg, key",
    [
        (dict(physics_dt=0.0), "physics_dt"),
        (dict(decimation=0), "decimation"),
        (dict(integrator="verlet"), "integrator"),
        (dict(thrust_map="cubic"), "thrust_map"),
        (dict(n_threads=-1), "n_threads"),
    ],
)
def test_invalid_world_config(cfg, key):
    from avist_ma.sim.world import WorldConfig

    with pytest.raises(ValueError, match=key):
        WorldConfig(**cfg)


def test_invalid_world_arguments(make_world):
    with pytest.raises(ValueError, match="mass"):
        make_world(team=[{"name": "bad", "size": [0.1, 0.1, 0.1], "mass": -2.0}])
    with pytest.raises(ValueError, match="unknown morphology"):
        make_world(team=["5U"])
    with pytest.raises(ValueError, match="per-env seeds"):
        make_world(n_envs=2, seed=[1, 2, 3])
    world = make_world(n_envs=2)
    with pytest.raises(ValueError, match="env_ids"):
        world.reset([2])
    with pytest.raises(ValueError, match="position"):
        world.reset([0], position=np.zeros((1, 1, 2)))


def test_divergence_is_reported(make_world):
    world = make_world(team=["6U"])
    world.reset([0], angular_velocity=np.array([[[3e6, 2e6, -1e6]]]))
    world.step(np.zeros((1, 1, 8)))
    assert world.diverged[0]
    world.reset([0])
    world.step(np.zeros((1, 1, 8)))
    assert not world.diverged[0]


def test_single_threaded_blas_limits_and_restores():
    from threadpoolctl import threadpool_info

    from avist_ma.sim.threads import single_threaded_blas

    def blas_threads():
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    before = blas_threads()
    with single_threaded_blas():
        inside = blas_threads()
    assert inside == [1] * len(before)
    assert blas_threads() == before


def test_turn_toward_turns_by_at_most_the_limit_in_the_common_plane():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 500, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[0] = -a[0]  # opposite: any plane through a
    limit = 0.3
    out = turn_toward(a, b, limit)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    angle = lambda u, v: np.arccos(np.clip(np.sum(u * v, axis=1), -1, 1))  # noqa: E731
    whole = angle(a, b)
    np.testing.assert_allclose(angle(a, out), np.minimum(whole, limit), atol=1e-7)
    np.testing.assert_allclose(angle(out, b), np.maximum(whole - limit, 0.0), atol=1e-7)  # on the great circle toward b
    near = whole <= limit
    assert near.any() and np.array_equal(out[near], b[near])  # within reach: exactly there
