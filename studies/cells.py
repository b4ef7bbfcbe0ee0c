"""One cell of a study: one controller on one robot in one scenario with one seed, measured.

A cell is a plain dict (JSON-able, so it hashes, pickles to a worker process and travels to a Ray
task unchanged):

    {"study": "littledog-push", "robot": "littledog", "variant": None, "seed": 0, "seconds": 10.0,
     "controller": {"name": "mpc", "kind": "reference", "policy": None},
     "scenario": {"name": "side kick", "kind": "push_sweep", "command": [0.3, 0, 0], ...}}

`run_cell(cell)` builds the simulator and the controller the scenario asks for, runs it with
`run_controller` (the engine of `stridelab walk`) and returns the walk keys of docs/metrics.md
plus the study keys below, a velocity trace for the report, and the cell's wall time. It never
raises for a run that goes wrong: an exception becomes {"error": ...}, so one crashed cell does not
stop a study.

What a seed changes: the initial joint angles (uniform +-INIT_PERTURB_RAD around home), the
terrain's heightfield, the sensor noise, and where in the gait a push lands (a jitter of up to a
tenth of a gait period). The simulator and the controllers are otherwise deterministic.

Study keys, beside the walk keys of docs/metrics.md (per-axis RMSEs included):
    cost_of_transport                 mean mechanical power sum_j |tau_j dq_j| over m g |v|, scored window
    torque_rms_nm                     RMS over joints and ticks of the applied joint torque
    foot_slip_mps                     mean horizontal speed of the feet while they touch the ground
    compute_ms_per_tick               the controller's wall time per control tick (median)
    largest_push_mps                  push_sweep: the largest kick survived at every phase tried
    largest_push_mean_mps             push_sweep: the mean over phases of the largest kick survived
"""
from __future__ import annotations

import hashlib
import json
import time
import traceback

import numpy as np

INIT_PERTURB_RAD = 0.03
PUSH_RECOVER_S = 2.5          # a kicked run counts as survived if it is still up this long after the kick


