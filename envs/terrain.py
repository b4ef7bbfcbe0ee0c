"""Terrains the Simulator adds to a robot's MJCF at load time: a flat plane or a heightfield.

Give a terrain as a string (the same form the command line takes):

    flat                      the plane z = 0
    rough[:AMPLITUDE[,SCALE[,SEED]]]
                              random bumps, uniform in [0, AMPLITUDE] m (default 0.02): one value per
                              grid cell, or with SCALE (m) > the grid spacing a smooth surface through
                              values on a SCALE lattice; SEED picks the surface (default: the
                              simulator's seed)
    steps[:HEIGHT,LENGTH]     stairs rising along +x (defaults 0.03 m high, 0.3 m deep)
    slope[:ANGLE]             a ramp rising along +x at ANGLE rad (default 0.1)
    board[:SEED]              a randomised 3 m terrain board along +x (the LittleDog boards): six
                              0.5 m sections in a seeded order, a rough patch, a step up and down,
                              a slope up and down, a gap, scattered blocks and a second rough patch,
                              heights in units of the robot's standing height (`scale`, set by the
                              Simulator from the spec: steps up to 0.41 of it, 6 cm on LittleDog)

Heightfields keep a flat patch around the start (1 m x 1 m by default) so a robot resets on flat
ground, and `height(x, y)` returns the surface height, used for fall detection and footholds.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stridelab.models.errors import UserError

TERRAIN_KINDS = ("flat", "rough", "steps", "slope", "board")
_DEFAULTS = {"rough": (0.02,), "steps": (0.03, 0.3), "slope": (0.1,), "board": ()}
_COUNTS = {"rough": (1, 2, 3), "steps": (2,), "slope": (1,), "board": (0, 1)}   # parameters each takes
_EXAMPLES = {"rough": "rough:0.02 or rough:0.04,0.1,7", "steps": "steps:0.03,0.3", "slope": "slope:0.1",
             "board": "board or board:3"}
BOARD_LENGTH = 3.0          # m along +x, from the end of the flat start
BOARD_HALF_WIDTH = 0.6      # m either side of the x axis
# board heights in units of the robot's standing height (Terrain.scale)
BOARD_STEP = (0.2, 0.41)            # a step's height
BOARD_ROUGH = (0.12, 0.2)           # a rough patch's amplitude
BOARD_BLOCK = (0.1, 0.3)            # a block's height
BOARD_GAP_WIDTH = (0.2, 0.3)        # a gap's width
BOARD_GAP_DEPTH = 0.5


def _bilinear(Z, r0, c0, fu, fv):
    """Bilinear interpolation in grid Z inside cell (r0, c0) at fractions (fu, fv)."""
    return ((1 - fv) * ((1 - fu) * Z[r0, c0] + fu * Z[r0, c0 + 1])
            + fv * ((1 - fu) * Z[r0 + 1, c0] + fu * Z[r0 + 1, c0 + 1]))


@dataclass
class Terrain:
    kind: str = "flat"
    params: tuple[float, ...] = ()
    half_size: float = 5.0        # the heightfield covers [-half_size, half_size]^2 (m)
    resolution: float = 0.02      # grid spacing (m)
    flat_start: float = 0.5       # half width of the flat patch around the origin (m)
    seed: int = 0
    scale: float | None = None    # a board's height unit (m; the robot's standing height): Simulator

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
            raise UserError(f"terrain '{text}': parameters must be numbers, e.g. {_EXAMPLES[kind]}") from None
        counts = _COUNTS[kind]
        if len(params) not in counts or not all(np.isfinite(params)) or (params and min(params) < 0):
            raise UserError(f"terrain '{text}': {kind} takes {' or '.join(str(c) for c in counts)} non-negative "
                            f"number(s), e.g. {_EXAMPLES[kind]}")
        seed_at = {"rough": 2, "board": 0}.get(kind)
        if seed_at is not None and len(params) > seed_at:
            if params[seed_at] != int(params[seed_at]):
                raise UserError(f"terrain '{text}': the seed must be a whole number, e.g. {_EXAMPLES[kind]}")
            seed = int(params[seed_at])
            params = params[:seed_at]
        if kind == "rough" and len(params) == 2 and params[1] <= 0:
            raise UserError(f"terrain '{text}': the rough surface's spatial scale must be positive, e.g. rough:0.04,0.1")
        return cls(kind, params, seed=seed)

    @property
    def label(self) -> str:
        """A terrain string for this terrain, its seed named where it has one."""
        if self.kind == "board":
            return f"board:{self.seed}"
        if self.kind == "rough":
            scale = self.params[1] if len(self.params) > 1 else self.resolution
            return f"rough:{self.params[0]:g},{scale:g},{self.seed}"
        return self.kind + (":" + ",".join(f"{v:g}" for v in self.params) if self.params else "")

    # --- geometry -----------------------------------------------------------------------------
    def grid(self) -> np.ndarray:
        """Surface heights on the grid (rows along y from -half_size, columns along x)."""
        n = int(round(2 * self.half_size / self.resolution)) + 1
        xs = np.linspace(-self.half_size, self.half_size, n)
        X, Y = np.meshgrid(xs, xs)
        if self.kind == "rough":
            rng = np.random.default_rng(self.seed)
            if len(self.params) < 2 or self.params[1] <= self.resolution:
                Z = rng.uniform(0.0, self.params[0], size=X.shape)
            else:
                Z = _smooth_noise(xs, self.params[1], self.params[0], rng)
        elif self.kind == "board":
            Z = self._board(X, Y)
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
        # MuJoCo's heightfield spans [0, top] above its geom: a terrain below zero (a board's gap)
        # lowers the geom to its lowest point
        low = min(float(Z.min()), 0.0)
        top = max(float(Z.max()) - low, 1e-3)
        n = Z.shape[0]
        spec.add_hfield(name="terrain", size=[self.half_size, self.half_size, top, 0.1], nrow=n, ncol=n,
                        userdata=((Z - low) / top).ravel().tolist())
        spec.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain", pos=[0, 0, low],
                                contype=0, conaffinity=1, material="stridelab_floor", condim=3,
                                friction=[1.0, 0.005, 0.0001])
        return ["terrain"]

    def heights(self, x, y) -> np.ndarray:
        """Ground heights at arrays of points (x, y): `height`'s bilinear surface, vectorised."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.kind == "flat":
            return np.zeros(x.shape)
        Z, u, v = self._grid_coordinates(x, y)
        n = Z.shape[0]
        c0 = np.minimum(u.astype(int), n - 2)
        r0 = np.minimum(v.astype(int), n - 2)
        return _bilinear(Z, r0, c0, u - c0, v - r0)

    def height(self, x: float, y: float) -> float:
        """Ground height at (x, y): bilinear in the grid, as MuJoCo's heightfield surface."""
        if self.kind == "flat":
            return 0.0
        Z, u, v = self._grid_coordinates(x, y)
        n = Z.shape[0]
        c0, r0 = min(int(u), n - 2), min(int(v), n - 2)
        return float(_bilinear(Z, r0, c0, u - c0, v - r0))

    def _grid_coordinates(self, x, y):
        """The height grid and (x, y) in its cell units (column, row), clipped to the terrain."""
        if getattr(self, "_grid", None) is None:
            self._grid = self.grid()
        u = (np.clip(x, -self.half_size, self.half_size) + self.half_size) / self.resolution
        v = (np.clip(y, -self.half_size, self.half_size) + self.half_size) / self.resolution
        return self._grid, u, v

    # --- the board ----------------------------------------------------------------------------
    def board_layout(self) -> list[dict]:
        """The board's sections in order: {kind, x0, x1, and the section's numbers (m)}."""
        rng = np.random.default_rng(self.seed)
        h = self.scale if self.scale is not None else 0.146
        kinds = ["rough", "step", "slope", "gap", "blocks", "rough"]
        order = rng.permutation(len(kinds))
        length = BOARD_LENGTH / len(kinds)
        out = []
        for k, i in enumerate(order.tolist()):
            kind = kinds[i]
            x0 = self.flat_start + k * length
            sec = {"kind": kind, "x0": round(x0, 4), "x1": round(x0 + length, 4)}
            if kind == "rough":
                sec.update(amplitude=float(rng.uniform(*BOARD_ROUGH) * h), scale=float(rng.uniform(0.04, 0.08)),
                           seed=int(rng.integers(1 << 30)))
            elif kind == "step":
                sec.update(height=float(rng.uniform(*BOARD_STEP) * h), up=float(x0 + rng.uniform(0.08, 0.14)),
                           down=float(x0 + length - rng.uniform(0.08, 0.14)))
            elif kind == "slope":
                top = float(rng.uniform(*BOARD_STEP) * h)
                sec.update(height=top, angle=float(np.arctan(top / (0.4 * length))))
            elif kind == "gap":
                width = float(rng.uniform(*BOARD_GAP_WIDTH) * h)
                mid = float(x0 + length / 2 + rng.uniform(-0.1, 0.1))
                sec.update(width=width, gap_x0=mid - width / 2, gap_x1=mid + width / 2, depth=BOARD_GAP_DEPTH * h)
            else:
                n = int(rng.integers(6, 11))
                blocks = []
                for _ in range(n):
                    side = rng.uniform(0.04, 0.08, size=2)
                    cx = rng.uniform(x0 + 0.05, x0 + length - 0.05)
                    cy = rng.uniform(-0.25, 0.25)
                    blocks.append([float(cx), float(cy), float(side[0]), float(side[1]),
                                   float(rng.uniform(*BOARD_BLOCK) * h)])
                sec.update(blocks=blocks)
            out.append(sec)
        return out

    def _board(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        Z = np.zeros_like(X)
        xs = X[0]
        inside_y = np.abs(Y) <= BOARD_HALF_WIDTH
        for sec in self.board_layout():
            x0, x1 = sec["x0"], sec["x1"]
            band = (X >= x0) & (X < x1) & inside_y
            if sec["kind"] == "rough":
                noise = _smooth_noise(xs, sec["scale"], sec["amplitude"], np.random.default_rng(sec["seed"]))
                Z[band] = noise[band]
            elif sec["kind"] == "step":
                Z[band & (X >= sec["up"]) & (X < sec["down"])] = sec["height"]
            elif sec["kind"] == "slope":
                run = 0.4 * (x1 - x0)
                up = np.clip((X - x0) / run, 0.0, 1.0)
                down = np.clip((x1 - X) / run, 0.0, 1.0)
                Z[band] = (sec["height"] * np.minimum(up, down))[band]
            elif sec["kind"] == "gap":
                Z[band & (X >= sec["gap_x0"]) & (X <= sec["gap_x1"])] = -sec["depth"]
            else:
                for cx, cy, sx, sy, hb in sec["blocks"]:
                    box = (np.abs(X - cx) <= sx / 2) & (np.abs(Y - cy) <= sy / 2)
                    Z[box] = np.maximum(Z[box], hb)
        return Z


def _smooth_noise(xs: np.ndarray, scale: float, amplitude: float, rng) -> np.ndarray:
    """A surface in [0, amplitude] through uniform random values on a lattice `scale` apart,
    bilinear between them, on the grid xs x xs."""
    n = int(np.ceil((xs[-1] - xs[0]) / scale)) + 2
    lattice = rng.uniform(0.0, amplitude, size=(n, n))
    u = (xs - xs[0]) / scale
    i = np.minimum(u.astype(int), n - 2)
    f = u - i
    rows = lattice[i] * (1 - f)[:, None] + lattice[i + 1] * f[:, None]            # along y
    return rows[:, i] * (1 - f)[None, :] + rows[:, i + 1] * f[None, :]            # along x
