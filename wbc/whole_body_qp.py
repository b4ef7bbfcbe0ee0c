"""The whole-body QP: weighted tasks under the floating-base dynamics and contact constraints.

Variables x = [qdd (nv), w_i for each foot in stance] (w = force (3) for point feet, force and
moment (6) for flat soles, world axes at the foot site). Torques are eliminated:

    floating base (6 rows):   M_b qdd + h_b = sum J_i,b^T w_i                      (equality)
    stance feet:              J_i qdd + Jdot_i v = 0            (cost, weight contact_weight)
    friction, CoP, fz bounds on each w_i                                           (inequality)
    torque limits:            -tau_max <= M_j qdd + h_j - sum J_i,j^T w_i <= tau_max (inequality)
    joint limits:             qdd_lo <= qdd_j <= qdd_hi                            (inequality)
    cost:                     sum_k weight_k ||A_k x - b_k||^2 + eps ||x||^2

and recovered as tau = M_j qdd + h_j - sum J_i,j^T w_i.

Joint limits are bounds on the joint accelerations (`joint_accel_bounds`): the acceleration that,
held over `joint_limit_horizon`, brings the joint from (q, dq) exactly to its position limit, and
where the model has a finite velocity limit, the one that reaches it within the horizon. A joint
already past its limit gets a bound that accelerates it back. The rows never make a QP
infeasible on their own: with the base acceleration free, any joint accelerations and wrenches
meet the floating-base equations, so the retry without torque limits always has an answer.

Solvers (`WBCConfig.solver`):
- "active_set" (default): a small primal-dual active-set method (active_set.py; the compiled
  core runs its C++ twin, active_set_qp.hpp), started from the contact pattern's last active set,
  which is nearly always the answer. It returns only answers that meet the QP's optimality
  conditions; where it cannot (a cycle, dependent rows) that tick is solved with DAQP and counted
  (`fallbacks`; the controller's `wbc_qp_fallbacks`). Compiled, it solves in the core with no
  matrices crossing to Python: on captured LittleDog trot QPs ~9 us a call against DAQP's ~25 us,
  the same solutions to ~1e-8.
- "daqp": DAQP (a dual active-set method, called directly: at these sizes qpsolvers' own set-up
  would cost as much as the solve). On 2000 captured LittleDog trot QPs it took 0.067 ms median
  against 0.138 ms for proxsuite's dense solver kept warm per contact pattern, with the same
  solutions to 1e-3 (median) and no stored solver state.
- "proxqp": proxsuite's dense solver, one object per contact pattern, warm-started from its last
  solution and retried cold once when the warm solve fails.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import daqp
import numpy as np
import proxsuite

from stridelab.models import solve_time_log
from stridelab.models.contact import ContactLimits

from .active_set import solve_active_set
from .contacts import INF, flat_contact_rows, point_contact_rows
from .dynamics import RobotDynamics
from .tasks import Task, TaskContext

GRAVITY = 9.81
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_DAQP_EQUALITY = 5                              # DAQP's constraint sense for an equality row
SOLVERS = ("active_set", "daqp", "proxqp")
_N_EQ = 6                                       # floating-base rows of the equation of motion
_SOLE_AXES = [1, 1, 0, 0, 2, 2]                 # rows of R^T: the sole's y, x and z axes
_NONE = np.zeros(0)                             # the core's "no joint-limit rows"
_SOLE_SIGNS = np.array([[1.0], [-1.0], [1.0], [-1.0], [1.0], [-1.0]])


@dataclass
class WBCConfig:
    contact: ContactLimits = field(default_factory=ContactLimits)
    regularization: float = 1e-6
    solver: str = "active_set"    # or "daqp", "proxqp" (module docstring)
    active_set_max_iter: int = 30  # then the tick goes to DAQP
    eps_abs: float = 1e-5         # proxqp only
    max_iter: int = 200           # proxqp only
    # Stance feet stay put as a heavily weighted cost rather than an equality: with legs that
    # cannot move their feet in every direction (no abduction, Ji-Dog 8), several stance feet
    # over-determine the base motion and the equalities contradict each other as soon as anything
    # slips, making every QP infeasible. TSID weights contacts 1e2 over tasks at 1.
    contact_weight: float = 1e4
    # where the dynamics terms and the QP's matrices are computed: "native" (the compiled core,
    # wbc/native.py), "python" (the reference code in this package) or "auto" (native where it
    # can be built). The solver call is the same Python for all.
    backend: str = "auto"
    # Joint limits as acceleration bounds (module docstring) over this horizon (s); None: no
    # joint-limit rows. Where nothing leans on a stop they change nothing (LittleDog's trot, to the
    # bit) or help (its bound: the front knee 0.04 rad past its stop on 1% of ticks instead of
    # 0.145 rad on 17%). A biped's ankle pitch has none (ReferenceConfig.biped_joint_limit_free).
    joint_limit_horizon: float | None = 0.04
    joint_limit_margin: float = 0.0   # rad inside the position limits
    # joints (indices in the spec's order) whose rows bound nothing: a joint the robot is meant to
    # rest on its mechanical stop (the T1's ankle pitch, ReferenceConfig.biped_joint_limit_free)
    joint_limit_free: tuple = ()


@dataclass
class WBCResult:
    qdd: np.ndarray
    wrenches: dict          # foot -> wrench
    tau: np.ndarray         # joint torques (spec order)
    ok: bool
    solve_ms: float
    status: str = ""
    relaxed: bool = False   # solved only after dropping the torque limits (a counted failure)


@dataclass
class WholeBodyQP:
    dynamics: RobotDynamics
    tasks: list[Task]
    effort: np.ndarray
    mass: float
    config: WBCConfig = field(default_factory=WBCConfig)

    def __post_init__(self):
        if self.config.solver not in SOLVERS:
            raise ValueError(f"unknown WBC solver {self.config.solver!r}; choose one of {', '.join(SOLVERS)}")
        self._solvers: dict = {}     # per QP pattern: DAQP's last solution or a proxqp solver
        self._templates: dict = {}
        self._layouts: dict = {}
        self.cold_retries = 0      # warm solves that failed and a cold solve rescued (not failures)
        self.fallbacks = 0         # active-set solves handed to DAQP (not failures)
        self.failures = 0
        self.solve_times = solve_time_log()
        model = self.dynamics.model
        self._q_lo, self._q_hi = (np.clip(lim[7:], -INF, INF) for lim in (model.lowerPositionLimit, model.upperPositionLimit))
        self._v_max = np.clip(np.asarray(model.velocityLimit[6:], dtype=float), 0.0, INF)
        self._free = np.asarray(self.config.joint_limit_free, dtype=int)

    def reset(self) -> None:
        """Forget the warm starts (DAQP's last solutions, proxqp's solver objects), so a new run
        does not depend on the one before."""
        self._solvers.clear()

    def _inequality_template(self, offsets, n, nv, nj, torque_limits):
        """Contact rows (friction, CoP, normal-force bounds) and room for the torque rows, built
        once per contact pattern. A flat sole's CoP rows turn with the sole: their moment
        columns are refilled every tick (`_turn_soles`); `soles` lists where they are."""
        c, dyn = self.config.contact, self.dynamics
        fz_max = c.fz_max_weight_share * self.mass * GRAVITY
        fz_min = c.fz_min_weight_share * self.mass * GRAVITY
        blocks, soles = [], []
        r = 0
        for i, col in offsets.items():
            if dyn.flat[i]:
                Ci, li, ui = flat_contact_rows(c.mu, fz_min, fz_max, np.eye(3), c.toe, c.heel,
                                               c.half_width, c.mu_z)
                soles.append((i, r + 5, col + 3))
            else:
                Ci, li, ui = point_contact_rows(c.mu, fz_min, fz_max)
            blocks.append((col, Ci, li, ui))
            r += len(li)
        n_contact_rows = r
        joint_rows = nj if self.config.joint_limit_horizon is not None else 0
        n_in = n_contact_rows + (nj if torque_limits else 0) + joint_rows
        # the 6 floating-base equality rows go last, in the same arrays: DAQP takes all rows in
        # one matrix (sense says which are equalities), so nothing is stacked per tick
        C = np.zeros((n_in + _N_EQ, n))
        lo = np.zeros(n_in + _N_EQ)
        up = np.zeros(n_in + _N_EQ)
        r = 0
        for col, Ci, li, ui in blocks:
            C[r:r + len(li), col:col + Ci.shape[1]] = Ci
            lo[r:r + len(li)], up[r:r + len(li)] = li, ui
            r += len(li)
        # the joint-limit rows, the last inequalities: qdd_j alone (bounds filled per tick)
        if joint_rows:
            C[n_in - joint_rows:n_in, 6:nv] = np.eye(joint_rows)
        sense = np.zeros(n_in + _N_EQ, dtype=np.intc)
        sense[n_in:] = _DAQP_EQUALITY
        return C, lo, up, r, soles, sense

    def _new_solver(self, dims):
        c = self.config
        qp = proxsuite.proxqp.dense.QP(*dims)
        qp.settings.eps_abs = c.eps_abs
        qp.settings.max_iter = c.max_iter
        qp.settings.verbose = False
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp

    def _run_qp(self, key, dims, H, g, rows, lo, up, sense, solver: str | None = None) -> tuple[bool, np.ndarray | None, str]:
        """rows, lo, up: the inequality rows, then the equality rows (sense marks them)."""
        solver = solver or self.config.solver
        if solver == "active_set":
            eq = sense == _DAQP_EQUALITY
            x = self._active_set(key, lambda start: solve_active_set(H, g, rows, lo, up, eq, start,
                                                                     self.config.active_set_max_iter))
            if x is not None:
                return True, x, "solved"
            solver = "daqp"
        if solver == "daqp":
            return self._run_daqp(key, H, g, rows, lo, up, sense)
        n_in = dims[2]
        problem = (H, g, rows[n_in:], up[n_in:], rows[:n_in], lo[:n_in], up[:n_in])
        return self._run_proxqp(key, dims, problem)

    def _active_set(self, key, solve) -> np.ndarray | None:
        """One active-set solve, `solve(start) -> (x or None, active set)`, started from the
        pattern's last active set (None: nothing held). Without a certified answer the caller
        solves the tick with DAQP: counted (not a failure), and the pattern's next tick starts
        from an empty active set."""
        x, active = solve(self._solvers.get(("active", key)))
        if x is None:
            self._solvers.pop(("active", key), None)
            self.fallbacks += 1
        else:
            self._solvers[("active", key)] = active
        return x

    def _run_daqp(self, key, H, g, rows, lo, up, sense) -> tuple[bool, np.ndarray | None, str]:
        """min 1/2 x'Hx + g'x s.t. lo <= rows x <= up (equality rows: lo = up), as one DAQP
        call, its active set started from the pattern's last solution (T1 walk QPs: 0.074 ms
        warm against 0.103 ms cold, same solutions)."""
        start = self._solvers.get(key)
        try:
            x, _, exitflag, _ = daqp.solve(H, g, rows, up, lo, sense,
                                           **({} if start is None else {"primal_start": start}))
        except Exception as exc:  # a solver exception is a failed tick: the controller falls back
            exitflag, x = f"error: {exc}", None
        if exitflag == 1 and math.isfinite(float(x.sum())):
            self._solvers[key] = x
            return True, x, "solved"
        self._solvers.pop(key, None)
        return False, None, f"daqp exit flag {exitflag}"

    def _run_proxqp(self, key, dims, problem) -> tuple[bool, np.ndarray | None, str]:
        """Solve with the pattern's kept solver, warm-started from its last solution. If that
        fails, once more with a fresh solver from a cold start: the warm solver's carried-over
        state made proxsuite report feasible QPs as primal infeasible (4 captured LittleDog
        crawl QPs, each feasible by an LP check and solved cold in 18-38 iterations)."""
        qp = self._solvers.get(key)
        attempts = ("warm", "cold") if qp is not None else ("cold",)
        status = ""
        for attempt in attempts:
            try:
                if attempt == "cold":
                    qp = self._new_solver(dims)
                    qp.init(*problem)
                    self._solvers[key] = qp
                else:
                    qp.update(*problem)
                qp.solve()
                results = qp.results
                x = results.x
                if results.info.status == _SOLVED and math.isfinite(float(x.sum())):
                    if attempt == "cold" and len(attempts) == 2:
                        self.cold_retries += 1
                    return True, x, "solved"
                status = str(results.info.status)
            except Exception as exc:  # a solver exception is a failed tick: the controller falls back
                status = f"solver error: {exc}"
        self._solvers.pop(key, None)   # never warm-start from a failed solve
        return False, None, status

    def _turn_soles(self, C: np.ndarray, soles) -> None:
        """The CoP rows' moment columns in the sole's current axes (flat_contact_rows' order:
        +-y, +-x, +-z of the sole)."""
        for i, row, col in soles:
            C[row:row + 6, col:col + 3] = self.dynamics.foot_rot[i].T[_SOLE_AXES] * _SOLE_SIGNS

    def joint_accel_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(qdd_lo, qdd_hi) of the joints at the dynamics' current state (module docstring)."""
        T, margin = self.config.joint_limit_horizon, self.config.joint_limit_margin
        q, dq = self.dynamics.q[7:], self.dynamics.v[6:]
        drift = q + dq * T
        hi = 2.0 * (self._q_hi - margin - drift) / (T * T)
        lo = 2.0 * (self._q_lo + margin - drift) / (T * T)
        hi = np.minimum(hi, (self._v_max - dq) / T)
        lo = np.maximum(lo, (-self._v_max - dq) / T)
        # a joint past both (a limit range narrower than the margins): the upper bound decides
        lo, hi = np.clip(np.minimum(lo, hi), -INF, INF), np.clip(hi, -INF, INF)
        if self._free.size:
            lo[self._free], hi[self._free] = -INF, INF
        return lo, hi

    def solve(self, stance: np.ndarray, references: dict) -> WBCResult:
        """One tick. If the QP is infeasible (usually the torque limits, with stretched legs), it
        is solved once more without the torque-limit rows and the torques are clipped, which is
        what the motors do anyway; such a tick still counts as failed (`ok` False,
        `status` says 'torque limits relaxed') so that the controller counts it."""
        t0 = time.perf_counter()
        result = self._solve(stance, references, torque_limits=True)
        if not result.ok:
            relaxed = self._solve(stance, references, torque_limits=False)
            if relaxed.ok:
                relaxed.ok = False
                relaxed.relaxed = True
                relaxed.status = f"{result.status}; solved with torque limits relaxed"
                result = relaxed
        result.solve_ms = (time.perf_counter() - t0) * 1e3
        self.solve_times.append(result.solve_ms)
        return result

    def _layout(self, stance: np.ndarray):
        """Per contact pattern, built once: the wrench columns of the stance feet, their rows in
        the dynamics' stacked Jacobian, and the constant start of H."""
        key = np.asarray(stance, dtype=bool).tobytes()
        layout = self._layouts.get(key)
        if layout is None:
            dyn = self.dynamics
            offsets, off, rows = {}, dyn.nv, []
            for i, down in enumerate(stance):
                if down:
                    offsets[i] = off
                    off += 6 if dyn.flat[i] else 3
                    rows.append(dyn.foot_rows[i])
            rows = np.concatenate(rows) if rows else np.zeros(0, dtype=int)
            layout = self._layouts[key] = (key, offsets, off, rows, np.eye(off) * self.config.regularization)
        return layout

    def _solve(self, stance: np.ndarray, references: dict, torque_limits: bool) -> WBCResult:
        if getattr(self.dynamics, "core", None) is not None and all(t.native for t in self.tasks):
            return self._solve_native(stance, references, torque_limits)
        t0 = time.perf_counter()
        dyn, c = self.dynamics, self.config
        nv = dyn.nv
        stance_key, offsets, n, rows, H0 = self._layout(stance)
        # the stance feet's Jacobian rows, in the order of their wrench blocks in x
        Js = dyn.J_all[rows]
        ctx = TaskContext(dyn=dyn, n_vars=n, force_offsets=offsets, references=references)

        H = H0.copy()
        g = np.zeros(n)
        for task in self.tasks:
            obj = task.objective(ctx)
            if obj is None:
                continue
            s0, k = obj.start, obj.start + obj.A.shape[-1]
            WA = obj.weight * obj.A
            if obj.A.ndim == 1:            # diagonal rows: add to H's diagonal (a strided view)
                H.reshape(-1)[s0 * (n + 1):k * (n + 1):n + 1] += WA * obj.A
                g[s0:k] -= WA * obj.b
            else:
                H[s0:k, s0:k] += WA.T @ obj.A
                g[s0:k] -= WA.T @ obj.b

        # stance foot acceleration J qdd + Jdot v = 0, as a heavy cost
        if len(rows):
            H[:nv, :nv] += c.contact_weight * (Js.T @ Js)
            g[:nv] += c.contact_weight * (Js.T @ dyn.Jdot_v_all[rows])

        # inequalities: contacts, then torque limits. The contact rows depend only on the contact
        # pattern and the contact model (a biped's controller switches between its single- and
        # double-support limits, two long-lived objects): built once per pair and kept.
        key = (stance_key, torque_limits, id(c.contact))
        nj = nv - 6
        template = self._templates.get(key)
        if template is None:
            template = self._inequality_template(offsets, n, nv, nj, torque_limits)
            self._templates[key] = template
        C, lo, up, r, soles, sense = template
        C, lo, up = C.copy(), lo.copy(), up.copy()
        if soles:
            self._turn_soles(C, soles)
        n_in = len(lo) - _N_EQ
        if torque_limits:
            C[r:r + nj, :nv] = dyn.M[6:]
            C[r:r + nj, nv:] = -Js[:, 6:].T
            lo[r:r + nj] = -self.effort - dyn.h[6:]
            up[r:r + nj] = self.effort - dyn.h[6:]
        if c.joint_limit_horizon is not None:
            lo[n_in - nj:n_in], up[n_in - nj:n_in] = self.joint_accel_bounds()
        # equality: the floating-base rows of the equation of motion, M_b qdd - J_b^T w = -h_b
        C[n_in:, :nv] = dyn.M[:6]
        C[n_in:, nv:] = -Js[:, :6].T
        lo[n_in:] = up[n_in:] = -dyn.h[:6]

        solved, x, status = self._run_qp(key, (n, _N_EQ, n_in), H, g, C, lo, up, sense)
        if not solved:
            return self._failed(t0, status, torque_limits)

        qdd = x[:nv].copy()
        wrenches = self._wrenches(x, offsets)
        tau = dyn.M[6:] @ qdd + dyn.h[6:] - Js[:, 6:].T @ x[nv:]
        ms = (time.perf_counter() - t0) * 1e3
        return WBCResult(qdd, wrenches, np.minimum(np.maximum(tau, -self.effort), self.effort), True, ms, status)

    def _solve_native(self, stance: np.ndarray, references: dict, torque_limits: bool) -> WBCResult:
        """`_solve` with the matrices built by the compiled core (wbc_core.cpp does, line for
        line, what `_solve`, `_inequality_template`, `_turn_soles` and the tasks do above)."""
        t0 = time.perf_counter()
        dyn, c = self.dynamics, self.config
        core = dyn.core
        stance_key, offsets, n, _, _ = self._layout(stance)
        core.begin(stance, c.regularization)
        for task in self.tasks:
            task.add_native(core, references)
        lim = c.contact
        weight = self.mass * GRAVITY
        qdd_lo, qdd_hi = self.joint_accel_bounds() if c.joint_limit_horizon is not None else (_NONE, _NONE)
        core.finish(torque_limits, c.contact_weight, lim.mu, lim.fz_min_weight_share * weight,
                    lim.fz_max_weight_share * weight, lim.toe, lim.heel, lim.half_width, lim.mu_z, self.effort,
                    qdd_lo, qdd_hi)
        key = (stance_key, torque_limits, id(lim))
        x, status = None, "solved"
        if c.solver == "active_set":    # solved inside the core: no matrices cross to Python
            x = self._active_set(key, lambda start: _core_solve(core, start, c.active_set_max_iter))
        if x is None:
            H, g, C, lo, up, sense = core.matrices()
            solved, x, status = self._run_qp(key, (n, _N_EQ, len(lo) - _N_EQ), H, g, C, lo, up, sense,
                                             solver="daqp" if c.solver == "active_set" else c.solver)
            if not solved:
                return self._failed(t0, status, torque_limits)
        qdd, tau = core.torques(x, self.effort)
        return WBCResult(qdd, self._wrenches(x, offsets), tau, True, (time.perf_counter() - t0) * 1e3, status)

    def _failed(self, t0: float, status: str, torque_limits: bool) -> WBCResult:
        """A solve that failed; counted once, on the first try (with the torque limits).
        (_run_qp has dropped the pattern's warm start.)"""
        if torque_limits:
            self.failures += 1
        nv = self.dynamics.nv
        return WBCResult(np.zeros(nv), {}, np.zeros(nv - 6), False, (time.perf_counter() - t0) * 1e3, status)

    def _wrenches(self, x: np.ndarray, offsets: dict) -> dict:
        """Each stance foot's wrench from the solution: 6 numbers for a flat sole, 3 for a point foot."""
        flat = self.dynamics.flat
        return {i: x[col:col + (6 if flat[i] else 3)].copy() for i, col in offsets.items()}


def _core_solve(core, start, max_iter: int):
    """The compiled core's active-set solve in solve_active_set's form: (x or None, active set)."""
    ok, x, active, _ = core.solve(start, max_iter)
    return (x if ok else None), active
