"""Deploy-interface latency and command rate over CycloneDDS on loopback, against the SDK targets.

    python benchmarks/sdk_latency.py [--seconds 60] [--reference-seconds 10] [--out benchmarks/results/sdk_latency.json]

Two processes on one machine, DDS domain chosen at random (never 0), loopback only:
- this process plays the robot: every 2 ms (500 Hz) it publishes a LowState of LittleDog at its
  home pose (stamp = its monotonic clock) on rt/low_state and waits for the next LowCmd on
  rt/joint_ctrl;
- `python -m stridelab.sdk.deploy` is the deploy runner, unchanged, as its own process (ticking on
  each new LowState, safety checks, effort clipping, logging, publishing).

`round_trip_ms`: from writing a LowState to the arrival of the next LowCmd (the runner's answer to
it: it ticks on each LowState and otherwise only after 1.5 periods of silence); p50, p99, max over
every LowState (an answer later than the period delays the next LowState, as it would a robot's
next tick), and the count with no answer within 20 ms. `command_rate_hz`: LowCmds received
per second over the whole run and the lowest 1 s window. Target: p99 <= 2 ms, >= 490 Hz
sustained for 60 s. Phase 1 runs the `stand` controller (the SDK path alone); phase 2 the
`reference` controller (gait -> MPC -> WBC behind the Kalman filter, on a state that does not move)
to show what the controller adds.

The CPU is shared with whatever else runs: the JSON records the load average before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

from stridelab.models import load_robot  # noqa: E402
from stridelab.sdk import LowCmd, LowState, TOPIC_JOINT_CTRL, TOPIC_LOW_STATE, make_channel_factory  # noqa: E402
from stridelab.sdk.deploy import CONFIG_DIR  # noqa: E402
from stridelab.sdk.messages import low_state_from_robot_state  # noqa: E402

PERIOD = 0.002
ANSWER_TIMEOUT = 0.02   # a LowState unanswered this long counts as lost (and lowers the rate)


def home_low_state(robot) -> LowState:
    from stridelab.envs.simulator import Simulator
    state = Simulator(robot).state()
    return low_state_from_robot_state(state, robot)


def run_phase(controller: str, seconds: float, domain: int, factory, robot, nice: int = 0) -> dict:
    raw = yaml.safe_load((CONFIG_DIR / "littledog.yaml").read_text())
    raw["controller"] = {"name": controller, "control_dt": 0.002}
    if controller == "reference":
        raw["controller"]["gait"] = "stand"
    raw.pop("command", None)
    raw["prepare"]["duration_s"] = 0.2
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "bench.yaml"
        cfg.write_text(yaml.safe_dump(raw))
        js = Path(tmp) / "deploy.json"
        state_pub = factory.publisher(TOPIC_LOW_STATE, LowState)
        cmd_sub = factory.subscriber(TOPIC_JOINT_CTRL, LowCmd)
        proc = subprocess.Popen([*(["nice", "-n", str(nice)] if nice else []), sys.executable, "-m", "stridelab.sdk.deploy", "--config", str(cfg), "--transport",
                                 "dds", "--domain", str(domain), "--seconds", str(seconds + 0.5), "--json", str(js)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        low = home_low_state(robot)
        try:
            # discovery: publish until the runner answers
            deadline = time.monotonic() + 30
            while cmd_sub.count == 0:
                low.stamp = time.monotonic()
                state_pub.write(low)
                time.sleep(PERIOD)
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"deploy runner did not answer: {proc.stderr.read().decode()[-500:]}")
            rtt, arrivals, missed = [], [], 0
            start = time.monotonic()
            next_tick = start
            while time.monotonic() - start < seconds:
                seen = cmd_sub.count
                sent = time.monotonic()
                low.stamp = sent
                state_pub.write(low)
                if cmd_sub.wait_newer(seen, ANSWER_TIMEOUT):
                    rtt.append(time.monotonic() - sent)
                else:
                    missed += 1
                next_tick += PERIOD
                lag = next_tick - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                elif lag < -0.05:
                    next_tick = time.monotonic()
                arrivals.append((time.monotonic(), cmd_sub.count))
            wall = time.monotonic() - start
            total_cmds = arrivals[-1][1] - arrivals[0][1]
            # lowest rate over 1 s windows
            t = np.array([a[0] for a in arrivals])
            c = np.array([a[1] for a in arrivals])
            windows = []
            w0 = t[0]
            while w0 + 1.0 <= t[-1]:
                i0, i1 = np.searchsorted(t, w0), np.searchsorted(t, w0 + 1.0)
                windows.append((c[i1 - 1] - c[i0]) / (t[i1 - 1] - t[i0]))
                w0 += 1.0
        finally:
            proc.wait(timeout=60)
            state_pub.close()
            cmd_sub.close()
        deploy = json.loads(js.read_text()) if js.exists() else {}
    r = np.array(rtt) * 1000
    return {
        "controller": controller, "seconds": round(wall, 2), "low_states_sent": len(rtt) + missed,
        "round_trip_ms": {"p50": float(np.percentile(r, 50)), "p99": float(np.percentile(r, 99)),
                          "max": float(r.max()), "answered": len(rtt), "unanswered_20ms": missed,
                          "over_2ms_share": float(np.mean(r > 2.0))},
        "command_rate_hz": {"received_overall": total_cmds / wall, "received_lowest_1s_window": float(min(windows)),
                            "deploy_reported": deploy.get("command_rate_hz")},
        "deploy_safety_trips": deploy.get("safety_trips"),
    }


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--reference-seconds", type=float, default=10.0)
    p.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "sdk_latency.json"))
    p.add_argument("--nice", type=int, default=0,
                   help="niceness of both processes (negative: raised priority, needs root) on a shared machine")
    args = p.parse_args()
    if args.nice:
        os.nice(args.nice)
    domain = random.randint(20, 200)
    factory = make_channel_factory("dds", domain_id=domain)
    robot = load_robot("littledog")
    load_before = os.getloadavg()
    phases = {"stand": run_phase("stand", args.seconds, domain, factory, robot, args.nice)}
    if args.reference_seconds > 0:
        phases["reference"] = run_phase("reference", args.reference_seconds, domain, factory, robot, args.nice)
    load_after = os.getloadavg()
    stand = phases["stand"]
    result = {
        "benchmark": "sdk_latency", "machine": machine_info(), "transport": "dds (CycloneDDS, loopback)",
        "nice": args.nice,
        "load_average_1_5_15": {"before": [round(x, 2) for x in load_before], "after": [round(x, 2) for x in load_after]},
        "targets": {"round_trip_p99_ms": 2.0, "command_rate_hz_sustained_60s": 490.0},
        "met": {"round_trip_p99": stand["round_trip_ms"]["p99"] <= 2.0,
                "command_rate": stand["command_rate_hz"]["received_overall"] >= 490.0 and args.seconds >= 60},
        "phases": phases,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("load_average_1_5_15", "met")}, indent=1))
    for name, ph in phases.items():
        print(name, json.dumps(ph["round_trip_ms"]), json.dumps(ph["command_rate_hz"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
