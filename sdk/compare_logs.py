"""`stridelab compare-logs A.npz B.npz --out FILE.png`: joint positions and velocities of two deploy
logs, over one gait cycle and over the whole run, with the RMS gaps (the thesis's policy-vs-baseline
and sim-vs-real figures).

Both logs are `stridelab deploy --log` files (DeployRunner.save_log). Only their Custom-mode rows
are compared, on the robot's clock: t = LowState stamp - the stamp of the first Custom row.

- overall: B is interpolated onto A's times over the span both cover; per joint the RMS of
  q_A - q_B (rad) and dq_A - dq_B (rad/s); `q_rms_rad` / `dq_rms_rad_s` are the RMS over all joints.
- one gait cycle: each log is folded on the gait period (from the log, or --period) after the
  first `--skip` seconds (default 2 s, the settle window of docs/metrics.md) and averaged in 50 phase
  bins; the RMS gaps are those of the two phase-averaged cycles. Without a period (a standing
  gait) the cycle panel is left out.

The figure shows `--joints` (default: the three joints that move most in A), A solid and B dashed;
the numbers for every joint go to stdout and to a JSON next to the PNG (FILE.json).
"""
from __future__ import annotations

import argparse
import json
import sys
import zipfile
from pathlib import Path

import numpy as np

from stridelab.models import UserError

from .messages import MODE_CUSTOM, MOTOR_FIELDS

PHASE_BINS = 50
REQUIRED = ("t", "mode", "low_state", "joint_names")


