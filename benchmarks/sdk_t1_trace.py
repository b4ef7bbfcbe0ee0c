"""The T1 over DDS, traced tick by tick: what the estimator and the controller saw before a trip.

    python benchmarks/sdk_t1_trace.py [--domain 91] [--seconds 22] [--out benchmarks/results/sdk_t1_trace.json]

Runs `stridelab bridge` (real time, DDS) as its own process and the deploy runner with the
`t1_rested` config in this one, recording on every controller tick the estimated base position,
the estimated feet, the controller's CoM height reference and the knee and ankle-pitch angles.
The JSON has the trip (if any), ground truth from the bridge, and samples of those traces every
0.5 s. Used to trace the T1 row of
sdk_acceptance.py to the ankle-pitch stop (README, deploy section).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

from stridelab.sdk.channels import make_channel_factory  # noqa: E402
from stridelab.sdk.deploy import DeployRunner, load_deploy_config  # noqa: E402

JOINTS = ("L_knee", "R_knee", "L_ankle_pitch", "R_ankle_pitch")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, default=91)
    ap.add_argument("--seconds", type=float, default=22.0, help="deploy seconds (prepare included)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "sdk_t1_trace.json"))
    args = ap.parse_args()
    out = Path(args.out)
    truth_path = Path(tempfile.gettempdir()) / f"sdk_t1_trace_bridge_{args.domain}.json"   # read into the JSON
    bridge = subprocess.Popen(["stridelab", "bridge", "--robot", "t1", "--variant", "rested", "--transport", "dds",
                               "--domain", str(args.domain), "--realtime", "--hold-until-command",
                               "--seconds", str(args.seconds + 23.0), "--json", str(truth_path)])
    time.sleep(3.0)
    config = load_deploy_config("t1_rested")
    runner = DeployRunner(config, make_channel_factory("dds", domain_id=args.domain))
    controller = runner.controller          # EstimatedController around the ReferenceController
    reference = controller.inner
    idx = [reference.spec.joint_names.index(n) for n in JOINTS]
    rows = []
    act = controller.act

    def traced_act(state, command):
        cmd = act(state, command)
        est = controller.last_estimate
        rows.append(np.r_[state.t, est.base_pos, controller.estimator.x[6:], reference.p_des[2], state.q[idx]])
        return cmd

    controller.act = traced_act
    try:
        summary = runner.run(args.seconds)
    finally:
        runner.close()
        bridge.wait(timeout=120)
    trace = np.array(rows)
    n_feet = len(reference.spec.feet)
    t = trace[:, 0] - trace[0, 0]
    base_z = trace[:, 3]
    feet_z = trace[:, 4:4 + 3 * n_feet].reshape(len(t), n_feet, 3)[:, :, 2]
    com_ref_z = trace[:, 4 + 3 * n_feet]
    q = trace[:, 5 + 3 * n_feet:]
    samples = []
    for second in np.arange(0.0, t[-1], 0.5):
        i = int(np.searchsorted(t, second))
        samples.append({"t_s": round(float(t[i]), 3), "base_z_m": round(float(base_z[i]), 4),
                        "feet_z_m": [round(float(z), 4) for z in feet_z[i]],
                        "com_height_reference_m": round(float(com_ref_z[i]), 4),
                        **{name: round(float(q[i, k]), 3) for k, name in enumerate(JOINTS)}})
    result = {
        "benchmark": "sdk_t1_trace", "machine": machine_info(),
        "deploy": {k: summary.get(k) for k in ("fell", "seconds", "command_rate_hz", "safety_trips")},
        "ground_truth": json.loads(truth_path.read_text()) if truth_path.exists() else None,
        "ankle_pitch_min_rad": round(float(q[:, 2:].min()), 4), "ankle_pitch_lower_limit_rad": -0.40,
        "knee_min_rad_before_last_second": round(float(q[t < t[-1] - 1.0, :2].min()), 3),
        "stance_feet_z_abs_max_m": round(float(np.abs(np.min(feet_z, axis=1)).max()), 4),
        "every_half_second": samples,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: result[k] for k in ("deploy", "ankle_pitch_min_rad", "knee_min_rad_before_last_second",
                                               "stance_feet_z_abs_max_m")}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
