"""Centroidal convex MPC (Di Carlo et al. 2018, MIT Cheetah 3), generalised to feet with area.

Single rigid body, 13 states and one input block per foot in contact:

    x = [roll, pitch, yaw, p (3), omega (3, world), v (3, world), g]      g = -9.81 (a constant state)
    rpy'  = Rz(yaw)^T omega              (small roll and pitch)
    p'    = v
    omega' = I_w^-1 sum_i (r_i x f_i + m_i)     r_i = foot_i - CoM, m_i only for flat feet
    v'    = sum_i f_i / m + [0, 0, g]

Point foot: input f (3), friction pyramid |fx|, |fy| <= mu fz, fz_min <= fz <= fz_max.
Flat foot (biped sole): input (f, m) (6), the same friction rows plus centre-of-pressure rows in
the foot's yaw frame: -toe fz <= My <= heel fz, |Mx| <= half_width fz, |Mz| <= mu_z fz.

Exact discretisation: A^3 = 0 and A^2 B = 0 for this model, so
    Ad = I + A dt + A^2 dt^2 / 2,     Bd = B dt + A B dt^2 / 2.
The horizon is condensed (X = Sx x0 + Su U) over the forces of feet planned in contact only, and
solved as one QP, warm-started from the previous solution shifted by one step.
The default solver is DAQP (a dual active-set method): on QPs recorded from LittleDog's trot and
the T1's walk it solves 2.6x and 2.5x faster than proxqp, with no worse objective (the active-set
solution is exact; proxqp stops at its tolerance), benchmarks/mpc_solvers.py. DAQP and proxqp are
called directly; any other solver qpsolvers knows (osqp, ...) goes through qpsolvers.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import daqp
import numpy as np
import proxsuite
import qpsolvers

from stridelab.models import solve_time_log
from stridelab.models.contact import ContactLimits

GRAVITY = 9.81
_MAX_LAYOUTS = 512


@dataclass
class MPCConfig:
    horizon: int = 10
    dt: float = 0.025
    contact: ContactLimits = field(default_factory=ContactLimits)
    # state weights on [rpy, p, omega, v] (Di Carlo et al.: Cheetah 3)
    q_weights: tuple = (0.25, 0.25, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.2, 0.2, 0.1)
    # force weight 4e-5 as in MIT's code for the 9 kg Mini Cheetah (88 N), scaled by
    # (88 / weight)^2 so the balance between state errors and forces is the same for a 3 kg dog
    # and a 30 kg humanoid
    r_force: float = 4e-5
    r_reference_weight: float = 88.0
    r_moment_factor: float = 10.0         # moment weight relative to the force weight (flat feet)
    solver: str = "daqp"                  # via qpsolvers; "proxqp" calls proxsuite dense directly
    eps_abs: float = 1e-5                 # proxqp's absolute tolerance (its default, as qpsolvers used)
    # who builds the condensed QP: "native" (mpc_core.cpp, mpc/native.py), "python" (the numpy
    # below, the reference) or "auto" (native where it can be built, else Python). The solver
    # call is the same either way.
    backend: str = "auto"


@dataclass
class Contact:
    """A foot in the MPC: where it is (world) and its kind; yaw is the sole's heading."""

    position: np.ndarray
    flat: bool = False
    yaw: float = 0.0
    # where the foot lands at its next touchdown after the stance `position` describes (world),
    # for a horizon that outlasts that stance; None: at `position` again. The convex MPC holds
    # its lever arms at the current CoM and reads only `position`; the nonlinear MPC moves its
    # lever arms with the predicted CoM, so a foot left at its old place behind a body that has
    # walked on would ask it to brake (mpc/nonlinear_mpc.py)
    next_position: np.ndarray | None = None


@dataclass
class MPCSolution:
    forces: np.ndarray        # (n_feet, 3) world-frame forces to apply now
    moments: np.ndarray       # (n_feet, 3) world-frame moments (flat feet; zero otherwise)
    predicted: np.ndarray     # (horizon, 13) predicted states
    solve_ms: float
    ok: bool
    status: str = ""
    force_plan: np.ndarray | None = None   # (horizon, n_feet, 3) planned forces per step
    moment_plan: np.ndarray | None = None  # (horizon, n_feet, 3) planned sole moments (flat feet)


def skew(r: np.ndarray) -> np.ndarray:
    x, y, z = r.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass
