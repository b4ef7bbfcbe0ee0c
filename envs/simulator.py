"""The MuJoCo simulator every controller runs in: it applies a JointCommand with the joint law.

    sim = Simulator(load_robot("littledog"), terrain="flat")
    state = sim.reset()
    sim.step(command)            # one physics step (or n=...)
    state = sim.state()

The motors in the MJCF are plain torque actuators; each physics step the joint law
tau = tau_ff + kp (q* - q) + kd (dq* - dq) is evaluated for the newest command (after the optional
command delay), clipped to the effort limits and applied: what a motor driver does with an SDK's
LowCmd. Without a delay the law runs inside MuJoCo's step (the actuators set as affine servos,
one call per tick); with one, in Python, one physics step at a time. Fall detection follows
docs/metrics.md ("fell").
"""
from __future__ import annotations

import math
from collections import deque

import mujoco
import numpy as np

from stridelab.models import JointCommand, Robot, RobotState, UserError

from .terrain import Terrain

BODY_CONTACT_FALL_S = 0.2   # a non-foot body on the ground this long counts as a fall
TILT_FALL_RAD = 1.0
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_NO_ISLANDS = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)


class Simulator:
    def __init__(self, robot: Robot, terrain: "str | Terrain" = "flat", dt: float | None = None,
                 command_delay: float = 0.0, seed: int | None = None):
        self.robot = robot
        self.terrain = Terrain.parse(terrain, seed=seed or 0)
        if self.terrain.kind == "board" and self.terrain.scale is None:
            self.terrain.scale = robot.spec.nominal_base_height     # a board's heights scale with the robot
        spec = mujoco.MjSpec.from_file(str(robot.spec.mjcf_path))
        if dt is not None:
            if not (0.0001 <= dt <= 0.01):
                raise UserError(f"physics dt {dt} s is outside [0.0001, 0.01]; use 0.001-0.002")
            spec.option.timestep = dt
        _add_scenery(spec, robot.spec.nominal_base_height)
        # One robot is one kinematic tree, so all its constraints form one island: MuJoCo's
        # island discovery (on by default) only costs time, ~8% of a LittleDog step. Same
        # states to the bit (a test).
        spec.option.disableflags |= _NO_ISLANDS
        ground_names = self.terrain.add_to(spec)
        self.model = _with_ground_pairs(spec, spec.compile(), ground_names)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        if command_delay < 0:
            raise UserError("command delay must be >= 0 s")
        self.delay_steps = int(round(command_delay / self.dt))

        m = self.model
        # joint addresses; a slice (a view, no gather) where they are contiguous, as in every spec here
        self._qadr = _as_slice(robot.mj_qpos_adr)
        self._dadr = _as_slice(robot.mj_dof_adr)
        self._njoints = len(robot.mj_qpos_adr)
        self._effort = robot.spec.effort
        self._base = m.body(robot.spec.base_body).id
        self._ground = np.array([m.geom(n).id for n in ground_names])
        self._foot_geoms = np.array([m.geom(f.geom).id for f in robot.spec.feet])
        allowed = [m.geom(n).id for n in robot.spec.allowed_contact_geoms] + list(self._foot_geoms)
        self._is_ground = np.zeros(m.ngeom, dtype=bool)
        self._is_ground[self._ground] = True
        self._is_allowed = np.zeros(m.ngeom, dtype=bool)
        self._is_allowed[allowed] = True
        # geom id -> foot index (-1: not a foot); one entry more, so that index -1 reads -1 too
        self._foot_of_geom = np.full(m.ngeom + 1, -1)
        self._foot_of_geom[self._foot_geoms] = np.arange(len(self._foot_geoms))
        self._cos_tilt_fall = float(np.cos(TILT_FALL_RAD))
        not_allowed = ~self._is_allowed
        # per geom pair: a ground contact not allowed (nested lists: read every tick, per contact)
        self._bad_pair = (np.outer(self._is_ground, not_allowed) | np.outer(not_allowed, self._is_ground)).tolist()
        self._flat = self.terrain.kind == "flat"
        self._fall_height = float(robot.spec.fall_height)
        self._gyro_adr = m.sensor_adr[m.sensor("imu_gyro").id]
        self._acc_adr = m.sensor_adr[m.sensor("imu_acc").id]
        # state(): one copy of qpos | qvel | sensordata and views of it, where the joints' addresses
        # are contiguous (every spec here); else a copy per field
        self._state_slices = None
        if isinstance(self._qadr, slice) and isinstance(self._dadr, slice):
            nq, nv = m.nq, m.nv
            self._state_slices = (slice(0, 3), slice(3, 7), slice(nq, nq + 3), slice(nq + 3, nq + 6),
                                  self._qadr, slice(nq + self._dadr.start, nq + self._dadr.stop),
                                  slice(nq + nv + self._gyro_adr, nq + nv + self._gyro_adr + 3),
                                  slice(nq + nv + self._acc_adr, nq + nv + self._acc_adr + 3))
        self._sole_corners: list | None = None     # per foot, a flat sole's corners (support_points)
        self._pyramidal = m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        self._nfeet = len(self._foot_geoms)
        self._is_ground_list = self._is_ground.tolist()
        self._foot_of_geom_list = self._foot_of_geom.tolist()
        self._servo = False
        # for envs/servo_batch.py: the MjModel and MjData a compiled core steps, and what must be
        # equal for two Simulators to be read with one's geom and foot tables
        self.mj_addresses = (m._address, self.data._address)
        self.layout_key = (robot.spec.name, robot.spec.variant, self.terrain.kind, m.ngeom, m.nsite, m.nu,
                           tuple(int(i) for i in robot.foot_site_ids), tuple(self._ground.tolist()))
        self.rng = np.random.default_rng(seed)
        self.reset()

    def scale_effort(self, factor: float) -> None:
        """Motors `factor` times as strong as the spec says: every joint torque clips at factor x
        its effort limit (a motor-strength study). The controllers keep the spec's limits."""
        if not (math.isfinite(factor) and factor > 0):
            raise UserError(f"motor strength factor must be a positive number, got {factor}")
        self._effort = np.asarray(self.robot.spec.effort, dtype=float) * float(factor)
        m, limits = self.model, np.c_[-self._effort, self._effort]
        m.actuator_ctrlrange[:] = limits        # torque motors (the delayed path) clip their ctrl
        m.actuator_forcerange[:] = limits       # the servo actuators clip their force
        if self._servo:
            self._torque_actuators[5][:] = limits

    # --- lifecycle ---------------------------------------------------------------------------
    def reset(self, qpos: np.ndarray | None = None, perturb: float = 0.0, seed: int | None = None) -> RobotState:
        """Back to the home keyframe (or `qpos`), joints perturbed uniformly by +-perturb rad."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = self.robot.home_qpos() if qpos is None else qpos
        if perturb > 0:
            d.qpos[self._qadr] += self.rng.uniform(-perturb, perturb, self._njoints)
        d.qpos[2] += self.terrain.height(d.qpos[0], d.qpos[1])
        mujoco.mj_forward(self.model, d)
        self._pending: deque[JointCommand] = deque()
        self._command = JointCommand.damping(self._njoints, self.robot.spec.kd)
        self._body_contact_s = 0.0
        self._fall_reason: str | None = None
        self._impulse_until = -1.0
        self.last_tau = np.zeros(self._njoints)
        return self.state()

    @property
    def t(self) -> float:
        return float(self.data.time)

    # --- stepping ----------------------------------------------------------------------------
    def step(self, command: JointCommand, n: int = 1) -> None:
        """Hold `command` for n physics steps (the law is re-evaluated every step). Falls are
        checked once after the n steps (a body contact counts as lasting all of them)."""
        if command.n != self._njoints:
            raise ValueError(f"command has {command.n} joints, robot has {self._njoints}")
        if n < 1:
            return
        if self.delay_steps:
            self._step_delayed(command, n)
            return
        kp, kd = command.kp, command.kd
        ctrl = command.tau_ff + kp * command.q_des + kd * command.dq_des
        # NaN and inf propagate through the products and the sum, so this one check covers every
        # field: an infinite gain times a zero target is NaN, times any other target inf
        if not math.isfinite(sum(ctrl.tolist())):
            raise FloatingPointError(f"t={self.t:.3f}s: the joint command is not finite")
        self._command = command
        self._servo_law(ctrl, kp, kd, n, check_every=n)

    def _step_delayed(self, command: JointCommand, n: int) -> None:
        """step() with a command delay: the law in Python, one physics step at a time, each
        applying the command sent delay_steps earlier."""
        d, m = self.data, self.model
        if self._servo:
            self._torque_mode()
        qadr, dadr, effort, ctrl = self._qadr, self._dadr, self._effort, d.ctrl
        for _ in range(n):
            self._pending.append(command)
            if len(self._pending) > self.delay_steps:
                self._command = self._pending.popleft()
            tau = self._command.torque(d.qpos[qadr], d.qvel[dadr], effort)
            if not math.isfinite(tau.sum()):       # NaN and inf propagate through the sum
                raise FloatingPointError(f"t={self.t:.3f}s: the joint command is not finite")
            ctrl[:] = tau
            self._end_impulse()
            mujoco.mj_step(m, d)
        self.last_tau = tau
        self._update_fall(n)

    def _end_impulse(self) -> None:
        d = self.data
        if self._impulse_until >= 0 and d.time >= self._impulse_until:
            d.xfrc_applied[self._base, :3] = 0.0
            self._impulse_until = -1.0

    def step_servo(self, q_des: np.ndarray, kp: np.ndarray, kd: np.ndarray, n: int, check_every: int = 1) -> None:
        """A pure PD command (tau_ff = 0, dq* = 0; what a direct position policy sends) held for
        n physics steps, falls checked every `check_every` steps (a body contact is counted as
        lasting those steps). No command delay on this path."""
        if self.delay_steps:
            raise ValueError("step_servo has no command delay; use step()")
        self._servo_law(kp * q_des, kp, kd, n, check_every)

    def _servo_law(self, ctrl: np.ndarray, kp: np.ndarray, kd: np.ndarray, n: int, check_every: int) -> None:
        """The joint law evaluated inside MuJoCo's step, each actuator an affine servo:
        force = ctrl - kp q - kd dq, with ctrl = tau_ff + kp q* + kd dq*, clipped to the effort
        limit. That is tau_ff + kp (q* - q) + kd (dq* - dq), computed every physics step (n
        steps cost one call per `check_every`). MuJoCo's implicitfast integrator treats the
        kd term implicitly, as a motor driver's much faster loop would act: stable at gains an
        explicit 1 ms step would not be."""
        m, d = self.model, self.data
        if not self._servo:
            self._servo_mode()
        gains = kp.tobytes() + kd.tobytes()   # a controller's gains change with its contact pattern only
        if gains != self._servo_gains:
            m.actuator_biasprm[:, 1] = -kp
            m.actuator_biasprm[:, 2] = -kd
            self._servo_gains = gains
        d.ctrl[:] = ctrl
        check_every = max(1, int(check_every))
        k = n if self._impulse_until < 0 else 1     # an impulse ends on its own physics step
        done = 0
        while done < n:
            steps = min(k, check_every, n - done)
            self._mj_step(steps)
            done += steps
            self._update_fall(steps)
            if self._impulse_until >= 0:
                self._end_impulse()
                k = n if self._impulse_until < 0 else 1
        self.last_tau = d.actuator_force.copy()

    def _servo_mode(self) -> None:
        """The actuators as affine servos (force = ctrl - kp q - kd dq, clipped to the effort
        limits), the gains still to be set: `_servo_gains` None says so. (_torque_mode undoes it.)"""
        m = self.model
        self._torque_actuators = (m.actuator_gainprm.copy(), m.actuator_biasprm.copy(), m.actuator_biastype.copy(),
                                  m.actuator_ctrllimited.copy(), m.actuator_forcelimited.copy(),
                                  m.actuator_forcerange.copy())
        m.actuator_gainprm[:, 0] = 1.0
        m.actuator_biastype[:] = mujoco.mjtBias.mjBIAS_AFFINE
        m.actuator_biasprm[:, 0] = 0.0
        m.actuator_ctrllimited[:] = 0
        m.actuator_forcelimited[:] = 1
        m.actuator_forcerange[:] = np.c_[-self._effort, self._effort]
        self._servo = True
        self._servo_gains = None

    def _mj_step(self, steps: int) -> None:
        """`steps` physics steps, the sensors computed on the last one only. Nothing reads them
        in between, and they do not feed the dynamics (same states, bit for bit; a test), but
        the accelerometer asks MuJoCo for the body accelerations and forces, ~6% of a step."""
        m, d = self.model, self.data
        if steps > 1:
            flags = m.opt.disableflags
            m.opt.disableflags = flags | _NO_SENSORS
            try:
                mujoco.mj_step(m, d, steps - 1)
            finally:
                m.opt.disableflags = flags
        mujoco.mj_step(m, d, 1)

    def _torque_mode(self) -> None:
        """Back to plain torque motors (the delayed path computes the law itself)."""
        m = self.model
        (m.actuator_gainprm[:], m.actuator_biasprm[:], m.actuator_biastype[:], m.actuator_ctrllimited[:],
         m.actuator_forcelimited[:], m.actuator_forcerange[:]) = self._torque_actuators
        self._servo = False

    def push(self, velocity: tuple[float, float] | None = None, impulse: tuple[float, float, float] | None = None,
             duration: float = 0.1) -> None:
        """A velocity kick (m/s added to the base's world linear velocity in one step) or an
        impulse (N s on the base, applied as a constant force over `duration`): docs/metrics.md."""
        if velocity is not None:
            v = np.zeros(3)
            v[: len(velocity)] = velocity
            self.data.qvel[0:3] += v
        if impulse is not None:
            self.data.xfrc_applied[self._base, :3] = np.asarray(impulse, dtype=float) / duration
            self._impulse_until = self.t + duration

    # --- reading -----------------------------------------------------------------------------
    def state(self) -> RobotState:
        d = self.data
        contact, force = self.foot_contacts()
        if self._state_slices is not None:
            buf = np.concatenate((d.qpos, d.qvel, d.sensordata))
            pos, quat, lin, ang, q, dq, gyro, acc = self._state_slices
            return RobotState(t=self.t, base_pos=buf[pos], base_quat=buf[quat], base_lin_vel=buf[lin],
                              base_ang_vel=buf[ang], q=buf[q], dq=buf[dq], imu_gyro=buf[gyro], imu_acc=buf[acc],
                              foot_contact=contact, foot_force=force, tau=self.last_tau.copy())
        return RobotState(
            t=self.t,
            base_pos=d.qpos[0:3].copy(), base_quat=d.qpos[3:7].copy(),
            base_lin_vel=d.qvel[0:3].copy(), base_ang_vel=d.qvel[3:6].copy(),
            q=d.qpos[self._qadr].copy(), dq=d.qvel[self._dadr].copy(),
            imu_gyro=d.sensordata[self._gyro_adr:self._gyro_adr + 3].copy(),
            imu_acc=d.sensordata[self._acc_adr:self._acc_adr + 3].copy(),
            foot_contact=contact, foot_force=force, tau=self.last_tau.copy(),
        )

    def foot_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per foot: touching the ground, and the total normal force (N) (_foot_ground_forces)."""
        contact = [False] * self._nfeet
        force = [0.0] * self._nfeet
        for foot, fz, _ in self._foot_ground_forces():
            contact[foot] = True
            force[foot] += fz
        return np.array(contact), np.array(force)

    def _foot_ground_forces(self) -> list[tuple[int, float, int]]:
        """(foot, normal force, contact index) for each active contact between a foot and the ground.

        The normal force is read from the constraint forces as mj_contactForce decodes it: with
        pyramidal cones the sum of the contact's 2 (condim - 1) edge forces, with elliptic ones
        (and a frictionless contact) its first row; 0 for a contact without constraint rows. In
        Python lists: a handful of contacts, read every tick (4x faster than the same in numpy)."""
        d = self.data
        ncon = d.ncon
        if not ncon:
            return []
        con = d.contact
        efc = d.efc_force.tolist()
        is_ground, foot_of, pyramidal = self._is_ground_list, self._foot_of_geom_list, self._pyramidal
        rows = []
        for i, ((g1, g2), adr, dim) in enumerate(zip(con.geom[:ncon].tolist(), con.efc_address[:ncon].tolist(),
                                                     con.dim[:ncon].tolist())):
            foot = foot_of[g2 if is_ground[g1] else (g1 if is_ground[g2] else -1)]
            if foot >= 0:
                fz = 0.0 if adr < 0 else (sum(efc[adr:adr + 2 * (dim - 1)]) if pyramidal and dim > 1 else efc[adr])
                rows.append((foot, fz, i))
        return rows

    def com(self) -> np.ndarray:
        """Whole-body centre of mass (world)."""
        return self.data.subtree_com[self._base].copy()

    def support_points(self) -> np.ndarray:
        """Ground-contact points of the feet now on the ground (k x 3): point feet give their
        site, flat soles their four corners (docs/metrics.md's support polygon)."""
        contact, _ = self.foot_contacts()
        if self._sole_corners is None:
            self._sole_corners = [f.sole_corners() if f.type == "flat" else None for f in self.robot.spec.feet]
        pts = []
        for i, corners in enumerate(self._sole_corners):
            if not contact[i]:
                continue
            sid = self.robot.foot_site_ids[i]
            pos = self.data.site_xpos[sid]
            if corners is not None:
                pts.extend(pos + corners @ self.data.site_xmat[sid].reshape(3, 3).T)
            else:
                pts.append(pos.copy())
        return np.array(pts).reshape(-1, 3)

    def _contact_feet(self) -> np.ndarray:
        """Per active contact: the index of the foot it puts on the ground, -1 for any other."""
        geoms = self.data.contact.geom[: self.data.ncon]
        g1, g2 = geoms[:, 0], geoms[:, 1]
        other = np.where(self._is_ground[g1], g2, np.where(self._is_ground[g2], g1, -1))
        return self._foot_of_geom[other]          # -1 (the table's last entry) for no foot

    def center_of_pressure(self) -> np.ndarray | None:
        """Centre of pressure of the feet's ground contacts (x, y), None in flight; in Python lists
        (_foot_ground_forces), as this runs every tick of a biped's metrics."""
        rows = self._foot_ground_forces()
        if not rows:
            return None
        pos = self.data.contact.pos[:self.data.ncon, :2].tolist()
        total, mx, my = 0.0, 0.0, 0.0
        for _, fz, i in rows:
            total += fz
            mx += fz * pos[i][0]
            my += fz * pos[i][1]
        return np.array([mx / total, my / total]) if total > 1e-6 else None

    def base_height(self) -> float:
        """Base height above the terrain directly under it."""
        x, y, z = self.data.qpos[0:3]
        return float(z - self.terrain.height(x, y))

    def fell(self) -> str | None:
        """None while upright, else the reason the run counts as a fall (docs/metrics.md)."""
        return self._fall_reason

    def _update_fall(self, steps: int = 1, pose: list | None = None, bad: int | None = None) -> None:
        # Runs after every physics step (or every `check_every` of step_servo): kept to scalar
        # arithmetic where it can be, since on the direct env it was a third of the Python time.
        # `pose` (qpos[0:7] as floats) and `bad` (bad_contact_count()): what a caller that has
        # read them already (envs/servo_batch.py) passes
        if self._fall_reason is not None:
            return
        x, y, z, _, qx, qy, _ = self.data.qpos[0:7].tolist() if pose is None else pose
        height = z if self._flat else z - self.terrain.height(x, y)
        if height < self._fall_height:
            self._fall_reason = f"base height {height:.3f} m below fall height {self._fall_height} m"
            return
        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)   # R[2, 2] of the base rotation
        if cos_tilt < self._cos_tilt_fall:
            self._fall_reason = f"base tilt {np.degrees(np.arccos(np.clip(cos_tilt, -1, 1))):.0f} deg above 57 deg"
            return
        # a ground contact of a geom not allowed there: one lookup per contact in a per-pair table
        touching = (self.bad_contact_count() if bad is None else bad) > 0
        self._body_contact_s = self._body_contact_s + steps * self.dt if touching else 0.0
        if self._body_contact_s > BODY_CONTACT_FALL_S:
            self._fall_reason = f"a non-foot body touched the ground for more than {BODY_CONTACT_FALL_S} s"

    def bad_contact_count(self) -> int:
        """Ground contacts of robot geoms not allowed there (the collision reward term; the
        names are in `ground_contacts`)."""
        ncon = self.data.ncon
        if not ncon:
            return 0
        bad = self._bad_pair
        return sum(bad[g1][g2] for g1, g2 in self.data.contact.geom[:ncon].tolist())

    def ground_contacts(self) -> list[str]:
        """Names of the robot geoms touching the ground now (for checks and debugging)."""
        d, m = self.data, self.model
        names = []
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if g1 in self._ground:
                names.append(m.geom(g2).name)
            elif g2 in self._ground:
                names.append(m.geom(g1).name)
        return names


