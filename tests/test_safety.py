"""Distance field, exact collision checks and the safety filter, around the Lunar Gateway (and a box, where an exact
answer is needed)."""

import numpy as np
import pytest
import trimesh

from avist_ma.assets.spacecraft import MORPHOLOGIES
from avist_ma.assets.targets import Target, lunar_gateway
from avist_ma.safety.collision import CollisionChecker, box_corners
from avist_ma.safety.filter import SafetyFilter, SafetyFilterConfig, brake_basis
from avist_ma.safety.sdf import SDFConfig, SignedDistanceField
from avist_ma.sim.rotations import quat_to_matrix
from avist_ma.sim.world import World, WorldConfig

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def gateway():
    return lunar_gateway()


@pytest.fixture(scope="module")
def field(gateway, tmp_path_factory):
    return SignedDistanceField.for_target(gateway, SDFConfig(), cache_dir=tmp_path_factory.mktemp("cache"))


def _exact_signed(target, points):
    """Independent reference: trimesh closest point, sign from per-part containment (parts are closed)."""
    _, dist, _ = trimesh.proximity.closest_point(target.mesh, points)
    inside = np.zeros(len(points), dtype=bool)
    for part in target.parts.values():
        inside |= part.contains(points)
    return np.where(inside, -dist, dist)


def _array_top(gateway):
    a = gateway.parts["solar_array_starboard"]
    return a.bounds, a.bounds[1, 2]


def test_field_accuracy_near_surface_edges_and_standoff(gateway, field):
    rng = np.random.default_rng(0)
    surface, _ = trimesh.sample.sample_surface(gateway.mesh, 1500, seed=3)
    edges = gateway.mesh.vertices[rng.integers(0, len(gateway.mesh.vertices), 500)]  # corners and rims
    base = np.vstack([surface, edges])
    direction = rng.normal(size=base.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    near = base + direction * rng.uniform(0.0, 1.0, (len(base), 1))
    at_standoff = base[:300] + direction[:300] * gateway.standoff
    points = np.vstack([near, at_standoff])
    exact = _exact_signed(gateway, points)
    d, grad, bound = field.query(points)
    err = np.abs(d - exact)
    assert np.all(err <= bound), err.max()
    in_band = np.abs(exact) <= 1.0
    assert np.all(bound[: len(near)][in_band[: len(near)]] <= field.fine_error_bound)
    assert field.fine_error_bound < 0.09  # 0.1 m cells: 0.1 * sqrt(3) / 2
    # the sign is right wherever the bound guarantees it, and some points are inside
    sure = np.abs(exact) > bound
    assert np.all(np.sign(d[sure]) == np.sign(exact[sure])) and (exact[sure] < 0).sum() > 20
    np.testing.assert_allclose(np.linalg.norm(grad, axis=1), 1.0, rtol=1e-6)


def test_field_gradient_points_away_from_a_flat_face(gateway, field):
    (lo, hi), top = _array_top(gateway)
    xy = np.c_[np.linspace(lo[0] + 1, hi[0] - 1, 20), np.linspace(lo[1] + 1, hi[1] - 1, 20)]
    points = np.c_[xy, np.full(20, top + 0.5)]
    d, grad, _ = field.query(points)
    np.testing.assert_allclose(d, 0.5, atol=1e-3)
    np.testing.assert_allclose(grad, np.tile([0, 0, 1.0], (20, 1)), atol=1e-3)


def test_field_cache_round_trip(gateway, field, tmp_path):
    small = SDFConfig(cell=0.4, band_out=0.5, band_in=0.2, padding=2.0)
    built = SignedDistanceField.for_target(gateway, small, cache_dir=tmp_path)
    assert built.build_seconds > 0
    files = list((tmp_path / "sdf").glob("*.npz"))
    assert len(files) == 1
    loaded = SignedDistanceField.for_target(gateway, small, cache_dir=tmp_path)
    assert loaded.build_seconds == 0.0
    np.testing.assert_array_equal(loaded.tiles, built.tiles)
    np.testing.assert_array_equal(loaded.coarse, built.coarse)
    SignedDistanceField.for_target(
        gateway, SDFConfig(cell=0.5, band_out=0.5, band_in=0.2, padding=2.0), cache_dir=tmp_path
    )
    assert len(list((tmp_path / "sdf").glob("*.npz"))) == 2  # keyed by resolution
    files[0].write_bytes(b"damaged")
    assert SignedDistanceField.for_target(gateway, small, cache_dir=tmp_path).build_seconds > 0  # rebuilt


def test_field_beyond_grid_and_bad_input(field):
    far = np.array([[500.0, 0.0, 0.0]])
    d, grad, bound = field.query(far)
    assert d[0] - bound[0] <= 500.0 - 11.65 <= d[0] + bound[0]
    np.testing.assert_allclose(grad[0], [1, 0, 0], atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        field.query(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="cell"):
        SDFConfig(cell=-1.0)


def test_box_on_solar_array_contact_and_distance(gateway, field):
    checker = CollisionChecker(gateway, field, margin=1.0)
    m = MORPHOLOGIES["3U"]
    (lo, hi), top = _array_top(gateway)
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])

    def at(z):
        pos = np.array([[centre + [0, 0, z]]])
        return checker.check(pos, IDENTITY[None, None], [[m]])

    hz = m.half_extents[2]
    touching = at(top + hz - 0.02)
    assert touching.collided_target[0, 0] and touching.target_distance[0, 0] == 0.0
    off = at(top + hz + 0.01)
    assert not off.collided_target[0, 0] and off.target_exact[0, 0]
    assert abs(off.target_distance[0, 0] - 0.01) < 1e-3
    # a tilted box: the distance is that of its lowest corner to the array's top face
    q = np.array([np.cos(0.3), np.sin(0.3), 0.0, 0.0])
    q = trimesh.transformations.quaternion_multiply(q, [np.cos(0.2), 0, np.sin(0.2), 0])
    pos = centre + [0, 0, top + 0.3]
    lowest = box_corners(pos, q, m)[:, 2].min()
    tilted = checker.check(pos[None, None], q[None, None], [[m]])
    assert abs(tilted.target_distance[0, 0] - (lowest - top)) < 1e-3
    # far away: a lower bound, no fcl call
    far = at(top + 5.0)
    assert not far.target_exact[0, 0] and far.target_distance[0, 0] <= 5.0 - hz


