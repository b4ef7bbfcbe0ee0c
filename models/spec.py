"""Robot spec files: everything robot-specific that controllers read, in one TOML file per robot.

A spec names its MJCF (the one description MuJoCo and Pinocchio both read) and adds what an MJCF
cannot say: the joint order, legs and feet, the home pose, default gains, effort limits, the nominal
base height, fall thresholds, gait defaults and named variants. The format is documented field by
field in README.md ("Adding a robot"); `load_spec` checks every field and names the bad one.
"""
from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import UserError

ROBOTS_DIR = Path(__file__).resolve().parent

TOP_KEYS = {
    "name": "robot name (str)",
    "mjcf": "MJCF file, relative to the spec file (str)",
    "kind": "'quadruped' or 'biped'",
    "description": "one line (str)",
    "base_body": "name of the floating-base body in the MJCF",
    "imu_site": "site carrying the gyro and accelerometer",
    "nominal_base_height": "base height above flat ground at home (m)",
    "fall_height": "base height below which the run counts as a fall (m)",
    "timestep": "physics time step (s)",
    "allowed_contact_geoms": "geoms other than feet that may touch the ground (list)",
    "joints": "list of {name, home, kp, kd, effort}, in control order",
    "feet": "list of {name, site, geom, type, joints, ...}",
    "default_variant": "variant used when none is named",
    "variants": "table of named overrides",
    "gaits": "table of gait defaults (period, duty, nominal_vx, ...)",
    "limits": "table of command limits (max_vx, max_vy, max_yaw_rate)",
    "assumptions": "list of design choices where no number is published",
    "markers": "motion-capture markers on the base: list of {name, pos} (pos in the base frame, m)",
}
JOINT_KEYS = {"name", "home", "kp", "kd", "effort"}
FOOT_KEYS = {"name", "site", "geom", "type", "joints", "radius", "size"}
VARIANT_KEYS = {"description", "home", "kp", "kd"}
MARKER_KEYS = {"name", "pos"}


@dataclass(frozen=True)
class JointSpec:
    name: str
    home: float
    kp: float
    kd: float
    effort: float


@dataclass(frozen=True)
class FootSpec:
    """A foot: `point` (a sphere of `radius` at the site) or `flat` (a sole of `size` = (length,
    width) whose bottom-face centre is the site, sole x along the foot's forward axis)."""

    name: str
    site: str
    geom: str
    type: str
    joints: tuple[str, ...]
    radius: float = 0.0
    size: tuple[float, float] = (0.0, 0.0)

    def sole_corners(self) -> np.ndarray:
        """Corners of a flat sole in the site frame (4 x 3), or the origin for a point foot."""
        if self.type != "flat":
            return np.zeros((1, 3))
        lx, ly = self.size[0] / 2, self.size[1] / 2
        return np.array([[lx, ly, 0.0], [lx, -ly, 0.0], [-lx, -ly, 0.0], [-lx, ly, 0.0]])


@dataclass(frozen=True)
class MarkerSpec:
    """A motion-capture marker fixed to the base: its name and position in the base frame (m)."""

    name: str
    pos: tuple[float, float, float]


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True)
class RobotSpec:
    name: str
    variant: str | None
    variants: tuple[str, ...]
    description: str
    kind: str
    spec_path: Path
    mjcf_path: Path
    base_body: str
    imu_site: str
    nominal_base_height: float
    fall_height: float
    timestep: float
    joints: tuple[JointSpec, ...]
    feet: tuple[FootSpec, ...]
    allowed_contact_geoms: tuple[str, ...] = ()
    gaits: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    assumptions: tuple[str, ...] = ()
    markers: tuple[MarkerSpec, ...] = ()

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    # Per-joint arrays, built once and read-only: controllers read them every tick (building them
    # from the joint list cost ~8 us a read), and a caller that wants to change one copies it.
    @cached_property
    def home(self) -> np.ndarray:
        return _frozen([j.home for j in self.joints])

    @cached_property
    def kp(self) -> np.ndarray:
        return _frozen([j.kp for j in self.joints])

    @cached_property
    def kd(self) -> np.ndarray:
        return _frozen([j.kd for j in self.joints])

    @cached_property
    def effort(self) -> np.ndarray:
        return _frozen([j.effort for j in self.joints])

    @property
    def foot_names(self) -> list[str]:
        return [f.name for f in self.feet]

    @property
    def label(self) -> str:
        return self.name if self.variant is None else f"{self.name} ({self.variant})"


