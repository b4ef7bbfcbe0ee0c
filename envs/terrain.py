"""Terrains the Simulator adds to a robot's MJCF at load time: a flat plane or a heightfield.

Give a terrain as a string (the same form the command line takes):

    flat                      the plane z = 0
    rough[:AMPLITUDE]         random bumps, uniform in [0, AMPLITUDE] m (default 0.02)
    steps[:HEIGHT,LENGTH]     stairs rising along +x (defaults 0.03 m high, 0.3 m deep)
    slope[:ANGLE]             a ramp rising along +x at ANGLE rad (default 0.1)

Heightfields keep a flat patch around the start (1 m x 1 m by default) so a robot resets on flat
ground, and `height(x, y)` returns the surface height, used for fall detection and footholds.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stridelab.models.errors import UserError

TERRAIN_KINDS = ("flat", "rough", "steps", "slope")
_DEFAULTS = {"rough": (0.02,), "steps": (0.03, 0.3), "slope": (0.1,)}


@dataclass
class Terrain:
    kind: str = "flat"
    params: tuple[float, ...] = ()
    half_size: float = 5.0        # the heightfield covers [-half_size, half_size]^2 (m)
    resolution: float = 0.02      # grid spacing (m)
    flat_start: float = 0.5       # half width of the flat patch around the origin (m)
    seed: int = 0

    @classmethod
    def parse(cls, text: "str | Terrain", seed: int = 0) -> "Terrain":
        if isinstance(text, Terrain):
            return text
        kind, _, rest = str(text).partition(":")
        if kind not in TERRAIN_KINDS:
            raise UserError(f"unknown terrain '{text}'; choose one of: {', '.join(TERRAIN_KINDS)} "
                            "(e.g. rough:0.02, steps:0.03,0.3, slope:0.1)")
        if kind == "flat":
            if rest:
                raise UserError("terrain 'flat' takes no parameters")
            return cls("flat")
        try:
            params = tuple(float(x) for x in rest.split(",")) if rest else _DEFAULTS[kind]
        except ValueError:
            raise UserError(f"terrain '{text}': parameters must be numbers, e.g. {kind}:"
                            f"{','.join(str(p) for p in _DEFAULTS[kind])}") from None
        if len(params) != len(_DEFAULTS[kind]) or not all(np.isfinite(params)) or min(params) < 0:
            raise UserError(f"terrain '{kind}' takes {len(_DEFAULTS[kind])} non-negative number(s), "
                            f"e.g. {kind}:{','.join(str(p) for p in _DEFAULTS[kind])}")
        return cls(kind, params, seed=seed)

    # --- geometry -----------------------------------------------------------------------------
    def grid(self) -> np.ndarray:
        """Surface heights on the grid (rows along y from -half_size, columns along x)."""
        n = int(round(2 * self.half_size / self.resolution)) + 1
        xs = np.linspace(-self.half_size, self.half_size, n)
        X, Y = np.meshgrid(xs, xs)
        if self.kind == "rough":
            rng = np.random.default_rng(self.seed)
            Z = rng.uniform(0.0, self.params[0], size=X.shape)
        elif self.kind == "steps":
            h, length = self.params
            Z = h * np.floor(np.maximum(X - self.flat_start, 0.0) / length + 1.0) * (X > self.flat_start)
        elif self.kind == "slope":
            Z = np.tan(self.params[0]) * np.maximum(X - self.flat_start, 0.0)
        else:
            Z = np.zeros_like(X)
        Z[(np.abs(X) <= self.flat_start) & (np.abs(Y) <= self.flat_start)] = 0.0
        return Z

    def add_to(self, spec: mujoco.MjSpec) -> list[str]:
        """Add the ground to a model spec; returns the names of the ground geoms."""
        if self.kind == "flat":
            spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                                    contype=0, conaffinity=1, material="stridelab_floor", condim=3,
                                    friction=[1.0, 0.005, 0.0001])
            self._grid = None
            return ["floor"]
        Z = self.grid()
        self._grid = Z
        top = max(float(Z.max()), 1e-3)
        n = Z.shape[0]
        spec.add_hfield(name="terrain", size=[self.half_size, self.half_size, top, 0.1], nrow=n, ncol=n,
                        userdata=(Z / top).ravel().tolist())
        spec.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain",
                                contype=0, conaffinity=1, material="stridelab_floor", condim=3,
                                friction=[1.0, 0.005, 0.0001])
        return ["terrain"]

    def height(self, x: float, y: float) -> float:
        """Ground height at (x, y): bilinear in the grid, as MuJoCo's heightfield surface."""
        if self.kind == "flat":
            return 0.0
        if getattr(self, "_grid", None) is None:
            self._grid = self.grid()
        Z = self._grid
        n = Z.shape[0]
        u = (np.clip(x, -self.half_size, self.half_size) + self.half_size) / self.resolution
        v = (np.clip(y, -self.half_size, self.half_size) + self.half_size) / self.resolution
        c0, r0 = min(int(u), n - 2), min(int(v), n - 2)
        fu, fv = u - c0, v - r0
        return float((1 - fv) * ((1 - fu) * Z[r0, c0] + fu * Z[r0, c0 + 1])
                     + fv * ((1 - fu) * Z[r0 + 1, c0] + fu * Z[r0 + 1, c0 + 1]))