def test_box_inside_a_module_is_colliding(gateway, field):
    checker = CollisionChecker(gateway, field)
    halo_centre = gateway.parts["halo"].centroid
    status = checker.check(halo_centre[None, None], IDENTITY[None, None], [[MORPHOLOGIES["1U"]]])
    assert status.collided_target[0, 0]


def test_one_distance_query_decides_contact_as_fcl_collide(gateway, field):
    """exact_distance reads contact from fcl's distance (<= 0 in contact): on boxes placed across the
    Gateway's surface, in and out of contact, it agrees with fcl's own collide test, and away from
    contact the distance is positive."""
    import fcl

    checker = CollisionChecker(gateway, field)
    rng = np.random.default_rng(0)
    points = rng.uniform(gateway.bounds[0], gateway.bounds[1], (20000, 3))
    d = field.distance(points)
    points = points[np.abs(d) < 0.3][:200]  # the box's half-diagonal is ~0.19 m: both outcomes occur
    q = rng.normal(size=(len(points), 4))
    rotations = quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    hits = 0
    for p, r in zip(points, rotations):
        box = checker._box_object(MORPHOLOGIES["3U"], p, r)
        distance, contact = checker.exact_distance(box, checker._target_object)
        assert contact == (fcl.collide(box, checker._target_object, fcl.CollisionRequest(), fcl.CollisionResult()) > 0)
        assert (distance == 0.0) if contact else (distance > 0.0)
        hits += contact
    assert 20 < hits < len(points) - 20


def test_agent_pairs(gateway, field):
    checker = CollisionChecker(gateway, field, margin=0.5)
    m = MORPHOLOGIES["1U"]
    far_from_station = np.array([0.0, 0.0, 30.0])
    quats = np.tile(IDENTITY, (1, 3, 1))
    for gap, colliding in ((0.01, False), (-0.01, True)):
        pos = far_from_station + np.array([[[0, 0, 0], [0.1 + gap, 0, 0], [0, 0, 5.0]]])
        status = checker.check(pos, quats, [[m, m, m]])
        assert status.collided_agent[0, :2].tolist() == [colliding] * 2 and not status.collided_agent[0, 2]
        if not colliding:
            assert np.all(np.abs(status.agent_distance[0, :2] - gap) < 1e-3) and status.agent_exact[0, :2].all()
    # the third agent is 5 m away: a sphere lower bound below the exact 4.9 m
    assert not status.agent_exact[0, 2] and status.agent_distance[0, 2] <= 4.9