class ConvexMPC:
    mass: float
    config: MPCConfig = field(default_factory=MPCConfig)
    # does solve() read Contact.next_position? (its lever arms stay at the current CoM: no)
    reads_next_position = False

    def __post_init__(self):
        c = self.config
        weight = self.mass * GRAVITY
        self.fz_max = c.contact.fz_max_weight_share * weight
        self.fz_min = c.contact.fz_min_weight_share * weight
        self.r_force = c.r_force * (c.r_reference_weight / weight) ** 2
        self.q_diag = np.tile(np.r_[c.q_weights, 0.0], c.horizon)
        self._warm = None            # (plan (N, feet, 6), schedule) of the last solve
        self._layouts: dict = {}
        self.solve_times = solve_time_log()
        self.failures = 0
        self._core = self._native_core(c)

    def _native_core(self, c: MPCConfig):
        if c.backend not in ("auto", "native", "python"):
            raise ValueError(f"unknown MPC backend {c.backend!r}; use 'auto', 'native' or 'python'")
        if c.backend == "python":
            return None
        from . import native
        module = native.load()
        if module is None:
            if c.backend == "native":
                raise RuntimeError(f"the native MPC core is not available: {native.why_unavailable()}")
            return None
        return module.MPCCore(self.mass, c.horizon, c.dt, np.r_[c.q_weights, 0.0], self.r_force, c.r_moment_factor)

    @property
    def native(self) -> bool:
        """Is the condensed QP built by the compiled core?"""
        return self._core is not None

    def reset(self) -> None:
        """Forget the warm start, so a new run does not depend on the one before."""
        self._warm = None
        if self._core is not None:
            self._core.reset()

    # --- model ---------------------------------------------------------------------------------
    def _continuous_A(self, yaw: float) -> np.ndarray:
        A = np.zeros((13, 13))
        c, s = math.cos(yaw), math.sin(yaw)
        A[0, 6], A[0, 7], A[1, 6], A[1, 7], A[2, 8] = c, s, -s, c, 1.0   # Rz^T
        A[3, 9] = A[4, 10] = A[5, 11] = 1.0
        A[11, 12] = 1.0
        return A

    def _input_block(self, r: np.ndarray, inertia_inv: np.ndarray, flat: bool) -> np.ndarray:
        B = np.zeros((13, 6 if flat else 3))
        B[6:9, 0:3] = inertia_inv @ skew(r)
        B[9, 0] = B[10, 1] = B[11, 2] = 1.0 / self.mass
        if flat:
            B[6:9, 3:6] = inertia_inv
        return B

    # --- solve ---------------------------------------------------------------------------------
    def solve(self, x0: np.ndarray, x_ref: np.ndarray, contacts: list[Contact], schedule: np.ndarray,
              com: np.ndarray, inertia_world: np.ndarray) -> MPCSolution:
        """x0: (13,) current state; x_ref: (horizon, 13) references for steps 1..N;
        schedule: (horizon, n_feet) bool, planned contact over the horizon; com: CoM position;
        inertia_world: 3x3 rotational inertia about the CoM in world axes."""
        if self._core is not None:
            return self._solve_native(x0, x_ref, contacts, schedule, com, inertia_world)
        t0 = time.perf_counter()
        c = self.config
        N, dt = c.horizon, c.dt
        n_feet = len(contacts)
        A = self._continuous_A(float(x0[2]))
        A2 = A @ A
        Ad = np.eye(13) + A * dt + A2 * (dt * dt / 2)
        Apow = np.empty((N + 1, 13, 13))
        Apow[0] = np.eye(13)
        for k in range(1, N + 1):
            Apow[k] = Ad @ Apow[k - 1]
        I_inv = _inv3(inertia_world)

        lay = self._layout(schedule, contacts)
        blocks, nu = lay.blocks, lay.nu
        if nu == 0:  # nothing on the ground over the whole horizon: no force can be planned
            return self._no_plan(n_feet, t0, True, "flight")

        # The foot's lever arm is held over the horizon, so its input block is the same at every
        # step: its responses Ad^j Bd (j = 0..N-1) are computed once per foot and sliced per step.
        Su = np.zeros((13 * N, nu))
        response = {}
        for k, i, off, size in blocks:
            if i not in response:
                Bc = self._input_block(contacts[i].position - com, I_inv, contacts[i].flat)
                Bd = Bc * dt + (A @ Bc) * (dt * dt / 2)
                response[i] = (Apow[:N] @ Bd).reshape(13 * N, size)
            Su[13 * k:, off:off + size] = response[i][:13 * (N - k)]
        free = (Apow[1:] @ x0).reshape(-1)
        err = free - x_ref.reshape(-1)

        Qs = Su * self.q_diag[:, None]
        H = Su.T @ Qs
        g = Qs.T @ err
        # Force regularisation around each step's gravity-compensating share (m g / feet down)
        # rather than around zero: without it the plan lets the body sag late in the horizon
        # and over-pushes now (a bias of ~10% of the weight at these weights).
        H[lay.diagonal] += lay.rdiag
        g -= lay.rdiag * lay.f_nominal

        G, h, lb, ub = self._constraints(lay, contacts)
        U, status = self._run_qp(H, g, G, h, lb, ub, self._warm_start(lay))
        if U is None:
            return self._no_plan(n_feet, t0, False, status)

        # the plan per (step, foot): forces in its first 3 entries, a sole's moment in the last 3
        full = np.zeros((N, n_feet, 6))
        full[lay.block_step[:, None], lay.block_foot[:, None], lay.block_entry] = U[lay.block_cols]
        self._warm = (full, schedule.copy())
        plan, moment_plan = np.ascontiguousarray(full[:, :, :3]), np.ascontiguousarray(full[:, :, 3:])
        return self._planned(plan, moment_plan, (free + Su @ U).reshape(N, 13), t0, status)

    def _solve_native(self, x0, x_ref, contacts, schedule, com, inertia_world) -> MPCSolution:
        """`solve` with the QP built, and the plan read back, by the compiled core."""
        t0 = time.perf_counter()
        c = self.config
        N, n_feet, cc = c.horizon, len(contacts), c.contact
        built = self._core.build(x0, x_ref, np.array([f.position for f in contacts]), [f.flat for f in contacts],
                                 np.array([f.yaw for f in contacts]), schedule, com, inertia_world,
                                 self.fz_min, self.fz_max, cc.mu, cc.toe, cc.heel, cc.half_width, cc.mu_z)
        if built[0] == 0:
            return self._no_plan(n_feet, t0, True, "flight")
        _, H, g, G, lb, ub, init = built
        U, status = self._run_qp(H, g, G, np.zeros(len(G)), lb, ub, init)
        if U is None:
            return self._no_plan(n_feet, t0, False, status)
        forces, moments, predicted = self._core.finish(U)
        return self._planned(forces.reshape(N, n_feet, 3), moments.reshape(N, n_feet, 3), predicted, t0, status)

    def _layout(self, schedule: np.ndarray, contacts: list[Contact]) -> "_Layout":
        """Everything that depends only on which feet are down at which step, which feet are
        flat and the contact limits: the variable blocks, the nominal forces, the regulariser and
        the constraint rows that do not turn with a sole. Built once per pattern and kept."""
        flat = tuple(c.flat for c in contacts)
        # the controller swaps the contact limits (a biped's double- and single-support CoP
        # boxes): the rows are kept per set of limits too
        cc = self.config.contact
        key = (schedule.tobytes(), schedule.shape, flat, cc.mu, cc.toe, cc.heel, cc.half_width, cc.mu_z)
        lay = self._layouts.get(key)
        if lay is None:
            if len(self._layouts) >= _MAX_LAYOUTS:   # a gait has tens; unusual schedules must not pile up
                self._layouts.clear()
            lay = self._layouts[key] = self._build_layout(schedule, flat, cc)
        return lay

    def _build_layout(self, schedule: np.ndarray, flat: tuple, cc: ContactLimits) -> "_Layout":
        c = self.config
        N, n_feet = schedule.shape
        blocks = []   # (k, foot, offset, size): one block per (step, foot in contact)
        offset = 0
        for k in range(N):
            for i in range(n_feet):
                if schedule[k, i]:
                    size = 6 if flat[i] else 3
                    blocks.append((k, i, offset, size))
                    offset += size
        nu = offset
        lay = _Layout(blocks=blocks, nu=nu)
        if nu == 0:
            return lay
        steps, feet, offs, sizes = (np.array(col) for col in zip(*blocks))
        lay.block_step, lay.block_foot = steps, feet
        # a 3-block's entries 0-2 twice: it fills the forces of its (step, foot) and no moment
        lay.block_entry = np.where(sizes[:, None] == 6, np.arange(6)[None, :], np.array([0, 1, 2, 0, 1, 2])[None, :])
        lay.block_cols = offs[:, None] + lay.block_entry
        lay.diagonal = np.diag_indices(nu)
        lay.rdiag = np.full(nu, self.r_force)
        for off in offs[sizes == 6].tolist():
            lay.rdiag[off + 3:off + 6] = self.r_force * c.r_moment_factor
        lay.f_nominal = np.zeros(nu)
        lay.f_nominal[offs + 2] = self.mass * GRAVITY / schedule.sum(axis=1)[steps]
        # warm start: each block takes the previous plan's next step for the same foot, where
        # that foot was down then; else half the weight on it
        lay.default_init = np.zeros(nu)
        lay.default_init[offs + 2] = self.mass * GRAVITY / 2
        lay.shift = (np.minimum(steps + 1, N - 1), steps + 1 < N)     # (next step, has one)
        # where each block's columns sit in the previous plan's (N, n_feet, 6) array, flattened
        lay.warm_source = ((lay.shift[0] * n_feet + feet) * 6)[:, None] + lay.block_entry

        big = 1e6
        lay.lb = np.full(nu, -big)
        lay.ub = np.full(nu, big)
        lay.lb[offs + 2], lay.ub[offs + 2] = self.fz_min, self.fz_max
        is_flat = sizes == 6
        n_rows = 4 * len(blocks) + 6 * int(is_flat.sum())
        G = np.zeros((n_rows, nu))
        # friction pyramid: +-fx - mu fz <= 0, +-fy - mu fz <= 0
        r0 = 4 * np.arange(len(blocks))
        for j, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
            G[r0 + j, offs + axis] = sign
            G[r0 + j, offs + 2] = -cc.mu
        lay.G, lay.h = G, np.zeros(n_rows)
        if is_flat.any():
            fo = offs[is_flat]
            r = 4 * len(blocks) + 6 * np.arange(len(fo))
            cols = fo[:, None] + 3 + np.arange(3)[None, :]
            for j, bound in enumerate((cc.heel, cc.toe, cc.half_width, cc.half_width)):
                G[r + j, fo + 2] = -bound
            for j, sign in ((4, 1.0), (5, -1.0)):
                G[(r + j)[:, None], cols] = sign * np.array([0.0, 0.0, 1.0])
                G[r + j, fo + 2] = -cc.mu_z
            lay.soles = (r, cols, feet[is_flat])
        return lay

    def _run_qp(self, H, g, G, h, lb, ub, init) -> tuple[np.ndarray | None, str]:
        """(U, status), U None (and the failure counted) when the solver raised, found nothing
        or returned NaN or inf: the caller keeps its last plan."""
        try:
            U = self._solve_qp(H, g, G, h, lb, ub, init)
        except Exception as exc:  # a solver error is a failed solve: the caller falls back
            U, status = None, f"solver error: {exc}"
        else:
            status = "ok" if U is not None else "infeasible or not converged"
        if U is None or not math.isfinite(float(U.sum())):    # NaN and inf propagate through the sum
            self.failures += 1
            return None, status
        return U, status

    def _solve_qp(self, H, g, G, h, lb, ub, init):
        """The horizon's QP (min 1/2 U'HU + g'U, G U <= h, lb <= U <= ub) with the configured
        solver; None when it finds no solution."""
        if self.config.solver == "proxqp":
            return self._solve_proxqp(H, g, G, h, lb, ub, init)
        if self.config.solver == "daqp":
            return self._solve_daqp(H, g, G, h, lb, ub, init)
        return qpsolvers.solve_qp(H, g, G, h, lb=lb, ub=ub, solver=self.config.solver, initvals=init)

    @staticmethod
    def _solve_daqp(H, g, G, h, lb, ub, init):
        """DAQP called directly, with the very arrays qpsolvers would hand it (the box first as
        simple bounds, then G U <= h): the same solution, without qpsolvers' problem checks and
        set-up (0.05 ms a solve on LittleDog)."""
        n_box = len(lb)
        upper = np.concatenate((ub, h))
        lower = np.full(len(upper), -1e30)
        lower[:n_box] = lb
        sense = np.zeros(len(upper), dtype=np.intc)
        x, _, exitflag, _ = daqp.solve(H, g, G, upper, lower, sense, primal_start=init)
        return x if exitflag > 0 else None

    def _solve_proxqp(self, H, g, G, h, lb, ub, init):
        """proxsuite's dense solver called directly, with only the real bounds (fz) as rows: the
        +-1e6 placeholder bounds that qpsolvers turns into a box on every variable cost 35 % of
        the solve at the biped's size (same solution to 1e-9)."""
        bounded = np.nonzero((lb > -1e5) | (ub < 1e5))[0]
        n, m = H.shape[0], G.shape[0]
        C = np.zeros((m + len(bounded), n))
        C[:m] = G
        C[m + np.arange(len(bounded)), bounded] = 1.0
        lower = np.r_[np.full(m, -1e20), lb[bounded]]
        upper = np.r_[h, ub[bounded]]
        qp = proxsuite.proxqp.dense.QP(n, 0, len(lower))
        qp.settings.eps_abs = self.config.eps_abs
        qp.settings.verbose = False
        if init is not None:
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        qp.init(H, g, None, None, C, lower, upper)
        if init is not None:
            qp.solve(init, None, None)
        else:
            qp.solve()
        if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            return None
        return qp.results.x.copy()

    def _result(self, forces, moments, predicted, t0, ok, status) -> MPCSolution:
        ms = (time.perf_counter() - t0) * 1e3
        self.solve_times.append(ms)
        return MPCSolution(forces, moments, predicted, ms, ok, status)

    def _no_plan(self, n_feet: int, t0: float, ok: bool, status: str) -> MPCSolution:
        """No forces: a failed solve (the caller keeps its last plan), or a flight phase."""
        return self._result(np.zeros((n_feet, 3)), np.zeros((n_feet, 3)), np.zeros((self.config.horizon, 13)),
                            t0, ok, status)

    def _planned(self, plan, moment_plan, predicted, t0, status) -> MPCSolution:
        """A solve's result: plan and moment_plan (N, n_feet, 3), predicted (N, 13)."""
        sol = self._result(plan[0].copy(), moment_plan[0].copy(), predicted, t0, True, status)
        sol.force_plan, sol.moment_plan = plan, moment_plan
        return sol

    def _warm_start(self, lay: "_Layout"):
        """The previous plan shifted by one step: block (k, foot) starts from the previous
        solution's (k + 1, foot) where that foot was down, else from half the weight on it."""
        if self._warm is None:
            return None
        full, was_down = self._warm
        (k1, inside), feet = lay.shift, lay.block_foot
        init = lay.default_init.copy()
        take = inside & was_down[k1, feet]
        if take.any():
            init[lay.block_cols[take]] = full.reshape(-1)[lay.warm_source[take]]
        return init

    def _constraints(self, lay: "_Layout", contacts):
        """The pattern's rows (friction pyramid on every block, CoP and torsion rows on flat-foot
        blocks, one row per inequality, G x <= 0) and fz bounds. Only the CoP rows turn with
        the soles' yaw: their moment columns are refilled here."""
        if lay.soles is None:
            return lay.G, lay.h, lay.lb, lay.ub
        G = lay.G.copy()
        r, cols, feet = lay.soles
        yaws = np.array([contacts[i].yaw for i in feet.tolist()])
        cy, sy = np.cos(yaws), np.sin(yaws)
        zero = np.zeros_like(cy)
        ex = np.stack([cy, sy, zero], axis=1)           # sole axes in world, per block
        ey = np.stack([-sy, cy, zero], axis=1)
        # My_local = ey . m in [-toe fz, heel fz];  |Mx_local| <= w fz
        for j, vec in enumerate((ey, -ey, ex, -ex)):
            G[(r + j)[:, None], cols] = vec
        return G, lay.h, lay.lb, lay.ub


