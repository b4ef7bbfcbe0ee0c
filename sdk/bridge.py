"""The simulator as a robot on the deploy interface: LowState out, LowCmd in.

    bridge = Bridge(load_robot("littledog"), make_channel_factory("inprocess"))
    bridge.run(seconds=5)          # paced to the wall clock; or bridge.tick() from your own loop

As its own process (what a real robot looks like to the deploy runner):

    stridelab bridge --robot littledog --transport dds --domain 37           # until Ctrl-C
    stridelab bridge --robot littledog --transport dds --seconds 30 --json runs/truth.json

By default the bridge behaves like a robot: it runs on the wall clock (500 Hz LowState, LowCmds aged
on time.monotonic) until Ctrl-C / SIGTERM or `--seconds`, and until the first LowCmd arrives it holds
the robot's home pose with the spec's gains, as a robot stands in its prepare mode before a deploy
program takes over. `--fast` (`fast=True`) free-runs on simulated time instead, as fast as the CPU
allows, ageing LowCmds on simulated time: for tests and batch runs, where the deploy side is stepped
in lock-step. `--realtime` and `--hold-until-command` are accepted for old scripts and change nothing.

Every publish tick (500 Hz when the robot's physics dt allows: every round(0.002 / dt) physics steps)
the bridge takes the newest LowCmd from rt/joint_ctrl, converts it with the messages module and lets
the Simulator apply it with the joint law (clipped to the effort limits) for those physics steps, then
publishes one LowState on rt/low_state (IMU rpy / gyro / acc from the simulated sensors, and the motor
states). When the newest LowCmd is older than `command_timeout`, or does not fit the robot / is not
finite, the bridge holds a damping command (zero stiffness, the spec's kd) instead, as a motor driver
does when its controller goes silent.

With the booster transport (`--transport booster`, sdk/booster.py) the bridge speaks Booster's own
wire to the official SDK's clients and obeys robot modes as a T1 does: it starts in prepare mode
(holding the home pose), answers the SDK's ChangeMode / GetMode calls, applies LowCmds only in
custom mode (MotorCmd.mode is then not read) and damps in damping mode.

Only LowState is published: the Booster message has no fields for the ground-truth base pose, so the
deploy side works from what a real robot reports. A test that wants the truth reads `bridge.sim`.

Ground truth (`ground_truth()`, `--json FILE`): the bridge measures the walk keys of docs/metrics.md
(fell, distance_m, mean_vx, ..., min_stability_margin_m) from the simulator over the window in which
it applies Custom-mode LowCmds (MotorCmd.mode 3; the first such window): the honest measure of a
deploy run, to compare with `stridelab walk`. `fell` covers that window only. What follows the window
(the deploy ended or tripped: damping LowCmds, or none and the bridge's own damping) is no part of the
run; `after_custom` says in words how the window ended and where the base went after it (a robot
sinking in damping is not a fall of the deploy). The velocity command is not on the wire, so
velocity_rmse and vx_tracking_error are left to the deploy JSON.

Clocks: `tick()` called from your own loop ages LowCmds on simulated time (or on `clock` when given),
so lock-step tests, which call it alternately with the runner, are deterministic. `run()` paces each
tick to the wall clock and ages LowCmds on it, unless `fast`.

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
from .messages import (MODE_CUSTOM, MODE_DAMPING, MODE_PREPARE, MODE_WALKING, LowCmd, LowState,
                       joint_command_from_low_cmd, low_state_from_robot_state)
from .realtime import freeze_heap

PUBLISH_DT = 0.002  # 500 Hz, the Booster / Unitree low-level rate
MODE_WORDS = {MODE_DAMPING: "damping", MODE_PREPARE: "prepare", MODE_WALKING: "walking", MODE_CUSTOM: "custom"}


class Bridge:
    def __init__(self, robot, factory, terrain: str = "flat", command_timeout: float = 0.1,
                 latency: float = 0.0, freeze_after: int | None = None, nan_after: int | None = None,
                 fast: bool = False, clock=None, hold_until_command: bool = True):
        """`fast`: run() free-runs on simulated time (default: paced to the wall clock).
        `clock`: what LowCmds are aged on (default: simulated time in tick(), the wall clock in a
        paced run()). `hold_until_command` (default true): the home pose with the spec's gains until
        the first LowCmd; false: damping from the start."""
        if command_timeout <= 0:
            raise UserError(f"command timeout must be > 0 s; given {command_timeout}")
        if latency < 0:
            raise UserError(f"latency must be >= 0 s; given {latency}")
        self.robot = robot
        self.sim = Simulator(robot, terrain=terrain, command_delay=latency)
        self.steps_per_tick = max(1, int(round(PUBLISH_DT / self.sim.dt)))
        self.tick_dt = self.steps_per_tick * self.sim.dt
        self.command_timeout = float(command_timeout)
        self.freeze_after, self.nan_after = freeze_after, nan_after
        self.fast = fast
        self.clock = clock
        self.state_pub = factory.publisher(TOPIC_LOW_STATE, LowState)
        self.cmd_sub = factory.subscriber(TOPIC_JOINT_CTRL, LowCmd)
        # a transport with a robot-mode service (booster): the robot's mode, not MotorCmd.mode, decides
        self.robot_modes = getattr(factory, "robot_modes", None)
        self.damping = JointCommand.damping(robot.spec.n_joints, robot.spec.kd)
        self.hold_until_command = hold_until_command
        self.stand = JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd)
        self.published = 0          # LowStates written
        self.commands_applied = 0   # ticks that applied a received LowCmd (others held damping / the home pose)
        self.rejected = 0           # LowCmds that did not fit the robot or were not finite
        self._seen = 0
        self._cmd_arrived = -np.inf
        self._cmd: JointCommand | None = None
        self._cmd_mode: int | None = None
        self._applied = "hold" if hold_until_command else "damping"   # what the last tick applied
        self._frozen: LowState | None = None
        self._first_cmd_t: float | None = None
        # the Custom-mode window (simulated time) and what came after it
        self._recorder: MetricsRecorder | None = None
        self._custom_t0: float | None = None
        self._custom_t1: float | None = None      # end of the last tick that applied a Custom LowCmd
        self._custom_fall: str | None = None
        self._fall_before: str | None = None
        self._rec_t0 = 0.0
        self._after: list[tuple[float, str]] = []  # (t, what the bridge applied from then on)
        self._after_h: list[float] | None = None   # base height after the window: first, lowest, last
        self._custom_again: float | None = None

    # --- one publish tick ------------------------------------------------------------------------
    def current_command(self, now: float) -> JointCommand:
        """The newest LowCmd as a JointCommand; the home pose before the first one (with
        hold_until_command); damping when it is stale or unusable."""
        count = self.cmd_sub.count
        if count != self._seen:
            self._seen = count
            self._cmd_arrived = now
            if self._first_cmd_t is None:
                self._first_cmd_t = self.sim.t
            low = self.cmd_sub.read_latest()
            try:
                cmd = joint_command_from_low_cmd(low, self.robot)
                self._cmd = cmd if cmd.is_finite() else None
                if self.robot_modes is None:
                    self._cmd_mode = int(low.motor_cmd[0].mode) if low.motor_cmd else None
            except (UserError, ValueError):
                self._cmd = None
            if self._cmd is None:
                self.rejected += 1
        if self.robot_modes is not None:
            mode = self.robot_modes.mode
            if mode == MODE_PREPARE:        # the robot's own controller holds its pose; LowCmds wait
                self._applied = "hold"
                return self.stand
            if mode != MODE_CUSTOM:
                self._applied = "damping"
                return self.damping
            self._cmd_mode = MODE_CUSTOM
        if self._seen == 0:
            self._applied = "hold" if self.hold_until_command else "damping"
            return self.stand if self.hold_until_command else self.damping
        if self._cmd is None:
            self._applied = "rejected"
            return self.damping
        if now - self._cmd_arrived > self.command_timeout:
            self._applied = "timeout"
            return self.damping
        self._applied = "custom" if self._cmd_mode == MODE_CUSTOM else f"mode {self._cmd_mode}"
        self.commands_applied += 1
        return self._cmd

    def _base_height(self, state) -> float:
        x, y, z = (float(v) for v in state.base_pos[:3])
        return z - float(self.sim.terrain.height(x, y))

    def _record_truth(self, state) -> None:
        """Ground-truth metrics over the (first) Custom-mode window; heights after it."""
        sim = self.sim
        custom = self._applied == "custom"
        if self._custom_t0 is None:
            if not custom:
                return
            self._fall_before = sim.fell()   # latched before the window: the deploy started on a fallen robot
            self._recorder = MetricsRecorder(len(self.robot.spec.feet), state.base_pos[:2].copy())
            self._custom_t0 = sim.t - self.tick_dt
            self._rec_t0 = sim.t
        if not self._after:
            if custom:
                cop = sim.center_of_pressure() if self.robot.spec.kind == "biped" else None
                self._recorder.record(sim.t - self._rec_t0, state, Command(), sim.com()[:2],
                                      sim.support_points(), cop)
                self._custom_fall = sim.fell()
                self._custom_t1 = sim.t
                return
            self._after.append((sim.t - self.tick_dt, self._applied))
        elif custom:
            if self._custom_again is None:
                self._custom_again = sim.t - self.tick_dt
        elif self._applied != self._after[-1][1] and len(self._after) < 4:
            self._after.append((sim.t - self.tick_dt, self._applied))
        h = self._base_height(state)
        if self._after_h is None:
            self._after_h = [h, h, h]
        else:
            self._after_h[1] = min(self._after_h[1], h)
            self._after_h[2] = h

    def _describe(self, what: str) -> str:
        if what == "timeout":
            return f"no LowCmd for {self.command_timeout:g} s"
        if what == "rejected":
            return "a LowCmd that did not fit the robot or was not finite"
        if what.startswith("mode "):
            mode = what.split()[1]
            word = MODE_WORDS.get(int(mode)) if mode.lstrip("-").isdigit() else None
            return f"LowCmds in {word or 'unknown'} mode (MotorCmd.mode {mode})"
        return what

    def after_custom(self) -> str | None:
        """In words: how the Custom-mode window ended and what the robot did after it (None when
        there was no window)."""
        if self._custom_t0 is None:
            return None
        if not self._after:
            return f"the Custom-mode window was still open when the bridge stopped (t={self.sim.t:.2f} s)"
        steps = ", then ".join(f"{self._describe(what)} from t={t:.2f} s" for t, what in self._after)
        damping = all(w in ("timeout", "rejected", f"mode {MODE_DAMPING}") for _, w in self._after)
        text = f"{steps}: {'damping' if damping else 'those commands, or damping once stale'}"
        if self._after_h is not None:
            first, lowest, last = self._after_h
            text += f"; base settled from {first:.3f} m to {last:.3f} m by t={self.sim.t:.2f} s"
            if lowest < self.robot.spec.fall_height and self._custom_fall is None and self._fall_before is None:
                text += (f" (below the fall height {self.robot.spec.fall_height} m only after the "
                         "Custom-mode window: not a fall of the run)")
        if self._custom_again is not None:
            text += f"; Custom-mode LowCmds again from t={self._custom_again:.2f} s (not scored)"
        return text

    def ground_truth(self) -> dict:
        """The walk keys of the Custom-mode window, from the simulator (see the module docstring)."""
        rec = self._recorder
        fall = self._custom_fall
        if self._fall_before is not None:
            fall = f"fallen before the Custom-mode window began ({self._fall_before})"
        out = {"robot": self.robot.spec.name, "variant": self.robot.spec.variant,
               "metrics_source": "simulator ground truth over the Custom-mode window",
               "custom_window_s": ([round(self._custom_t0, 4), round(self._custom_t1, 4)]
                                   if self._custom_t0 is not None else None),
               "seconds": round(rec.t[-1], 4) if rec is not None and rec.t else 0.0,
               "fell": fall is not None, "fall_reason": fall, "after_custom": self.after_custom()}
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
        """Apply the current command for one publish period of physics, then publish a LowState.
        `now` (what LowCmds are aged on): default `clock()`, else simulated time."""
        if now is None:
            now = self.clock() if self.clock is not None else self.sim.t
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
        is set. Paced (not `fast`), each tick waits for the wall clock and never runs ahead of it;
        when the bridge itself falls behind (a busy CPU) it does not catch up with a burst of ticks
        (the runner could not answer inside a burst: the robot would see one stale command for
        several ticks, which a real robot, whose physics never lags, does not): simulated time
        slips instead, and `slipped_s` in the summary says by how much."""
        if seconds is not None and seconds <= 0:
            raise UserError(f"--seconds must be > 0; given {seconds}")
        paced = not self.fast
        clock = self.clock or (time.monotonic if paced else (lambda: self.sim.t))
        start_sim = self.sim.t
        wall0 = time.monotonic()
        deadline = wall0
        slipped = 0.0
        freeze_heap()        # no 28 ms full collections inside the loop (sdk/realtime.py)
        self.publish_initial()
        while (seconds is None or self.sim.t - start_sim < seconds - 1e-9) and not (stop is not None and stop.is_set()):
            self.tick(clock())
            if paced:
                deadline += self.tick_dt
                lag = deadline - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                elif lag < -0.5 * self.tick_dt:
                    slipped -= lag
                    deadline = time.monotonic()
        wall = time.monotonic() - wall0
        return {"clock": "wall (paced)" if paced else "simulated (fast)",
                "sim_s": round(self.sim.t - start_sim, 4), "wall_s": round(wall, 3), "published": self.published,
                "first_low_cmd_s": None if self._first_cmd_t is None else round(self._first_cmd_t, 4),
                "commands_applied": self.commands_applied, "rejected": self.rejected,
                "slipped_s": round(slipped, 3) if paced else None}

    def close(self) -> None:
        self.state_pub.close()
        self.cmd_sub.close()


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"'{text}' must be a positive number")
    return value


