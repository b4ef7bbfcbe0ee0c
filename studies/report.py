"""A study's report: one self-contained HTML file (figures embedded as PNG data), from DIR/study.json,
DIR/summary.json and the cells (studies/study.py writes them).

Sections: the study as run and the machine; a summary table (controllers x scenarios, each headline
key's mean and 95% CI, the best per column marked); the paired differences to the first controller
(significant where the CI excludes 0); per scenario a bar chart with CI whiskers, the push-recovery
curve of a push sweep and the velocity trace of the median seed; the cells that failed.
"""
from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from stridelab.models import UserError

# the keys a scenario kind is judged by, first one first
KIND_KEYS = {
    "push_sweep": ["largest_push_mps", "fell", "velocity_rmse"],
    "command_script": ["velocity_rmse", "fell", "vx_rmse", "yaw_rate_rmse"],
}
DEFAULT_KEYS = ["velocity_rmse", "fell", "vx_rmse", "vy_rmse", "yaw_rate_rmse", "cost_of_transport"]
TABLE_KEYS_PER_SCENARIO = 2
LABEL = {"fell": "fall rate", "largest_push_mps": "largest push survived (m/s)", "velocity_rmse": "velocity RMSE",
         "vx_rmse": "vx RMSE (m/s)", "vy_rmse": "vy RMSE (m/s)", "yaw_rate_rmse": "yaw-rate RMSE (rad/s)",
         "cost_of_transport": "cost of transport", "compute_ms_per_tick": "compute per tick (ms)",
         "torque_rms_nm": "torque RMS (N m)", "foot_slip_mps": "foot slip (m/s)", "vx_tracking_error": "vx error"}


def _png(fig) -> str:
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _fmt(stat: dict | None) -> str:
    if not stat:
        return "-"
    m, (lo, hi) = stat["mean"], stat["ci95"]
    return f"{m:.3g} <span class=ci>[{lo:.3g}, {hi:.3g}]</span>"


def _keys_for(kind: str, available: set) -> list[str]:
    return [k for k in KIND_KEYS.get(kind, DEFAULT_KEYS) if k in available]


