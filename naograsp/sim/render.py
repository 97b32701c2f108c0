"""Offscreen rendering: one MuJoCo renderer per resolution (each with a framebuffer of its own
size), built once per model, and the decorations (`Mark`) drawn into a view but not simulated."""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class Mark:
    """A decoration drawn into a rendered view only (no physics): the servo plane of Fig. 1(a),
    the thumb and its virtual projection."""

    geom_type: int
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    mat: tuple[float, ...] = (1, 0, 0, 0, 1, 0, 0, 0, 1)
    rgba: tuple[float, float, float, float] = (0.0, 0.9, 0.9, 0.35)

    @classmethod
    def plane(cls, centre, normal, half_size: float, rgba=(0.0, 0.9, 0.9, 0.35)) -> Mark:
        n = np.asarray(normal, float) / np.linalg.norm(normal)
        x = np.cross([0.0, 1.0, 0.0], n)
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(n, x), n])
        return cls(
            int(mujoco.mjtGeom.mjGEOM_BOX),
            (half_size, half_size, 0.0005),
            tuple(centre),
            tuple(R.flatten()),
            rgba,
        )

    @classmethod
    def point(cls, centre, radius: float, rgba) -> Mark:
        return cls(
            int(mujoco.mjtGeom.mjGEOM_SPHERE), (radius, radius, radius), tuple(centre), rgba=rgba
        )


# Mesa's software rasteriser (llvmpipe, MuJoCo's offscreen EGL renderer on a machine without a
# GPU) renders in the calling thread with LP_NUM_THREADS=0: the same pixels, and on this
# project's 2-core machine less CPU per frame and less wall time per trial, in one process as in
# each of a campaign's workers (README, "Measured on this machine"). Mesa reads it when the first
# context of the process is made; a value the user set is kept.
RENDER_ENV = {"LP_NUM_THREADS": "0"}


class Renderers:
    """Offscreen renderers, one per resolution, created once per model and reused."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._by_size: dict[tuple[int, int], mujoco.Renderer] = {}
        self.option = mujoco.MjvOption()
        # Sites and frames are for debugging, never in a camera image.
        self.option.sitegroup[:] = 0

    def get(self, width: int, height: int) -> mujoco.Renderer:
        """The renderer of one resolution. Its offscreen framebuffer is made exactly that size:
        MuJoCo sizes a context's framebuffer from ``visual.global.offwidth/offheight``, and a
        software renderer clears (and resolves) all of it every frame — at 320x240 from a
        1280x960 buffer that was ~10 % of the frame's cost. The pixels are the same."""
        key = (width, height)
        if key not in self._by_size:
            for name, value in RENDER_ENV.items():
                os.environ.setdefault(name, value)
            vis = self.model.vis.global_
            kept = (vis.offwidth, vis.offheight)
            vis.offwidth, vis.offheight = width, height
            try:
                self._by_size[key] = mujoco.Renderer(self.model, height=height, width=width)
            finally:
                vis.offwidth, vis.offheight = kept
        return self._by_size[key]

    def render(
        self,
        data: mujoco.MjData,
        camera: str,
        width: int,
        height: int,
        marks: list[Mark] | None = None,
    ) -> np.ndarray:
        r = self.get(width, height)
        r.update_scene(data, camera=camera, scene_option=self.option)
        for mk in marks or ():
            scn = r.scene
            if scn.ngeom >= scn.maxgeom:
                break
            mujoco.mjv_initGeom(
                scn.geoms[scn.ngeom],
                mk.geom_type,
                np.asarray(mk.size, float),
                np.asarray(mk.pos, float),
                np.asarray(mk.mat, float).flatten(),
                np.asarray(mk.rgba, np.float32),
            )
            scn.ngeom += 1
        return r.render()

    def close(self) -> None:
        for r in self._by_size.values():
            r.close()
        self._by_size.clear()