def load_log(path: str | Path) -> dict:
    """The arrays of a deploy log, checked; UserError naming the problem otherwise."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"log '{path}' does not exist; give a file written by `stridelab deploy --log FILE.npz`")
    if not zipfile.is_zipfile(path):
        raise UserError(f"log '{path}' is not an .npz archive; give a file written by `stridelab deploy --log`")
    try:
        with np.load(path, allow_pickle=False) as data:
            log = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise UserError(f"log '{path}' is not a readable .npz ({exc}); give a `stridelab deploy --log` file") from None
    missing = [k for k in REQUIRED if k not in log]
    if missing:
        raise UserError(f"log '{path}' lacks {', '.join(missing)}: not a `stridelab deploy --log` file")
    names = [str(n) for n in np.atleast_1d(log["joint_names"])]
    n = len(names)
    states = np.asarray(log["low_state"], dtype=float)
    if states.ndim != 2 or states.shape[1] < 12 + MOTOR_FIELDS * n or len(states) != len(log["mode"]):
        raise UserError(f"log '{path}': low_state has shape {states.shape}, expected (rows, >= {12 + MOTOR_FIELDS * n}) "
                        f"for {n} joints with one row per mode entry; the file is damaged")
    custom = np.asarray(log["mode"]) == MODE_CUSTOM
    rows = states[custom]
    rows = rows[np.all(np.isfinite(rows[:, :12 + MOTOR_FIELDS * n]), axis=1)]
    if len(rows) < 10:
        raise UserError(f"log '{path}' has {len(rows)} usable Custom-mode rows; a run that reached the "
                        "controller is needed (did it trip before custom mode?)")
    # one row per LowState: keep the first row of each stamp (a runner may act twice on one state)
    _, first = np.unique(rows[:, 0], return_index=True)
    rows = rows[np.sort(first)]
    motors = rows[:, 12:12 + MOTOR_FIELDS * n].reshape(len(rows), n, MOTOR_FIELDS)
    period = float(log["gait_period_s"]) if "gait_period_s" in log else float("nan")
    return {"path": str(path), "names": names, "t": rows[:, 0] - rows[0, 0], "q": motors[:, :, 1],
            "dq": motors[:, :, 2], "period": period,
            "label": str(log["robot"]) if "robot" in log else path.stem,
            "gait": str(log["gait"]) if "gait" in log else ""}


def _rms(x: np.ndarray, axis=None) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def phase_average(t: np.ndarray, x: np.ndarray, period: float, skip: float) -> np.ndarray:
    """Mean of x (rows over t) in PHASE_BINS bins of ((t mod period) / period), after `skip` s."""
    keep = t >= skip
    if keep.sum() < PHASE_BINS:
        raise UserError(f"fewer than {PHASE_BINS} samples after the first {skip} s: the run is too short "
                        "for a gait-cycle comparison (lower --skip)")
    phase = ((t[keep] % period) / period * PHASE_BINS).astype(int).clip(0, PHASE_BINS - 1)
    out = np.full((PHASE_BINS, x.shape[1]), np.nan)
    for b in range(PHASE_BINS):
        sel = phase == b
        if sel.any():
            out[b] = x[keep][sel].mean(axis=0)
    return out


def compare(a: dict, b: dict, period: float | None = None, skip: float = 2.0) -> dict:
    """RMS gaps (see the module docstring); raises UserError when the logs do not match."""
    if a["names"] != b["names"]:
        raise UserError(f"the logs are of different joints ({len(a['names'])} in {a['path']}, "
                        f"{len(b['names'])} in {b['path']}); compare runs of the same robot")
    end = min(a["t"][-1], b["t"][-1])
    sel = a["t"] <= end
    if sel.sum() < 10:
        raise UserError("the two logs overlap by less than 10 samples in Custom mode")
    ta = a["t"][sel]
    result = {"a": a["path"], "b": b["path"], "joints": a["names"], "window_s": float(end)}
    gaps = {}
    for key in ("q", "dq"):
        bi = np.column_stack([np.interp(ta, b["t"], b[key][:, j]) for j in range(len(a["names"]))])
        gaps[key] = a[key][sel] - bi
    result["overall"] = {
        "q_rms_rad": float(_rms(gaps["q"])), "dq_rms_rad_s": float(_rms(gaps["dq"])),
        "per_joint": {n: {"q_rms_rad": float(_rms(gaps["q"][:, j])), "dq_rms_rad_s": float(_rms(gaps["dq"][:, j]))}
                      for j, n in enumerate(a["names"])},
    }
    period = period if period is not None else (a["period"] if np.isfinite(a["period"]) else None)
    result["period_s"] = period
    if period is not None:
        if period <= 0:
            raise UserError(f"--period must be > 0; given {period}")
        cyc = {}
        for key in ("q", "dq"):
            ca, cb = phase_average(a["t"], a[key], period, skip), phase_average(b["t"], b[key], period, skip)
            cyc[key] = (ca, cb)
        d_q = cyc["q"][0] - cyc["q"][1]
        d_dq = cyc["dq"][0] - cyc["dq"][1]
        result["cycle"] = {
            "skip_s": skip, "q_rms_rad": float(np.sqrt(np.nanmean(d_q ** 2))),
            "dq_rms_rad_s": float(np.sqrt(np.nanmean(d_dq ** 2))),
            "per_joint": {n: {"q_rms_rad": float(np.sqrt(np.nanmean(d_q[:, j] ** 2))),
                              "dq_rms_rad_s": float(np.sqrt(np.nanmean(d_dq[:, j] ** 2)))}
                          for j, n in enumerate(a["names"])},
        }
        result["_cycles"] = cyc
    return result


def plot(a: dict, b: dict, result: dict, joints: list[int], out: Path, labels: tuple[str, str]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has_cycle = "cycle" in result
    cols = 2 if has_cycle else 1
    fig, axes = plt.subplots(2, cols, figsize=(6.5 * cols, 6.5), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for row, (key, unit) in enumerate((("q", "rad"), ("dq", "rad/s"))):
        ax = axes[row, cols - 1]
        for c, j in enumerate(joints):
            ax.plot(a["t"], a[key][:, j], color=colors[c % len(colors)], lw=0.8, label=f"{a['names'][j]} A")
            ax.plot(b["t"], b[key][:, j], "--", color=colors[c % len(colors)], lw=0.8, label=f"{a['names'][j]} B")
        ov = result["overall"][f"{key}_rms_rad" if key == "q" else "dq_rms_rad_s"]
        ax.set_title(f"overall: {'joint position' if key == 'q' else 'joint velocity'}, RMS gap {ov:.3g} {unit}",
                     fontsize=9)
        ax.set_xlabel("time in custom mode (s)")
        ax.set_ylabel(f"{key} ({unit})")
        ax.grid(alpha=0.3)
        if has_cycle:
            ax = axes[row, 0]
            ca, cb = result["_cycles"][key]
            phase = (np.arange(PHASE_BINS) + 0.5) / PHASE_BINS
            for c, j in enumerate(joints):
                ax.plot(phase, ca[:, j], color=colors[c % len(colors)], label=f"{a['names'][j]}")
                ax.plot(phase, cb[:, j], "--", color=colors[c % len(colors)])
            cy = result["cycle"][f"{key}_rms_rad" if key == "q" else "dq_rms_rad_s"]
            ax.set_title(f"one gait cycle ({result['period_s']:.3g} s, phase-averaged): RMS gap {cy:.3g} {unit}",
                         fontsize=9)
            ax.set_xlabel("gait phase")
            ax.set_ylabel(f"{key} ({unit})")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{a['label']}: A = {labels[0]} (solid), B = {labels[1]} (dashed)", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stridelab compare-logs", description="Compare the joint positions and "
                                "velocities of two `stridelab deploy --log` files (one gait cycle and overall).")
    p.add_argument("a", metavar="A.npz")
    p.add_argument("b", metavar="B.npz")
    p.add_argument("--out", required=True, metavar="FILE.png", help="the figure; the numbers go to FILE.json")
    p.add_argument("--joints", default=None, help="comma-separated joint names to plot (default: the 3 that move most)")
    p.add_argument("--period", type=float, default=None, help="gait period in s (default: from log A)")
    p.add_argument("--skip", type=float, default=2.0, help="seconds of custom mode left out of the cycle (default 2)")
    p.add_argument("--labels", default="A,B", help="two names for the legend, e.g. 'bridge+deploy,direct'")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        out = Path(args.out)
        if out.suffix.lower() != ".png":
            raise UserError(f"--out '{args.out}' must end in .png")
        labels = tuple(s.strip() for s in args.labels.split(","))
        if len(labels) != 2:
            raise UserError(f"--labels '{args.labels}' must be two names separated by a comma")
        a, b = load_log(args.a), load_log(args.b)
        result = compare(a, b, args.period, args.skip)
        if args.joints:
            wanted = [s.strip() for s in args.joints.split(",") if s.strip()]
            unknown = [w for w in wanted if w not in a["names"]]
            if unknown:
                raise UserError(f"--joints: {', '.join(unknown)} not in the logs; joints: {', '.join(a['names'])}")
            joints = [a["names"].index(w) for w in wanted]
        else:
            joints = list(np.argsort(-np.ptp(a["q"], axis=0))[:3])
        plot(a, b, result, joints, out, labels)
        result.pop("_cycles", None)
        result["labels"] = list(labels)
        js = out.with_suffix(".json")
        try:
            js.write_text(json.dumps(result, indent=2) + "\n")
        except OSError as exc:
            raise UserError(f"cannot write '{js}': {exc.strerror}") from None
    except UserError as exc:
        print(f"stridelab compare-logs: error: {exc}", file=sys.stderr)
        return 2
    ov = result["overall"]
    print(f"compare-logs: {result['window_s']:.1f} s of custom mode; overall RMS gap q {ov['q_rms_rad']:.4f} rad, "
          f"dq {ov['dq_rms_rad_s']:.4f} rad/s")
    if "cycle" in result:
        cy = result["cycle"]
        print(f"  one gait cycle ({result['period_s']} s, phase-averaged after {cy['skip_s']} s): "
              f"q {cy['q_rms_rad']:.4f} rad, dq {cy['dq_rms_rad_s']:.4f} rad/s")
    print(f"  {'joint':<18} {'q overall':>10} {'dq overall':>11}" + (f" {'q cycle':>9} {'dq cycle':>9}" if "cycle" in result else ""))
    for n in result["joints"]:
        o = ov["per_joint"][n]
        line = f"  {n:<18} {o['q_rms_rad']:>10.4f} {o['dq_rms_rad_s']:>11.4f}"
        if "cycle" in result:
            c = result["cycle"]["per_joint"][n]
            line += f" {c['q_rms_rad']:>9.4f} {c['dq_rms_rad_s']:>9.4f}"
        print(line)
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
