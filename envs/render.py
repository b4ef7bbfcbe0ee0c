"""Offscreen pictures and videos of a Simulator (MuJoCo's Renderer; no window needed).

The GL backend is chosen when stridelab is first imported (see stridelab/__init__.py): EGL on a
headless Linux machine (Mesa renders on the CPU at ~50 ms per 320x240 frame), OSMesa if EGL is
missing, GLFW when there is a display.
"""
from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from stridelab.models import UserError


class SceneRenderer:
    """A camera that follows the robot's base from a fixed angle."""

    def __init__(self, sim, width: int = 320, height: int = 240, azimuth: float = 135.0,
                 elevation: float = -18.0, distance: float | None = None):
        self.sim = sim
        try:
            self.renderer = mujoco.Renderer(sim.model, height, width)
        except Exception as exc:
            raise UserError(
                f"cannot render offscreen with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {exc}. "
                "On a headless machine install Mesa (apt-get install libegl1 libgl1-mesa-dri) and set "
                "MUJOCO_GL=egl, or install libosmesa6 and set MUJOCO_GL=osmesa") from None
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth = azimuth
        self.camera.elevation = elevation
        h = sim.robot.spec.nominal_base_height
        self.camera.distance = distance if distance is not None else 2.2 * h + 0.5
        self._lookat_z = 0.6 * h

    def render(self) -> np.ndarray:
        base = self.sim.data.qpos[0:3]
        self.camera.lookat[:] = (base[0], base[1], self._lookat_z + self.sim.terrain.height(base[0], base[1]))
        self.renderer.update_scene(self.sim.data, self.camera)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


def save_image(image: np.ndarray, path: str | Path) -> None:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)


class VideoWriter:
    """Frames at a fixed rate into an mp4 (ffmpeg from imageio-ffmpeg)."""

    def __init__(self, path: str | Path, fps: int = 25):
        import imageio.v2 as iio2

        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".gif"):
            raise UserError(f"video file '{path}' must end in .mp4 or .gif")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.writer = iio2.get_writer(self.path, fps=fps, macro_block_size=8) if self.path.suffix == ".mp4" \
            else iio2.get_writer(self.path, duration=1000 / fps)

    def add(self, frame: np.ndarray) -> None:
        self.writer.append_data(frame)

    def close(self) -> None:
        self.writer.close()
