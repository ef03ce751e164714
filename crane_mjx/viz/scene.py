"""Frames of a simulated episode: its recorded ``qpos`` replayed into an ``MjData``, two cameras, an overlay.

Rendering reads the episode and never feeds back into it: the physics ran before, in the batched rollout
(``crane_mjx.study.runner.run_episodes(record_qpos=True)``, MJX or native), and here each recorded state only
places the bodies (``mj_kinematics``) of a separate ``MjData`` on a separate ``MjModel``.

Cameras (free cameras, so the MJCF stays as the physics uses it):

- ``wide``: crane, discharge unit and container; placed once per episode from the container's start pose,
  beyond the container and to the side of the line column -> container, looking back at the crane.
- ``close``: the container roof with its two rings; looks along the rings' bar axis (the container's local
  y, turned 35 deg) so that a J-hook entering a ring is seen in profile; follows the container when it is lifted.

Overlay values come from the same step's traces as the study's metrics (``overlay_values``): time, segment,
swing angle, tracking error, container height; "hooked" once the container's lowest corner is more than
``HOOKED_HEIGHT`` off the ground (only the hooks can raise it), "LIFTED" from the episode's success flag
(z^c > 0.5 m and level, ``crane_mjx.sim.env``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from crane_mjx.sim.trajectory import quaternion_yaw

VIEWS = ("wide", "close")
SEGMENT_NAMES = ("A: approach", "B: insertion", "C: lift")
HOOKED_HEIGHT = 0.02  # m: container off the ground by more than this hangs on the hooks
CLOSE_DISTANCE = 3.6  # m, close camera to the container roof
ROOF_LOOKAT = 1.9  # m above the container's bottom face: the rings' bars are at 1.94 m
SHADOW_SIZE = 1024  # px of the shadow map: 4096 (MuJoCo's default) draws 1.8x slower (docs/rendering.md)
TEXT = (255, 255, 255)
GOOD = (120, 235, 120)
BAD = (255, 140, 110)


@dataclasses.dataclass(frozen=True)
class Camera:
    lookat: tuple[float, float, float]
    distance: float
    azimuth: float  # deg, MuJoCo's free-camera convention
    elevation: float  # deg

    def apply(self, cam) -> None:
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation


def render_model(model_path: str):
    """The MJCF compiled for drawing: the physics' model plus a sky and a checkered ground (motion reads against it).

    Only textures and a material are added, so bodies, joints and the qpos layout are those of the physics."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(model_path))
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.7, 0.9],
        rgb2=[0.95, 0.97, 1.0],
        width=256,
        height=1536,
    )
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.36, 0.41, 0.36],
        rgb2=[0.31, 0.36, 0.31],
        width=512,
        height=512,
    )
    material = spec.add_material(name="grid")
    textures = [""] * len(material.textures)
    textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    material.textures = textures
    material.texrepeat = [30, 30]  # 2 m squares on the 60 m ground
    ground = spec.geom("ground")
    ground.material = "grid"
    ground.rgba = [1, 1, 1, 1]
    return spec.compile()


def container_pose(qpos: np.ndarray, container_qpos: int) -> tuple[np.ndarray, float]:
    """Position (3,) of the container frame (bottom-face centre) and its yaw (rad) from a qpos vector."""
    pos = np.asarray(qpos[container_qpos : container_qpos + 3], float)
    yaw = quaternion_yaw([float(v) for v in qpos[container_qpos + 3 : container_qpos + 7]], math.atan2)
    return pos, yaw


def wide_camera(container_start: np.ndarray) -> Camera:
    """Beyond the container, 50 deg off the line column -> container, looking back at the crane."""
    c = np.asarray(container_start, float)
    reach = float(np.hypot(c[0], c[1]))
    direction = math.degrees(math.atan2(c[1], c[0]))  # column -> container
    lookat = (0.45 * c[0], 0.45 * c[1], 2.4)
    return Camera(lookat=lookat, distance=9.0 + 0.8 * reach, azimuth=direction + 180.0 + 50.0, elevation=-22.0)


def close_camera(container_now: np.ndarray, container_yaw_start: float) -> Camera:
    """On the container roof, along the rings' bar axis (the container's local y) turned by 35 deg."""
    c = np.asarray(container_now, float)
    azimuth = math.degrees(container_yaw_start) + 90.0 + 35.0
    return Camera(lookat=(c[0], c[1], c[2] + ROOF_LOOKAT), distance=CLOSE_DISTANCE, azimuth=azimuth, elevation=-12.0)