def test_clearance_bound_never_exceeds_exact_distance(gateway, field):
    rng = np.random.default_rng(5)
    checker = CollisionChecker(gateway, field, margin=0.0)  # bounds only: fcl never runs in check()
    surface, _ = trimesh.sample.sample_surface(gateway.mesh, 300, seed=9)
    normal_ish = rng.normal(size=surface.shape)
    normal_ish /= np.linalg.norm(normal_ish, axis=1, keepdims=True)
    pos = surface + normal_ish * rng.uniform(0.3, 3.0, (300, 1))
    quat = rng.normal(size=(300, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    morphs = [list(MORPHOLOGIES.values())[i % 4] for i in range(300)]
    status = checker.check(pos[:, None], quat[:, None], [[m] for m in morphs])
    assert not status.target_exact.any()
    from avist_ma.sim.rotations import quat_to_matrix

    rotation = quat_to_matrix(quat)
    for i in range(300):
        exact, _ = checker.exact_distance(checker._box_object(morphs[i], pos[i], rotation[i]), checker._target_object)
        assert status.target_distance[i, 0] <= exact + 1e-9


def test_brake_authority_is_real():
    for m in MORPHOLOGIES.values():
        basis, a_min = brake_basis(m)
        # 1 N pure force along each axis, zero torque, nonnegative
        np.testing.assert_allclose(
            m.wrench_matrix @ (basis.T * m.max_thrust),
            np.vstack([np.kron(np.eye(3), [1, -1]), np.zeros((3, 6))]),
            atol=1e-9,
        )
        assert np.all(basis >= -1e-12) and a_min > 0


def _fly_at_target(gateway, field, enabled, seconds=80.0):
    m = MORPHOLOGIES["6U"]
    world = World(1, [m], WorldConfig(), seed=0)
    (lo, hi), top = _array_top(gateway)
    start = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, top + m.half_extents[2] + 10.0])
    world.reset([0], position=start[None, None])
    checker = CollisionChecker(gateway, field, margin=1.0)
    safety = SafetyFilter(SafetyFilterConfig(enabled=enabled, margin=1.0))
    u_down = brake_basis(m)[0][5]  # -z pure force, 1 N
    command = (u_down / u_down.max())[None, None]  # full thrust straight at the array
    min_distance, intervened = np.inf, False
    for _ in range(int(seconds / world.control_dt)):
        status = checker.check(world.position, world.quaternion, world.morphologies)
        min_distance = min(min_distance, status.target_distance[0, 0])
        if status.collided[0, 0]:
            break
        _, normal, _ = field.query(world.position)
        filtered, hit = safety.apply(world, command, status.target_distance, normal)
        intervened |= bool(hit[0, 0])
        world.step(filtered)
    world.close()
    return status.collided[0, 0], min_distance, intervened


def test_safety_filter_stops_a_full_thrust_approach(gateway, field):
    collided, _, _ = _fly_at_target(gateway, field, enabled=False)
    assert collided
    collided, min_distance, intervened = _fly_at_target(gateway, field, enabled=True)
    assert not collided and intervened
    assert min_distance >= 1.0 - 1e-6


def test_safety_filter_passes_safe_commands_unchanged(gateway, field):
    world = World(2, ["1U", "12U"], WorldConfig(), seed=0)
    pos = np.array([[[0.0, 0.0, 30.0], [5.0, 0.0, 30.0]], [[0.0, 30.0, 10.0], [0.0, 35.0, 10.0]]])
    world.reset([0, 1], position=pos, linear_velocity=np.full((2, 2, 3), 0.05))
    command = np.random.default_rng(0).uniform(-1, 1, (2, 2, 8))
    d, normal, err = field.query(world.position)
    safety = SafetyFilter(SafetyFilterConfig(enabled=True))
    out, hit = safety.apply(world, command, d - err, normal)
    world.close()
    assert not hit.any()
    np.testing.assert_array_equal(out, command)


def test_collision_monitor_records_first_collision_and_minimum():
    from avist_ma.safety.collision import CollisionMonitor, CollisionStatus

    mon = CollisionMonitor(2, 2)
    z = np.zeros((2, 2), dtype=bool)

    def status(target_d, hit):
        return CollisionStatus(np.array(target_d, float), z, np.full((2, 2), 3.0), z, np.array(hit), z)

    mon.update(status([[2.0, 1.0], [4.0, 4.0]], [[False, False], [False, False]]), np.array([0, 0]))
    new = mon.update(status([[0.0, 1.5], [4.0, 4.0]], [[True, False], [False, False]]), np.array([1, 1]))
    assert new.tolist() == [[True, False], [False, False]]
    mon.update(status([[0.5, 1.5], [4.0, 4.0]], [[True, False], [False, False]]), np.array([2, 2]))
    assert mon.first_collision_step.tolist() == [[1, -1], [-1, -1]]
    np.testing.assert_array_equal(mon.min_distance, [[0.0, 1.0], [3.0, 3.0]])
    mon.reset([0])
    assert not mon.collided.any() and np.isinf(mon.min_target_distance[0]).all() and mon.min_distance[1, 0] == 3.0


