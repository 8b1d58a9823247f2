"""Rendering: one MuJoCo model holding the target mesh and the agents' visual boxes.

Used only for images; the physics models of ``world.py`` never hold the target. Agents are
mocap bodies, so a frame is drawn by writing poses, with no dynamics. Offscreen rendering
needs an OpenGL backend: set ``MUJOCO_GL=egl`` (Mesa's EGL works on a CPU-only machine).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from avist_ma.assets.spacecraft import Morphology
from avist_ma.assets.targets import Target

TARGET_RGBA = (0.78, 0.78, 0.74, 1.0)
ARRAY_RGBA = (0.16, 0.22, 0.48, 1.0)
AGENT_RGBA = (0.95, 0.55, 0.1, 1.0)


def build_render_model(
    target: Target, morphologies: Sequence[Morphology] = (), extent: float | None = None, marker_radius: float = 0.0
) -> mujoco.MjModel:
    """A static model: the target's parts as mesh geoms, one mocap box per agent, lights, and a
    mocap camera (``view``) that :meth:`SceneRenderer.camera_view` places at an agent's camera.

    ``extent`` (m) sets the scene size that MuJoCo scales its clipping planes by; by default the
    target's bounding radius, at least 30 m so agents flying around it stay in view.
    ``marker_radius`` > 0 adds a translucent sphere around each agent, so that 10 cm craft
    stay visible in wide free-space views.
    """
    spec = mujoco.MjSpec()
    spec.modelname = f"avist_ma_render_{target.name}"
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.stat.extent = float(extent if extent is not None else max(target.bounding_radius, 30.0))
    world = spec.worldbody
    for name, part in target.parts.items():
        mesh = spec.add_mesh()
        mesh.name = f"target_{name}"
        mesh.uservert = np.asarray(part.vertices, dtype=np.float32).ravel().tolist()
        mesh.userface = np.asarray(part.faces, dtype=np.int32).ravel().tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        geom = world.add_geom()
        geom.name = f"target_{name}"
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
        geom.contype = geom.conaffinity = 0
        geom.rgba = ARRAY_RGBA if "array" in name else TARGET_RGBA
    light = world.add_light()
    light.pos = [0.0, 0.0, 3.0 * target.bounding_radius]
    light.dir = [0.3, 0.2, -1.0]
    light.diffuse = [0.7, 0.7, 0.7]
    view = world.add_body()  # the inspection camera: a mocap body holding a MuJoCo camera (last mocap index)
    view.name = "view_camera"
    view.mocap = True
    camera = view.add_camera()
    camera.name = "view"
    for k, m in enumerate(morphologies):
        body = world.add_body()
        body.name = f"agent{k}"
        body.mocap = True
        geom = body.add_geom()
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = m.half_extents.tolist()
        geom.pos = m.box_center.tolist()
        geom.contype = geom.conaffinity = 0
        geom.rgba = AGENT_RGBA
        if marker_radius > 0:
            marker = body.add_geom()
            marker.type = mujoco.mjtGeom.mjGEOM_SPHERE
            marker.size = [marker_radius, 0.0, 0.0]
            marker.contype = marker.conaffinity = 0
            marker.rgba = [*AGENT_RGBA[:3], 0.35]
    return spec.compile()


def free_space_target() -> Target:
    """A 5 cm marker at the origin: the scene of a free-space (target-less) env."""
    import trimesh

    return Target("origin_marker", {"marker": trimesh.creation.icosphere(1, radius=0.05)}, standoff=1.0)


class SceneRenderer:
    """Offscreen frames of a target with agents at given poses."""

    def __init__(
        self,
        target: Target,
        morphologies: Sequence[Morphology] = (),
        width: int = 640,
        height: int = 480,
        marker_radius: float = 0.0,
    ) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        self.target = target
        self.model = build_render_model(target, morphologies, marker_radius=marker_radius)
        self.data = mujoco.MjData(self.model)
        self._renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = overview_camera(np.zeros(3), target.bounding_radius)
        self._view_renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def render(self, positions: np.ndarray | None = None, quaternions: np.ndarray | None = None) -> np.ndarray:
        """RGB image [H, W, 3] uint8 with agents at ``positions`` [K, 3] and ``quaternions`` [K, 4]."""
        self._place_agents(positions, quaternions)
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render().copy()

    def _place_agents(self, positions, quaternions) -> None:
        k = self.model.nmocap - 1  # mocap 0 is the view camera
        if positions is not None:
            self.data.mocap_pos[1:] = np.asarray(positions).reshape(k, 3)
        if quaternions is not None:
            self.data.mocap_quat[1:] = np.asarray(quaternions).reshape(k, 4)

    def camera_view(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        hfov_deg: float,
        vfov_deg: float,
        height: int = 120,
        segmentation: bool = False,
        positions=None,
        quaternions=None,
    ) -> np.ndarray:
        """What an inspection camera sees: its exact pose (``position`` [3] m, camera-to-world ``rotation``
        [3, 3], +x the boresight, as ``CameraConfig.world_pose`` gives it, roll included) and field of
        view (``vfov_deg`` as MuJoCo's fovy, the image's aspect set so that the horizontal angle is
        ``hfov_deg``). RGB [H, W, 3] uint8, or with ``segmentation`` the geom id of each pixel [H, W]
        (-1: nothing). Agents move to ``positions``/``quaternions`` first when given."""
        width = max(1, int(round(height * np.tan(np.deg2rad(hfov_deg) / 2) / np.tan(np.deg2rad(vfov_deg) / 2))))
        key = (width, height)
        if key not in self._view_renderers:
            self._view_renderers[key] = mujoco.Renderer(self.model, height=height, width=width)
        renderer = self._view_renderers[key]
        self.model.cam_fovy[0] = vfov_deg
        self._place_agents(positions, quaternions)
        # MuJoCo's camera looks along its -z with +y up; ours along +x with +z up (+y left)
        frame = np.asarray(rotation, dtype=float) @ _MUJOCO_CAMERA_AXES
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, frame.ravel())
        self.data.mocap_pos[0], self.data.mocap_quat[0] = position, quat
        mujoco.mj_forward(self.model, self.data)
        renderer.update_scene(self.data, camera="view")
        if not segmentation:
            return renderer.render().copy()
        renderer.enable_segmentation_rendering()
        try:
            seg = renderer.render().copy()
        finally:
            renderer.disable_segmentation_rendering()
        return np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)

    def close(self) -> None:
        self._renderer.close()
        for r in self._view_renderers.values():
            r.close()
        self._view_renderers.clear()


class CameraBatchRenderer:
    """RGB images of many inspection cameras at once (the ``rgb`` observation): each camera is drawn into its own
    tile of one offscreen buffer, which is read back once. Shadows, reflections and the skybox are off (the shadow
    map is nearly all of a small image's cost under software rendering). Each env's crafts take their own poses and
    box sizes before its cameras are drawn."""

    def __init__(self, target: Target, n_agents: int, size: int = 64, buffer: int = 1024) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        from mujoco import gl_context

        if gl_context.GLContext is None:
            raise RuntimeError("images.channels has rgb, but MuJoCo has no OpenGL backend here (MUJOCO_GL=egl)")
        from avist_ma.assets.spacecraft import MORPHOLOGIES

        self.size, self.n_agents = int(size), int(n_agents)
        self.columns = self.rows = max(1, buffer // self.size)
        self.model = build_render_model(target, [MORPHOLOGIES["1U"]] * n_agents)
        self.model.vis.global_.offwidth = self.model.vis.global_.offheight = self.columns * self.size
        self.data = mujoco.MjData(self.model)
        try:
            self._gl = gl_context.GLContext(self.columns * self.size, self.rows * self.size)
            self._gl.make_current()
        except Exception as exc:  # no EGL device or library
            raise RuntimeError(f"images.channels has rgb, but no OpenGL context starts here: {exc}") from exc
        self._context = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(self.model, maxgeom=max(200, self.model.ngeom + 50))
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            self._scene.flags[flag] = 0
        self._option, self._perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type, self._camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, 0
        self._agent_geoms = [int(self.model.body(f"agent{k}").geomadr[0]) for k in range(n_agents)]
        self._buffer = np.zeros((self.rows * self.size, self.columns * self.size, 3), dtype=np.uint8)

    def render(self, position, quaternion, cam_pos, cam_rot, teams, hfov_deg: float, vfov_deg: float) -> np.ndarray:
        """Crafts at ``position`` [N, K, 3] / ``quaternion`` [N, K, 4] (morphologies ``teams[i][k]``), cameras at
        ``cam_pos`` [N, K, 3] with camera-to-world ``cam_rot`` [N, K, 3, 3]: RGB [N, K, size, size, 3] uint8."""
        n, k = cam_pos.shape[:2]
        out = np.empty((n, k, self.size, self.size, 3), dtype=np.uint8)
        # the camera's own two angles on a square image (pixels taller than wide, as the ray channels): a pinhole of
        # unit focal length whose sensor spans 2 tan(fov / 2) each way
        self.model.cam_sensorsize[0] = [2 * np.tan(np.deg2rad(hfov_deg) / 2), 2 * np.tan(np.deg2rad(vfov_deg) / 2)]
        self.model.cam_intrinsic[0] = [1.0, 1.0, 0.0, 0.0]
        self.model.cam_resolution[0] = [self.size, self.size]
        frames = np.asarray(cam_rot, dtype=float) @ _MUJOCO_CAMERA_AXES
        quat = np.zeros(4)
        per_pass = self.columns * self.rows
        jobs = [(i, j) for i in range(n) for j in range(k)]
        for start in range(0, len(jobs), per_pass):
            chunk = jobs[start : start + per_pass]
            for slot, (i, j) in enumerate(chunk):
                if slot == 0 or chunk[slot - 1][0] != i:
                    self._place_team(position[i], quaternion[i], teams[i])
                mujoco.mju_mat2Quat(quat, frames[i, j].ravel())
                self.data.mocap_pos[0], self.data.mocap_quat[0] = cam_pos[i, j], quat
                mujoco.mj_kinematics(self.model, self.data)
                mujoco.mj_camlight(self.model, self.data)
                mujoco.mjv_updateScene(
                    self.model, self.data, self._option, self._perturb, self._camera, mujoco.mjtCatBit.mjCAT_ALL,
                    self._scene,
                )  # fmt: skip
                col, row = slot % self.columns, slot // self.columns
                viewport = mujoco.MjrRect(col * self.size, row * self.size, self.size, self.size)
                mujoco.mjr_render(viewport, self._scene, self._context)
            mujoco.mjr_readPixels(self._buffer, None, mujoco.MjrRect(0, 0, *self._buffer.shape[1::-1]), self._context)
            for slot, (i, j) in enumerate(chunk):  # read back bottom row first, as OpenGL's viewports count
                col, row = slot % self.columns, slot // self.columns
                tile = self._buffer[row * self.size : (row + 1) * self.size, col * self.size : (col + 1) * self.size]
                out[i, j] = tile[::-1]
        return out

    def _place_team(self, position, quaternion, team) -> None:
        self.data.mocap_pos[1:] = position
        self.data.mocap_quat[1:] = quaternion
        for g, m in zip(self._agent_geoms, team):
            self.model.geom_size[g] = m.half_extents
            self.model.geom_pos[g] = m.box_center

    def close(self) -> None:
        self._context.free()
        self._gl.free()


_MUJOCO_CAMERA_AXES = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""Columns: MuJoCo's camera x (right), y (up), z (back) in our camera frame (+x boresight, +y left, +z up)."""


def overview_camera(centre: np.ndarray, radius: float) -> mujoco.MjvCamera:
    """A free camera looking at ``centre`` from 2.2 radii, 135 deg azimuth, 30 deg above."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = centre
    camera.distance = 2.2 * float(radius)
    camera.azimuth, camera.elevation = 135.0, -30.0
    return camera


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an H x W x 3 uint8 image to a PNG file (folders created) and return its path."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path


def render_target_png(target: Target, path: str | Path, width: int = 960, height: int = 720) -> Path:
    """Write an offscreen render of ``target`` to a PNG file and return its path."""
    renderer = SceneRenderer(target, width=width, height=height)
    try:
        image = renderer.render()
    finally:
        renderer.close()
    return save_png(image, path)