def _collide(m: mujoco.MjModel, i: int, j: int) -> bool:
    """MuJoCo's contype/conaffinity filter for geoms i and j."""
    return bool((m.geom_contype[i] & m.geom_conaffinity[j]) or (m.geom_contype[j] & m.geom_conaffinity[i]))


def _geom_mixing(m: mujoco.MjModel) -> bool:
    """Whether contacts mix their parameters per geom as sync_contact_pairs does (MuJoCo 3.3-4.0:
    solmix is a geom attribute; 4.1 moved it to the options)."""
    return hasattr(m, "geom_solmix")


def _with_ground_pairs(spec: mujoco.MjSpec, model: mujoco.MjModel, ground_names: list[str]) -> mujoco.MjModel:
    """The model with its robot-ground contacts as explicit <pair>s, where every contact it can
    make is one (as in every robot here), else the model as it is.

    MuJoCo then skips its broad phase: 1.1 us of LittleDog's 11.3 us physics step. The pairs are
    the ones the broad phase would find, in the order it gives them (by robot body, then geom),
    and `sync_contact_pairs` gives them the parameters MuJoCo mixes from the two geoms, so the
    contacts and the simulation are the same to the bit (tests/test_simulator.py). A model
    whose robot geoms touch each other, with excludes or pairs of its own, or a MuJoCo whose
    mixing rule this does not know, keeps its broad phase."""
    m = model
    if not _geom_mixing(m):
        return model
    ground = [m.geom(n).id for n in ground_names]
    robot = [g for g in range(m.ngeom) if g not in ground and (m.geom_contype[g] or m.geom_conaffinity[g])]
    if (m.npair or m.nexclude or any(m.geom_bodyid[g] != 0 for g in ground)
            or any(_collide(m, i, j) for i in robot for j in robot if i < j)
            or any(_collide(m, i, j) for i in ground for j in ground if i < j)):
        return model
    # the broad phase's order: body pairs (world, body) by body, then geom by geom within them
    pairs = [(g, r) for body in sorted({int(m.geom_bodyid[r]) for r in robot})
             for g in ground for r in robot if m.geom_bodyid[r] == body and _collide(m, g, r)]
    if not pairs or len(pairs) > 64:     # many pairs: the broad phase's pruning pays for itself
        return model
    for g, r in pairs:
        spec.add_pair(geomname1=m.geom(g).name, geomname2=m.geom(r).name)
    for geom in spec.geoms:
        geom.contype = geom.conaffinity = 0
    paired = spec.compile()
    sync_contact_pairs(paired)
    return paired