def builtin_spec_paths() -> dict[str, Path]:
    """Robot name -> spec file for every robot shipped in models/ (one folder per robot)."""
    out = {}
    for path in sorted(ROBOTS_DIR.glob("*/*.toml")):
        out[path.stem] = path
    return out


def resolve_spec_path(name_or_path: str | Path) -> Path:
    """A built-in robot name, or the path of a user's spec file."""
    text = str(name_or_path)
    builtin = builtin_spec_paths()
    if text in builtin:
        return builtin[text]
    if text.endswith(".toml") or "/" in text or "\\" in text:
        path = Path(text).expanduser()
        if not path.is_file():
            raise UserError(f"robot spec file '{text}' does not exist; give a built-in robot "
                            f"({', '.join(builtin)}) or the path of an existing .toml spec")
        return path.resolve()
    raise UserError(f"unknown robot '{text}'; choose one of: {', '.join(builtin)} "
                    f"(or give the path of a spec .toml file, see README 'Adding a robot')")


def _need(table: dict, key: str, types, where: str):
    if key not in table:
        raise UserError(f"{where}: missing key '{key}'")
    value = table[key]
    if not isinstance(value, types):
        raise UserError(f"{where}: '{key}' = {value!r} has the wrong type")
    return value


def _number(table: dict, key: str, where: str, positive: bool = False) -> float:
    value = _need(table, key, (int, float), where)
    if isinstance(value, bool):
        raise UserError(f"{where}: '{key}' = {value!r} must be a number")
    value = float(value)
    if not np.isfinite(value) or (positive and value <= 0):
        raise UserError(f"{where}: '{key}' = {value!r} must be a {'positive ' if positive else ''}finite number")
    return value


