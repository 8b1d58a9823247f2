"""Viewpoints chosen by a policy (``env.inspector.action=viewpoint``): which candidates each agent is offered, which
one its scores pick, and the route its goal then flies.

The greedy planner (:mod:`avist_ma.coverage.greedy`) chooses and flies; here a policy chooses and the planner's
steering flies: its assignment holds the policy's choices, and an agent chooses again only where that viewpoint is
done (:meth:`~avist_ma.coverage.assignment.ViewpointAssignment.due`: none held, reached, or mostly seen).
"""

from __future__ import annotations

import numpy as np

from avist_ma.coverage.greedy import GreedyPlanner
from avist_ma.coverage.images import sphere_direction


class ViewpointChoice:
    """Chosen viewpoints for N envs x K agents, ``count`` candidates each, flown by ``router``'s steering."""

    router: GreedyPlanner
    """Flies each goal along the route to the viewpoint its agent chose (its assignment holds the choices; it never
    chooses)."""
    candidates: np.ndarray
    """The viewpoints each agent is offered and scores [N, K, C] (-1: none), as of the last :meth:`offer`."""
    choosing: np.ndarray
    """The agents whose scores choose a viewpoint this decision [N, K], as of the last :meth:`offer`."""
    chosen_slot: np.ndarray
    """Which of its candidates (0: the best per metre) each agent chose at the last :meth:`choose` [N, K] (-1: it did
    not choose, or none was left)."""

    speeds: np.ndarray
    """The route speeds an agent chooses among (shares of the top speed; empty: the router's cruise for all)."""
    cruise: np.ndarray
    """Each agent's route speed [N, K] (share of the top speed), chosen with its viewpoint."""

    def __init__(
        self, router: GreedyPlanner, n_envs: int, n_agents: int, count: int, speeds: tuple[float, ...] = ()
    ) -> None:
        self.router = router
        self.speeds = np.asarray(speeds, dtype=float)
        self.cruise = np.full((n_envs, n_agents), router.settings.cruise)
        self.candidates = np.full((n_envs, n_agents, count), -1)
        self.choosing = np.zeros((n_envs, n_agents), dtype=bool)
        self.chosen_slot = np.full((n_envs, n_agents), -1)

    @property
    def target(self) -> np.ndarray:
        """Each agent's chosen viewpoint [N, K] (-1: none)."""
        return self.router.target

    def reset(self, env_ids) -> None:
        self.router.reset(env_ids)
        self.cruise[env_ids] = self.router.settings.cruise

    def offer(self, goal, gain, routes, active) -> np.ndarray:
        """Who chooses this decision and what they are offered: the ``count`` best viewpoints per metre of flight
        from ``goal`` [N, K, 3] (``gain`` [N, V] m^2, ``routes`` from :meth:`Viewpoints.routes_from`), leaving out
        those teammates hold (a done viewpoint is nobody's); frozen agents (``active`` False) never choose.
        Returns :attr:`candidates`."""
        assignment = self.router.assignment
        self.choosing = assignment.due(goal, gain) & active
        held = np.where(self.choosing, -1, assignment.target)
        exclude = np.zeros(held.shape + (len(self.router.viewpoints),), dtype=bool)
        env, agent = np.nonzero(held >= 0)
        exclude[env, :, held[env, agent]] = True  # everyone's held viewpoint, then each agent's own back
        exclude[env, agent, held[env, agent]] = False
        count = self.candidates.shape[-1]
        self.candidates = self.router.viewpoints.ranked(gain, count, routes, exclude)
        return self.candidates

    def choose(self, scores: np.ndarray, gain: np.ndarray) -> None:
        """The agents :attr:`choosing` take their best-scored candidate (``scores`` [N, K, C (+ S)]) that no teammate
        holds (in agent order where two choose at once; -1 where none is left), and with :attr:`speeds` the
        best-scored of the last S scores as their route's speed."""
        if len(self.speeds):
            speed = self.speeds[np.argmax(scores[..., -len(self.speeds) :], axis=-1)]
            self.cruise = np.where(self.choosing, speed, self.cruise)
            scores = scores[..., : -len(self.speeds)]
        n, k = self.choosing.shape
        rows, chosen = np.arange(n), self.router.target.copy()
        self.chosen_slot = np.full((n, k), -1)
        for j in np.flatnonzero(self.choosing.any(axis=0)):  # over agents, never over envs
            cand = self.candidates[:, j]
            mates = np.delete(chosen, j, axis=1)
            free = (cand >= 0) & ~(cand[:, :, None] == mates[:, None, :]).any(-1)
            slot = np.argmax(np.where(free, scores[:, j], -np.inf), axis=-1)
            pick = np.where(free[rows, slot], cand[rows, slot], -1)
            chosen[:, j] = np.where(self.choosing[:, j], pick, chosen[:, j])
            self.chosen_slot[:, j] = np.where(self.choosing[:, j] & (pick >= 0), slot, -1)
        self.router.assignment.choose(self.choosing, chosen, gain)

    def move(self, goal: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        """The goal moves [N, K, 3] toward the chosen viewpoints (target frame, units of ``max_move``)."""
        return self.router.steer(goal, anchor, self.router.target, self.cruise if len(self.speeds) else None)


class PointedChoice(ViewpointChoice):
    """Viewpoints chosen by pointing the camera (``env.inspector.action=look``), for a policy that sees no map.

    An agent's action is a direction in its camera's field of view, ``(u, v)`` in [-1, 1] from the image's left and
    top (:func:`~avist_ma.coverage.images.pixel_directions`' convention), or with ``field="sphere"`` any direction
    around the camera (azimuth and elevation). Where that ray meets the target (or, where
    it meets nothing, at the camera's ``range_max`` along it) is the point the agent asks to look at next, which a
    depth camera gives as well; the agent takes the candidate viewpoint that looks nearest that point and no teammate
    holds, and its goal flies the route there. The candidates are the flight graph the route follows, never an
    observation: the policy chooses from its images where to look, the route there is flown for it. An agent points
    again where its viewpoint is done (:meth:`ViewpointAssignment.due`), which the observation flags.
    """

    looks: np.ndarray
    """The surface point each candidate viewpoint looks at [V, 3] (the face centre it was lifted off), m."""

    def __init__(
        self, router: GreedyPlanner, looks: np.ndarray, rays, camera, n_envs: int, n_agents: int, field: str = "view"
    ) -> None:
        super().__init__(router, n_envs, n_agents, count=1)
        self.looks = np.asarray(looks, dtype=np.float64)
        self.camera = camera
        self.field = field
        """``view`` (actions across the field of view) or ``sphere`` (any direction: ``env.inspector.look_field``)."""
        self.rays = rays
        """The target's :class:`~avist_ma.coverage.visibility.RayCaster` (the coverage model's own)."""
        self.pointed = np.zeros((n_envs, n_agents, 3))
        """Where each agent last pointed [N, K, 3] (target frame), m."""

    def offer(self, goal, gain, routes, active) -> np.ndarray:
        """Who points this decision [N, K] (their viewpoint done, and active); nothing is offered."""
        self.choosing = self.router.assignment.due(goal, gain) & active
        return self.candidates

    def point(self, action: np.ndarray, cam_pos: np.ndarray, cam_rot: np.ndarray) -> np.ndarray:
        """The surface points [N, K, 3] the actions [N, K, 2] point the cameras at (poses ``cam_pos`` [N, K, 3] and
        camera-to-world ``cam_rot`` [N, K, 3, 3]): the first hit on the target along each ray, or the point
        ``range_max`` along it where it meets nothing."""
        direction = np.einsum("nkij,nkj->nki", cam_rot, self.camera_direction(action))
        far = np.minimum(self.rays.first_hit(cam_pos.reshape(-1, 3), direction.reshape(-1, 3)), self.camera.range_max)
        return cam_pos + direction * far.reshape(cam_pos.shape[:-1] + (1,))

    def camera_direction(self, action: np.ndarray) -> np.ndarray:
        """Unit directions [..., 3] in the camera's frame (x boresight, y left, z up) of actions [..., 2]: across the
        field of view (``view``), or azimuth and elevation (``sphere``; u = 1 is straight behind)."""
        if self.field == "sphere":
            return sphere_direction(action[..., 0], action[..., 1])
        th = np.tan(np.deg2rad(self.camera.hfov_deg) / 2)
        tv = np.tan(np.deg2rad(self.camera.vfov_deg) / 2)
        local = np.stack([np.ones(action.shape[:-1]), -action[..., 0] * th, -action[..., 1] * tv], axis=-1)
        return local / np.linalg.norm(local, axis=-1, keepdims=True)

    def choose(self, pointed: np.ndarray, gain: np.ndarray) -> None:
        """The agents :attr:`choosing` take the viewpoint that looks nearest their ``pointed`` points [N, K, 3] and
        no teammate holds (in agent order where two choose at once)."""
        self.pointed = np.where(self.choosing[..., None], pointed, self.pointed)
        chosen = self.router.target.copy()
        for j in np.flatnonzero(self.choosing.any(axis=0)):  # over agents, never over envs
            distance = np.linalg.norm(self.looks[None] - pointed[:, j, None], axis=-1)  # [N, V]
            mates = np.delete(chosen, j, axis=1)
            env, mate = np.nonzero(mates >= 0)
            distance[env, mates[env, mate]] = np.inf
            chosen[:, j] = np.where(self.choosing[:, j], np.argmin(distance, axis=-1), chosen[:, j])
        self.chosen_slot = np.where(self.choosing, 0, -1)
        self.router.assignment.choose(self.choosing, chosen, gain)