def sync_contact_pairs(m: mujoco.MjModel) -> None:
    """Give each explicit pair the contact parameters MuJoCo mixes for a dynamic contact of its
    two geoms (engine_collision_driver.c, mj_contactParam): from the geom of higher priority, or
    at equal priority the larger condim, gap, margin and frictions, and solref / solimp weighted
    by solmix (solref's direct form, negative, takes the smaller), in numpy over the pairs with
    MuJoCo's arithmetic per pair. Call it after changing a geom's contact parameters
    (envs/randomization.py writes the pairs' friction itself, at every reset)."""
    if not m.npair:
        return
    g1, g2 = m.pair_geom1, m.pair_geom2
    m.pair_margin[:] = np.maximum(m.geom_margin[g1], m.geom_margin[g2])
    m.pair_gap[:] = np.maximum(m.geom_gap[g1], m.geom_gap[g2])
    s1, s2 = m.geom_solmix[g1], m.geom_solmix[g2]
    ok1, ok2 = s1 >= mujoco.mjMINVAL, s2 >= mujoco.mjMINVAL
    with np.errstate(divide="ignore", invalid="ignore"):
        weighted = s1 / (s1 + s2)
    mix = np.where(ok1 & ok2, weighted, np.where(~ok1 & ~ok2, 0.5, np.where(ok1, 1.0, 0.0)))[:, None]
    r1, r2 = m.geom_solref[g1], m.geom_solref[g2]
    standard = ((r1[:, 0] > 0) & (r2[:, 0] > 0))[:, None]
    solref = np.where(standard, mix * r1 + (1 - mix) * r2, np.minimum(r1, r2))
    solimp = m.geom_solimp[g1] * mix + m.geom_solimp[g2] * (1 - mix)
    friction = np.maximum(m.geom_friction[g1], m.geom_friction[g2])
    condim = np.maximum(m.geom_condim[g1], m.geom_condim[g2])
    # at different priorities the higher one's geom gives everything but gap and margin
    p1, p2 = m.geom_priority[g1], m.geom_priority[g2]
    ranked = p1 != p2
    if ranked.any():
        top = np.where(p1 > p2, g1, g2)
        solref[ranked], solimp[ranked] = m.geom_solref[top[ranked]], m.geom_solimp[top[ranked]]
        friction[ranked], condim[ranked] = m.geom_friction[top[ranked]], m.geom_condim[top[ranked]]
    m.pair_dim[:] = condim
    m.pair_solref[:] = solref
    m.pair_solimp[:] = solimp
    m.pair_friction[:] = friction[:, [0, 0, 1, 2, 2]]     # slide, slide, spin, roll, roll


