"""Locap: the body pose from the motion-capture markers on the top of the base (the LittleDog seed).

A motion-capture system sees the markers fixed to the base (the spec's `[[markers]]`, positions in
the base frame: the template). It loses markers (occluded) and swaps them (two labels exchanged for
a frame). The fit trusts no label:

1. every triple of seen markers is matched to the template triples by its three side lengths
   (`side_tolerance`); the spec's layout makes every template triangle scalene and unlike every
   other, so the sides name the template points whatever labels the capture gave;
2. each matched triple gives a pose by a template fit (Kabsch: the rotation that best maps the
   template trio onto the seen trio, centroids made coincident), applied to the body centre;
3. the poses that agree (within `cluster_position` and `cluster_angle`) form clusters; the
   largest is averaged (one template fit over every marker its triples matched), and its size
   (triples in it) is the validity check: a frame whose largest cluster is smaller than
   `min_cluster`, or that has no matching triple at all, is reported invalid, never guessed.

`MocapStream` simulates the capture: frames at `rate_hz` from the true pose, marker noise, dropped
and swapped markers, delivered `latency_s` after capture. `LocapEstimator` fuses the frames with the
leg-kinematics Kalman filter (IMU + legs between frames): each valid frame is a measurement of the
base position at its capture time, moved to now by what the filter integrated since then.

Faults at run time and their fallback: an invalid frame is counted (`invalid_frames`) and skipped;
when no valid frame has arrived for `stale_s` the estimate is the filter's alone (IMU and legs) and
the ticks are counted (`stale_ticks`) until frames come back.

    fit = locap_fit(template, seen)          # template (n, 3) base frame; seen (n, 3), NaN = lost
    fit.valid, fit.position, fit.rotation, fit.cluster
"""
from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass

import numpy as np

from stridelab.models import RobotState, UserError


@dataclass
class LocapConfig:
    """The capture's simulated imperfections and the fit's tolerances."""

    rate_hz: float = 120.0              # frames per second
    latency_s: float = 0.008            # capture to delivery
    noise_std: float = 0.0002           # per marker coordinate (m; a Vicon system: 0.1-0.5 mm)
    drop_probability: float = 0.05      # per marker and frame: the marker is not seen
    swap_probability: float = 0.02      # per frame: two markers' labels exchanged
    side_tolerance: float = 0.003       # a seen side matches a template side within this (m)
    cluster_position: float = 0.006     # two triples' poses agree within this (m) ...
    cluster_angle: float = np.radians(5.0)   # ... and this (rad): a short side turns noise into angle
    min_cluster: int = 1                # triples that must agree for a valid frame
    position_noise: float = 0.001       # the filter's measurement noise of a Locap position (m)
    stale_s: float = 0.1                # no valid frame this long: the filter runs alone
    seed: int = 0


@dataclass
class LocapFit:
    valid: bool
    position: np.ndarray | None        # the base origin in the world (m)
    rotation: np.ndarray | None        # base to world
    cluster: int                       # triples in the largest agreeing cluster
    candidates: int                    # triples that matched a template triple
    markers_seen: int


def template_of(spec) -> np.ndarray:
    """The marker template (n, 3) of a spec; a UserError when the spec has fewer than three."""
    if len(getattr(spec, "markers", ())) < 3:
        raise UserError(f"robot '{spec.name}' has no motion-capture markers (needs 3 or more in its spec's "
                        "[[markers]] tables); use --estimator truth or kf")
    return np.array([m.pos for m in spec.markers], dtype=float)


class _Template:
    """The template's ordered triples and their sides, for matching seen triples by shape."""

    def __init__(self, template: np.ndarray):
        self.points = np.asarray(template, dtype=float)
        n = len(self.points)
        self.triples = np.array([p for c in itertools.combinations(range(n), 3) for p in itertools.permutations(c)])
        self.sides = _sides(self.points[self.triples])


def _sides(trios: np.ndarray) -> np.ndarray:
    """Side lengths (|p0 p1|, |p1 p2|, |p0 p2|) of each trio (k, 3, 3) -> (k, 3)."""
    return np.stack((np.linalg.norm(trios[:, 0] - trios[:, 1], axis=1),
                     np.linalg.norm(trios[:, 1] - trios[:, 2], axis=1),
                     np.linalg.norm(trios[:, 0] - trios[:, 2], axis=1)), axis=1)


