"""`load_robot`: one MJCF read by MuJoCo and by Pinocchio, plus its spec and the frame conversion.

The only place where MuJoCo's and Pinocchio's conventions meet (docs/design.md, "Conventions"):

    MuJoCo    qpos = [p_world, quat w x y z, joints]   qvel = [v_world, omega_body, dq]
    Pinocchio q    = [p_world, quat x y z w, joints]   v    = [v_body,  omega_body, dq]

Joint order is the spec's joint order, which load_robot checks is MuJoCo's and Pinocchio's.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from .errors import UserError
from .spec import RobotSpec, builtin_spec_paths, load_spec, resolve_spec_path
from .types import quat_to_rotmat


@dataclass
class Robot:
    """A robot ready to simulate and to control."""

    spec: RobotSpec
    mj_model: mujoco.MjModel
    pin_model: pin.Model
    mj_qpos_adr: np.ndarray   # qpos index of each spec joint
    mj_dof_adr: np.ndarray    # qvel index of each spec joint
    foot_site_ids: np.ndarray  # MuJoCo site id per foot
    foot_frame_ids: list[int]  # Pinocchio frame id per foot
    base_body_id: int

    def __post_init__(self) -> None:
        n = len(self.mj_qpos_adr)
        # the joints right after the free joint, in order (every built-in robot): the state's
        # arrays are joined in one call instead of scattered (state_to_pin, every control tick)
        self._joints_follow_base = bool(np.array_equal(self.mj_qpos_adr, np.arange(7, 7 + n))
                                        and np.array_equal(self.mj_dof_adr, np.arange(6, 6 + n))
                                        and self.mj_model.nq == 7 + n and self.mj_model.nv == 6 + n)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def variant(self) -> str | None:
        return self.spec.variant

    @property
    def nq(self) -> int:
        return self.mj_model.nq

    @property
    def nv(self) -> int:
        return self.mj_model.nv

    @property
    def mass(self) -> float:
        return float(self.mj_model.body_subtreemass[self.base_body_id])

    # --- the one conversion between MuJoCo and Pinocchio ----------------------------------------
    def mj_to_pin(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo (qpos, qvel) -> Pinocchio (q, v)."""
        q = np.array(qpos, dtype=float, copy=True)
        q[3:7] = (qpos[4], qpos[5], qpos[6], qpos[3])
        v = np.array(qvel, dtype=float, copy=True)
        v[0:3] = quat_to_rotmat(qpos[3:7]).T @ qvel[0:3]
        return q, v

    def state_to_pin(self, state) -> tuple[np.ndarray, np.ndarray]:
        """RobotState -> Pinocchio (q, v): mj_to_pin of the state's qpos and qvel, written straight
        into fresh arrays (every control tick; the state's rotation is computed once per state)."""
        w, x, y, z = state.base_quat.tolist()
        if self._joints_follow_base:
            return (np.concatenate((state.base_pos, (x, y, z, w), state.q)),
                    np.concatenate((state.rotation.T @ state.base_lin_vel, state.base_ang_vel, state.dq)))
        q, v = np.empty(self.nq), np.empty(self.nv)
        q[0:3] = state.base_pos
        q[3:7] = (x, y, z, w)
        q[self.mj_qpos_adr] = state.q
        v[0:3] = state.rotation.T @ state.base_lin_vel
        v[3:6] = state.base_ang_vel
        v[self.mj_dof_adr] = state.dq
        return q, v

    def pin_to_mj(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v) -> MuJoCo (qpos, qvel)."""
        qpos = np.array(q, dtype=float, copy=True)
        qpos[3:7] = (q[6], q[3], q[4], q[5])
        qvel = np.array(v, dtype=float, copy=True)
        qvel[0:3] = quat_to_rotmat(qpos[3:7]) @ v[0:3]
        return qpos, qvel

    def velocity_map(self, qpos: np.ndarray) -> np.ndarray:
        """T with v_pin = T qvel_mj; so M_mj = T^T M_pin T and J_mj = J_pin T."""
        T = np.eye(self.nv)
        T[:3, :3] = quat_to_rotmat(qpos[3:7]).T
        return T

    def home_qpos(self) -> np.ndarray:
        """qpos of the 'home' keyframe with the variant's joint home pose."""
        key = self.mj_model.key("home")
        qpos = key.qpos.copy()
        qpos[self.mj_qpos_adr] = self.spec.home
        return qpos


