"""Domain randomisation (seed thesis table A.1) and fixed model perturbations, applied to a Simulator.

    dr = DomainRandomization.thesis()            # the table's distributions
    sample = dr.apply(sim, rng)                  # new model parameters; sample.kp_scale etc. for the env
    Perturbation(base_mass_scale=1.4, com_offset=(0.03, 0.01, 0), friction=0.5).apply(sim)

Both change the MuJoCo model only: the controller keeps the nominal Pinocchio model, which is what
makes a perturbation something the reference handles poorly and a residual can learn to correct.
Every apply starts from the nominal values saved on first use, so nothing accumulates over resets.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _nominal(sim) -> dict:
    m = sim.model
    if not hasattr(sim, "_nominal_model"):
        sim._nominal_model = {
            "body_mass": m.body_mass.copy(), "body_inertia": m.body_inertia.copy(),
            "body_ipos": m.body_ipos.copy(), "body_sameframe": m.body_sameframe.copy(),
            "geom_friction": m.geom_friction.copy(), "pair_friction": m.pair_friction.copy(),
        }
    return sim._nominal_model


def restore_nominal(sim) -> None:
    m, nom = sim.model, _nominal(sim)
    m.body_mass[:] = nom["body_mass"]
    m.body_inertia[:] = nom["body_inertia"]
    m.body_ipos[:] = nom["body_ipos"]
    m.body_sameframe[:] = nom["body_sameframe"]
    m.geom_friction[:] = nom["geom_friction"]
    m.pair_friction[:] = nom["pair_friction"]     # the contacts read their pair's (envs/simulator.py)


def _base_id(sim) -> int:
    return sim.model.body(sim.robot.spec.base_body).id


def _set_friction(sim, mu: float) -> None:
    # every geom's sliding friction, and so every contact pair's two sliding entries: MuJoCo's mix
    # (the larger of the two geoms', or the higher-priority geom's) of equal values is that value
    sim.model.geom_friction[:, 0] = mu
    sim.model.pair_friction[:, :2] = mu


def _scale_body(sim, body: int, scale: float) -> None:
    sim.model.body_mass[body] *= scale
    sim.model.body_inertia[body] *= scale


@dataclass
class Perturbation:
    """A fixed change of the robot and ground (the residual-learning scenario): base (torso) mass
    scale, base CoM offset in the base frame (m), ground friction (None: keep the model's)."""

    base_mass_scale: float = 1.0
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction: float | None = None

    @classmethod
    def from_dict(cls, d: dict | None) -> "Perturbation":
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in (d or {}).items()})

    def apply(self, sim) -> None:
        b = _base_id(sim)
        _scale_body(sim, b, self.base_mass_scale)
        if any(self.com_offset):
            sim.model.body_ipos[b] += np.asarray(self.com_offset, dtype=float)
            sim.model.body_sameframe[b] = 0   # MuJoCo skips body_ipos for bodies compiled "same frame"
        if self.friction is not None:
            _set_friction(sim, self.friction)

    def describe(self) -> str:
        parts = [f"base mass x{self.base_mass_scale:g}", f"base CoM offset {tuple(self.com_offset)} m"]
        if self.friction is not None:
            parts.append(f"friction {self.friction:g}")
        return ", ".join(parts)


@dataclass
class DRSample:
    friction: float
    kp_scale: np.ndarray
    kd_scale: np.ndarray
    joint_offset: np.ndarray
    torso_mass_add: float


@dataclass
class DomainRandomization:
    """Ranges (low, high) of uniform distributions; None switches a term off."""

    friction: tuple[float, float] | None = None
    link_mass_scale: tuple[float, float] | None = None
    torso_mass_add_kg: tuple[float, float] | None = None
    joint_offset_rad: tuple[float, float] | None = None     # initial joint position jitter
    kp_scale: tuple[float, float] | None = None
    kd_scale: tuple[float, float] | None = None
    push_interval_s: tuple[float, float] | None = None       # random velocity kicks every U(a, b) s
    push_velocity: float = 0.0                                # their largest planar speed (m/s)
    extra: dict = field(default_factory=dict)

    @classmethod
    def thesis(cls) -> "DomainRandomization":
        """Seed thesis table A.1, verbatim."""
        return cls(friction=(0.2, 0.6), link_mass_scale=(0.98, 1.02), torso_mass_add_kg=(-1.0, 1.0),
                   joint_offset_rad=(-0.05, 0.05), kp_scale=(0.7, 1.3), kd_scale=(0.7, 1.3))

    @classmethod
    def from_dict(cls, d: dict | None) -> "DomainRandomization":
        if not d:
            return cls()
        if d.get("preset") == "thesis":
            base = cls.thesis()
            d = {k: v for k, v in d.items() if k != "preset"}
            for k, v in d.items():
                setattr(base, k, tuple(v) if isinstance(v, list) else v)
            return base
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    @property
    def enabled(self) -> bool:
        return any(v is not None for v in (self.friction, self.link_mass_scale, self.torso_mass_add_kg,
                                           self.joint_offset_rad, self.kp_scale, self.kd_scale,
                                           self.push_interval_s))

    def apply(self, sim, rng: np.random.Generator, n_joints: int) -> DRSample:
        """Randomise the model (on top of whatever Perturbation was applied before) and return what
        the environment applies itself (gains, joint offsets)."""
        m = sim.model

        def u(r, size=None):
            return rng.uniform(r[0], r[1], size) if r is not None else (np.ones(size) if size else 1.0)

        friction = float(u(self.friction)) if self.friction is not None else float(m.geom_friction[0, 0])
        if self.friction is not None:
            _set_friction(sim, friction)
        if self.link_mass_scale is not None:
            scales = u(self.link_mass_scale, m.nbody)
            scales[0] = 1.0    # the world body
            m.body_mass[:] *= scales
            m.body_inertia[:] *= scales[:, None]
        add = 0.0
        if self.torso_mass_add_kg is not None:
            b = _base_id(sim)
            add = float(u(self.torso_mass_add_kg))
            add = max(add, -0.5 * m.body_mass[b])          # never below half the torso
            ratio = (m.body_mass[b] + add) / m.body_mass[b]
            _scale_body(sim, b, ratio)
        offsets = (rng.uniform(*self.joint_offset_rad, n_joints) if self.joint_offset_rad is not None
                   else np.zeros(n_joints))
        kp = rng.uniform(*self.kp_scale, n_joints) if self.kp_scale is not None else np.ones(n_joints)
        kd = rng.uniform(*self.kd_scale, n_joints) if self.kd_scale is not None else np.ones(n_joints)
        return DRSample(friction, kp, kd, offsets, add)