def _nonneg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"'{text}' must be a number >= 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    from stridelab.models.spec import builtin_spec_paths

    from .deploy import HelpFormatter
    p = argparse.ArgumentParser(
        prog="stridelab bridge", formatter_class=HelpFormatter,
        description="Run the simulator as a robot on the deploy interface: LowState out, LowCmd in.\n"
                    "Paced to the wall clock, it stands in its home pose (the spec's gains) until the first\n"
                    "LowCmd and runs until Ctrl-C / SIGTERM or --seconds; --fast free-runs on simulated time.",
        epilog="example, two terminals:\n"
               "  stridelab bridge --robot littledog --transport dds --json runs/truth.json\n"
               "  stridelab deploy --config littledog --transport dds --vx 0.2 --seconds 15")
    p.add_argument("--robot", required=True,
                   help=f"a built-in robot ({', '.join(builtin_spec_paths())}) or a spec .toml path")
    p.add_argument("--variant", default=None, help="the robot's variant (e.g. t1: rested, retracted)")
    p.add_argument("--terrain", default="flat", help="terrain")
    p.add_argument("--transport", choices=TRANSPORTS, default="inprocess", help="channel transport")
    p.add_argument("--domain", type=int, default=DEFAULT_DOMAIN_ID, help="DDS domain (never the robot's 0)")
    p.add_argument("--interface", default="lo", help="DDS network interface")
    p.add_argument("--seconds", type=_positive, default=None,
                   help="simulated seconds to run (default: until Ctrl-C / SIGTERM)")
    p.add_argument("--fast", action="store_true",
                   help="free-run on simulated time, as fast as the CPU allows (tests; default: paced to the wall clock)")
    p.add_argument("--realtime", action="store_true", help=argparse.SUPPRESS)            # the default now
    p.add_argument("--hold-until-command", action="store_true", help=argparse.SUPPRESS)  # the default now
    p.add_argument("--latency", type=_nonneg, default=0.0, help="command latency (s)")
    p.add_argument("--command-timeout", type=_positive, default=0.1,
                   help="hold damping when the newest LowCmd is older than this (s)")
    p.add_argument("--json", default=None, metavar="FILE",
                   help="at exit, write the ground-truth walk metrics of the Custom-mode window here "
                        "(default: none written)")
    p.add_argument("--freeze-after", type=int, default=None, help=argparse.SUPPRESS)  # test flag
    p.add_argument("--nan-after", type=int, default=None, help=argparse.SUPPRESS)     # test flag
    return p