def _bars(scenario: str, keys: list[str], summary: dict):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ctrls = summary["controllers"]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.8), squeeze=False)
    for ax, key in zip(axes[0], keys):
        means, los, his = [], [], []
        for c in ctrls:
            st = summary["cells"][scenario][c]["metrics"].get(key)
            means.append(st["mean"] if st else np.nan)
            los.append(st["mean"] - st["ci95"][0] if st else 0.0)
            his.append(st["ci95"][1] - st["mean"] if st else 0.0)
        ax.bar(range(len(ctrls)), means, yerr=[los, his], capsize=4, color=[f"C{i}" for i in range(len(ctrls))])
        ax.set_xticks(range(len(ctrls)), ctrls, rotation=20, ha="right", fontsize=8)
        ax.set_title(LABEL.get(key, key), fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"{scenario}: mean over seeds, 95% bootstrap CI", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def _push_curves(scenario: str, rows: list[dict], controllers: list[str]):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 3))
    for i, c in enumerate(controllers):
        per = [r["_metrics"].get("largest_push_by_phase_mps") for r in rows if r["controller"] == c]
        per = [p for p in per if p]
        if not per:
            continue
        arr = np.array(per, dtype=float)
        x = np.arange(arr.shape[1])
        ax.plot(x, arr.mean(axis=0), "o-", color=f"C{i}", label=c)
        ax.fill_between(x, arr.min(axis=0), arr.max(axis=0), color=f"C{i}", alpha=0.15)
    ax.set_xlabel("kick time (share of a gait period, + seed jitter)")
    ax.set_ylabel("largest kick survived (m/s)")
    ax.set_title(f"{scenario}: push recovery (mean over seeds, band: min-max)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _traces(scenario: str, rows: list[dict], controllers: list[str]):
    """vx, vy and yaw rate of each controller's median seed (by velocity_rmse), with the command."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 1, figsize=(7, 5), sharex=True)
    drawn = False
    for i, c in enumerate(controllers):
        mine = [r for r in rows if r["controller"] == c and r.get("_trace") and r["_trace"].get("t")]
        if not mine:
            continue
        mine.sort(key=lambda r: (r["_metrics"].get("velocity_rmse") is None, r["_metrics"].get("velocity_rmse") or 0))
        r = mine[len(mine) // 2]
        tr = r["_trace"]
        for ax, key in zip(axes, ("vx", "vy", "yaw_rate")):
            ax.plot(tr["t"], tr[key], color=f"C{i}", lw=1, label=f"{c} (seed {r['seed']})")
            if not drawn:
                ax.plot(tr["t"], tr[key + "_cmd"], "k--", lw=0.8, label="command")
        drawn = True
    for ax, label in zip(axes, ("vx (m/s)", "vy (m/s)", "yaw rate (rad/s)")):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"{scenario}: heading-frame velocity of the median seed", fontsize=10)
    fig.tight_layout()
    return _png(fig)


CSS = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #ccc;padding:4px 8px;text-align:right}
th{background:#f3f3f3}td.name,th.name{text-align:left}.best{background:#e3f6e3;font-weight:600}
.ci{color:#666;font-size:0.85em}.sig{color:#0a6d0a;font-weight:600}.ns{color:#888}
pre{background:#f7f7f7;padding:1em;overflow-x:auto;font-size:0.85em}img{max-width:100%}"""


def write_report(out_dir: Path) -> Path:
    """DIR/report.html from a finished (or partly finished) study in DIR."""
    info_p, summary_p = out_dir / "study.json", out_dir / "summary.json"
    if not info_p.is_file() or not summary_p.is_file():
        raise UserError(f"'{out_dir}' holds no finished study (study.json and summary.json); run "
                        f"`stridelab study run STUDY.toml --out {out_dir}` first")
    info, summary = json.loads(info_p.read_text()), json.loads(summary_p.read_text())
    study = info["study"]
    ctrls = summary["controllers"]
    rows = []
    for p in sorted((out_dir / "cells").glob("*.json")):
        rec = json.loads(p.read_text())
        if rec["cell"]["study"] != study["name"]:
            continue
        rows.append({"controller": rec["cell"]["controller"]["name"], "scenario": rec["cell"]["scenario"]["name"],
                     "seed": rec["cell"]["seed"], "error": rec.get("error"), "_metrics": rec.get("metrics") or {},
                     "_trace": rec.get("trace")})
    esc = html.escape
    parts = [f"<!doctype html><html><head><meta charset=utf-8><title>study {esc(study['name'])}</title>"
             f"<style>{CSS}</style></head><body>",
             f"<h1>Study: {esc(study['name'])}</h1>"]
    if study.get("description"):
        parts.append(f"<p>{esc(study['description'])}</p>")
    m = summary.get("machine", info.get("machine", {}))
    parts.append(f"<p>{len(rows)} cells: {len(ctrls)} controllers x {len(summary['scenarios'])} scenarios x "
                 f"{len(summary['seeds'])} seeds (seeds {esc(str(summary['seeds']))}). Machine: {esc(str(m.get('cpu')))}, "
                 f"{m.get('cores')} cores, Python {esc(str(m.get('python')))}; commit {esc(str(m.get('commit')))}; "
                 f"{esc(str(m.get('date')))}. Wall time of the last run: {summary.get('wall_s_this_run')} s "
                 f"({summary.get('cell_wall_s_total')} s of cells in all).</p>")
    parts.append("<p>Each value: the mean over seeds and its 95% bootstrap confidence interval "
                 f"({summary['bootstrap']['resamples']} resamples). Fall rate: the share of seeds that fell. "
                 "Timing keys (compute per tick, solve times) depend on the machine's load.</p>")
    # summary table: a row per scenario and headline key, a column per controller (it stays narrow
    # however many scenarios a study has)
    parts.append("<h2>Summary</h2><table><tr><th class=name>scenario</th><th class=name>key</th>"
                 + "".join(f"<th>{esc(c)}</th>" for c in ctrls) + "</tr>")
    for sc in study["scenarios"]:
        available = set().union(*(summary["cells"][sc["name"]][c]["metrics"].keys() for c in ctrls))
        for n, key in enumerate(_keys_for(sc["kind"], available)[:TABLE_KEYS_PER_SCENARIO]):
            parts.append(f"<tr><td class=name>{esc(sc['name']) if n == 0 else ''}</td>"
                         f"<td class=name>{esc(LABEL.get(key, key))}</td>")
            for c in ctrls:
                best = summary["best"].get(sc["name"], {}).get(key) == c
                parts.append(f"<td class={'best' if best else 'v'}>"
                             f"{_fmt(summary['cells'][sc['name']][c]['metrics'].get(key))}"
                             f"{' &#9733;' if best else ''}</td>")
            parts.append("</tr>")
    parts.append("</table><p>&#9733;: the best mean in its row (it may not differ significantly: see below).</p>")
    # paired differences
    if len(ctrls) > 1:
        parts.append(f"<h2>Paired differences to {esc(ctrls[0])} (same seeds)</h2><table><tr><th class=name>"
                     "scenario</th><th class=name>difference</th><th class=name>key</th><th>mean [95% CI]</th>"
                     "<th class=name>significant</th></tr>")
        for scn, cols_ in summary["paired_differences"].items():
            kind = next(s["kind"] for s in study["scenarios"] if s["name"] == scn)
            for label, diffs in cols_.items():
                for key in _keys_for(kind, set(diffs)):
                    d = diffs[key]
                    sig = "<span class=sig>yes</span>" if d["significant"] else "<span class=ns>no</span>"
                    parts.append(f"<tr><td class=name>{esc(scn)}</td><td class=name>{esc(label)}</td><td class=name>"
                                 f"{esc(LABEL.get(key, key))}</td><td>{_fmt(d)}</td><td class=name>{sig}</td></tr>")
        parts.append("</table>")
    # figures
    parts.append("<h2>Scenarios</h2>")
    for sc in study["scenarios"]:
        mine = [r for r in rows if r["scenario"] == sc["name"]]
        available = set().union(*(summary["cells"][sc["name"]][c]["metrics"].keys() for c in ctrls))
        keys = _keys_for(sc["kind"], available)[:4]
        params = {k: v for k, v in sc.items() if k not in ("name",)}
        parts.append(f"<h3>{esc(sc['name'])} <span class=ci>({esc(sc['kind'])})</span></h3>"
                     f"<p class=ci>{esc(json.dumps(params))}</p>")
        if keys:
            parts.append(f"<img alt='{esc(sc['name'])} bars' src='{_bars(sc['name'], keys, summary)}'>")
        if sc["kind"] == "push_sweep":
            parts.append(f"<img alt='{esc(sc['name'])} push recovery' src='{_push_curves(sc['name'], mine, ctrls)}'>")
        if any(r.get("_trace") for r in mine):
            parts.append(f"<img alt='{esc(sc['name'])} traces' src='{_traces(sc['name'], mine, ctrls)}'>")
    failed = [r for r in rows if r.get("error")]
    parts.append(f"<h2>Failed cells</h2><p>{len(failed)} of {len(rows)}.</p>")
    if failed:
        parts.append("<table><tr><th class=name>scenario</th><th class=name>controller</th><th>seed</th>"
                     "<th class=name>error</th></tr>")
        for r in failed:
            parts.append(f"<tr><td class=name>{esc(r['scenario'])}</td><td class=name>{esc(r['controller'])}</td>"
                         f"<td>{r['seed']}</td><td class=name>{esc(str(r['error']))}</td></tr>")
        parts.append("</table>")
    parts.append(f"<h2>The study as run</h2><pre>{esc(json.dumps(study, indent=2))}</pre></body></html>")
    path = out_dir / "report.html"
    path.write_text("\n".join(parts))
    return path