def test_safety_filter_in_free_space_keeps_teammates_apart_only():
    """No target: zero normals and infinite clearance must pass commands through, not NaN."""
    from avist_ma.envs import BatchedEnv, EnvConfig

    env = BatchedEnv(
        EnvConfig(task="track", target=None, n_agents=2, safety=SafetyFilterConfig(enabled=True)), n_envs=2, seed=0
    )
    command = np.random.default_rng(0).uniform(-1, 1, (2, 2, 8))
    for _ in range(5):
        res = env.step(command)
        assert np.isfinite(res.observation).all()
    assert not env.safety_intervened.any()  # teammates spawn at least 2 m apart and drift slowly
    env.close()


def test_segments_clear_agrees_with_the_exact_distance_to_a_box(tmp_path):
    half = np.array([2.0, 1.0, 0.5])
    box = Target("box", {"box": trimesh.creation.box(extents=2 * half)}, standoff=1.0)
    field = SignedDistanceField.for_target(box, SDFConfig(), cache_dir=tmp_path)
    rng = np.random.default_rng(3)
    start, end = rng.uniform(-6, 6, (400, 3)), rng.uniform(-6, 6, (400, 3))
    s = np.linspace(0.0, 1.0, 4001)[None, :, None]
    dense = start[:, None] + (end - start)[:, None] * s  # 1.5 mm steps at most
    outside = np.linalg.norm(np.maximum(np.abs(dense) - half, 0.0), axis=-1)  # exact box distance (0 inside)
    closest = outside.min(axis=1)
    clear = field.segments_clear(start, end, clearance=1.0)
    far, near = closest > 1.0 + 0.2, closest < 1.0 - 0.2  # resolution / 2 plus the field's error, with room
    assert far.sum() > 50 and near.sum() > 50
    assert clear[far].all() and not clear[near].any()
    point = np.array(
        [[0.0, 0.0, 3.0], [0.0, 0.0, 1.0]]
    )  # a zero-length segment: the point's own clearance (2.5 and 0.5 m)
    assert field.segments_clear(point, point, 1.0).tolist() == [True, False]
    with pytest.raises(ValueError, match="resolution=0 is invalid"):
        field.segments_clear(start, end, 1.0, resolution=0)