def main(argv=None) -> int:
    from .deploy import check_output_path, stop_on_signals

    args = build_parser().parse_args(argv)
    if args.realtime and args.fast:
        print("stridelab bridge: error: --realtime and --fast contradict; drop --realtime (pacing is the default)",
              file=sys.stderr)
        return 2
    stop, restore = stop_on_signals()
    try:
        if args.json:
            check_output_path(args.json, "--json")
        robot = load_robot(args.robot, args.variant)
        factory = make_channel_factory(args.transport, args.domain, args.interface, robot=robot, side="robot")
        bridge = Bridge(robot, factory, terrain=args.terrain, command_timeout=args.command_timeout,
                        latency=args.latency, freeze_after=args.freeze_after, nan_after=args.nan_after,
                        fast=args.fast)
        print(f"bridge: {robot.spec.label} on {args.transport}"
              + (f" domain {args.domain}" if args.transport != "inprocess" else "")
              + (" (Booster's topics and types; mode calls answered, LowCmds obeyed in custom mode)"
                 if args.transport == "booster" else "")
              + f", LowState every {bridge.tick_dt * 1000:.1f} ms, "
              + ("simulated time (fast)" if args.fast else "paced to the wall clock")
              + ", home pose until the first LowCmd; "
              + (f"{args.seconds:g} s" if args.seconds else "until Ctrl-C"), flush=True)
        try:
            summary = bridge.run(args.seconds, stop=stop)
        finally:
            bridge.close()
        if stop.is_set():
            summary["stopped_by"] = stop.signal_name
        modes = getattr(factory, "robot_modes", None)
        if modes is not None:
            summary["robot_modes"] = modes.changes
            summary["mode_requests"] = modes.requests
        if hasattr(factory, "close"):
            factory.close()
        truth = bridge.ground_truth()
        truth["bridge_run"] = summary
        if args.json:
            try:
                Path(args.json).write_text(json.dumps(truth, indent=2) + "\n")
            except OSError as exc:
                raise UserError(f"cannot write '{args.json}': {exc.strerror}; choose a writable path") from None
    except UserError as exc:
        print(f"stridelab bridge: error: {exc}", file=sys.stderr)
        return 2
    finally:
        restore()
    print(f"bridge: done {json.dumps(summary)}", flush=True)
    print(f"bridge: ground truth {json.dumps({k: v for k, v in truth.items() if k != 'bridge_run'})}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