def load_spec(name_or_path: str | Path, variant: str | None = None) -> RobotSpec:
    """Read, validate and resolve a robot spec (with the named variant's overrides applied)."""
    path = resolve_spec_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"robot spec '{path}' is not valid TOML: {exc}") from None
    except OSError as exc:
        raise UserError(f"cannot read robot spec '{path}': {exc}") from None
    where = f"robot spec '{path.name}'"
    unknown = set(raw) - set(TOP_KEYS)
    if unknown:
        raise UserError(f"{where}: unknown key(s) {sorted(unknown)}; valid keys: {', '.join(TOP_KEYS)}")

    name = _need(raw, "name", str, where)
    mjcf = path.parent / _need(raw, "mjcf", str, where)
    if not mjcf.is_file():
        raise UserError(f"{where}: its MJCF file '{mjcf}' does not exist; fix the 'mjcf' key")
    kind = _need(raw, "kind", str, where)
    if kind not in ("quadruped", "biped"):
        raise UserError(f"{where}: kind '{kind}' must be 'quadruped' or 'biped'")

    variants = raw.get("variants", {})
    if not isinstance(variants, dict):
        raise UserError(f"{where}: 'variants' must be a table of tables")
    variant_names = tuple(variants)
    if variant is None:
        variant = raw.get("default_variant")
    if variant is not None and variant not in variants:
        if variant_names:
            raise UserError(f"robot '{name}' has no variant '{variant}'; choose one of: {', '.join(variant_names)}")
        raise UserError(f"robot '{name}' has no variants; drop --variant")
    overrides = copy.deepcopy(variants.get(variant, {})) if variant else {}
    bad = set(overrides) - VARIANT_KEYS
    if bad:
        raise UserError(f"{where}: variant '{variant}' has unknown key(s) {sorted(bad)}; valid: {sorted(VARIANT_KEYS)}")

    joints_raw = _need(raw, "joints", list, where)
    joint_names = []
    joints = []
    for i, j in enumerate(joints_raw):
        jw = f"{where}, joints[{i}]"
        if not isinstance(j, dict):
            raise UserError(f"{jw}: must be a table {{name, home, kp, kd, effort}}")
        unknown = set(j) - JOINT_KEYS
        if unknown:
            raise UserError(f"{jw}: unknown key(s) {sorted(unknown)}; valid: {sorted(JOINT_KEYS)}")
        jname = _need(j, "name", str, jw)
        joint_names.append(jname)
        values = {k: _number(j, k, jw, positive=(k == "effort")) for k in ("home", "kp", "kd", "effort")}
        for k in ("home", "kp", "kd"):
            over = overrides.get(k, {})
            if jname in over:
                values[k] = float(over[jname])
        joints.append(JointSpec(jname, **values))
    for k in ("home", "kp", "kd"):
        for jname in overrides.get(k, {}):
            if jname not in joint_names:
                raise UserError(f"{where}: variant '{variant}' sets {k} of unknown joint '{jname}'; "
                                f"joints are: {', '.join(joint_names)}")
    if len(set(joint_names)) != len(joint_names):
        raise UserError(f"{where}: joint names repeat")

    feet = []
    for i, f in enumerate(_need(raw, "feet", list, where)):
        fw = f"{where}, feet[{i}]"
        unknown = set(f) - FOOT_KEYS
        if unknown:
            raise UserError(f"{fw}: unknown key(s) {sorted(unknown)}; valid: {sorted(FOOT_KEYS)}")
        ftype = _need(f, "type", str, fw)
        if ftype not in ("point", "flat"):
            raise UserError(f"{fw}: type '{ftype}' must be 'point' or 'flat'")
        leg = tuple(_need(f, "joints", list, fw))
        for jname in leg:
            if jname not in joint_names:
                raise UserError(f"{fw}: joint '{jname}' is not in the spec's joints")
        feet.append(FootSpec(
            name=_need(f, "name", str, fw), site=_need(f, "site", str, fw), geom=_need(f, "geom", str, fw),
            type=ftype, joints=leg,
            radius=_number(f, "radius", fw, positive=True) if ftype == "point" else 0.0,
            size=tuple(float(x) for x in _need(f, "size", list, fw)) if ftype == "flat" else (0.0, 0.0),
        ))

    markers = _markers(raw.get("markers", []), where)
    return RobotSpec(
        name=name, variant=variant, variants=variant_names,
        description=raw.get("description", "") if variant is None else
        f"{raw.get('description', '')} [{variant}: {overrides.get('description', '')}]",
        kind=kind, spec_path=path, mjcf_path=mjcf,
        base_body=_need(raw, "base_body", str, where), imu_site=_need(raw, "imu_site", str, where),
        nominal_base_height=_number(raw, "nominal_base_height", where, positive=True),
        fall_height=_number(raw, "fall_height", where, positive=True),
        timestep=_number(raw, "timestep", where, positive=True),
        joints=tuple(joints), feet=tuple(feet),
        allowed_contact_geoms=tuple(raw.get("allowed_contact_geoms", [])),
        gaits=dict(raw.get("gaits", {})), limits=dict(raw.get("limits", {})),
        assumptions=tuple(raw.get("assumptions", [])), markers=markers,
    )


def _markers(raw, where: str) -> tuple[MarkerSpec, ...]:
    """The `[[markers]]` tables: unique names, three finite coordinates each."""
    if not isinstance(raw, list):
        raise UserError(f"{where}: 'markers' must be a list of tables {{name, pos}}")
    out = []
    for i, m in enumerate(raw):
        mw = f"{where}, markers[{i}]"
        if not isinstance(m, dict):
            raise UserError(f"{mw}: must be a table {{name, pos}}")
        unknown = set(m) - MARKER_KEYS
        if unknown:
            raise UserError(f"{mw}: unknown key(s) {sorted(unknown)}; valid: {sorted(MARKER_KEYS)}")
        pos = _need(m, "pos", list, mw)
        if len(pos) != 3 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pos) \
                or not np.all(np.isfinite(pos)):
            raise UserError(f"{mw}: 'pos' = {pos!r} must be three finite numbers (x, y, z in the base frame, m)")
        out.append(MarkerSpec(_need(m, "name", str, mw), tuple(float(x) for x in pos)))
    if len({m.name for m in out}) != len(out):
        raise UserError(f"{where}: marker names repeat")
    return tuple(out)
