"""Gaits: which feet are on the ground when, as a periodic schedule (MIT Cheetah's `Gait`).

A gait has a period T, a duty factor (share of the cycle each foot is on the ground) and, per
foot, the phase at which its swing starts. Phase offsets are given by foot *role* (front-left,
front-right, hind-left, hind-right for quadrupeds; left, right for bipeds), so the same gait works
for any robot whose spec lists its feet: `foot_roles` finds each foot's role from the home pose.

    foot i swings while ((phase - swing_start[i]) mod 1) < 1 - duty

Gait changes requested at run time take effect at a safe phase: when every foot is on the ground,
at a touchdown instant, or at once from `stand`; the new gait starts just before its first swing
(bipeds: at the start of the double support before it).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from stridelab.models import UserError

QUAD_ROLES = ("FL", "FR", "HL", "HR")
BIPED_ROLES = ("L", "R")


@dataclass(frozen=True)
class Gait:
    name: str
    period: float                   # s
    duty: float                     # share of the period each foot is in stance
    swing_start: dict[str, float]   # role -> phase in [0, 1) where its swing begins
    static: bool = False            # crawl: shift the CoM over the support triangle before each lift
    nominal_vx: float = 0.0         # m/s, the speed used when the user gives none
    swing_height: float | None = None  # m; None = the spec's / controller's default
    body_height: float | None = None   # m, base height while in this gait; None = the spec's nominal
    trunk_pitch: float | None = None   # rad (forward positive), a biped's trunk while in this gait;
                                       # None = the home pose's
    # lateral foothold offsets from the body's centre line, as a share of the home stance's
    stance_width: float = 1.0
    # a gait that cannot start from the home stance first runs this one for a period, at its own
    # stance width (the pace: its narrow stance is reached by a trot's steps)
    lead_in: "Gait | None" = None
    # footholds correct the lateral velocity with the capture point's gain (FootholdPlanner)
    capture_lateral: bool = False

    @property
    def swing_time(self) -> float:
        return (1.0 - self.duty) * self.period

    @property
    def stance_time(self) -> float:
        return self.duty * self.period


# Phase offsets (swing start) by role. Crawl/walk use the lateral sequence HL -> FL -> HR -> FR
# reordered as published for LittleDog's crawl (RL -> FR -> RR -> FL): hind-left, front-right, hind-right, front-left.
QUADRUPED_GAITS = {
    "stand": dict(duty=1.0, swing_start={r: 0.0 for r in QUAD_ROLES}, period=0.5),
    "crawl": dict(duty=0.8, swing_start={"HL": 0.0, "FR": 0.25, "HR": 0.5, "FL": 0.75}, static=True, period=1.2),
    "walk": dict(duty=0.75, swing_start={"HL": 0.0, "FL": 0.25, "HR": 0.5, "FR": 0.75}, period=0.6),
    "trot": dict(duty=0.5, swing_start={"FL": 0.0, "HR": 0.0, "FR": 0.5, "HL": 0.5}, period=0.3),
    # A pace stands on a same-side pair: its forces hold the roll only if the CoM is within
    # mu x height of that side's feet (ReferenceController._unheld_support_axis). Home stances are
    # wider (LittleDog: 0.54 x height against mu 0.4), so the pace narrows its stance, stepping
    # there with a trot first.
    "pace": dict(duty=0.5, swing_start={"FL": 0.0, "HL": 0.0, "FR": 0.5, "HR": 0.5}, period=0.3,
                 stance_width=0.6, lead_in="trot", capture_lateral=True),
    "bound": dict(duty=0.5, swing_start={"FL": 0.0, "FR": 0.0, "HL": 0.5, "HR": 0.5}, period=0.3),
}
BIPED_GAITS = {
    "stand": dict(duty=1.0, swing_start={"L": 0.0, "R": 0.0}, period=0.8),
    "step": dict(duty=0.6, swing_start={"L": 0.0, "R": 0.5}, period=0.8),
    "walk": dict(duty=0.6, swing_start={"L": 0.0, "R": 0.5}, period=0.8),
}


def gait_names(kind: str) -> list[str]:
    return list(QUADRUPED_GAITS if kind == "quadruped" else BIPED_GAITS)


def make_gait(name: str, spec) -> Gait:
    """The named gait with the robot spec's overrides (its [gaits.NAME] table) applied."""
    table = QUADRUPED_GAITS if spec.kind == "quadruped" else BIPED_GAITS
    if name not in table:
        raise UserError(f"unknown gait '{name}' for {spec.kind} '{spec.name}'; choose one of: {', '.join(table)}")
    params = dict(table[name])
    override = dict(spec.gaits.get(name, {}))
    valid = ("period", "duty", "nominal_vx", "swing_height", "body_height", "stance_width", "trunk_pitch")
    unknown = set(override) - set(valid)
    if unknown:
        raise UserError(f"robot spec '{spec.name}', [gaits.{name}]: unknown key(s) {sorted(unknown)}; "
                        f"valid: {', '.join(valid)}")
    params.update(override)
    if not (0 < params["duty"] <= 1) or params["period"] <= 0:
        raise UserError(f"gait '{name}' of '{spec.name}': duty must be in (0, 1] and period > 0")
    if not (0.2 <= params.get("stance_width", 1.0) <= 1.5):
        raise UserError(f"gait '{name}' of '{spec.name}': stance_width must be in [0.2, 1.5] (a share of the home stance)")
    lead_in = params.pop("lead_in", None)
    if lead_in is not None:   # the lead-in steps to this gait's stance width
        params["lead_in"] = replace(make_gait(lead_in, spec), stance_width=params.get("stance_width", 1.0))
    return Gait(name=name, **params)


