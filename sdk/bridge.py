"""The simulator as a robot on the deploy interface: LowState out, LowCmd in (issue 6).

    bridge = Bridge(load_robot("littledog"), make_channel_factory("inprocess"))
    bridge.run(seconds=5, realtime=True)        # or bridge.tick() from your own loop

As its own process (what a real robot looks like to the deploy runner):

    python -m stridelab.sdk.bridge --robot littledog --transport dds --seconds 5 --domain 37 --realtime

Every publish tick (500 Hz when the robot's physics dt allows: every round(0.002 / dt) physics steps)
the bridge takes the newest LowCmd from rt/joint_ctrl, converts it with the messages module and lets
the Simulator apply it with the joint law (clipped to the effort limits) for those physics steps, then
publishes one LowState on rt/low_state (IMU rpy / gyro / acc from the simulated sensors, and the motor
states). When no LowCmd has arrived yet, when the newest is older than `command_timeout`, or when it
does not fit the robot / is not finite, the bridge holds a damping command (zero stiffness, the spec's
kd) instead, as a motor driver does when its controller goes silent.

`hold_until_command` (`--hold-until-command`): until the first LowCmd arrives the bridge holds the
robot's home pose with the spec's gains instead of damping, as a Booster robot stands in its own
Prepare mode before a deploy program takes over (a T1 left in damping falls before the runner starts).

Only LowState is published: the Booster message has no fields for the ground-truth base pose, so the
deploy side works from what a real robot reports. A test that wants the truth reads `bridge.sim`.

Ground truth (`ground_truth()`, `--json FILE`): the bridge measures the walk keys of METRICS.md
(fell, distance_m, mean_vx, ..., min_stability_margin_m) from the simulator over the ticks whose
applied LowCmd is in Custom mode (MotorCmd.mode 3): the honest measure of a deploy run, to compare
with `stridelab walk`. The velocity command is not on the wire, so velocity_rmse and
vx_tracking_error are left to the deploy JSON.

Clocks: with `realtime` the bridge sleeps to the wall clock (time.monotonic) and ages LowCmds on it;
without, it runs as fast as it can and ages LowCmds on simulated time (so lock-step tests, which call
tick() alternately with the runner, are deterministic).

Fault-injection flags for tests (never for real use): `freeze_after=N` keeps re-sending the N-th
LowState unchanged (same stamp) from then on, as a robot whose state stream has hung;
`nan_after=N` puts NaN in joint 0's position of every LowState after the N-th.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from stridelab.control.metrics import MetricsRecorder
from stridelab.envs.simulator import Simulator
from stridelab.models import Command, JointCommand, UserError, load_robot

from .channels import DEFAULT_DOMAIN_ID, TOPIC_JOINT_CTRL, TOPIC_LOW_STATE, TRANSPORTS, make_channel_factory
from .messages import MODE_CUSTOM, LowCmd, LowState, joint_command_from_low_cmd, low_state_from_robot_state

PUBLISH_DT = 0.002  # 500 Hz, the Booster / Unitree low-level rate


class Bridge:
    def __init__(self, robot, factory, terrain: str = "flat", command_timeout: float = 0.1,
                 latency: float = 0.0, freeze_after: int | None = None, nan_after: int | None = None,
                 realtime: bool = False, clock=None, hold_until_command: bool = False):
        if command_timeout <= 0:
            raise UserError(f"command timeout must be > 0 s; given {command_timeout}")
        self.robot = robot
        self.sim = Simulator(robot, terrain=terrain, command_delay=latency)
        self.steps_per_tick = max(1, int(round(PUBLISH_DT / self.sim.dt)))
        self.tick_dt = self.steps_per_tick * self.sim.dt
        self.command_timeout = float(command_timeout)
        self.freeze_after, self.nan_after = freeze_after, nan_after
        self.realtime = realtime
        self.clock = clock or (time.monotonic if realtime else (lambda: self.sim.t))
        self.state_pub = factory.publisher(TOPIC_LOW_STATE, LowState)
        self.cmd_sub = factory.subscriber(TOPIC_JOINT_CTRL, LowCmd)
        self.damping = JointCommand.damping(robot.spec.n_joints, robot.spec.kd)
        self.hold_until_command = hold_until_command
        self.stand = JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd)
        self._cmd_mode = None          # robot mode of the newest applied LowCmd
        self._recorder: MetricsRecorder | None = None
        self._custom_t0: float | None = None
        self._custom_fall: str | None = None
        self._custom_done = False
        self.published = 0          # LowStates written
        self.commands_applied = 0   # ticks that applied a received LowCmd (others held damping)
        self.rejected = 0           # LowCmds that did not fit the robot or were not finite
        self._seen = 0
        self._cmd_arrived = -np.inf
        self._cmd: JointCommand | None = None
        self._frozen: LowState | None = None

    # --- one publish tick ------------------------------------------------------------------------
    def current_command(self, now: float) -> JointCommand:
        """The newest LowCmd as a JointCommand, or damping when none is fresh."""
        count = self.cmd_sub.count
        if count != self._seen:
            self._seen = count
            self._cmd_arrived = now
            low = self.cmd_sub.read_latest()
            try:
                cmd = joint_command_from_low_cmd(low, self.robot)
                self._cmd = cmd if cmd.is_finite() else None
                self._cmd_mode = low.motor_cmd[0].mode if low.motor_cmd else None
            except (UserError, ValueError):
                self._cmd = None
            if self._cmd is None:
                self.rejected += 1
        if self._cmd is None and self._seen == 0 and self.hold_until_command:
            return self.stand
        if self._cmd is None or now - self._cmd_arrived > self.command_timeout:
            self._cmd_mode = None
            return self.damping
        self.commands_applied += 1
        return self._cmd

    def _record_truth(self, state) -> None:
        """Ground-truth metrics over the Custom-mode window (the first one)."""
        custom = self._cmd_mode == MODE_CUSTOM
        if self._custom_done or not (custom or self._recorder is not None):
            return
        sim = self.sim
        if not custom:                      # the window ended (damping / exit)
            self._custom_done = True
            return
        if self._recorder is None:
            self._recorder = MetricsRecorder(len(self.robot.spec.feet), state.base_pos[:2].copy())
            self._custom_t0 = sim.t
        cop = sim.center_of_pressure() if self.robot.spec.kind == "biped" else None
        self._recorder.record(sim.t - self._custom_t0, state, Command(), sim.com()[:2], sim.support_points(), cop)
        self._custom_fall = sim.fell()

    def ground_truth(self) -> dict:
        """The walk keys of the Custom-mode window, from the simulator (see the module docstring)."""
        rec = self._recorder
        out = {"robot": self.robot.spec.name, "variant": self.robot.spec.variant,
               "metrics_source": "simulator ground truth over the Custom-mode window",
               "seconds": round(rec.t[-1], 4) if rec is not None and rec.t else 0.0,
               "fell": self._custom_fall is not None, "fall_reason": self._custom_fall}
        if rec is None or not rec.t:
            out["distance_m"] = 0.0
            return out
        summary = rec.summary(None)
        summary.pop("velocity_rmse", None)   # the command is not on the wire
        out.update(summary)
        return out

    def make_low_state(self, state=None) -> LowState:
        low = low_state_from_robot_state(self.sim.state() if state is None else state, self.robot)
        n = self.published + 1  # the number this message will have
        if self.nan_after is not None and n > self.nan_after:
            low.motor_state_serial[0].q = float("nan")
        if self.freeze_after is not None:
            if n == self.freeze_after:
                self._frozen = low
            elif n > self.freeze_after and self._frozen is not None:
                return LowState.from_array(self._frozen.to_array())
        return low

    def tick(self, now: float | None = None) -> LowState:
        """Apply the current command for one publish period of physics, then publish a LowState."""
        now = self.clock() if now is None else now
        self.sim.step(self.current_command(now), self.steps_per_tick)
        state = self.sim.state()
        self._record_truth(state)
        low = self.make_low_state(state)
        self.state_pub.write(low)
        self.published += 1
        return low

    def publish_initial(self) -> None:
        """Publish the state before any physics step (the runner can start from it)."""
        self.state_pub.write(self.make_low_state())
        self.published += 1

    # --- loop --------------------------------------------------------------------------------
    def run(self, seconds: float | None = None, stop=None) -> dict:
        """Tick until `seconds` of simulated time (None: forever) or until `stop` (a threading.Event)
        is set. With realtime, each tick is paced to the wall clock and never runs ahead of it; when
        the bridge itself falls behind (a busy CPU) it does not catch up with a burst of ticks (the
        runner could not answer inside a burst: the robot would see one stale command for several
        ticks, which a real robot, whose physics never lags, does not): simulated time slips
        instead, and `slipped_s` in the summary says by how much."""
        if seconds is not None and seconds <= 0:
            raise UserError(f"--seconds must be > 0; given {seconds}")
        start_sim = self.sim.t
        wall0 = time.monotonic()
        deadline = wall0
        slipped = 0.0
        self.publish_initial()
        while (seconds is None or self.sim.t - start_sim < seconds - 1e-9) and not (stop is not None and stop.is_set()):
            self.tick()
            if self.realtime:
                deadline += self.tick_dt
                lag = deadline - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                elif lag < -0.5 * self.tick_dt:
                    slipped -= lag
                    deadline = time.monotonic()
        wall = time.monotonic() - wall0
        return {"sim_s": self.sim.t - start_sim, "wall_s": wall, "published": self.published,
                "commands_applied": self.commands_applied, "rejected": self.rejected,
                "slipped_s": round(slipped, 3) if self.realtime else None,
                "fell_any_time": self.sim.fell()}

    def close(self) -> None:
        self.state_pub.close()
        self.cmd_sub.close()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stridelab bridge", description="Run the simulator as a LowState "
                                "publisher / LowCmd subscriber (the deploy interface of a robot).")
    p.add_argument("--robot", required=True)
    p.add_argument("--variant", default=None)
    p.add_argument("--terrain", default="flat")
    p.add_argument("--transport", choices=TRANSPORTS, default="inprocess")
    p.add_argument("--domain", type=int, default=DEFAULT_DOMAIN_ID, help="DDS domain (default 1, never the robot's 0)")
    p.add_argument("--interface", default="lo", help="DDS network interface (default the loopback)")
    p.add_argument("--seconds", type=float, default=None, help="simulated seconds to run (default: until killed)")
    p.add_argument("--realtime", action="store_true", help="pace to the wall clock (default: as fast as possible)")
    p.add_argument("--latency", type=float, default=0.0, help="command latency in seconds")
    p.add_argument("--command-timeout", type=float, default=0.1,
                   help="hold damping when the newest LowCmd is older than this (s)")
    p.add_argument("--hold-until-command", action="store_true",
                   help="stand in the home pose (spec gains) until the first LowCmd, as a robot in Prepare mode")
    p.add_argument("--json", default=None, metavar="FILE",
                   help="write the ground-truth walk metrics of the Custom-mode window here at exit")
    p.add_argument("--freeze-after", type=int, default=None, help=argparse.SUPPRESS)  # test flag
    p.add_argument("--nan-after", type=int, default=None, help=argparse.SUPPRESS)     # test flag
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        robot = load_robot(args.robot, args.variant)
        factory = make_channel_factory(args.transport, args.domain, args.interface)
        bridge = Bridge(robot, factory, terrain=args.terrain, command_timeout=args.command_timeout,
                        latency=args.latency, freeze_after=args.freeze_after, nan_after=args.nan_after,
                        realtime=args.realtime, hold_until_command=args.hold_until_command)
        print(f"bridge: {robot.spec.label} on {args.transport}"
              + (f" domain {args.domain}" if args.transport == "dds" else "")
              + f", LowState every {bridge.tick_dt * 1000:.1f} ms", flush=True)
        stop = _stop_on_sigterm()
        try:
            summary = bridge.run(args.seconds, stop=stop)
        except KeyboardInterrupt:
            summary = {"interrupted": True}
        finally:
            bridge.close()
        truth = bridge.ground_truth()
        truth["bridge_run"] = summary
        if args.json:
            try:
                Path(args.json).parent.mkdir(parents=True, exist_ok=True)
                Path(args.json).write_text(json.dumps(truth, indent=2) + "\n")
            except OSError as exc:
                raise UserError(f"cannot write '{args.json}': {exc.strerror}; choose a writable path") from None
    except UserError as exc:
        print(f"stridelab bridge: error: {exc}", file=sys.stderr)
        return 2
    print(f"bridge: done {summary}", flush=True)
    print(f"bridge: ground truth {json.dumps(truth)}", flush=True)
    return 0


def _stop_on_sigterm():
    """A threading.Event set by SIGTERM / SIGINT, so `kill PID` still writes the --json."""
    import signal
    import threading

    stop = threading.Event()

    def handler(signum, frame):
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return stop


if __name__ == "__main__":
    sys.exit(main())
