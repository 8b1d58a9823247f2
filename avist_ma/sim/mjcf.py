"""MJCF of one env: K free CubeSat bodies with 8 thruster sites and actuators each.

The physics model holds no target mesh (the target does no physics: collisions are found
by fcl, not resolved by MuJoCo), gravity is off and contacts are disabled. Each thruster is
a ``general`` actuator on a site whose +z axis is the thruster's force direction, so
MuJoCo applies the force at the true offset and the torque follows. Control is the applied
thrust fraction in [0, 1]; the gain is the thruster's max thrust in N.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from avist_ma.assets.spacecraft import NUM_THRUSTERS, Morphology
from avist_ma.sim.rotations import quat_from_z_axis

INTEGRATORS = {"euler": "Euler", "implicitfast": "implicitfast", "implicit": "implicit", "rk4": "RK4"}
"""Config names of MuJoCo integrators."""


def agent_body_name(k: int) -> str:
    return f"agent{k}"


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def build_env_xml(morphologies: Sequence[Morphology], physics_dt: float, integrator: str = "implicitfast") -> str:
    """MJCF text of one env holding one free body per morphology (agents spaced 1 m apart on x)."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator {integrator!r} unknown; allowed: {sorted(INTEGRATORS)}")
    bodies, actuators = [], []
    for k, m in enumerate(morphologies):
        name = agent_body_name(k)
        sites = []
        quats = quat_from_z_axis(m.thruster_directions)
        for i in range(NUM_THRUSTERS):
            sites.append(
                f'<site name="{name}_thruster{i}" pos="{_fmt(m.thruster_positions[i])}" '
                f'quat="{_fmt(quats[i])}" size="0.005"/>'
            )
            actuators.append(
                f'<general name="{name}_thruster{i}" site="{name}_thruster{i}" gear="0 0 1 0 0 0" '
                f'ctrllimited="true" ctrlrange="0 1" gainprm="{m.max_thrust!r}"/>'
            )
        bodies.append(
            f'<body name="{name}" pos="{float(k)!r} 0 0">\n'
            f'  <freejoint name="{name}_root"/>\n'
            f'  <inertial pos="0 0 0" mass="{m.mass!r}" diaginertia="{_fmt(np.diag(m.inertia))}"/>\n'
            f'  <geom name="{name}_box" type="box" pos="{_fmt(m.box_center)}" size="{_fmt(m.half_extents)}" '
            f'contype="0" conaffinity="0"/>\n  ' + "\n  ".join(sites) + "\n</body>"
        )
    return (
        '<mujoco model="avist_ma_env">\n'
        f'<option timestep="{float(physics_dt)!r}" integrator="{INTEGRATORS[integrator]}" gravity="0 0 0">\n'
        '  <flag contact="disable"/>\n</option>\n'
        "<worldbody>\n" + "\n".join(bodies) + "\n</worldbody>\n"
        "<actuator>\n" + "\n".join(actuators) + "\n</actuator>\n</mujoco>\n"
    )


def build_env_model(
    morphologies: Sequence[Morphology], physics_dt: float, integrator: str = "implicitfast"
) -> mujoco.MjModel:
    """Compiled physics model of one env (see :func:`build_env_xml`)."""
    return mujoco.MjModel.from_xml_string(build_env_xml(morphologies, physics_dt, integrator))


def write_morphology(model: mujoco.MjModel, data: mujoco.MjData, agent: int, m: Morphology) -> None:
    """Overwrite agent ``agent``'s mass, inertia, box and thrusters in a compiled model.

    No recompilation. ``mj_setConst`` is required: without it MuJoCo keeps integrating with
    the old mass after ``body_mass``/``body_inertia`` are written.
    """
    body = agent + 1  # body 0 is the world
    model.body_mass[body] = m.mass
    model.body_inertia[body] = np.diag(m.inertia)
    model.body_ipos[body] = 0.0
    model.body_iquat[body] = (1.0, 0.0, 0.0, 0.0)
    geom = model.body_geomadr[body]
    model.geom_size[geom] = m.half_extents
    model.geom_pos[geom] = m.box_center
    model.geom_rbound[geom] = float(np.linalg.norm(m.half_extents))
    sites = np.flatnonzero(model.site_bodyid == body)
    model.site_pos[sites] = m.thruster_positions
    model.site_quat[sites] = quat_from_z_axis(m.thruster_directions)
    acts = slice(agent * NUM_THRUSTERS, (agent + 1) * NUM_THRUSTERS)
    model.actuator_gainprm[acts, 0] = m.max_thrust
    mujoco.mj_setConst(model, data)
