"""Morphologies: sizes, inertia, thruster layout, positive spanning and authority."""

import numpy as np
import pytest
from scipy.optimize import nnls

from avist_ma.assets.spacecraft import MORPHOLOGIES, Morphology, get_morphology, max_pure_wrench

ALL = list(MORPHOLOGIES.values()) + [
    Morphology("custom", size=(0.2, 0.3, 0.5), mass=7.0, max_thrust=0.4, com_offset=(0.01, -0.02, 0.03))
]
AXES = [s * np.eye(6)[j] for j in range(6) for s in (1.0, -1.0)]


@pytest.mark.parametrize("m", ALL, ids=lambda m: m.name)
def test_inertia_of_solid_box(m):
    a, b, c = m.size
    expected = m.mass / 12.0 * np.array([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    np.testing.assert_allclose(np.diag(m.inertia), expected, rtol=1e-12)
    assert np.count_nonzero(m.inertia - np.diag(np.diag(m.inertia))) == 0


@pytest.mark.parametrize("m", ALL, ids=lambda m: m.name)
def test_thrusters_sit_on_own_corners_with_unit_directions(m):
    corners = m.thruster_positions + np.asarray(m.com_offset)  # back to the box-centre frame
    np.testing.assert_allclose(np.abs(corners), np.broadcast_to(np.asarray(m.size) / 2, (8, 3)), rtol=1e-12)
    assert len({tuple(np.sign(c)) for c in corners}) == 8
    np.testing.assert_allclose(np.linalg.norm(m.thruster_directions, axis=1), 1.0, rtol=1e-12)


def test_thruster_zero_direction_by_hand():
    # corner (+,+,+): -0.4 (1,1,0) - 0.9 (0,0,1) + 1.1 * (+1) * (-1, 1, 0) = (-1.5, 0.7, -0.9)
    d = np.array([-1.5, 0.7, -0.9]) / np.linalg.norm([-1.5, 0.7, -0.9])
    m = MORPHOLOGIES["1U"]
    np.testing.assert_allclose(m.thruster_positions[0], [0.05, 0.05, 0.05])
    np.testing.assert_allclose(m.thruster_directions[0], d, rtol=1e-12)
    w = m.wrench_matrix[:, 0]
    np.testing.assert_allclose(w[3:], np.cross([0.05, 0.05, 0.05], d), rtol=1e-12)


@pytest.mark.parametrize("m", ALL, ids=lambda m: m.name)
def test_positive_spanning_nnls(m):
    for target in AXES:
        thrusts, residual = nnls(m.wrench_matrix, target)
        assert residual < 1e-9, (m.name, target, residual)
        assert np.all(thrusts >= 0.0)


def test_reference_layout_cannot_yaw():
    """The flaw the layout fixes: the reference corners (+-0.408, +-0.408, +-0.816) never yaw."""
    import itertools

    signs = np.array(list(itertools.product((1.0, -1.0), repeat=3)))
    r = 0.05 * signs
    d = signs * np.array([0.408, 0.408, 0.816])
    w = np.vstack([d.T, np.cross(r, d).T])
    assert np.allclose(w[5], 0.0)  # every column has zero yaw torque
    _, residual = nnls(w, np.eye(6)[5])
    assert residual == pytest.approx(1.0)
    with pytest.raises(ValueError, match="cannot make the wrench"):
        Morphology("ref", size=(0.1, 0.1, 0.1), mass=1.0, radial=-0.408, axial=-0.816, tangential=0.0)


@pytest.mark.parametrize("m", ALL, ids=lambda m: m.name)
def test_authority_bounds(m):
    h_min = m.half_extents.min()
    for j in range(3):
        for s in (1.0, -1.0):
            f = max_pure_wrench(m.wrench_matrix, s * np.eye(6)[j], m.max_thrust)
            assert f >= 0.5 * m.max_thrust, (m.name, j, s, f)
            tau = max_pure_wrench(m.wrench_matrix, s * np.eye(6)[3 + j], m.max_thrust)
            assert tau >= 0.25 * m.max_thrust * h_min, (m.name, j, s, tau)


def test_lp_matches_hand_solution_for_a_single_column():
    # Only thruster 0 can push along its own wrench column: max is P times the column scale.
    w = np.eye(6)[:, :2]
    assert max_pure_wrench(w, np.eye(6)[0], 3.0) == pytest.approx(3.0)
    assert max_pure_wrench(w, -np.eye(6)[0], 3.0) == pytest.approx(0.0)


@pytest.mark.parametrize(
    "cfg, key",
    [
        ({"name": "x", "size": [0.1, 0.1, 0.1], "mass": -1.0}, "mass"),
        ({"name": "x", "size": [0.1, 0.0, 0.1], "mass": 1.0}, "size"),
        ({"name": "x", "size": [0.1, 0.1, 0.1], "mass": 1.0, "max_thrust": 0.0}, "max_thrust"),
        ({"name": "x", "size": [0.1, 0.1, 0.1], "mass": 1.0, "com_offset": [0.2, 0, 0]}, "com_offset"),
        ({"name": "x", "size": [0.1, 0.1, 0.1], "mass": 1.0, "colour": "red"}, "colour"),
        ({"name": "x", "size": [0.1, 0.1, 0.1]}, "mass"),
    ],
)
def test_invalid_config_names_the_key(cfg, key):
    with pytest.raises(ValueError, match=key):
        Morphology.from_config(cfg)


def test_config_round_trip_and_lookup():
    m = ALL[-1]
    assert Morphology.from_config(m.to_config()) == m
    assert get_morphology("6U") is MORPHOLOGIES["6U"]
    with pytest.raises(ValueError, match="unknown morphology"):
        get_morphology("7U")


def test_custom_morphology_from_shipped_config():
    from pathlib import Path

    from omegaconf import OmegaConf

    path = Path(__file__).resolve().parents[1] / "avist_ma" / "configs" / "spacecraft" / "custom.yaml"
    m = Morphology.from_config(OmegaConf.to_container(OmegaConf.load(path))["env"]["morphologies"][0])
    assert m.name == "custom_8U" and m.size == (0.2, 0.2, 0.2) and m.com_offset == (0.0, 0.0, 0.01)
    np.testing.assert_allclose(m.thruster_positions[0], [0.1, 0.1, 0.09])