def overlay_values(traces: dict, episode: int, t: int, control_dt: float) -> dict:
    """What the overlay shows at control step ``t`` of ``episode`` (column of the batch): that step's traces.

    ``lifted`` is the env's sticky success flag at step ``t``; on the episode's last step it is the episode's
    success in the study."""
    height = traces["container_height"][:, episode]
    return {
        "time_s": (t + 1) * control_dt,
        "segment": int(traces["segment"][t, episode]),
        "swing_deg": float(np.degrees(traces["swing_angle"][t, episode])),
        "tracking_error_m": float(traces["tracking_error"][t, episode]),
        "container_height_m": float(height[t]),
        "hooked": bool(height[t] > HOOKED_HEIGHT),
        "lifted": bool(traces["lifted"][t, episode]),
    }


def overlay_lines(
    values: dict, title: str, done: str | None, episode: str = ""
) -> list[tuple[str, tuple[int, int, int]]]:
    """Text lines (with colours) of the overlay; ``episode`` (e.g. "episode 1, left") opens the time line."""
    status = "LIFTED" if values["lifted"] else ("hooked" if values["hooked"] else "")
    lines = [
        (title, TEXT),
        (
            f"{episode + '   ' if episode else ''}t {values['time_s']:5.2f} s   "
            f"segment {SEGMENT_NAMES[values['segment']]}",
            TEXT,
        ),
        (f"swing {values['swing_deg']:4.1f} deg   tracking error {1000 * values['tracking_error_m']:3.0f} mm", TEXT),
        (
            f"container z {round(values['container_height_m'], 2) + 0.0:.2f} m   {status}",
            GOOD if values["lifted"] else TEXT,
        ),
    ]
    if done is not None:
        lines.append((done, GOOD if values["lifted"] else BAD))
    return lines


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        return ImageFont.load_default()


def draw_text(image: np.ndarray, lines, label_size: int | None = None) -> np.ndarray:
    """``lines`` top-left on a translucent band (a copy of ``image``); text 14 px high at 480 px width, scaled."""
    from PIL import Image, ImageDraw

    label_size = label_size or max(9, round(image.shape[1] / 34))
    pil = Image.fromarray(image).convert("RGBA")
    band = Image.new("RGBA", pil.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(band)
    font = _font(label_size)
    step = label_size + 4
    width = max(int(draw.textlength(text, font=font)) for text, _ in lines) + 12
    draw.rectangle((0, 0, min(width, pil.size[0]), step * len(lines) + 8), fill=(0, 0, 0, 140))
    for i, (text, colour) in enumerate(lines):
        draw.text((6, 4 + i * step), text, fill=colour + (255,), font=font)
    return np.asarray(Image.alpha_composite(pil, band).convert("RGB"))


class EpisodeRenderer:
    """Renders the recorded states of one episode from the wide and close cameras (``views``)."""

    def __init__(self, mj_model, container_qpos: int, width: int, height: int, views=VIEWS, backend: str = "egl"):
        import mujoco

        from crane_mjx.viz import gl

        self._mujoco = mujoco
        self.model = mj_model
        self.model.vis.global_.offwidth = max(width, int(self.model.vis.global_.offwidth))
        self.model.vis.global_.offheight = max(height, int(self.model.vis.global_.offheight))
        self.model.vis.quality.shadowsize = SHADOW_SIZE
        self.model.vis.quality.offsamples = 0  # no multisampling: 2.0x faster on a software rasteriser
        self.data = mujoco.MjData(self.model)
        self.container_qpos = container_qpos
        self.views = tuple(views)
        self.renderer = gl.open_renderer(self.model, height, width, backend)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE

    def frame(self, qpos: np.ndarray, container_start: np.ndarray, container_yaw_start: float) -> list[np.ndarray]:
        """One image per view of the state ``qpos``."""
        mujoco = self._mujoco
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        container_now, _ = container_pose(qpos, self.container_qpos)
        cameras = {"wide": wide_camera(container_start), "close": close_camera(container_now, container_yaw_start)}
        images = []
        for view in self.views:
            cameras[view].apply(self.camera)
            self.renderer.update_scene(self.data, self.camera)
            images.append(self.renderer.render().copy())
        return images

    def close(self) -> None:
        # explicitly: a Renderer left to the garbage collector prints EGL errors at interpreter exit
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
