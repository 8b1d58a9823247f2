"""The batched physics world: N envs x K CubeSats, stepped by MuJoCo without a Python loop over envs.

One ``MjModel`` per env (agents of one env share a model; morphologies may differ per env
and change at reset). A control step holds the thrust command for ``decimation`` physics
substeps and runs all envs in one ``mujoco.rollout`` call on a thread pool.

Integrator: MuJoCo's ``implicitfast`` by default. All of MuJoCo's first-order integrators
drift on torque-free tumbling (the gyroscopic term is explicit): at 40 Hz a 6U tumbling at
0.37 rad/s loses about 1% of its angular momentum over 100 s, and the error halves when the
step halves (tests/test_world.py). That error torque is under 1% of any morphology's
control authority, so it does not matter while thrusters fly the craft. Semi-implicit
``euler`` is 10-25% faster but diverged in tests once random thrust spun a 3U/6U up to
a few rad/s; ``implicitfast`` stays bounded (it can only lose energy). ``rk4`` conserves
momentum to 1e-9 but costs 3x per step: use it for passive-tumbling fidelity.

Frames: positions and linear velocities are of the centre of mass (the body origin) in the
world frame; quaternions (w, x, y, z) rotate body to world; MuJoCo's free-joint angular
velocity is in the body frame, and both frames are offered.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import rollout

from avist_ma.assets.spacecraft import NUM_THRUSTERS, Morphology, get_morphology
from avist_ma.sim.disturbances import PushSchedule, sample_faults
from avist_ma.sim.mjcf import build_env_model, write_morphology
from avist_ma.sim.orbit import cw_acceleration
from avist_ma.sim.rotations import rotate, rotate_inverse
from avist_ma.sim.thrusters import check_array, count_thrust, take_final_states, thrust_controls, thrust_fractions
from avist_ma.sim.wheels import limit_wheel_torque, wheel_limits
from avist_ma.sim.world_config import THRUST_MAPS, WorldConfig, env_seed_sequences, resolve_team

__all__ = ["THRUST_MAPS", "World", "WorldConfig", "check_array", "env_seed_sequences"]

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


class World:
    """N envs x K agents of rigid CubeSats with 8 thrusters each.

    Arrays are shaped [n_envs, n_agents, ...], float64, SI units.
    """

    n_envs: int
    """Number of independent envs in the batch."""
    n_agents: int
    """CubeSats per env."""
    config: WorldConfig
    """Physics settings."""
    morphologies: list[list[Morphology]]
    """Current morphology of each agent, [n_envs][n_agents]."""

    def __init__(
        self,
        n_envs: int,
        morphologies: Sequence,
        config: WorldConfig | None = None,
        seed: int | Sequence[int | np.random.SeedSequence] | None = 0,
    ) -> None:
        if int(n_envs) != n_envs or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs}")
        self.n_envs = int(n_envs)
        self.config = config if config is not None else WorldConfig()
        self.morphologies = resolve_team(morphologies, self.n_envs)
        self.n_agents = len(self.morphologies[0])
        cfg = self.config

        self._build_models()
        n, k = self.n_envs, self.n_agents
        self._rngs = [np.random.default_rng(s) for s in env_seed_sequences(seed, n)]

        self._mass = np.zeros((n, k))
        self._max_thrust = np.zeros((n, k))
        self._directions = np.zeros((n, k, NUM_THRUSTERS, 3))
        self._radius = np.zeros((n, k))
        self._inertia = np.zeros((n, k, 3, 3))
        self._torque_rows = np.zeros((n, k, 3, NUM_THRUSTERS))
        self.wheel_momentum = np.zeros((n, k, 3))
        """Momentum stored in each craft's reaction wheels (``config.wheels``), body frame, N m s."""
        self.wheel_torque = np.zeros((n, k, 3))
        """Wheel torque on each body over the last control step, after the wheels' limits, body frame, N m."""
        self.step_count = np.zeros(n, dtype=np.int64)
        """Control steps since each env's last reset."""
        self.thrust_fraction = np.zeros((n, k, NUM_THRUSTERS))
        """Applied thrust fraction of the last control step, after faults, in [0, 1]."""
        self.fuel_delta_v = np.zeros((n, k))
        """Fuel-equivalent delta-v since reset: sum over thrusters of u P dt / m, m/s."""
        self.net_delta_v = np.zeros((n, k))
        """Sum over control steps of |net thrust force| dt / m since reset, m/s."""
        self.thruster_on_time = np.zeros((n, k, NUM_THRUSTERS))
        """Time each thruster spent firing (u > 0) since reset, s."""
        self.fault_efficiency = np.ones((n, k, NUM_THRUSTERS))
        """Thrust each thruster delivers once its fault is active (1 = healthy)."""
        self.fault_onset_step = np.zeros((n, k, NUM_THRUSTERS), dtype=np.int64)
        """Control step (since reset) from which ``fault_efficiency`` applies."""
        self.disturbance_impulse = np.zeros((n, k, 6))
        """World-frame push impulse received since reset: [force * time (N s), torque * time (N m s)]."""
        self.diverged = np.zeros(n, dtype=bool)
        """Envs whose physics blew up in the last step (MuJoCo reset them); reset them yourself."""
        self.pushes = PushSchedule(n, k, cfg.pushes, cfg.control_dt)
        """Random and explicit pushes: when each starts and ends, and its wrench."""
        self._refresh_morphology_arrays(range(n))
        self.reset(np.arange(n))

    def _build_models(self) -> None:
        """One MuJoCo model per env (compiled once per distinct team), the rollout threads and the state buffers."""
        cfg = self.config
        compiled: dict[tuple[Morphology, ...], mujoco.MjModel] = {}
        self.models: list[mujoco.MjModel] = []
        for team in self.morphologies:
            key = tuple(team)
            if key not in compiled:
                compiled[key] = build_env_model(team, cfg.physics_dt, cfg.integrator)
            self.models.append(copy.copy(compiled[key]))  # own copy: morphology writes stay per env
        n_threads = min(cfg.n_threads or os.cpu_count() or 1, self.n_envs)  # a thread per env at most
        self._datas = [mujoco.MjData(self.models[0]) for _ in range(n_threads)]
        self._rollout = rollout.Rollout(nthread=n_threads)

        m0 = self.models[0]
        self._nu = m0.nu
        self._nstate = mujoco.mj_stateSize(m0, _STATE_SPEC)
        self._qpos = slice(1, 1 + m0.nq)
        self._qvel = slice(1 + m0.nq, 1 + m0.nq + m0.nv)
        self._uses_xfrc = cfg.pushes.enabled or cfg.orbit.enabled or cfg.wheels.enabled
        spec = mujoco.mjtState.mjSTATE_CTRL
        if self._uses_xfrc:
            spec |= mujoco.mjtState.mjSTATE_XFRC_APPLIED
        self._control_spec = int(spec)
        ncontrol = mujoco.mj_stateSize(m0, spec)
        n = self.n_envs
        self._control = np.zeros((n, cfg.decimation, ncontrol))
        self._trajectory = np.zeros((n, cfg.decimation, self._nstate))
        self._sensordata = np.zeros((n, cfg.decimation, m0.nsensordata))

        self._state = np.zeros((n, self._nstate))
        self._initial_state = np.zeros((n, self._nstate))
        for i, model in enumerate(self.models):
            data = mujoco.MjData(model)
            mujoco.mj_getState(model, data, self._initial_state[i], _STATE_SPEC)

    # ----------------------------------------------------------------- state access
    def _qpos_view(self) -> np.ndarray:
        return self._state[:, self._qpos].reshape(self.n_envs, self.n_agents, 7)

    def _qvel_view(self) -> np.ndarray:
        return self._state[:, self._qvel].reshape(self.n_envs, self.n_agents, 6)

    @property
    def time(self) -> np.ndarray:
        """Simulated time since each env's reset, [n_envs], s."""
        return self._state[:, 0].copy()

    @property
    def position(self) -> np.ndarray:
        """Centre-of-mass positions in the world frame, [N, K, 3], m."""
        return self._qpos_view()[..., :3].copy()

    @property
    def quaternion(self) -> np.ndarray:
        """Attitudes (w, x, y, z), body to world, [N, K, 4]."""
        return self._qpos_view()[..., 3:].copy()

    @property
    def linear_velocity(self) -> np.ndarray:
        """Centre-of-mass velocity in the world frame, [N, K, 3], m/s."""
        return self._qvel_view()[..., :3].copy()

    @property
    def angular_velocity_body(self) -> np.ndarray:
        """Angular velocity in the body frame, [N, K, 3], rad/s."""
        return self._qvel_view()[..., 3:].copy()

    @property
    def angular_velocity(self) -> np.ndarray:
        """Angular velocity in the world frame, [N, K, 3], rad/s."""
        return rotate(self._qpos_view()[..., 3:], self._qvel_view()[..., 3:])

    @property
    def linear_velocity_body(self) -> np.ndarray:
        """Centre-of-mass velocity in the body frame, [N, K, 3], m/s."""
        return rotate_inverse(self._qpos_view()[..., 3:], self._qvel_view()[..., :3])

    @property
    def push_count(self) -> np.ndarray:
        """Pushes started since reset, [N, K]."""
        return self.pushes.count

    @property
    def mass(self) -> np.ndarray:
        """Agent masses, [N, K], kg."""
        return self._mass.copy()

    @property
    def inertia(self) -> np.ndarray:
        """Agent inertia tensors about the centre of mass, body frame, [N, K, 3, 3], kg m^2."""
        return self._inertia.copy()

    @property
    def wheel_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Each craft's largest wheel torque per axis (N m) and wheel momentum per axis (N m s), [N, K] each."""
        return self._wheel_limits

    def thruster_torque(self, command: np.ndarray) -> np.ndarray:
        """Body torque [N, K, 3] (N m) of thrust commands [N, K, 8] (before faults)."""
        return np.einsum("nkdt,nkt->nkd", self._torque_rows, self.thrust_fraction_from_command(command))

    @property
    def max_thrust(self) -> np.ndarray:
        """Each agent's thrust per thruster at full command, [N, K], N."""
        return self._max_thrust.copy()

    @property
    def circumradius(self) -> np.ndarray:
        """Radius of each agent's box about its centre of mass, [N, K] m."""
        return self._radius.copy()

    @property
    def control_dt(self) -> float:
        return self.config.control_dt

    def get_state(self) -> np.ndarray:
        """MuJoCo full physics state of every env, [N, nstate] (time, qpos, qvel)."""
        return self._state.copy()

    # ----------------------------------------------------------------- reset
    def reset(
        self,
        env_ids: Sequence[int] | np.ndarray,
        position: np.ndarray | None = None,
        quaternion: np.ndarray | None = None,
        linear_velocity: np.ndarray | None = None,
        angular_velocity: np.ndarray | None = None,
        morphologies: Sequence[Sequence] | None = None,
    ) -> None:
        """Reset chosen envs to given states; unspecified parts go to the model's initial state.

        Arrays are [len(env_ids), K, ...] in the world frame (``angular_velocity`` too).
        ``morphologies`` ([len(env_ids)][K], names, Morphology or mappings) is written into
        those envs' models first, without recompiling. Time, bookkeeping, push schedule and
        faults restart; each env's random stream continues.
        """
        ids = self._check_env_ids(env_ids)
        if len(ids) == 0:
            return
        if morphologies is not None:
            if len(morphologies) != len(ids):
                raise ValueError(f"morphologies: got {len(morphologies)} teams for {len(ids)} envs")
            for i, team in zip(ids, morphologies):
                if len(team) != self.n_agents:
                    raise ValueError(f"morphologies: env {i} got {len(team)} agents, expected {self.n_agents}")
                team = [get_morphology(m) for m in team]
                for k, m in enumerate(team):
                    if m != self.morphologies[i][k]:
                        write_morphology(self.models[i], self._datas[0], k, m)
                self.morphologies[i] = team
            self._refresh_morphology_arrays(ids)

        state = self._initial_state[ids].copy()
        qpos = state[:, self._qpos].reshape(len(ids), self.n_agents, 7)
        qvel = state[:, self._qvel].reshape(len(ids), self.n_agents, 6)
        if position is not None:
            qpos[..., :3] = check_array("position", position, (len(ids), self.n_agents, 3))
        if quaternion is not None:
            q = check_array("quaternion", quaternion, (len(ids), self.n_agents, 4))
            length = np.linalg.norm(q, axis=-1, keepdims=True)
            if np.any(length < 1e-9):
                raise ValueError("quaternion: zero-norm quaternion")
            qpos[..., 3:] = q / length
        if linear_velocity is not None:
            qvel[..., :3] = check_array("linear_velocity", linear_velocity, (len(ids), self.n_agents, 3))
        if angular_velocity is not None:
            w = check_array("angular_velocity", angular_velocity, (len(ids), self.n_agents, 3))
            qvel[..., 3:] = rotate_inverse(qpos[..., 3:], w)
        state[:, self._qpos] = qpos.reshape(len(ids), -1)
        state[:, self._qvel] = qvel.reshape(len(ids), -1)
        self._state[ids] = state

        self.step_count[ids] = 0
        for arr in (self.thrust_fraction, self.fuel_delta_v, self.net_delta_v, self.thruster_on_time):
            arr[ids] = 0
        self.disturbance_impulse[ids], self.wheel_momentum[ids], self.wheel_torque[ids] = 0, 0, 0
        cfg = self.config
        for i in ids:  # resets are rare events: a loop over the reset envs, not per step
            rng = self._rngs[i]
            self.fault_efficiency[i], self.fault_onset_step[i] = sample_faults(
                rng, cfg.faults, self.n_agents, cfg.control_dt
            )
            self.pushes.reset_env(i, rng)

    def reseed(self, seed: int | Sequence[int | np.random.SeedSequence] | None) -> None:
        """New per-env random streams (as at construction); takes effect from the next reset."""
        self._rngs = [np.random.default_rng(s) for s in env_seed_sequences(seed, self.n_envs)]

    def set_agent_state(
        self,
        env: int,
        agent: int,
        position: np.ndarray,
        quaternion: np.ndarray,
        linear_velocity: np.ndarray = (0.0, 0.0, 0.0),
        angular_velocity: np.ndarray = (0.0, 0.0, 0.0),
    ) -> None:
        """Place one agent (world-frame velocities); the rest of its env, time and bookkeeping stay."""
        env, agent = int(env), int(agent)
        if not (0 <= env < self.n_envs and 0 <= agent < self.n_agents):
            raise ValueError(f"no agent {agent} in env {env}")
        q = check_array("quaternion", quaternion, (4,))
        q = q / np.linalg.norm(q)
        qpos, qvel = self._qpos_view(), self._qvel_view()
        qpos[env, agent, :3] = check_array("position", position, (3,))
        qpos[env, agent, 3:] = q
        qvel[env, agent, :3] = check_array("linear_velocity", linear_velocity, (3,))
        qvel[env, agent, 3:] = rotate_inverse(q, check_array("angular_velocity", angular_velocity, (3,)))
        self._state[env, self._qpos] = qpos[env].reshape(-1)
        self._state[env, self._qvel] = qvel[env].reshape(-1)

    def set_thruster_fault(
        self, env: int, agent: int, thruster: int, efficiency: float, onset_step: int | None = None
    ) -> None:
        """Make one thruster deliver ``efficiency`` (0 = stuck off) of its thrust from ``onset_step`` on (default:
        now)."""
        env, agent, thruster = int(env), int(agent), int(thruster)
        if not (0 <= env < self.n_envs and 0 <= agent < self.n_agents and 0 <= thruster < NUM_THRUSTERS):
            raise ValueError(f"no thruster {thruster} of agent {agent} in env {env}")
        if not 0.0 <= efficiency <= 1.0:
            raise ValueError(f"efficiency must lie in [0, 1], got {efficiency}")
        self.fault_efficiency[env, agent, thruster] = efficiency
        self.fault_onset_step[env, agent, thruster] = self.step_count[env] if onset_step is None else int(onset_step)

    def push(self, env: int, agent: int, force, torque=(0.0, 0.0, 0.0), duration: float | None = None) -> None:
        """Push one agent now: a world-frame force (N) and torque (N m) held for ``duration`` s
        (default ``pushes.duration``), replacing any push in progress. The next random push,
        if any, is scheduled after it ends as usual."""
        if not self._uses_xfrc:
            raise ValueError(
                "World.push needs pushes.enabled=true (with a long pushes.interval to have only explicit pushes)"
            )
        env, agent = int(env), int(agent)
        if not (0 <= env < self.n_envs and 0 <= agent < self.n_agents):
            raise ValueError(f"no agent {agent} in env {env}")
        wrench = np.r_[np.asarray(force, dtype=float).reshape(3), np.asarray(torque, dtype=float).reshape(3)]
        if not np.isfinite(wrench).all():
            raise ValueError(f"push force and torque must be finite, got {wrench}")
        steps = None if duration is None else max(1, int(round(float(duration) / self.config.control_dt)))
        self.pushes.push_now(env, agent, wrench, int(self.step_count[env]), steps)

    # ----------------------------------------------------------------- step
    def thrust_fraction_from_command(self, command: np.ndarray) -> np.ndarray:
        """Commanded thrust fraction u in [0, 1] from an action in [-1, 1] (before faults)."""
        command = np.asarray(command, dtype=np.float64)
        out = np.empty(command.shape)
        thrust_fractions(command.reshape(-1), self.config.thrust_map == "clip", out.reshape(-1))
        return out

    def step(self, command: np.ndarray, wheel_torque: np.ndarray | None = None) -> None:
        """Advance every env by one control step under thrust commands [N, K, 8] in [-1, 1] and, with
        ``config.wheels`` on, wheel torques [N, K, 3] on each body (body frame, N m; held within the wheels'
        limits)."""
        if wheel_torque is not None:
            wheel_torque = check_array("wheel_torque", wheel_torque, (self.n_envs, self.n_agents, 3))
        self.advance(self.check_command(command), wheel_torque)

    def advance(self, a: np.ndarray, wheel_torque: np.ndarray | None = None) -> None:
        """:meth:`step` on commands already checked (float64, finite)."""
        cfg = self.config
        if wheel_torque is not None and not cfg.wheels.enabled:
            raise ValueError("wheel_torque given to a world without reaction wheels (env.world.wheels.enabled=false)")
        wheels = None
        if cfg.wheels.enabled:
            torque = np.zeros((self.n_envs, self.n_agents, 3)) if wheel_torque is None else wheel_torque
            self.wheel_torque = limit_wheel_torque(torque, self.wheel_momentum, *self._wheel_limits, cfg.control_dt)
            omega = self.angular_velocity_body
            wheels = self.wheel_torque - np.cross(omega, self.wheel_momentum)  # the wheels' gyroscopic term too
        u = np.empty(a.shape)
        ctrl = self._control
        thrust_controls(
            a, cfg.thrust_map == "clip", self.step_count, self.fault_onset_step, self.fault_efficiency, u, ctrl
        )
        push = self.pushes.active_wrench(self.step_count) if cfg.pushes.enabled else None
        if self._uses_xfrc:
            ctrl[:, :, self._nu :] = self._external_wrench(push, wheels).reshape(self.n_envs, 1, -1)
        self._rollout.rollout(
            self.models,
            self._datas,
            self._state,
            ctrl,
            control_spec=self._control_spec,
            skip_checks=True,
            nstep=cfg.decimation,
            state=self._trajectory,
            sensordata=self._sensordata,
        )
        # MuJoCo resets an env's data (time back to 0) when its accelerations blow up: the clock tells
        self.diverged = np.empty(self.n_envs, dtype=bool)
        take_final_states(self._state, self._trajectory, cfg.control_dt, 0.5 * cfg.physics_dt, self.diverged)
        self.step_count += 1
        if wheels is not None:
            self.wheel_momentum -= self.wheel_torque * cfg.control_dt

        self.thrust_fraction = u
        count_thrust(
            u,
            self._max_thrust,
            self._directions,
            self._mass,
            cfg.control_dt,
            self.fuel_delta_v,
            self.net_delta_v,
            self.thruster_on_time,
        )
        if push is not None:
            self.disturbance_impulse += push * cfg.control_dt
            self.pushes.advance(self.step_count, self._rngs)

    def _external_wrench(self, push: np.ndarray | None, wheels: np.ndarray | None = None) -> np.ndarray:
        """World-frame xfrc_applied for this control step, [N, nbody, 6] (body 0 = world, zero); ``wheels``: the
        wheels' torque on each body [N, K, 3], body frame."""
        wrench = np.zeros((self.n_envs, self.n_agents + 1, 6))
        if push is not None:
            wrench[:, 1:] += push
        if wheels is not None:
            wrench[:, 1:, 3:] += rotate(self.quaternion, wheels)
        if self.config.orbit.enabled:
            # Zero-order hold over the control step, evaluated at the predicted mid-step position
            # so the position-dependent terms carry no half-step lag.
            pos, vel = self._qpos_view()[..., :3], self._qvel_view()[..., :3]
            mid = pos + vel * (0.5 * self.config.control_dt)
            wrench[:, 1:, :3] += self._mass[..., None] * cw_acceleration(mid, vel, self.config.orbit.mean_motion)
        return wrench

    # ----------------------------------------------------------------- helpers
    def _refresh_morphology_arrays(self, ids) -> None:
        for i in ids:
            for k, m in enumerate(self.morphologies[i]):
                self._mass[i, k] = m.mass
                self._max_thrust[i, k] = m.max_thrust
                self._directions[i, k] = m.thruster_directions
                self._radius[i, k] = m.circumradius
                self._inertia[i, k] = m.inertia
                self._torque_rows[i, k] = m.wrench_matrix[3:] * m.max_thrust
        self._wheel_limits = wheel_limits(self._inertia, self.config.wheels)

    def _check_env_ids(self, env_ids) -> np.ndarray:
        ids = np.asarray(env_ids)
        if ids.dtype == bool:
            if ids.shape != (self.n_envs,):
                raise ValueError(f"env mask must have shape ({self.n_envs},), got {ids.shape}")
            return np.flatnonzero(ids)
        ids = ids.reshape(-1)
        if ids.size and (not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0 or ids.max() >= self.n_envs):
            raise ValueError(f"env_ids must be integers in [0, {self.n_envs}), got {env_ids}")
        if len(np.unique(ids)) != len(ids):
            raise ValueError(f"env_ids must not repeat, got {env_ids}")
        return ids.astype(np.int64)

    def check_command(self, command) -> np.ndarray:
        """``command`` as float64 [N, K, 8], or a clear error (wrong shape or dtype, NaN or inf)."""
        return check_array("thrust command", command, (self.n_envs, self.n_agents, NUM_THRUSTERS))

    def close(self) -> None:
        """Shut down the rollout thread pool."""
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