def _kabsch(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations R (k, 3, 3) and translations t (k, 3) with B ~ R A + t in the least-squares
    sense, for point sets A, B (k, m, 3) in correspondence."""
    ca, cb = A.mean(axis=1), B.mean(axis=1)
    H = np.einsum("kia,kib->kab", A - ca[:, None], B - cb[:, None])
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("kab,kbc->kac", Vt.transpose(0, 2, 1), U.transpose(0, 2, 1))))
    D = np.zeros((len(A), 3, 3))
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = Vt.transpose(0, 2, 1) @ D @ U.transpose(0, 2, 1)
    t = cb - np.einsum("kab,kb->ka", R, ca)
    return R, t


def locap_fit(template, seen: np.ndarray, config: LocapConfig | None = None) -> LocapFit:
    """The Locap pose of one frame. `template`: (n, 3) marker positions in the base frame (or a
    prepared _Template); `seen`: (n, 3) world positions in the capture's label order, NaN rows for
    lost markers."""
    cfg = config or LocapConfig()
    tpl = template if isinstance(template, _Template) else _Template(template)
    seen = np.asarray(seen, dtype=float)
    visible = np.nonzero(np.all(np.isfinite(seen), axis=1))[0]
    invalid = LocapFit(False, None, None, 0, 0, int(len(visible)))
    if len(visible) < 3:
        return invalid
    obs = np.array(list(itertools.combinations(visible.tolist(), 3)))
    obs_sides = _sides(seen[obs])
    err = np.max(np.abs(obs_sides[:, None, :] - tpl.sides[None, :, :]), axis=2)     # (n_obs, n_tpl)
    oi, ti = np.nonzero(err < cfg.side_tolerance)
    if oi.size == 0:
        return invalid
    R, t = _kabsch(tpl.points[tpl.triples[ti]], seen[obs[oi]])
    k = len(R)
    dp = np.linalg.norm(t[:, None, :] - t[None, :, :], axis=2)
    cos = (np.einsum("iab,jab->ij", R, R) - 1.0) / 2.0
    agree = (dp < cfg.cluster_position) & (cos > np.cos(cfg.cluster_angle))
    counts = agree.sum(axis=1)
    best = int(np.argmax(counts))            # ties: the first triple found
    members = np.nonzero(agree[best])[0]
    size = int(members.size)
    if size < cfg.min_cluster:
        return LocapFit(False, None, None, size, k, int(len(visible)))
    # the cluster's average: one template fit over every marker its triples matched (the least-
    # squares pose of their correspondences; a mean of per-triple poses weights a short-sided
    # triple's noisy rotation as much as a long one's)
    votes: dict = {}
    for m in members.tolist():
        for seen_i, tpl_i in zip(obs[oi[m]].tolist(), tpl.triples[ti[m]].tolist()):
            votes.setdefault(seen_i, {}).setdefault(tpl_i, 0)
            votes[seen_i][tpl_i] += 1
    pairs = [(i, max(v, key=v.get)) for i, v in votes.items()]
    A = tpl.points[[b for _, b in pairs]][None]
    B = seen[[a for a, _ in pairs]][None]
    Rm, tm = _kabsch(A, B)
    return LocapFit(True, tm[0], Rm[0], size, k, int(len(visible)))


@dataclass
class MocapFrame:
    t_capture: float
    t_delivery: float
    markers: np.ndarray          # (n, 3) world, capture label order, NaN rows lost
    true_position: np.ndarray
    true_rotation: np.ndarray


class MocapStream:
    """Simulated motion capture of the base markers: call `observe(t, position, rotation)` every
    control tick with the true base pose; a frame is captured on each 1 / rate_hz and comes back
    from `poll(t)` once its latency has passed. `force_lost` and `force_swap` make every frame lose
    those markers and exchange those labels (tests)."""

    def __init__(self, template: np.ndarray, config: LocapConfig | None = None,
                 force_lost: tuple = (), force_swap: tuple = ()):
        self.template = np.asarray(template, dtype=float)
        self.config = config or LocapConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self.force_lost, self.force_swap = tuple(force_lost), tuple(force_swap)
        self.reset()

    def reset(self) -> None:
        self._next_capture = None
        self._queue: deque[MocapFrame] = deque()

    def frame(self, t: float, position, rotation) -> MocapFrame:
        """One frame captured now from the true pose."""
        cfg, rng = self.config, self.rng
        R = np.asarray(rotation, dtype=float)
        p = np.asarray(position, dtype=float)
        pts = self.template @ R.T + p + rng.normal(0.0, cfg.noise_std, self.template.shape)
        n = len(pts)
        lost = rng.random(n) < cfg.drop_probability
        lost[list(self.force_lost)] = True
        order = np.arange(n)
        if rng.random() < cfg.swap_probability:
            a, b = rng.choice(n, 2, replace=False)
            order[[a, b]] = order[[b, a]]
        for a, b in self.force_swap:
            order[[a, b]] = order[[b, a]]
        pts = pts[order]
        pts[lost[order]] = np.nan
        return MocapFrame(t, t + cfg.latency_s, pts, p.copy(), R.copy())

    def observe(self, t: float, position, rotation) -> None:
        if self._next_capture is None:
            self._next_capture = t
        if t + 1e-9 >= self._next_capture:
            self._queue.append(self.frame(t, position, rotation))
            self._next_capture += 1.0 / self.config.rate_hz
            if self._next_capture < t:
                self._next_capture = t + 1.0 / self.config.rate_hz

    def poll(self, t: float) -> list[MocapFrame]:
        """Frames delivered by time t, oldest first."""
        out = []
        while self._queue and self._queue[0].t_delivery <= t + 1e-9:
            out.append(self._queue.popleft())
        return out


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """The angle (rad) of the rotation between two rotation matrices."""
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1.0) / 2.0, -1.0, 1.0)))


class LocapEstimator:
    """The leg-kinematics Kalman filter with Locap positions as measurements (module docstring).
    The same interface as the filter (n_feet, reset, estimate, update), so EstimatedController
    runs it. The simulated capture reads the true base pose from the state it is given (the
    simulator's); the estimate handed on replaces base position and velocity with the filter's."""

    history_s = 0.2

    def __init__(self, kf, template: np.ndarray, config: LocapConfig | None = None, stream: MocapStream | None = None):
        self.kf = kf
        self.config = config or LocapConfig()
        self.template = _Template(template)
        self.stream = stream or MocapStream(template, self.config)
        self.n_feet = kf.n_feet
        self.reset_counters()

    def reset_counters(self) -> None:
        self.frames = self.invalid_frames = self.stale_ticks = 0
        self.position_errors: list[float] = []
        self.angle_errors: list[float] = []
        self.clusters: list[int] = []

    def reset(self, state: RobotState) -> None:
        self.reset_counters()
        self.stream.reset()
        fit = locap_fit(self.template, self.stream.frame(float(state.t), state.base_pos, state.rotation).markers,
                        self.config)
        xy = (float(fit.position[0]), float(fit.position[1])) if fit.valid else (0.0, 0.0)
        self.kf.reset(state, xy=xy)
        self._history: deque = deque()
        self._last_valid = float(state.t) if fit.valid else -np.inf
        self._record(float(state.t))

    def estimate(self, state: RobotState, contact=None) -> RobotState:
        return self.kf.estimate(state, contact)

    def _record(self, t: float) -> None:
        self._history.append((t, self.kf.x[0:3].copy()))
        while self._history and self._history[0][0] < t - self.history_s:
            self._history.popleft()

    def _estimate_at(self, t: float) -> np.ndarray:
        """The filter's base position at (the last tick at or before) time t."""
        best = self._history[0][1]
        for tt, p in self._history:
            if tt <= t + 1e-9:
                best = p
            else:
                break
        return best

    def update(self, state: RobotState, contact, trust=None) -> RobotState:
        t = float(state.t)
        self.kf.update(state, contact, trust)
        self.stream.observe(t, state.base_pos, state.rotation)
        for frame in self.stream.poll(t):
            self.frames += 1
            fit = locap_fit(self.template, frame.markers, self.config)
            if not fit.valid:
                self.invalid_frames += 1
                continue
            self.clusters.append(fit.cluster)
            self.position_errors.append(float(np.linalg.norm(fit.position - frame.true_position)))
            self.angle_errors.append(rotation_angle(fit.rotation, frame.true_rotation))
            # the capture's position moved to now by what the filter integrated since the capture
            y = fit.position + (self.kf.x[0:3] - self._estimate_at(frame.t_capture))
            self._correct_position(y)
            self._last_valid = frame.t_capture
        if t - self._last_valid > self.config.stale_s:
            self.stale_ticks += 1       # fallback: the filter alone (IMU + legs) carries the estimate
        self._record(t)
        return self.kf.estimate(state, contact)

    def _correct_position(self, y: np.ndarray) -> None:
        kf = self.kf
        P = kf.P
        S = P[0:3, 0:3] + np.eye(3) * self.config.position_noise ** 2
        K = np.linalg.solve(S, P[0:3, :]).T          # P H^T S^-1, H = [I 0 ...]
        kf.x = kf.x + K @ (y - kf.x[0:3])
        P = P - K @ P[0:3, :]
        kf.P = 0.5 * (P + P.T)

    def stats(self) -> dict:
        pe, ae = np.array(self.position_errors), np.degrees(np.array(self.angle_errors))
        return {"mocap_frames": self.frames, "mocap_invalid_frames": self.invalid_frames,
                "mocap_stale_ticks": self.stale_ticks,
                "mocap_position_error_mm_median": float(np.median(pe) * 1e3) if pe.size else None,
                "mocap_position_error_mm_max": float(pe.max() * 1e3) if pe.size else None,
                "mocap_angle_error_deg_median": float(np.median(ae)) if ae.size else None,
                "mocap_angle_error_deg_max": float(ae.max()) if ae.size else None,
                "mocap_cluster_median": float(np.median(self.clusters)) if self.clusters else None}


__all__ = ["LocapConfig", "LocapEstimator", "LocapFit", "MocapFrame", "MocapStream", "locap_fit",
           "rotation_angle", "template_of"]