@dataclass
class _Layout:
    """ConvexMPC's per-pattern arrays (see ConvexMPC._layout)."""

    blocks: list
    nu: int
    block_step: np.ndarray | None = None
    block_foot: np.ndarray | None = None
    block_entry: np.ndarray | None = None   # (blocks, 6): entry of the (step, foot) plan per column
    block_cols: np.ndarray | None = None    # (blocks, 6): column of U per entry (3-blocks repeat)
    diagonal: tuple | None = None
    rdiag: np.ndarray | None = None
    f_nominal: np.ndarray | None = None
    default_init: np.ndarray | None = None
    shift: tuple | None = None              # (each block's next step, whether it has one)
    warm_source: np.ndarray | None = None   # each block's columns in the last plan, flattened
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    soles: tuple | None = None              # (rows, moment columns, feet) of the CoP rows


def _inv3(m: np.ndarray) -> np.ndarray:
    """Inverse of a 3x3 matrix by its adjugate, in floats (np.linalg.inv costs 10-60 us here)."""
    (a, b, c), (d, e, f), (g, h, i) = m.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    if not math.isfinite(det) or abs(det) < 1e-300:
        raise np.linalg.LinAlgError("singular inertia")
    s = 1.0 / det
    return np.array([[A * s, (c * h - b * i) * s, (b * f - c * e) * s],
                     [B * s, (a * i - c * g) * s, (c * d - a * f) * s],
                     [C * s, (b * g - a * h) * s, (a * e - b * d) * s]])