def _add_scenery(spec: mujoco.MjSpec, scale: float) -> None:
    """Floor material, sky and light: only what rendering needs."""
    spec.add_texture(name="stridelab_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                     rgb1=[0.32, 0.36, 0.40], rgb2=[0.26, 0.29, 0.33], mark=mujoco.mjtMark.mjMARK_EDGE,
                     markrgb=[0.45, 0.5, 0.55])
    mat = spec.add_material(name="stridelab_floor", texrepeat=[1.0 / max(scale, 0.05), 1.0 / max(scale, 0.05)],
                            reflectance=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "stridelab_grid"
    spec.add_texture(name="stridelab_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, width=64, height=64,
                     rgb1=[0.55, 0.68, 0.82], rgb2=[0.95, 0.96, 0.98])
    spec.worldbody.add_light(name="stridelab_sun", pos=[0, 0, 10 * scale + 2], dir=[0.2, 0.3, -1.0],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.8, 0.8, 0.8], castshadow=0)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960


def _as_slice(addresses) -> "slice | np.ndarray":
    """A slice for contiguous addresses (indexing with it gives a view), else the index array."""
    a = np.asarray(addresses, dtype=int)
    if len(a) and np.array_equal(a, np.arange(a[0], a[0] + len(a))):
        return slice(int(a[0]), int(a[0]) + len(a))
    return a