def test_safety_filter_brakes_for_a_teammate_closing_fast_behind_a_nearer_one():
    """Two pairs side by side, 1.5 m apart within each pair, coasting head-on at 0.5 m/s in two lanes.
    Each craft's nearest teammate is its own pair's (1.1 m gap, not closing) until the oncoming one is
    nearer still, and by then the oncoming one is inside the 2 m it takes to brake 0.5 m/s at the
    counted brake acceleration (about 0.063 m/s^2). The barrier must watch the teammate whose slack is
    least, so every head-on gap stays outside the margin."""
    margin = 1.0
    world = World(1, ["12U", "3U", "3U", "12U"], WorldConfig(), seed=0)
    position = np.array([[[0.0, 0.0, 0.0], [8.0, 0.0, 0.0], [8.0, 1.5, 0.0], [0.0, 1.5, 0.0]]])
    velocity = np.array([[[0.0, 0.0, 0.0], [-0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    world.reset([0], position=position, linear_velocity=velocity)
    radius = np.array([m.circumradius for m in world.morphologies[0]])
    a_b = 0.7 * min(brake_basis(m)[1] for m in world.morphologies[0])
    assert 0.5**2 / (2 * a_b) > 1.5  # the oncoming craft must be watched from beyond the pair's 1.1 m gap
    safety = SafetyFilter(SafetyFilterConfig(enabled=True, margin=margin))
    no_target = (np.full((1, 4), np.inf), np.zeros((1, 4, 3)))
    head_on = [(0, 1), (3, 2)]
    closest = np.inf
    for _ in range(600):
        filtered, _ = safety.apply(world, np.zeros((1, 4, 8)), *no_target)
        world.step(filtered)
        p = world.position[0]
        closest = min(closest, *(np.linalg.norm(p[i] - p[j]) - radius[i] - radius[j] for i, j in head_on))
    world.close()
    assert closest >= margin - 0.02, f"head-on sphere gap fell to {closest:.3f} m"


def test_the_core_counts_the_control_steps_its_filter_changed_and_forgets_them_at_reset():
    """Two crafts coasting head-on at 0.5 m/s each, 6 m apart, with the zero command: the filter must brake them
    (1 m/s closing needs about 8 m at the counted brake acceleration), and the count is the steps it did so."""
    from avist_ma.envs import BatchedEnv, EnvConfig

    env = BatchedEnv(
        EnvConfig(task="track", target=None, n_agents=2, auto_reset=False, safety=SafetyFilterConfig(enabled=True)),
        n_envs=1,
        seed=0,
    )
    position = np.array([[[0.0, 0.0, 0.0], [6.0, 0.0, 0.0]]])
    env.world.reset([0], position=position, linear_velocity=np.array([[[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]]]))
    env.sync()
    steps = np.zeros((1, 2), dtype=np.int64)
    for _ in range(50):
        env.step(-np.ones((1, 2, 8)))  # every thruster off
        steps += env.safety_intervened
    assert steps.min() > 0
    np.testing.assert_array_equal(env.safety_interventions, steps)
    env.reset()
    assert not env.safety_interventions.any()
    env.close()


@pytest.mark.parametrize("thrust_out", [False, True])
def test_safety_filter_keeps_a_craft_inside_its_flight_zone(thrust_out):
    """A 6U coasting at 0.7 m/s toward the +x wall of a 40 m zone, 3 m in (braking 0.7 m/s takes 3.8 m at the
    counted brake acceleration), with every thruster off or at full thrust outward: without the zone the filter
    lets it out, with it its centre never crosses the wall, and a craft that is safe is left alone."""
    m = MORPHOLOGIES["6U"]
    a_b = 0.7 * brake_basis(m)[1]
    assert 0.7**2 / (2 * a_b) > 3.0  # the filter must start braking at once
    zone = (np.full(3, -20.0), np.full(3, 20.0))
    u_out = brake_basis(m)[0][0]  # +x pure force
    command = (u_out / u_out.max())[None, None] if thrust_out else np.zeros((1, 1, 8))
    safety = SafetyFilter(SafetyFilterConfig(enabled=True))
    no_target = (np.full((1, 1), np.inf), np.zeros((1, 1, 3)))
    reach = {}  # farthest x reached, without and with the zone
    for name, keep_in in (("free", None), ("zone", zone)):
        world = World(1, [m], WorldConfig(), seed=0)
        world.reset([0], position=np.array([[[17.0, 0.0, 0.0]]]), linear_velocity=np.array([[[0.7, 0.0, 0.0]]]))
        farthest = -np.inf
        for _ in range(1200):
            filtered, _ = safety.apply(world, command, *no_target, keep_in=keep_in)
            world.step(filtered)
            farthest = max(farthest, world.position[0, 0, 0])
        reach[name] = farthest
        world.close()
    assert reach["free"] > 25.0  # no zone: it coasts (or thrusts) out
    assert 17.0 < reach["zone"] <= 20.0 + 1e-6
    world = World(1, [m], WorldConfig(), seed=0)  # at the centre, slow: nothing to do
    world.reset([0], position=np.zeros((1, 1, 3)), linear_velocity=np.full((1, 1, 3), 0.1))
    out, hit = safety.apply(world, command, *no_target, keep_in=zone)
    world.close()
    assert not hit.any()
    np.testing.assert_array_equal(out, command)


@pytest.mark.parametrize("morphology", ["1U", "6U", "12U"])
def test_safety_filter_keeps_a_craft_thrusting_into_a_corner_of_its_flight_zone_inside(morphology):
    """Coasting at 0.4 m/s on each axis toward the zone's (+, +, +) corner, 2 m from each of its three walls, with
    full thrust along the same diagonal: one brake has to keep three walls at once, and the centre stays in."""
    from avist_ma.safety.filter import _combine

    m = MORPHOLOGIES[morphology]
    diagonal = np.full(3, 1.0 / np.sqrt(3.0))
    push = _combine(brake_basis(m)[0], diagonal)
    command = (push / push.max())[None, None]
    zone = (np.full(3, -20.0), np.full(3, 20.0))
    safety = SafetyFilter(SafetyFilterConfig(enabled=True))
    world = World(1, [m], WorldConfig(), seed=0)
    world.reset([0], position=np.full((1, 1, 3), 18.0), linear_velocity=np.full((1, 1, 3), 0.4))
    farthest = -np.inf
    for _ in range(1500):
        filtered, _ = safety.apply(world, command, np.full((1, 1), np.inf), np.zeros((1, 1, 3)), keep_in=zone)
        world.step(filtered)
        farthest = max(farthest, world.position[0, 0].max())
    world.close()
    assert 18.0 < farthest <= 20.0 + 1e-6