def list_robots() -> list[tuple[str, str | None]]:
    """(name, variant) for every built-in robot and each of its variants."""
    out = []
    for name in builtin_spec_paths():
        spec = load_spec(name)
        if spec.variants:
            out.extend((name, v) for v in spec.variants)
        else:
            out.append((name, None))
    return out


def load_robot(name: str | Path, variant: str | None = None) -> Robot:
    """Load a built-in robot by name (`littledog`, `t1`, ...) or a user's spec file by path."""
    path = resolve_spec_path(name)
    return _load_robot_cached(str(path), variant)


@lru_cache(maxsize=32)
def _load_robot_cached(spec_path: str, variant: str | None) -> Robot:
    spec = load_spec(spec_path, variant)
    where = f"robot '{spec.name}' ({spec.mjcf_path.name})"
    try:
        mj_model = mujoco.MjModel.from_xml_path(str(spec.mjcf_path))
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise UserError(f"{where}: MuJoCo cannot load the MJCF: {exc}") from None
    try:
        pin_model = pin.buildModelFromMJCF(str(spec.mjcf_path))
    except Exception as exc:
        raise UserError(f"{where}: Pinocchio cannot load the MJCF: {exc}") from None

    if mj_model.njnt < 1 or mj_model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        raise UserError(f"{where}: the first joint must be the base's free joint (<freejoint/>)")
    if pin_model.nq != mj_model.nq or pin_model.nv != mj_model.nv:
        raise UserError(f"{where}: MuJoCo has nq={mj_model.nq}, Pinocchio nq={pin_model.nq}; "
                        "use only hinge joints below one free joint")

    mj_joints = [mj_model.joint(i).name for i in range(1, mj_model.njnt)]
    pin_joints = list(pin_model.names)[2:]
    if mj_joints != spec.joint_names or pin_joints != spec.joint_names:
        raise UserError(f"{where}: the spec's joint order {spec.joint_names} must equal the MJCF's "
                        f"depth-first order {mj_joints}")
    mj_qpos_adr = np.array([mj_model.joint(n).qposadr[0] for n in spec.joint_names])
    mj_dof_adr = np.array([mj_model.joint(n).dofadr[0] for n in spec.joint_names])

    # Motors: one torque actuator per joint, in joint order, with the spec's effort limit.
    if mj_model.nu != spec.n_joints:
        raise UserError(f"{where}: {mj_model.nu} actuators for {spec.n_joints} joints; add one <motor> per joint")
    for i, joint in enumerate(spec.joints):
        act = mj_model.actuator(i)
        if mj_model.joint(act.trnid[0]).name != joint.name:
            raise UserError(f"{where}: actuator {i} drives '{mj_model.joint(act.trnid[0]).name}', "
                            f"expected '{joint.name}' (actuators in joint order)")
        lo, hi = act.ctrlrange
        if not (np.isclose(-lo, joint.effort) and np.isclose(hi, joint.effort) and act.gear[0] == 1.0):
            raise UserError(f"{where}: actuator of '{joint.name}' has ctrlrange [{lo}, {hi}], gear "
                            f"{act.gear[0]}; the spec says effort {joint.effort} with gear 1")

    for foot in spec.feet:
        for kind, getter in (("site", mj_model.site), ("geom", mj_model.geom)):
            try:
                getter(getattr(foot, kind))
            except KeyError:
                raise UserError(f"{where}: foot '{foot.name}' names {kind} '{getattr(foot, kind)}', "
                                "which is not in the MJCF") from None
        if not pin_model.existFrame(foot.site):
            raise UserError(f"{where}: Pinocchio has no frame for foot site '{foot.site}'")
    for kind, name_ in (("body", spec.base_body), ("site", spec.imu_site)):
        try:
            getattr(mj_model, kind)(name_)
        except KeyError:
            raise UserError(f"{where}: spec names {kind} '{name_}', which is not in the MJCF") from None
    try:
        mj_model.key("home")
    except KeyError:
        raise UserError(f"{where}: the MJCF needs a keyframe named 'home'") from None
    if abs(mj_model.opt.timestep - spec.timestep) > 1e-12:
        raise UserError(f"{where}: MJCF timestep {mj_model.opt.timestep} differs from the spec's {spec.timestep}")

    return Robot(
        spec=spec, mj_model=mj_model, pin_model=pin_model,
        mj_qpos_adr=mj_qpos_adr, mj_dof_adr=mj_dof_adr,
        foot_site_ids=np.array([mj_model.site(f.site).id for f in spec.feet]),
        foot_frame_ids=[pin_model.getFrameId(f.site) for f in spec.feet],
        base_body_id=mj_model.body(spec.base_body).id,
    )
