"""ReferenceController: the model-based baseline (gait -> footholds -> convex MPC -> whole-body QP).

Every control tick (500 Hz by default), one `act`, one method per stage:

    state -> RobotDynamics (Pinocchio)
          -> _schedule_contacts   gait, contact pattern (a crawl waits for its CoM, a biped settles)
          -> _body_reference      the command integrated in the heading; crawl shifts, biped DCM
          -> _swing_feet          footholds (Raibert / capture point; DCM on bipeds), swing samples
          -> _mpc_stage           the convex MPC at its rate
          -> _planned_wrenches    this tick's forces and moments from the plan
          -> _wbc_references      the QP's task references, stance feet, task weights
          -> _wbc_stage           the whole-body QP -> JointCommand (tau_ff from the QP, plus
                                  low-gain joint targets integrated from its qdd), or a fallback

Gait-specific strategies are their own units, asked by the stages: `StaticCrawl`
(control/crawl.py: a crawl's CoM shifts and lift gating) and `DcmStepping` (control/biped.py: a
biped's ramped command, velocity integral, DCM reference and capture-point footholds); the
quadrupeds' footholds are mpc/footholds.py's FootholdPlanner.

Nothing here names a robot: feet, masses, heights, gains and gaits come from the spec.

Faults and fallbacks (counted in `qp_failures`, logged once each):
- MPC solve fails -> keep the last good force plan (shifted in time); after
  `max_consecutive_mpc_failures` in a row, switch the gait to `stand`, share the weight evenly
  over the stance feet and let the QP's base tasks lead until a solve succeeds again.
- WBC infeasible -> solved again without the torque-limit rows, torques clipped (what the motors
  do anyway); if that fails too, stance legs apply the planned forces through J^T (tau = -J^T f)
  and swing legs a joint PD to their last targets; after `max_consecutive_wbc_failures`, stand.
- A NaN in the state raises ControllerFault (the run stops with that message).
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from stridelab.models import Command, JointCommand, Robot, RobotState, solve_time_log
from stridelab.models.contact import ContactLimits
from stridelab.mpc import (Contact, FootholdPlanner, GaitScheduler, MPCConfig, NonlinearMPCConfig,
                           SwingTrajectory, foot_roles, make_gait, make_mpc)
from stridelab.mpc.terrain_footholds import TerrainPlanningConfig
from stridelab.wbc import WBCConfig, WholeBodyQP, make_robot_dynamics
from stridelab.wbc.tasks import (BaseOrientationTask, BasePositionTask, ForceTrackingTask, PostureTask,
                                 SwingFootTask)

from .base import Controller, ControllerFault
from .biped import DcmStepping
from .crawl import StaticCrawl
from .terrain_stage import TerrainStage

log = logging.getLogger("stridelab.control")
GRAVITY = 9.81


@dataclass
class ReferenceConfig:
    """Every number of the reference controller. Lengths are shares of the robot's nominal base
    height where they scale with the robot; the comments say what each was measured against."""

    # --- rates ---------------------------------------------------------------------------------
    control_dt: float = 0.002                # the QP runs every control tick (500 Hz)
    mpc_every: int = 12                      # control ticks per MPC solve (24 ms at 500 Hz)
    # True: a due MPC is solved in `after_command`, after the tick's command went out, and its
    # plan is used from the next tick on (the same plan, from the same state, one tick later).
    # The deploy runner sets it (sdk/deploy.py): there a tick that also solved the MPC took
    # longer than the 2 ms between LowStates and every such tick missed one (T1: 8% of them).
    defer_mpc: bool = False

    # --- MPC (quadrupeds; bipeds use mpc_biped) ---------------------------------------------------
    mpc: MPCConfig = field(default_factory=MPCConfig)
    # which MPC plans the forces: "convex" (ConvexMPC) or "nonlinear" (NonlinearMPC: the exact
    # rotation dynamics by a real-time SQP, mpc/nonlinear_mpc.py); both read `mpc` (or `mpc_biped`)
    mpc_kind: str = "convex"
    mpc_nonlinear: NonlinearMPCConfig = field(default_factory=NonlinearMPCConfig)
    # bipeds: the hardware-tuned weights of the force-and-moment biped MPC (as published for the Hector biped);
    # Cheetah's soft position weights let a humanoid's CoM drift over its toes and tip
    # Horizon 10 x 60 ms = 0.6 s: a biped's plan must see the next support. With 10 x 25 ms the
    # plan of the double support before a lift never saw the single support coming, kept half the
    # weight on the lifting foot until its last tick, and the step change at lift-off spun the
    # trunk (measured: 40 rad/s^2 of yaw in the QP within 10 ms of lift-off). Seeing it, the MPC
    # shifts the weight itself under its CoP limits (a ZMP preview); 15 x 40 ms steps as well
    # but costs 1.5x the solve time.
    mpc_biped: MPCConfig = field(default_factory=lambda: MPCConfig(
        horizon=10, dt=0.06,
        # Hector's weights, but 50 (not 10) on the horizontal velocity: with the DCM reference
        # the velocity carries the DCM error; at 10 the plan put its force off to later steps
        # (each re-solve applied the small first one) and the CoM lagged the LIPM's sway
        q_weights=(150.0, 150.0, 250.0, 100.0, 100.0, 500.0, 1.0, 1.0, 5.0, 50.0, 50.0, 1.0)))
    wbc: WBCConfig = field(default_factory=WBCConfig)
    # The QP's joint-limit rows on a biped, at every joint but these (names containing one of the
    # words). The T1 stands and walks on bent knees with flat soles, which needs more dorsiflexion
    # than the ankle pitch's -0.40 rad stop, and rests on it (60% of ticks at 0.3 m/s, up to
    # 0.019 rad past it; the stop's reaction is ankle torque the 20 N m motor lacks). With a row
    # there the QP keeps the ankle off the stop, asks the motor for that torque instead, and the
    # T1 falls within 2.3 s, stepping or walking (measured; with the trunk at 0.65 m it walks,
    # 23% slow, 14% of ticks on the stop). The other joints keep theirs: without them a stance
    # knee, delayed by a 2 ms command latency (a robot's, or a bridge's over DDS), straightened
    # 0.12 rad past its stop and tripped the deploy runner's joint-limit check at 13 s.
    biped_joint_limit_rows: bool = True
    biped_joint_limit_free: tuple = ("ankle_pitch",)
    # A gait's own trunk pitch (its spec's `trunk_pitch`, e.g. the T1's walking lean) is taken at
    # this rate (rad/s) while the biped settles into the gait, and the home pose's given back
    trunk_pitch_rate: float = 0.5
    mu: float = 0.4                          # friction coefficient assumed by MPC and QP
    sole_margin_share: float = 0.2           # CoP limits inset from the sole's edges (flat feet)

    # --- footholds and swing ------------------------------------------------------------------
    swing_height_share: float = 0.2          # swing apex / base height (a gait may set its own)
    reach_share: float = 0.45                # foothold clamp radius / base height
    foothold_gain: float = 0.03              # Raibert gain on the velocity error (quadrupeds, s)
    early_contact_after: float = 0.6         # swing progress after which measured contact = stance
    touchdown_depth_share: float = 0.02      # swings end this far (/ height) below the ground so
                                             # the foot really lands when its stance begins
    # flat soles land flat and early at that depth (0.07 s early in the humanoid runs: every step came up
    # short and the gait walked ~20 % under its command); 3 mm is enough for them
    flat_touchdown_depth_share: float = 0.005
    # --- body reference -----------------------------------------------------------------------
    max_position_error_share: float = 0.15   # the integrated position reference stays this close

    # --- static crawl (the LittleDog seed's stance control) ------------------------------------
    crawl_margin_share: float = 0.12         # CoM margin inside the support triangle / height
    crawl_ready_share: float = 0.5           # lift only once this share of the margin is reached
    crawl_max_hold_s: float = 0.3            # ... or after waiting this long for it
    crawl_reach_share: float | None = 0.6   # each staying foot within this (/ height) of its hip
                                             # after a shift (_crawl_project); None: no such bound
    # quadrupeds on a heightfield: footholds from the terrain-quality map, swings that clear it, the
    # pitch from the feet (control/terrain_stage.py); no effect on the plane
    terrain_planning: TerrainPlanningConfig = field(default_factory=TerrainPlanningConfig)

    # --- bipeds ---------------------------------------------------------------------------------
    # Body reference moved this far toward the stance foot. Off (0): with a horizon that sees the
    # next single support the MPC shifts the weight where its CoP limits need it; on top of that
    # the sway (0.6) overshot and the biped fell stepping in place within 3-7 s.
    biped_sway_share: float = 0.0
    biped_sway_tau: float = 0.08             # ... filtered with this time constant (s)
    # the T1's home pose has its CoM 5 cm ahead of the soles; with the CoP held at the toe by a
    # 20 N m ankle the shift back over the soles takes ~0.6 s
    biped_settle_s: float = 1.0
    # A biped that starts off balance first re-centres in double support. The deploy runner hands
    # over after a PD-held prepare pose: the T1 then has its CoM 6.2 cm ahead of the sole centres
    # and still tipping forward (trunk pitch 0.095 rad, not the home 0.05), beyond the 5.2 cm CoP
    # reach one 20 N m ankle has under the whole weight, so with the single-support limits the
    # QP's CoP stayed behind the CoM and the robot fell forward in 1 s (measured, with ground
    # truth as with the estimator). Re-centring starts when the DCM is outside the single-support
    # CoP limits around the feet's centre and plans with double support over the whole horizon
    # and the double-support CoP limits (each ankle carries half the weight); it ends once the DCM
    # is within `biped_recentre_share` of those single-support limits, and the settle below starts
    # then. A start inside them (the home keyframe at rest: 4.2 cm) does not re-centre.
    biped_recentre_share: float = 0.5
    biped_recentre_max_s: float = 3.0        # then the settle starts anyway (logged once)
    # Catching a sideways push in double support. Undisturbed, the T1's DCM stays 3.6-4.4 cm inside
    # the foot that is to carry the next single support (walking, sidestepping, turning, stepping in
    # place). A push that carries it past that foot's centre line cannot be caught by the coming
    # step, which would have to cross over (the kick-sweep falls). The lift then waits, the feet
    # staying down with the double-support CoP limits and the body reference at the feet's centre,
    # until the DCM is `biped_catch_release` (m) back inside, at most `biped_catch_max_hold_s`
    # (None: no catch).
    biped_catch_max_hold_s: float | None = 0.6
    biped_catch_release: float = 0.02
    biped_min_width_share: float = 0.75      # feet at least this share of their home distance apart
    # Tandem steps (push recovery): a DCM pushed past the stance foot asks the swing foot to
    # cross its line; beside the stance foot it stops at biped_min_width_share, but landing a
    # sole length plus this clearance (/ base height) ahead of the stance sole it may come this
    # share of the home foot distance to the stance foot's line. None: never. Measured on the
    # T1 walking 0.2 m/s, 0.3 m/s side kicks at 3.8 and 4.6-5.6 s and -0.3 m/s at 5.0, 5.6,
    # 6.2 s (20 runs, both arm variants): 0.25 survived all; 0.2 and 0.3 fell in one or two,
    # 0.4 in two of four; without tandem steps 7 of 16 fell. The swing path is the straight
    # one: in plan view the swing sole passes up to 3.4 cm over the stance sole's toe corner
    # (the MJCF has no self-collision), both soles down they stay >= 1 cm apart.
    biped_tandem_width_share: float | None = 0.25
    biped_sole_clearance_share: float = 0.03
    # The longest swing step, from its lift-off place (/ base height; None: no limit). After a
    # tandem step the trailing foot starts a sole length behind the stance foot, and the DCM's
    # landing place came to 0.46-0.60 m away: the T1's foot dragged, both knees locked straight
    # and it fell (kick sweep, benchmarks/kick_sweep.py: 37 of 40 kicks survived). 0.5 (0.33 m):
    # 39 of 40, 0.45: 39, 0.55: 38; the rested variant 40 of 40 with and without.
    biped_max_step_share: float | None = 0.5
    biped_step_gain: float = 1.0             # share of the DCM's orbit error a step corrects
    # share of the sole's CoP range the step planner credits to the stance ankle. 0.3 measured:
    # a 0.3 m/s side kick during a 0.2 m/s walk survived when it came mid-swing (5.3 s) and
    # fell when it came at a touch-down (5.0 s, as with 0); 0.3 m/s walking unchanged
    biped_ankle_share: float = 0.3
    biped_accel: float = 0.15                # command ramp (m/s^2; rad/s^2 for the yaw rate)
    biped_velocity_ki: float = 0.3           # 1/s, integral of the velocity error into the steps
    biped_velocity_int_max: float = 0.1      # m/s, bound of that integral (0.2 wound up: 0.4 m/s)
    body_height_rate: float = 0.05           # m/s, rate at which a new body height is taken

    # --- QP task gains and weights ----------------------------------------------------------
    base_kp: float = 100.0
    base_kd: float = 20.0
    orientation_kp: float = 150.0
    orientation_kd: float = 20.0
    # ... on a biped: critically damped (kd = 2 sqrt(kp)). At the quadrupeds' 150 / 20 the T1's
    # walk fell to a 2 or 4 ms command latency (a bridge's over DDS, a robot's) in 2 of 4 deploy
    # runs, pitching forward at 12-15 s; at 300 / 35 it walked all 6 runs up to 6 ms, survives
    # 0.5 m/s kicks at 4 of 8 gait phases (3 before) and sways less, but walks ~5% slower
    biped_orientation_kp: float = 300.0
    biped_orientation_kd: float = 35.0
    swing_kp: float = 600.0
    swing_kd: float = 50.0
    swing_weight: float = 100.0
    # Dynamic gaits are led by the MPC: the QP tracks its forces (weight 1) and the base tasks
    # only correct around its plan. A PD-led QP on a robot as tall as its footprint (Ji-Dog 8)
    # pitched the base and pushed backward against the MPC's plan. Static gaits (crawl) are a
    # CoM-placement problem: there the base position task leads.
    base_weight: float = 1.0
    force_weight: float = 1.0
    mpc_feedforward: float = 1.0             # share of the MPC's planned base acceleration fed forward
    static_base_weight: float = 10.0
    static_force_weight: float = 1e-2
    # ... and there the stance feet's tangential forces cost this much (ForceTrackingTask: pulled
    # nearly to zero, toward a small load share of the plan's total). Measured at LittleDog's
    # earlier 1.6 s crawl period, from home and 7 perturbed starts (joints +-0.02 rad), the 30 s
    # crawl's leg-up margin: 1.4 to -8.1 mm without; 5.8 mm or more with 2 (3: 7.5 or more; 1 and
    # 5: a fall each). The stand -> crawl -> trot script from home and 4 such starts: 3 falls of 5
    # without, none with 2 (3: 1 fall; 2.5 falls from home).
    static_tangential_weight: float = 2.0
    static_mpc_feedforward: float = 0.0
    # A weak posture pull: it also penalises joint accelerations, and a strong one makes the QP
    # heave the whole base to lend a swinging foot its acceleration (seen as hopping).
    posture_weight: float = 1e-5
    posture_kp: float = 20.0
    # joints that belong to no leg (arms, waist, head) hold the variant's pose this much harder
    upper_body_posture_factor: float = 1e5

    # --- joint-level gains around the QP's integrated targets (shares of the spec's gains) ------
    stance_kp_share: float = 0.0
    stance_kd_share: float = 0.3
    swing_kp_share: float = 0.5
    swing_kd_share: float = 0.5

    # --- faults -----------------------------------------------------------------------------------
    max_consecutive_mpc_failures: int = 5
    max_consecutive_wbc_failures: int = 25


@dataclass
class _Tick:
    """What the stages of one `ReferenceController.act` tick hand on to the next."""
    dt: float
    dyn_ms: float                       # the dynamics update's wall time
    gait: object = None                 # the scheduler's gait this tick
    contact: np.ndarray | None = None   # scheduled stance per foot
    progress: list | None = None        # swing progress per foot (< 0: stance)
    in_contact: list | None = None
    n_down: int = 0
    command: Command | None = None      # the command the body follows (zeroed, ramped)
    Rz: np.ndarray | None = None        # the heading reference
    v_cmd: np.ndarray | None = None     # the commanded velocity in the world
    ground: float = 0.0                 # terrain height under the robot


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ReferenceController(Controller):
    def __init__(self, robot: Robot, gait: str = "trot", config: ReferenceConfig | None = None, terrain=None):
        self.robot = robot
        self.spec = robot.spec
        self.config = config or ReferenceConfig()
        cfg = self.config
        self.control_dt = cfg.control_dt
        self.dyn = make_robot_dynamics(robot, cfg.wbc.backend)
        # the plane z = 0 is what no terrain means (footholds and ground height at 0): a flat
        # Terrain is dropped, so that no tick asks it for heights
        self.terrain = None if terrain is None or getattr(terrain, "kind", None) == "flat" else terrain
        self.n_feet = len(self.spec.feet)
        self.mass = robot.mass
        self.h_nominal = self.spec.nominal_base_height

        # nominal feet in the base frame, from the home pose
        home = robot.home_qpos()
        q, _ = robot.mj_to_pin(home, np.zeros(robot.nv))
        data = robot.pin_model.createData()
        pin.framesForwardKinematics(robot.pin_model, data, q)
        base = data.oMi[1]
        # the body's reference attitude: the home pose's roll and pitch (a humanoid's trunk leans)
        rpy_home = pin.rpy.matrixToRpy(base.rotation)
        self.home_roll_pitch = np.array([rpy_home[0], rpy_home[1]])
        self._home_pitch = float(rpy_home[1])
        self.R_home_tilt = pin.rpy.rpyToMatrix(rpy_home[0], rpy_home[1], 0.0)
        self.nominal_feet = np.array([base.actInv(data.oMf[f]).translation for f in robot.foot_frame_ids])
        # Footholds are planned around the hips (FACTS: p = p_hip + v T/2 + ...): x of each leg's
        # first joint, y of the home foot (a hip-roll axis sits inboard of the foot).
        self.foothold_nominal = self.nominal_feet.copy()
        for i, foot in enumerate(self.spec.feet):
            first = robot.pin_model.getJointId(foot.joints[0])
            self.foothold_nominal[i, 0] = base.actInv(data.oMi[first]).translation[0]
        self.base_height_above_feet = float(-self.nominal_feet[:, 2].mean())
        self.roles = foot_roles(self.spec, self.nominal_feet)
        self.scheduler = GaitScheduler(make_gait(gait, self.spec), self.roles,
                                       settle_before_first_lift=self.spec.kind == "biped")
        self.biped = self.spec.kind == "biped"
        self.any_flat = any(f.type == "flat" for f in self.spec.feet)
        self.crawl = StaticCrawl(cfg, self.h_nominal, self.foothold_nominal, self.control_dt)
        self.footholds = FootholdPlanner(self.foothold_nominal, self.h_nominal, cfg.reach_share * self.h_nominal,
                                         k_velocity=cfg.foothold_gain)
        self.terrain_stage = TerrainStage.for_controller(self, cfg.terrain_planning)
        limits = self._make_contact_limits(q, data)
        # bipeds step by the LIPM's DCM (capture point): control/biped.py
        self.stepping = DcmStepping(cfg, self.spec, self.nominal_feet, self.h_nominal, limits)
        self.mpc_config = cfg.mpc_biped if self.spec.kind == "biped" else cfg.mpc
        self.mpc = make_mpc(cfg.mpc_kind, self.mass, self.mpc_config, cfg.mpc_nonlinear)
        self.wbc = self._make_wbc()
        self.leg_joints = [np.array([self.spec.joint_names.index(j) for j in f.joints]) for f in self.spec.feet]
        self._logged: set[str] = set()
        self._gains: dict = {}           # contact pattern -> the joint gains (_joint_command)
        self.reset_counters()

    def _make_contact_limits(self, q, data) -> ContactLimits:
        """One contact model for plan and execution, sole limits from the spec, the CoP bounded by
        what the ankles can hold (single support); sets `limits_single` and `limits_double`."""
        cfg = self.config
        limits = ContactLimits.for_spec(self.spec, cfg.sole_margin_share, mu=cfg.mu)
        self._limit_cop_by_torque(limits, q, data)
        cfg.mpc.contact = cfg.mpc_biped.contact = cfg.wbc.contact = limits
        # Flat soles in double support (standing, re-centring): each ankle holds its moment under
        # half the weight, so the CoP reaches twice as far (up to the sole's margin). Used only
        # while the whole MPC horizon is in double support (see _select_contact_limits).
        self.limits_single = self.limits_double = limits
        if any(f.type == "flat" for f in self.spec.feet) and self.n_feet == 2:
            self.limits_double = ContactLimits.for_spec(self.spec, cfg.sole_margin_share, mu=cfg.mu)
            self._limit_cop_by_torque(self.limits_double, q, data, load_share=0.5)
        return limits

    def _make_wbc(self) -> WholeBodyQP:
        """The whole-body QP and its tasks (a biped's joint-limit rows: `biped_joint_limit_rows`,
        none at the joints `biped_joint_limit_free` names)."""
        cfg = self.config
        self.tasks = [
            BaseOrientationTask(cfg.biped_orientation_kp if self.biped else cfg.orientation_kp,
                                cfg.biped_orientation_kd if self.biped else cfg.orientation_kd, cfg.base_weight),
            BasePositionTask(cfg.base_kp, cfg.base_kd, cfg.base_weight),
            SwingFootTask(cfg.swing_kp, cfg.swing_kd, cfg.swing_weight,
                          leg_dofs=[6 + np.array([self.spec.joint_names.index(j) for j in f.joints])
                                    for f in self.spec.feet]),
            PostureTask(cfg.posture_kp, 2 * np.sqrt(cfg.posture_kp), cfg.posture_weight,
                        joint_weights=self._posture_joint_weights()),
            ForceTrackingTask(cfg.force_weight),
        ]
        wbc_config = cfg.wbc
        if self.biped and not cfg.biped_joint_limit_rows:
            wbc_config = replace(cfg.wbc, joint_limit_horizon=None)
        elif self.biped and cfg.biped_joint_limit_free:
            free = tuple(j for j, name in enumerate(self.spec.joint_names)
                         if any(word in name for word in cfg.biped_joint_limit_free))
            wbc_config = replace(cfg.wbc, joint_limit_free=free)
        return WholeBodyQP(self.dyn, self.tasks, self.spec.effort, self.mass, wbc_config)

    def _limit_cop_by_torque(self, limits, q, data, load_share: float = 1.0) -> None:
        """Flat soles: a centre of pressure is only reachable if the leg's motors can hold the
        moment it needs with the whole weight (`load_share` of it) on that foot. A sole moment M
        loads the leg joints by J_angular^T M; the largest |My|, |Mx| the efforts allow, over the
        load, bound the toe/heel and side limits (the T1's 20 N m ankle under 310 N: 6.5 cm, not
        the sole's 9)."""
        flat = [i for i, f in enumerate(self.spec.feet) if f.type == "flat"]
        if not flat:
            return
        model = self.robot.pin_model
        pin.computeJointJacobians(model, data, q)
        weight = load_share * self.mass * GRAVITY
        for i in flat:
            J = pin.getFrameJacobian(model, data, self.robot.foot_frame_ids[i], pin.LOCAL)[3:6]
            idx = 6 + np.array([self.spec.joint_names.index(j) for j in self.spec.feet[i].joints])
            effort = self.spec.effort[idx - 6]
            for axis, attr in ((1, ("toe", "heel")), (0, ("half_width",))):
                load = np.abs(J[axis, idx])          # joint torque per N m of sole moment
                reach = np.min(effort[load > 1e-6] / load[load > 1e-6]) / weight
                for name in attr:
                    setattr(limits, name, min(getattr(limits, name), (1.0 - self.config.sole_margin_share) * reach))

    def _posture_joint_weights(self) -> np.ndarray:
        in_leg = {j for f in self.spec.feet for j in f.joints}
        return np.array([1.0 if j in in_leg else self.config.upper_body_posture_factor
                         for j in self.spec.joint_names])

    # --- lifecycle ---------------------------------------------------------------------------
    def reset_counters(self) -> None:
        self.qp_failures = 0
        self.mpc_failures = 0
        self.wbc_failures = 0
        self.mpc_times = solve_time_log()
        self.wbc_times = solve_time_log()

    def reset(self, state: RobotState) -> None:
        self.mpc.reset()
        self.wbc.reset()
        self.dyn.update(state)
        self.tick = 0
        self.t = 0.0
        self.scheduler.restart()
        gait = self.scheduler.gait
        settle = self.scheduler.settle_before_first_lift and gait.duty < 1
        self.scheduler.phase = self.scheduler.start_phase() if settle else 0.0
        self.yaw_des = state.yaw
        self.p_des = self.dyn.com.copy()
        self.p_des[2] = state.base_pos[2]
        if self.spec.kind == "biped":
            # a biped balances over the middle of its soles: the T1's home pose leaves its CoM
            # 5 cm ahead of them, at the edge of what one ankle can hold in single support
            self.p_des[:2] = self.dyn.foot_pos[:, :2].mean(axis=0)
        self.com_offset = state.base_pos - self.dyn.com
        # bipeds started off balance re-centre first (ReferenceConfig.biped_recentre_share)
        self.settle_t0 = 0.0
        self.recentring = self.biped and self._off_balance(1.0)
        self.v_des = np.zeros(3)
        self.prev_contact = [True] * self.n_feet
        self.swing: dict[int, SwingTrajectory] = {}
        self.stance_pos = self.dyn.foot_pos.copy()
        self.landing = self.dyn.foot_pos.copy()
        self.force_plan = np.zeros((self.mpc_config.horizon, self.n_feet, 3))
        self.force_plan[:, :, 2] = self.mass * GRAVITY / self.n_feet
        self.moment_plan = np.zeros_like(self.force_plan)
        self.plan_age = 0
        self._mpc_due = None            # (state, command, v_cmd, contact) of a deferred solve
        self.consecutive_mpc_failures = 0
        self.consecutive_wbc_failures = 0
        self.fault_stand = False
        self.dcm_walk = False
        self.catching = False           # holding the lift for a push (biped_catch_max_hold_s)
        self.catch_hold_s = 0.0
        self.catch_holds = 0            # ticks held (a stat)
        self.stepping.reset()
        self.height_ref = float(state.base_pos[2])
        self._set_pitch_ref(self._home_pitch)   # the home pose's pitch (a reused controller)
        self.crawl.reset(self.dyn.com)
        if self.terrain_stage is not None:
            self.terrain_stage.reset()
        self.last_cmd = JointCommand.hold(self.spec.home, self.spec.kp, self.spec.kd)

    def _off_balance(self, share: float) -> bool:
        """Is the DCM (CoM + its velocity / omega) outside `share` of the single-support CoP
        limits around the centre of the soles, in the heading frame?"""
        dyn = self.dyn
        ground = float(np.mean(dyn.foot_pos[:, 2]))
        omega = np.sqrt(GRAVITY / max(dyn.com[2] - ground, 0.1 * self.h_nominal))
        offset = dyn.com[:2] + dyn.vcom[:2] / omega - dyn.foot_pos[:, :2].mean(axis=0)
        yaw = float(np.arctan2(dyn.R[1, 0], dyn.R[0, 0]))
        forward, left = _rz(yaw)[:2, :2].T @ offset
        lim = self.limits_single
        return bool(forward > share * lim.toe or forward < -share * lim.heel or abs(left) > share * lim.half_width)

    def _catch_in_double_support(self, state: RobotState, dt: float) -> bool:
        """Hold the next lift while a push has carried the DCM outward of the foot that would
        carry the coming single support (ReferenceConfig.biped_catch_*); sets `catching`."""
        cfg, sched = self.config, self.scheduler
        if cfg.biped_catch_max_hold_s is None or sched.gait.duty >= 1.0 or not sched.all_in_stance():
            self.catching, self.catch_hold_s = False, 0.0
            return False
        if self.catch_hold_s >= cfg.biped_catch_max_hold_s:
            self.catching = False          # held long enough: this double support steps on
            return False
        outward = self.stepping.dcm_outward(self.dyn, sched, state.yaw, self._ground_height())
        self.catching = outward > (-cfg.biped_catch_release if self.catching else 0.0)
        if self.catching:
            self.catch_hold_s += dt
        return self.catching

    def _settling(self) -> bool:
        """A biped in double support before its first step: re-centring, then the settle."""
        return self.biped and (self.recentring or self.t - self.settle_t0 < self.config.biped_settle_s)

    def holds_gait_phase(self) -> bool:
        """Does the controller hold its gait phase still (a biped re-centring or settling before
        its first step)? A wrapper that keeps the gait on the robot's clock must not advance it."""
        return self._settling()

    def _select_contact_limits(self, double_support_ahead: bool) -> None:
        """The CoP limits MPC and QP share: the double-support ones while the whole horizon is in
        double support (standing, re-centring), else those one foot can hold under the weight."""
        limits = self.limits_double if double_support_ahead else self.limits_single
        self.mpc_config.contact = self.wbc.config.contact = limits

    def _log_once(self, key: str, message: str) -> None:
        if key not in self._logged:
            self._logged.add(key)
            log.warning(message)

    # --- one tick ----------------------------------------------------------------------------
    def after_command(self) -> None:
        """Solve the MPC a tick deferred (`ReferenceConfig.defer_mpc`), from that tick's state."""
        if self._mpc_due is not None:
            due, self._mpc_due = self._mpc_due, None
            self._solve_mpc(*due, aged=True)

    def act(self, state: RobotState, command: Command) -> JointCommand:
        """One control tick, stage by stage: the contact schedule, the body reference, the swing
        feet, the MPC at its rate, the planned wrenches, the whole-body QP and its joint command."""
        if not state.is_finite():
            raise ControllerFault(f"t={state.t:.3f} s: the robot state contains NaN or inf; stopping")
        self.after_command()    # a deferred solve whose runner did not call after_command
        t_dyn = time.perf_counter()
        self.dyn.update(state)
        tick = _Tick(dt=self.control_dt, dyn_ms=(time.perf_counter() - t_dyn) * 1e3)
        self._schedule_contacts(state, command, tick)
        self._body_reference(state, command, tick)
        swing_refs = self._swing_feet(state, tick)
        self._mpc_stage(state, tick)
        f_ref, m_ref, plan_lost = self._planned_wrenches(tick)
        references, stance = self._wbc_references(state, tick, swing_refs, f_ref, m_ref, plan_lost)
        cmd = self._wbc_stage(state, tick, references, stance, f_ref)
        self.tick += 1
        self.t += tick.dt
        self.last_cmd = cmd
        return cmd

    # --- the stages of a tick ------------------------------------------------------------------
    def _schedule_contacts(self, state: RobotState, command: Command, tick: "_Tick") -> None:
        """Gait and contact schedule: the requested gait, a biped's re-centring and settle, a
        crawl's wait for its CoM, the scheduler's advance and early touchdowns; fills the tick's
        gait and contact pattern."""
        cfg, dt, dyn = self.config, tick.dt, self.dyn
        if self.fault_stand and self.consecutive_mpc_failures == 0 and self.consecutive_wbc_failures == 0:
            self.fault_stand = False          # solves succeed again: the user's gait is back
        if not self.fault_stand and command.gait is not None and command.gait != self.scheduler.target.name:
            self.scheduler.request(make_gait(command.gait, self.spec))
        if self.recentring and not self._off_balance(cfg.biped_recentre_share):
            self.recentring, self.settle_t0 = False, self.t      # over the soles: now the settle
        elif self.recentring and self.t >= cfg.biped_recentre_max_s:
            self._log_once("recentre", f"t={state.t:.3f} s: the CoM was not re-centred over the soles within "
                                       f"{cfg.biped_recentre_max_s} s; settling anyway (logged once)")
            self.recentring, self.settle_t0 = False, self.t
        if self._settling():
            pass   # bipeds first settle their weight over the soles, in double support
        elif self.biped and self._catch_in_double_support(state, dt):
            self.catch_holds += 1          # a push: the lift waits, both feet down
        elif (self.scheduler.gait.static and self.crawl.hold_s < cfg.crawl_max_hold_s
                and not self.crawl.ready_to_lift(self.scheduler, state, dyn, dt)):
            self.crawl.holds += 1          # static gait: wait for the CoM before the next lift
            self.crawl.hold_s += dt
        else:
            if (self.crawl.hold_s > 0 and self.scheduler.gait.static
                    and not self.crawl.ready_to_lift(self.scheduler, state, dyn, dt)):
                self._log_once("hold", f"t={state.t:.3f} s: crawl lifted a leg after waiting "
                                       f"{cfg.crawl_max_hold_s} s for the CoM shift (logged once)")
            self.crawl.hold_s = 0.0
            self.scheduler.advance(dt, self.t)
        tick.gait = self.scheduler.gait
        if self.biped:
            # a biped's swing foot that lands early starts its stance there and then: its weight
            # is in the MPC's plan from this tick (on the schedule, the MPC kept it at zero while
            # the QP loaded it, and the body dropped)
            swing_u = self.scheduler.swing_progress()
            for i in np.nonzero((swing_u > cfg.early_contact_after) & state.foot_contact)[0]:
                self.scheduler.touch_down(int(i))
        swing_u = self.scheduler.swing_progress()
        tick.contact = swing_u < 0         # the scheduler's contact(), from the same progress
        # the same in Python lists and counts, for the per-foot logic below (numpy's per-element
        # reads and reductions on four entries cost more than the logic)
        tick.progress = swing_u.tolist()
        tick.in_contact = [u < 0 for u in tick.progress]
        tick.n_down = sum(tick.in_contact)
        # feet on the ground now: their positions feed the crawl's support triangle and the MPC
        np.copyto(self.stance_pos, dyn.foot_pos, where=tick.contact[:, None])

    def _body_reference(self, state: RobotState, command: Command, tick: "_Tick") -> None:
        """The body reference: the command (held at zero while standing or settling, ramped on a
        biped), integrated in the heading, kept near the robot; the crawl's CoM shifts, a biped's
        DCM or sway. Fills the tick's command, heading and height."""
        cfg, dt, dyn, gait = self.config, tick.dt, self.dyn, tick.gait
        settling = self._settling()
        self._select_contact_limits(self.recentring or self.catching or gait.duty >= 1.0)
        if gait.duty >= 1.0 or settling:   # standing, or a biped settling before its first step:
            # no body velocity (a reference that walks off while the feet stay falls forward)
            command = Command(vx=0.0, vy=0.0, yaw_rate=0.0, gait=command.gait, body_height=command.body_height)
        if self.biped:   # no velocity step out of a stand: the command is ramped
            command = self.stepping.ramp(command, dt)
        tick.command = command
        self.yaw_des += command.yaw_rate * dt
        yaw_err = (self.yaw_des - state.yaw + np.pi) % (2 * np.pi) - np.pi
        if abs(yaw_err) > 0.3:
            self.yaw_des = state.yaw + np.sign(yaw_err) * 0.3
        tick.Rz = _rz(self.yaw_des)
        c_yaw, s_yaw = math.cos(self.yaw_des), math.sin(self.yaw_des)     # Rz's entries, as floats
        vcx, vcy = c_yaw * command.vx - s_yaw * command.vy, s_yaw * command.vx + c_yaw * command.vy
        v_cmd = tick.v_cmd = np.array((vcx, vcy, 0.0))
        com = dyn.com
        height = command.body_height
        if height is None:
            height = self.gait_body_height()
        # a change of body height is followed at a bounded rate (a gait's own height, e.g. a
        # biped walking on bent knees, is taken while it settles)
        step = cfg.body_height_rate * dt
        self.height_ref += min(max(float(height - self.height_ref), -step), step)
        height = self.height_ref
        terrain_pitch = self.terrain_stage.pitch(self) if self.terrain_stage is not None else None
        if gait.trunk_pitch is not None or self.pitch_ref != self._home_pitch or terrain_pitch is not None:
            self._lean_trunk(gait.trunk_pitch if terrain_pitch is None else terrain_pitch, dt)
        tick.ground = ground = self._ground_height()
        if gait.static:
            p_xy, v_xy = self.crawl.reference(self.scheduler, dyn, tick.contact, v_cmd, self.p_des[:2], self.landing,
                                              self.yaw_des, self.t)
            self.p_des[:2], self.v_des[:2] = p_xy, v_xy
        else:
            self.p_des[0] += vcx * dt          # v_cmd's x and y, as floats
            self.p_des[1] += vcy * dt
            self.v_des = v_cmd.copy()
        self.dcm_walk = self.biped and gait.duty < 1.0 and not settling and not self.catching
        if self.catching:    # the body over the middle of the feet, still
            self.p_des[:2] = dyn.foot_pos[:, :2].mean(axis=0)
            self.v_des[:2] = 0.0
        stepping = self.stepping
        if self.dcm_walk:
            # the CoM reference follows the footsteps' DCM (control/biped.py), from the measured CoM
            self.p_des[:2] = com[:2]
            self.v_des[:2] = v_cmd[:2]
            stepping.walk_tick(command, state.yaw, dyn, self.scheduler, self.yaw_des, self.v_des[:2], ground, dt)
        elif self.biped:
            stepping.update_sway(self.scheduler, tick.contact, self.stance_pos, self.p_des[:2], dt)
        err = self.p_des[:2] + stepping.sway - com[:2]
        limit = cfg.max_position_error_share * self.h_nominal
        err_norm = math.sqrt(float(err @ err))      # np.linalg.norm's arithmetic, without its overhead
        if err_norm > limit:
            self.p_des[:2] = com[:2] - stepping.sway + err * (limit / err_norm)
        self.p_des[2] = ground + height - self.com_offset[2]
        self.v_des[2] = 0.0

    def _swing_feet(self, state: RobotState, tick: "_Tick") -> dict:
        """Footholds (Raibert and capture point on quadrupeds, the DCM on bipeds) and each swinging
        foot's trajectory sample for this tick: {foot: swing reference}."""
        cfg, dt, dyn, gait = self.config, tick.dt, self.dyn, tick.gait
        progress, in_contact, command = tick.progress, tick.in_contact, tick.command
        swing_height = gait.swing_height if gait.swing_height is not None else cfg.swing_height_share * self.h_nominal
        time_to_td = [(1 - u) * gait.swing_time if u >= 0 else gait.swing_time for u in progress]
        v_world = state.base_lin_vel
        targets = None
        if tick.n_down < self.n_feet:   # footholds matter only for the feet in the air
            if self.biped:
                liftoffs = {i: traj.start for i, traj in self.swing.items() if not self.prev_contact[i]}
                targets = self.stepping.footholds(dyn, self.scheduler, tick.contact, time_to_td, command,
                                                  self.yaw_des, tick.ground, self.stance_pos, liftoffs,
                                                  self._terrain_fn(), flat_ground=self.terrain is None)
            else:
                cx, cy, _ = dyn.com.tolist()
                ox, oy, _ = self.com_offset.tolist()      # base minus CoM, fixed at reset
                targets = self.footholds.plan((cx + ox, cy + oy, 0.0), state.yaw, v_world,
                                              tick.v_cmd, command.yaw_rate, time_to_td, gait.stance_time,
                                              self._terrain_fn(), static=gait.static,
                                              width_share=gait.stance_width,
                                              capture_lateral=gait.capture_lateral)
                if self.terrain_stage is not None:
                    targets = self.terrain_stage.footholds(targets, tick, self.t, (cx + ox, cy + oy), self.yaw_des)
        swing_refs = {}
        for i in range(self.n_feet):
            if not in_contact[i]:
                if self.prev_contact[i] or i not in self.swing:
                    self.swing[i] = SwingTrajectory(dyn.foot_pos[i].copy(), targets[i], swing_height, gait.swing_time)
                traj = self.swing[i]
                if progress[i] < 0.8:
                    traj.end = targets[i].copy()
                    traj.end[2] += self.spec.feet[i].radius if self.spec.feet[i].type == "point" else 0.0
                    flat = self.spec.feet[i].type == "flat"
                    traj.end[2] -= (cfg.flat_touchdown_depth_share if flat else cfg.touchdown_depth_share) * self.h_nominal
                    if self.terrain_stage is not None:
                        self.terrain_stage.shape_swing(traj, i)
                self.landing[i] = traj.end
                swing_refs[i] = traj.sample(progress[i] + dt / max(gait.swing_time, 1e-6))
            elif not self.prev_contact[i]:
                self.swing.pop(i, None)
        self.prev_contact = in_contact
        return swing_refs

    def _mpc_stage(self, state: RobotState, tick: "_Tick") -> None:
        """The MPC at its rate (or deferred to after_command, the deploy runner's choice)."""
        mpc_due = self.tick % self.config.mpc_every == 0
        if mpc_due and not self.config.defer_mpc:
            self._solve_mpc(state, tick.command, tick.v_cmd, tick.contact)
        else:
            if mpc_due:    # deferred to after_command: this tick runs on the last plan
                self._mpc_due = (state, tick.command, tick.v_cmd, tick.contact.copy())
            self.plan_age += 1

    def _planned_wrenches(self, tick: "_Tick") -> tuple[np.ndarray, np.ndarray, bool]:
        """This tick's forces and moments from the MPC's plan (its age in plan steps), the weight
        shared over the stance feet where the plan has none or is lost: (f_ref, m_ref, plan_lost)."""
        cfg = self.config
        k = min(int(self.plan_age * tick.dt / self.mpc_config.dt), self.mpc_config.horizon - 1)
        f_ref = self.force_plan[k].copy()
        m_ref = self.moment_plan[k].copy()
        plan_lost = self.consecutive_mpc_failures >= cfg.max_consecutive_mpc_failures
        if plan_lost:   # no usable plan: share the weight over the stance feet, base tasks lead
            f_ref[:] = 0.0
            m_ref[:] = 0.0
        down = max(tick.n_down, 1)
        for i in range(self.n_feet):
            if not tick.in_contact[i]:
                f_ref[i] = 0.0
            elif f_ref[i, 2] <= 1e-6:
                f_ref[i] = (0.0, 0.0, self.mass * GRAVITY / down)
        return f_ref, m_ref, plan_lost

    def _wbc_references(self, state: RobotState, tick: "_Tick", swing_refs: dict, f_ref, m_ref,
                        plan_lost: bool) -> tuple[dict, np.ndarray]:
        """What the whole-body QP's tasks track this tick, its stance feet (early touchdowns
        included) and the task weights of a dynamic or a position-led (static, plan lost) gait."""
        cfg, gait, in_contact, progress = self.config, tick.gait, tick.in_contact, tick.progress
        # The planned base acceleration: the forces' sum over the mass, plus gravity, clipped to
        # +-2 g (the feet in the air hold zeros: the sum over all is the stance feet's). In
        # floats, summed foot by foot as numpy's sum over the rows.
        if tick.n_down:
            fx, fy, fz = (sum(column) for column in zip(*f_ref.tolist()))
            base_acc = (fx / self.mass, fy / self.mass, fz / self.mass - GRAVITY)
        else:
            base_acc = (0.0, 0.0, 0.0)
        feedforward = cfg.static_mpc_feedforward if gait.static else cfg.mpc_feedforward
        a_max = 2 * GRAVITY
        ox, oy, oz = self.com_offset.tolist()      # base minus CoM, fixed at reset
        (px, py, pz), (sx, sy) = self.p_des.tolist(), self.stepping.sway.tolist()
        (vx, vy, vz), (wx, wy) = self.v_des.tolist(), self.stepping.sway_rate.tolist()
        Rz = tick.Rz
        references = {
            "base_rotation": Rz @ self.R_home_tilt,      # Rz: the heading reference of this tick
            "base_omega": np.array([0.0, 0.0, tick.command.yaw_rate]),
            "base_position": np.array((px + ox + sx, py + oy + sy, pz + oz)),
            "base_velocity": np.array((vx + wx, vy + wy, vz)),
            # the MPC's planned acceleration, executed by the QP; the PD only corrects around it
            "base_acceleration": np.array([min(max(a, -a_max), a_max) * feedforward for a in base_acc]),
            "swing": swing_refs,
            "sole_rotation": Rz,       # flat soles swing level, heading with the body
            "posture": self.spec.home,
            # flat soles get the MPC's moment too (their QP block is a 6-D wrench)
            # (point feet only: the plan's rows themselves, foot i's wrench at row i)
            "wrenches": ({i: (np.concatenate((f_ref[i], m_ref[i])) if self.dyn.flat[i] else f_ref[i])
                          for i in range(self.n_feet)} if self.any_flat else f_ref),
        }
        # Early touchdown: a swinging foot late in its swing that already touches the ground is
        # a stance foot for the QP (otherwise the swing task keeps pushing it into the ground).
        touching, after = state.foot_contact.tolist(), cfg.early_contact_after
        early = [not c and f and u > after for c, f, u in zip(in_contact, touching, progress)]
        if any(early):
            for i, e in enumerate(early):
                if e:
                    references["swing"].pop(i, None)
            stance = tick.contact | np.array(early)
        else:
            stance = tick.contact
        down = [i for i, (c, e) in enumerate(zip(in_contact, early)) if c or e]
        if len(down) == 2 and not any(self.dyn.flat[i] for i in down):
            axis = self._unheld_support_axis(down)
            if axis is not None:
                references["support_axis"] = axis
        position_led = gait.static or plan_lost
        self.tasks[0].weight = self.tasks[1].weight = cfg.static_base_weight if position_led else cfg.base_weight
        self.tasks[4].weight = cfg.static_force_weight if position_led else cfg.force_weight
        self.tasks[4].tangential_weight = cfg.static_tangential_weight if position_led else 0.0
        if plan_lost:
            references["base_acceleration"] = np.zeros(3)
        return references, stance

    def _wbc_stage(self, state: RobotState, tick: "_Tick", references: dict, stance: np.ndarray,
                   f_ref: np.ndarray) -> JointCommand:
        """The whole-body QP and the joint command from it, or the fallbacks: torque limits
        relaxed, then J^T f on the stance legs, then a stand after repeated failures."""
        cfg = self.config
        result = self.wbc.solve(stance, references)
        t_cmd = time.perf_counter()
        if result.ok:
            self.consecutive_wbc_failures = 0
            cmd = self._joint_command(state, result.tau, result.qdd, stance)
        else:
            self.qp_failures += 1
            self.wbc_failures += 1
            self.consecutive_wbc_failures += 1
            if result.relaxed:
                self._log_once("wbc-relaxed", f"t={state.t:.3f} s: whole-body QP infeasible; solved with "
                                              "the torque limits relaxed and torques clipped (logged once)")
                cmd = self._joint_command(state, result.tau, result.qdd, stance)
            else:
                self._log_once("wbc", f"t={state.t:.3f} s: whole-body QP failed ({result.status}); "
                                      "falling back to J^T f on stance legs (logged once)")
                cmd = self._fallback_command(state, f_ref, tick.contact)
            if self.consecutive_wbc_failures >= cfg.max_consecutive_wbc_failures:
                self._to_stand("whole-body QP failed repeatedly")
        # docs/metrics.md: one whole WBC tick is the dynamics terms, the QP and the joint command
        self.wbc_times.append(tick.dyn_ms + result.solve_ms + (time.perf_counter() - t_cmd) * 1e3)
        return cmd

    # --- pieces ------------------------------------------------------------------------------
    def _unheld_support_axis(self, down) -> np.ndarray | None:
        """Two point feet: the line through them, if their forces cannot hold the rotation about it.

        Forces at two points make no moment about the line through them, so about the CoM they
        hold that rotation only by leaning toward the CoM: a lateral-to-vertical ratio of d / h
        (d: the CoM's horizontal distance from the line, h: its height above it), possible only
        within the friction pyramid, d <= mu h. Beyond it (a pace at LittleDog's home stance:
        d / h = 0.54 against mu 0.4) the QP asked for that rotation anyway drops the body instead
        (measured: from 0.146 to 0.07 m in 0.1 s), so the rotation about the line is left free.
        Within it (a trot's diagonal, a pace at its narrow stance) it is asked for: left free,
        the narrow pace's roll drifted until it rolled over in 1-3 s."""
        feet, com = self.dyn.foot_pos, self.dyn.com      # in floats: this runs every two-foot tick
        ax, ay, az = feet[down[0]].tolist()
        bx, by, bz = feet[down[1]].tolist()
        lx, ly, lz = bx - ax, by - ay, bz - az
        norm = max(math.sqrt(lx * lx + ly * ly + lz * lz), 1e-9)
        ux, uy, uz = lx / norm, ly / norm, lz / norm
        cx, cy, cz = com.tolist()
        rx, ry, rz = cx - ax, cy - ay, cz - az
        d = abs(ux * ry - uy * rx) / max(math.hypot(ux, uy), 1e-9)   # across the line, in the ground plane
        h = rz - uz * (ux * rx + uy * ry + uz * rz)                  # above the line
        return np.array([ux, uy, uz]) if d > self.config.mu * max(h, 1e-6) else None

    def _lean_trunk(self, pitch: float | None, dt: float) -> None:
        """The trunk's pitch reference toward the gait's `pitch` (None: the home pose's), at a
        bounded rate; MPC and QP read it from home_roll_pitch and R_home_tilt."""
        target = self._home_pitch if pitch is None else pitch
        if target != self.pitch_ref:          # reached: MPC and QP already hold it
            step = self.config.trunk_pitch_rate * dt
            self._set_pitch_ref(self.pitch_ref + min(max(target - self.pitch_ref, -step), step))

    def _set_pitch_ref(self, pitch: float) -> None:
        self.pitch_ref = pitch
        self.home_roll_pitch[1] = pitch
        self.R_home_tilt = pin.rpy.rpyToMatrix(float(self.home_roll_pitch[0]), pitch, 0.0)

    def _terrain_fn(self):
        return None if self.terrain is None else self.terrain.height

    def gait_body_height(self) -> float:
        """The base height the current gait keeps when a command names none (m above ground)."""
        gait = self.scheduler.gait
        return gait.body_height if gait.body_height is not None else self.h_nominal

    def _ground_height(self) -> float:
        if self.terrain is None:
            return 0.0
        return float(np.mean([self.terrain.height(p[0], p[1]) for p in self.stance_pos]))

    def _to_stand(self, reason: str) -> None:
        self.fault_stand = True               # latched until the solvers succeed again
        if self.scheduler.gait.name != "stand":
            self._log_once("stand:" + reason, f"{reason}: switching to stand")
            self.scheduler.request(make_gait("stand", self.spec))

    def _solve_mpc(self, state: RobotState, command: Command, v_cmd: np.ndarray, contact: np.ndarray,
                   aged: bool = False) -> None:
        """One MPC solve from this tick's state. `aged`: the tick already aged the last plan
        (a deferred solve), so a failure does not age it again."""
        cfg = self.mpc_config
        dyn = self.dyn
        N, dt = cfg.horizon, cfg.dt
        rpy = state.rpy
        omega_w = state.rotation @ state.base_ang_vel
        com = dyn.com
        vcom = state.base_lin_vel   # base velocity as the CoM's (single rigid body)
        x0 = np.concatenate((rpy, com, omega_w, vcom, (-GRAVITY,)))
        if self.dcm_walk:
            dcm_c, dcm_v = self.stepping.reference(command, (np.arange(N) + 1) * dt, dyn, self.scheduler,
                                                   self.yaw_des, self._ground_height())
        x_ref = np.zeros((N, 13))
        x_ref[:, 0:2] = self.home_roll_pitch
        tk = (np.arange(N) + 1) * dt
        x_ref[:, 2] = self.yaw_des + command.yaw_rate * tk
        if self.dcm_walk:
            x_ref[:, 3:5], x_ref[:, 9:11] = dcm_c, dcm_v
        elif self.scheduler.gait.static:
            x_ref[:, 3:5] = self.p_des[:2] + self.v_des[:2] * np.minimum(tk, 0.05)[:, None]
        else:
            x_ref[:, 3:5] = self.p_des[:2] + self.stepping.sway + v_cmd[:2] * tk[:, None]
        x_ref[:, 5] = self.p_des[2]
        x_ref[:, 8] = command.yaw_rate
        if not self.dcm_walk:
            x_ref[:, 9:11] = self.v_des[:2] + self.stepping.sway_rate
        x_ref[:, 12] = -GRAVITY
        # unwrap yaw reference around the measured yaw
        x_ref[:, 2] = rpy[2] + (x_ref[:, 2] - rpy[2] + np.pi) % (2 * np.pi) - np.pi
        schedule = self.scheduler.horizon(dt, N)
        if self.recentring or self.catching:      # the feet stay down until the CoM is back over them
            schedule[:] = True
        schedule[0] = contact
        positions = np.where(contact[:, None], dyn.foot_pos, self.landing)
        # a foot that lands again within the horizon lands about a stride on (the commanded
        # velocity over one gait period), for an MPC whose lever arms move (the nonlinear one)
        next_positions = [None] * self.n_feet
        if self.mpc.reads_next_position:
            next_positions = positions.copy()
            next_positions[:, :2] += v_cmd[:2] * self.scheduler.gait.period
        # a sole's CoP rows are in its own axes: a foot down has its measured heading, a foot
        # landing the heading the swing task gives it (the sole reference, Rz(yaw_des))
        contacts = []
        for i in range(self.n_feet):
            yaw = 0.0
            if dyn.flat[i]:
                R = dyn.foot_rot[i]
                yaw = math.atan2(R[1, 0], R[0, 0]) if contact[i] else self.yaw_des
            contacts.append(Contact(positions[i], flat=dyn.flat[i], yaw=yaw, next_position=next_positions[i]))
        try:
            inertia = dyn.centroidal_inertia()
            sol = self.mpc.solve(x0, x_ref, contacts, schedule, com, inertia)
        except Exception as exc:  # numerical trouble in the model: treat as a failed solve
            self._log_once("mpc-exc", f"MPC raised {exc!r}")
            sol = None
        self.mpc_times.append(sol.solve_ms if sol is not None else 0.0)
        if sol is not None and sol.ok:
            self.force_plan = sol.force_plan
            self.moment_plan = sol.moment_plan
            self.plan_age = 0
            self.consecutive_mpc_failures = 0
            return
        self.qp_failures += 1
        self.mpc_failures += 1
        self.consecutive_mpc_failures += 1
        if not aged:
            self.plan_age += 1
        self._log_once("mpc", f"t={state.t:.3f} s: MPC failed ({getattr(sol, 'status', 'exception')}); "
                              "keeping the last good force plan (logged once)")
        if self.consecutive_mpc_failures >= self.config.max_consecutive_mpc_failures:
            self._to_stand("MPC failed repeatedly")

    def _joint_command(self, state, tau, qdd, contact) -> JointCommand:
        cfg = self.config
        dt = self.control_dt
        ddq = qdd[6:]
        dq_des = state.dq + ddq * dt
        q_des = state.q + state.dq * dt + 0.5 * ddq * dt * dt
        key = contact.tobytes()
        gains = self._gains.get(key)
        if gains is None:    # per contact pattern, built once; read-only, as commands share them
            kp = self.spec.kp * cfg.stance_kp_share
            kd = self.spec.kd * cfg.stance_kd_share
            for i in range(self.n_feet):
                if not contact[i]:
                    idx = self.leg_joints[i]
                    kp[idx] = self.spec.kp[idx] * cfg.swing_kp_share
                    kd[idx] = self.spec.kd[idx] * cfg.swing_kd_share
            kp.setflags(write=False)
            kd.setflags(write=False)
            gains = self._gains[key] = (kp, kd)
        return JointCommand(q_des, dq_des, tau, *gains)

    def _fallback_command(self, state, f_ref, contact) -> JointCommand:
        """WBC failed: stance legs push the planned forces through J^T; the rest hold their
        last targets with the spec's gains."""
        dyn = self.dyn
        tau = np.zeros(self.spec.n_joints)
        for i in range(self.n_feet):
            if contact[i]:
                tau -= dyn.J[i][:3, 6:].T @ f_ref[i]
        last = self.last_cmd
        kp, kd = self.spec.kp.copy(), self.spec.kd.copy()
        for i in range(self.n_feet):
            if contact[i]:
                kp[self.leg_joints[i]] = 0.0
        return JointCommand(last.q_des, np.zeros(self.spec.n_joints), tau, kp, kd)

    def stats(self) -> dict:
        def med(x):
            return float(np.median(x)) if x else None

        def p99(x):
            return float(np.percentile(x, 99)) if x else None
        mpc = [t for t in self.mpc_times if t > 0]
        return {
            "mpc_solve_ms_median": med(mpc), "mpc_solve_ms_p99": p99(mpc),
            "wbc_solve_ms_median": med(self.wbc_times), "wbc_solve_ms_p99": p99(self.wbc_times),
            "qp_failures": int(self.qp_failures),
            "mpc_failures": int(self.mpc_failures), "wbc_failures": int(self.wbc_failures),
            # where the WBC's dynamics and matrices were computed (wbc/native.py)
            "wbc_backend": "native" if getattr(self.dyn, "core", None) is not None else "python",
            # active-set solves without a certified answer, re-solved by DAQP (not failures)
            "wbc_qp_fallbacks": int(self.wbc.fallbacks),
        }