def cell_key(cell: dict) -> str:
    """A stable name for a cell's definition: its results are cached under it."""
    blob = json.dumps(cell, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


# --- controllers --------------------------------------------------------------------------------
class NoisyStateController:
    """Passes the controller a copy of the state with Gaussian noise on what sensors measure (joint
    angles and rates, gyro, base linear velocity); the simulator keeps the truth."""

    def __init__(self, inner, stds: dict, seed: int):
        self.inner = inner
        self.control_dt = inner.control_dt
        self.stds = stds
        self.rng = np.random.default_rng(seed + 7_919)

    def reset(self, state):
        self.inner.reset(state)

    def act(self, state, command):
        from dataclasses import replace
        r, s = self.rng, self.stds
        gyro_noise = r.normal(0.0, s["gyro_std"], 3)
        noisy = replace(
            state,
            q=state.q + r.normal(0.0, s["joint_pos_std"], state.q.shape),
            dq=state.dq + r.normal(0.0, s["joint_vel_std"], state.dq.shape),
            base_ang_vel=state.base_ang_vel + gyro_noise,
            imu_gyro=state.imu_gyro + gyro_noise,
            base_lin_vel=state.base_lin_vel + r.normal(0.0, s["base_vel_std"], 3),
        )
        return self.inner.act(noisy, command)

    def stats(self) -> dict:
        return self.inner.stats()

    def __getattr__(self, name):           # the scheduler, phase, ... of the wrapped controller
        return getattr(self.inner, name)


def make_controller(ctrl: dict, robot, gait: str, terrain):
    """The controller a study names: reference, reference_integral, policy or residual (from an
    exported policy file, checked against the robot by load_policy_controller)."""
    from stridelab.control import make_reference_controller

    kind = ctrl["kind"]
    if kind in ("reference", "reference_integral"):
        return make_reference_controller(robot, gait, terrain=terrain, kind=kind, mpc=ctrl.get("mpc") or "convex")
    from stridelab.control.policy import load_policy_controller
    return load_policy_controller(ctrl["policy"], robot)


# --- one run ------------------------------------------------------------------------------------
class _Probe:
    """What the study keys need, sampled every control tick (RunOptions.on_tick)."""

    def __init__(self, sim, control_dt: float, settle_s: float):
        robot = sim.robot
        self.control_dt = control_dt
        self.dofs = np.asarray(robot.mj_dof_adr)
        self.sites = np.asarray(robot.foot_site_ids)
        self.settle_s = settle_s
        self.power, self.speed, self.tau_sq, self.slip = [], [], [], []
        self.compute = []
        self._feet_xy = None

    def __call__(self, sim, state, command, compute_s: float) -> None:
        d = sim.data
        tau = d.qfrc_actuator[self.dofs]
        self.tau_sq.append(float(np.mean(tau * tau)))
        self.compute.append(compute_s)
        feet_xy = d.site_xpos[self.sites, :2].copy()
        if self._feet_xy is not None:
            touching, _ = sim.foot_contacts()
            moved = np.linalg.norm(feet_xy - self._feet_xy, axis=1)[touching]
            if moved.size:
                self.slip.extend((moved / self.control_dt).tolist())
        self._feet_xy = feet_xy
        if sim.t < self.settle_s:
            return
        self.power.append(float(np.sum(np.abs(tau * state.dq))))
        self.speed.append(float(np.linalg.norm(state.base_lin_vel[:2])))

    def keys(self, mass: float) -> dict:
        out = {"torque_rms_nm": float(np.sqrt(np.mean(self.tau_sq))) if self.tau_sq else None,
               "foot_slip_mps": float(np.mean(self.slip)) if self.slip else 0.0,
               "compute_ms_per_tick": float(np.median(self.compute) * 1e3) if self.compute else None}
        speed = float(np.mean(self.speed)) if self.speed else 0.0
        out["cost_of_transport"] = (float(np.mean(self.power)) / (mass * 9.81 * speed)
                                    if self.power and speed > 0.02 else None)
        return out


def _build(cell: dict):
    """The simulator, the controller and the command schedule of a cell."""
    from stridelab.control.in_loop import with_estimator
    from stridelab.envs import Simulator
    from stridelab.envs.randomization import Perturbation
    from stridelab.models import Command, load_robot
    from stridelab.studies import CommandSchedule, load_commands

    sc, seed = cell["scenario"], int(cell["seed"])
    kind = sc["kind"]
    robot = load_robot(cell["robot"], cell.get("variant"))
    gait = sc.get("gait") or ("trot" if robot.spec.kind == "quadruped" else "walk")
    terrain = sc["terrain"] if kind == "terrain" else "flat"
    sim = Simulator(robot, terrain=terrain, command_delay=float(sc.get("delay_s", 0.0)) if kind == "latency" else 0.0,
                    seed=seed)
    sim.reset(perturb=INIT_PERTURB_RAD, seed=seed)
    if kind == "payload":
        Perturbation(base_mass_scale=float(sc.get("mass_factor", 1.0)),
                     com_offset=tuple(sc.get("com_offset", (0.0, 0.0, 0.0)))).apply(sim)
    elif kind == "friction":
        Perturbation(friction=float(sc["friction"])).apply(sim)
    elif kind == "motor_strength":
        sim.scale_effort(float(sc["factor"]))
    controller = make_controller(cell["controller"], robot, gait, sim.terrain)
    if kind == "sensor_noise":
        controller = NoisyStateController(controller, {k: float(sc.get(k, 0.0)) for k in
                                                       ("joint_pos_std", "joint_vel_std", "gyro_std", "base_vel_std")},
                                          seed)
    elif kind in ("estimator", "terrain") and sc.get("estimator", "kf" if kind == "estimator" else "truth") != "truth":
        controller = with_estimator(controller, robot, sc.get("estimator", "kf"), terrain=sim.terrain, seed=seed)
    vx, vy, wz = (list(sc.get("command", [0.0, 0.0, 0.0])) + [0.0, 0.0, 0.0])[:3]
    command = Command(vx=float(vx), vy=float(vy), yaw_rate=float(wz), gait=gait)
    if kind == "command_script":
        schedule = load_commands(sc["commands"], robot.spec, command)
    else:
        schedule = CommandSchedule.constant_command(command)
    return sim, controller, schedule


def _one_run(cell: dict, seconds: float, push_at: float | None = None, push_vel=None, trace: dict | None = None):
    from stridelab.studies.runner import RunOptions, run_controller

    sim, controller, schedule = _build(cell)
    probe = _Probe(sim, controller.control_dt, settle_s=2.0)
    options = RunOptions(seconds=seconds, push_at=push_at, push_vel=push_vel, on_tick=probe,
                         trace=trace if trace is not None else {})
    result = run_controller(sim, controller, schedule, options)
    result.update(probe.keys(sim.robot.mass))
    return result


def _push_sweep(cell: dict) -> dict:
    """For each of `phases` kick times spread over one gait period (plus a seeded jitter), the
    largest kick speed along `direction` that the robot survives, by bisection on [0, max_speed]."""
    from stridelab.models import load_robot
    from stridelab.mpc import make_gait

    sc = cell["scenario"]
    gait = make_gait(sc["gait"], load_robot(cell["robot"], cell.get("variant")).spec)
    period = float(gait.period) if gait.period > 0 else 0.5
    rng = np.random.default_rng(int(cell["seed"]) + 104_729)
    direction = np.asarray(sc.get("direction", [0.0, 1.0]), dtype=float)
    direction = direction / np.linalg.norm(direction)
    max_speed = float(sc.get("max_speed", 1.5))
    phases, iterations = int(sc.get("phases", 4)), int(sc.get("iterations", 5))
    push_at0 = float(sc.get("push_at", 3.0))
    survived = []
    runs = 0
    for k in range(phases):
        t_push = push_at0 + period * (k / phases + rng.uniform(0.0, 0.1))

        def survives(speed: float) -> bool:
            nonlocal runs
            runs += 1
            r = _one_run(cell, t_push + PUSH_RECOVER_S, push_at=t_push, push_vel=tuple(direction * speed))
            return not r["fell"] and not r.get("stopped")

        if survives(max_speed):
            survived.append(max_speed)
            continue
        lo, hi = 0.0, max_speed
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if survives(mid) else (lo, mid)
        survived.append(lo)
    return {"largest_push_mps": float(min(survived)), "largest_push_mean_mps": float(np.mean(survived)),
            "largest_push_by_phase_mps": [round(s, 4) for s in survived], "push_runs": runs}


def run_cell(cell: dict) -> dict:
    """Run one cell; {"key", "metrics", "trace", "wall_s"} or {"key", "error", "wall_s"}."""
    t0 = time.perf_counter()
    key = cell_key(cell)
    try:
        trace: dict = {}
        metrics = _one_run(cell, float(cell["seconds"]), trace=trace)
        if cell["scenario"]["kind"] == "push_sweep":
            metrics.update(_push_sweep(cell))
        keep = {k: trace[k][::5] for k in ("t", "vx", "vy", "yaw_rate", "vx_cmd", "vy_cmd", "yaw_rate_cmd")
                if k in trace}     # every 0.1 s: the report's velocity traces
        metrics = {k: v for k, v in metrics.items() if isinstance(v, (int, float, str, bool, list)) or v is None}
        return {"key": key, "metrics": metrics, "trace": keep, "wall_s": round(time.perf_counter() - t0, 3)}
    except Exception as exc:  # a crashed cell is a result, not the end of the study
        return {"key": key, "error": f"{exc.__class__.__name__}: {exc}",
                "traceback": traceback.format_exc(limit=8), "wall_s": round(time.perf_counter() - t0, 3)}