def foot_roles(spec, home_foot_positions: np.ndarray) -> list[str]:
    """Role of each foot from where it stands at home (body frame: x forward, y left)."""
    roles = []
    for x, y in home_foot_positions[:, :2]:
        if spec.kind == "biped":
            roles.append("L" if y > 0 else "R")
        else:
            roles.append(("F" if x > 0 else "H") + ("L" if y > 0 else "R"))
    expected = BIPED_ROLES if spec.kind == "biped" else QUAD_ROLES
    if sorted(roles) != sorted(expected):
        raise UserError(f"robot '{spec.name}': feet at home must be one per role {expected}, found {roles}")
    return roles


@dataclass
class GaitScheduler:
    """Advances the gait phase and answers which feet are in stance, now and over a horizon."""

    gait: Gait
    roles: list[str]
    phase: float = 0.0
    pending: Gait | None = None
    switches: list[tuple[float, str]] = field(default_factory=list)
    # begin a new gait with its all-feet-down window (a biped shifts its weight first); off, the
    # gait begins just before its first swing (the quadruped crawl measured better that way)
    settle_before_first_lift: bool = False

    def offsets(self, gait: Gait | None = None) -> np.ndarray:
        g = gait or self.gait
        if g is not getattr(self, "_offsets_gait", None):   # asked several times a tick: keep it
            self._offsets_gait, self._offsets = g, np.array([g.swing_start[r] for r in self.roles])
        return self._offsets

    def __post_init__(self):
        self.after_lead_in: Gait | None = None   # the gait a running lead-in leads to
        self.restart()

    @property
    def target(self) -> Gait:
        """The gait the scheduler is running or heading to (past any lead-in)."""
        return self.after_lead_in or self.pending or self.gait

    def restart(self) -> None:
        """Begin the target gait afresh (a new run): with its lead-in, if it has one."""
        gait = self.target
        self.gait, self.pending, self.after_lead_in, self.lead_in_left = gait, None, None, 0.0
        if gait.lead_in is not None:
            self.gait, self.pending, self.lead_in_left = gait.lead_in, gait, gait.lead_in.period

    def request(self, gait: Gait) -> None:
        if gait == self.target:
            return
        self.after_lead_in = None
        if gait.lead_in is not None and self.gait.stance_width != gait.stance_width:
            self.pending, self.after_lead_in = gait.lead_in, gait
        elif gait != self.gait:
            self.pending = gait
        else:
            self.pending = None

    def advance(self, dt: float, t: float = 0.0) -> None:
        if self.pending is None:    # no switch waiting: only the clock moves
            self.phase = (self.phase + dt / self.gait.period) % 1.0
            self.lead_in_left -= dt
            return
        before = self.contact()
        self.phase = (self.phase + dt / self.gait.period) % 1.0
        self.lead_in_left -= dt
        touchdown = bool(np.any(self.contact() & ~before))
        # Safe phases for a switch: every foot down, or a touchdown instant (the landing feet
        # and those about to lift are all on the ground; a trot has no other four-foot moment).
        # A lead-in runs a whole period first, so that every foot has stepped to its width.
        if self.pending is not None and self.lead_in_left <= 0 and (
                self.gait.duty >= 1.0 or self.all_in_stance() or touchdown):
            # Start the new gait at the beginning of the all-feet-down window that precedes its
            # first swing (none for a trot): a biped or a crawl shifts its weight before lifting.
            self.gait, self.pending = self.pending, None
            self.phase = self.start_phase() if self.gait.duty < 1 else 0.0
            self.switches.append((t, self.gait.name))
            if self.after_lead_in is not None:
                self.pending, self.after_lead_in = self.after_lead_in, None
                self.lead_in_left = self.gait.period

    def touch_down(self, foot: int) -> None:
        """A swinging foot met the ground early: the phase jumps ahead to its touch-down, so
        that the plan (and every other foot's timing) goes on from the contact that happened."""
        if self.gait.duty < 1.0 and self.swing_progress()[foot] >= 0:
            self.phase = (self.offsets()[foot] + (1.0 - self.gait.duty) + 1e-9) % 1.0

    def start_phase(self) -> float:
        """The phase at which this gait should begin: just before its first swing, or with
        `settle_before_first_lift` at the start of the all-feet-down window before it."""
        first = (min(self.offsets()) - 1e-9) % 1.0
        if not self.settle_before_first_lift:
            return first
        phase, step = first, 1.0 / 1000
        for _ in range(999):
            previous = (phase - step) % 1.0
            if not np.all(self.contact(previous)):
                break
            phase = previous
        return phase

    def swing_progress(self, phase: float | None = None) -> np.ndarray:
        """Per foot: progress through its swing in [0, 1), or -1 when in stance."""
        phase = self.phase if phase is None else phase
        memo = getattr(self, "_progress_memo", None)     # asked several times a tick at one phase
        if memo is not None and memo[0] == phase and memo[1] is self.gait:
            return memo[2].copy()
        if self.gait.duty >= 1.0:
            progress = -np.ones(len(self.roles))
        else:
            # in Python floats (a handful of feet, several times a tick; the same arithmetic as
            # numpy's remainder and division)
            swing_frac = 1.0 - self.gait.duty
            local = [(phase - o) % 1.0 for o in self.offsets().tolist()]
            progress = np.array([u / swing_frac if u < swing_frac else -1.0 for u in local])
        self._progress_memo = (phase, self.gait, progress)
        return progress.copy()

    def stance_progress(self, phase: float | None = None) -> np.ndarray:
        """Per foot: progress through its stance in [0, 1), or -1 when swinging."""
        phase = self.phase if phase is None else phase
        local = (phase - self.offsets()) % 1.0
        swing_frac = 1.0 - self.gait.duty
        if self.gait.duty >= 1.0:
            return np.zeros(len(self.roles))
        return np.where(local >= swing_frac, (local - swing_frac) / self.gait.duty, -1.0)

    def contact(self, phase: float | None = None) -> np.ndarray:
        return self.swing_progress(phase) < 0

    def all_in_stance(self) -> bool:
        return bool(np.all(self.contact()))

    def horizon(self, dt: float, steps: int) -> np.ndarray:
        """Planned contact (steps x feet) at the start of each of the next `steps` intervals."""
        if self.gait.duty >= 1.0:
            return np.ones((steps, len(self.roles)), dtype=bool)
        phases = (self.phase + np.arange(steps) * dt / self.gait.period) % 1.0
        local = (phases[:, None] - self.offsets()) % 1.0     # contact() at each phase, in one pass
        return local >= 1.0 - self.gait.duty

    def time_to_next_liftoff(self, phase: float | None = None) -> np.ndarray:
        """Per foot: time until its next swing starts (0 while swinging)."""
        phase = self.phase if phase is None else phase
        if self.gait.duty >= 1.0:
            return np.full(len(self.roles), np.inf)
        local = (phase - self.offsets()) % 1.0
        return np.where(local < 1.0 - self.gait.duty, 0.0, (1.0 - local) * self.gait.period)
