"""The numbers of docs/metrics.md, one key name per number, computed from whatever state the caller
records: the simulator's ground truth in `stridelab walk` and the bridge, the estimator on a robot
(`stridelab deploy`, which says so in its JSON). One recorder per run."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stridelab.mpc.support import stability_margin

SETTLE_AFTER_START_S = 2.0
SETTLE_AFTER_GAIT_S = 2.0
SETTLE_AFTER_VELOCITY_S = 1.0
RMSE_SAMPLE_S = 0.02
ON_STOP_RAD = 0.01          # a joint this close to a position limit (or past it) is on its stop


@dataclass
class MetricsRecorder:
    """Call `record` every control tick and `command_changed` whenever the command changes."""

    n_feet: int
    start_xy: np.ndarray
    t: list = field(default_factory=list)
    vel: list = field(default_factory=list)       # heading-frame (vx, vy, yaw_rate)
    cmd: list = field(default_factory=list)       # commanded (vx, vy, yaw_rate)
    margin: list = field(default_factory=list)    # stability margin (nan when < 3 feet down)
    feet_down: list = field(default_factory=list)
    height: list = field(default_factory=list)
    scored: list = field(default_factory=list)    # sample outside every settle window
    settle_until: float = SETTLE_AFTER_START_S
    end_xy: np.ndarray | None = None
    # the joints' position limits (spec order) and names: with them the summary has the joint-limit keys
    q_low: np.ndarray | None = None
    q_high: np.ndarray | None = None
    joint_names: list | None = None
    _excess_max: np.ndarray | None = None     # per joint, the most it passed a limit (every tick)
    _on_stop: np.ndarray | None = None        # per joint, scored ticks on a stop

    def command_changed(self, t: float, gait_changed: bool, velocity_changed: bool) -> None:
        if gait_changed:
            self.settle_until = max(self.settle_until, t + SETTLE_AFTER_GAIT_S)
        if velocity_changed:
            self.settle_until = max(self.settle_until, t + SETTLE_AFTER_VELOCITY_S)

    def record(self, t: float, state, command, com_xy: np.ndarray, support_points: np.ndarray,
               cop_xy: np.ndarray | None = None) -> None:
        """support_points: the contact points of the feet on the ground (k x 3)."""
        self.t.append(t)
        self.vel.append(state.heading_velocity())
        self.cmd.append((command.vx, command.vy, command.yaw_rate))
        self.height.append(float(state.base_pos[2]))
        self.feet_down.append(len(support_points))
        point = com_xy if cop_xy is None else cop_xy
        enough = len(support_points) >= 3
        self.margin.append(stability_margin(point, support_points) if enough else np.nan)
        self.end_xy = np.asarray(state.base_pos[:2], dtype=float)
        self.scored.append(t >= self.settle_until)
        if self.q_low is not None:
            q = state.q
            excess = np.maximum(np.maximum(q - self.q_high, self.q_low - q), 0.0)
            if self._excess_max is None:
                self._excess_max, self._on_stop = excess, np.zeros(len(q))
            else:
                self._excess_max = np.maximum(self._excess_max, excess)
            if self.scored[-1]:
                self._on_stop += (q >= self.q_high - ON_STOP_RAD) | (q <= self.q_low + ON_STOP_RAD)

    def summary(self, constant_command: tuple | None) -> dict:
        t = np.array(self.t)
        scored = np.array(self.scored, dtype=bool)
        out = {
            "distance_m": float(np.linalg.norm(self.end_xy - self.start_xy)) if self.end_xy is not None else 0.0,
        }
        if not scored.any():
            out.update({"mean_vx": None, "mean_vy": None, "mean_yaw_rate": None, "velocity_rmse": None,
                        "vx_rmse": None, "vy_rmse": None, "yaw_rate_rmse": None,
                        "min_stability_margin_m": None, "scored_seconds": 0.0})
            return out
        vel = np.array(self.vel)[scored]
        cmd = np.array(self.cmd)[scored]
        out["mean_vx"], out["mean_vy"], out["mean_yaw_rate"] = (float(x) for x in vel.mean(axis=0))
        # RMS of the velocity error vector, each sample a 20 ms average
        dt = float(np.median(np.diff(t))) if len(t) > 1 else RMSE_SAMPLE_S
        per = max(1, int(round(RMSE_SAMPLE_S / dt)))
        err = vel - cmd
        n = (len(err) // per) * per
        if n:
            blocks = err[:n].reshape(-1, per, 3).mean(axis=1)
            out["velocity_rmse"] = float(np.sqrt(np.mean(np.sum(blocks ** 2, axis=1))))
            # per axis, from the same samples: the three squared add up to velocity_rmse's
            out["vx_rmse"], out["vy_rmse"], out["yaw_rate_rmse"] = (float(x) for x in np.sqrt(np.mean(blocks ** 2,
                                                                                                       axis=0)))
        else:
            out["velocity_rmse"] = out["vx_rmse"] = out["vy_rmse"] = out["yaw_rate_rmse"] = None
        if constant_command is not None and abs(constant_command[0]) > 1e-9:
            out["vx_tracking_error"] = abs(out["mean_vx"] - constant_command[0]) / abs(constant_command[0])
        margin = np.array(self.margin)[scored]
        down = np.array(self.feet_down)[scored]
        valid = ~np.isnan(margin)
        out["min_stability_margin_m"] = float(margin[valid].min()) if valid.any() else None
        one_up = valid & (down == self.n_feet - 1)
        out["min_stability_margin_leg_up_m"] = float(margin[one_up].min()) if one_up.any() else None
        out["scored_seconds"] = float(scored.sum() * dt)
        if self._excess_max is not None:
            worst, busiest = int(np.argmax(self._excess_max)), int(np.argmax(self._on_stop))
            names = self.joint_names or [str(i) for i in range(len(self._on_stop))]
            out["joint_limit_excess_max_rad"] = float(self._excess_max[worst])
            out["joint_limit_excess_joint"] = names[worst] if self._excess_max[worst] > 0 else None
            out["joint_on_stop_share_max"] = float(self._on_stop[busiest] / scored.sum())
            out["joint_on_stop_joint"] = names[busiest] if self._on_stop[busiest] > 0 else None
        return out
