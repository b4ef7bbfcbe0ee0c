"""Centroidal nonlinear MPC: the single rigid body with its exact rotation dynamics
(mpc/srb_model.py), solved by a real-time SQP, beside the convex MPC and with its interface.

Where the convex MPC (convex_mpc.py) linearises the body about the reference yaw, holds the lever
arms at the current CoM and drops the gyroscopic term, this model keeps all three: the attitude is
a rotation matrix integrated by Runge-Kutta 4, the world inertia turns with the body, and each
foot's lever arm follows the predicted CoM. What it shares with the convex MPC is everything else:
the same state and reference layout (x = [rpy, p, omega (world), v, g]), the same weights, the
same contact schedule, footholds and contact model (models/contact.py: friction pyramid, fz
bounds, the soles' CoP and torsion rows, turned with each sole), the same force regulariser and
the same QP solver (DAQP by default), through the convex MPC's own constraint rows.

One solve is one Gauss-Newton SQP iteration of multiple shooting, condensed (a real-time
iteration; `iterations` > 1 iterates):

    1. linearisation point: the last plan shifted by one step, its forces (each foot's next
       planned force where it was down, else its share of the weight) and its predicted states
       (the reference's where there is no last plan), from the measured state x0
    2. the model at that point (mpc/srb_model.py, one call, compiled): per step the state
       integrated from the guess, F_k, its Jacobians A_k, B_k, and the cost outputs
       y_k = [attitude error, p, omega, v] at the guess with their Jacobians C_k
    3. condensing: the guess's defects d_k = F_k - z_{k+1} and the step's sensitivities, by
       dz_{k+1} = A_k dz_k + B_k du_k + d_k (dz_0 = 0), into y = y_guess + J U + r
    4. one QP in the forces U: min |y - y_ref|^2_Q + |U - f_nominal|^2_R under the contact
       rows, solved from the guess's forces; its solution is the plan, and its predicted states
       (projected back onto rotations) are the next solve's guess.

A failed QP, a model that raises, or NaN anywhere is a failed solve, exactly as in the convex MPC:
`ok` False, no forces, the failure counted, and the warm start kept (the controller keeps its last
plan). Timed as the convex MPC is: `solve_ms` is the whole update, model, condensing and QP.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from stridelab.models import UserError

from .convex_mpc import GRAVITY, Contact, ConvexMPC, MPCConfig, MPCSolution, _inv3

MPC_KINDS = ("convex", "nonlinear")


@dataclass
class NonlinearMPCConfig:
    """What the nonlinear MPC adds to MPCConfig (horizon, dt, weights, contact model and QP
    solver are MPCConfig's, shared with the convex MPC)."""

    iterations: int = 1              # SQP iterations per solve (1: a real-time iteration)
    # the state weights [attitude, p, omega, v]; None: MPCConfig.q_weights, the convex MPC's
    q_weights: tuple | None = None
    # ... with the roll and pitch weights at least this. Cheetah's 0.25 suits the convex model,
    # whose lever arms do not move: with exact ones a plan at 0.25 let LittleDog's bound pitch
    # past 0.6 rad and fall within 3 s on 3 seeds of 3, and a 1.0 m/s side kick, a 0.25 slope and
    # 5 cm steps felled it on 2 of 3; at 3 the bound, the slope and the steps walked 3 of 3 and
    # the kick 2 of 3 (the turn and the trot unchanged)
    min_roll_pitch_weight: float = 3.0
    max_integration_dt: float = 0.03  # Runge-Kutta 4 substeps per MPC step: ceil(dt / this)
    # the horizon model: "compiled" (CasADi's C, built once, cached), "casadi" (CasADi's virtual
    # machine) or "auto" (compiled where it can be built, else CasADi)
    backend: str = "auto"
    # the states the model is linearised at: "shifted" (the last plan's predicted states, moved
    # one step on) or "reference" (the reference's states at every solve)
    state_guess: str = "shifted"
    # a shifted guess whose attitude is this far (rad) from the reference anywhere, or whose
    # body rate is over max_guess_rate (rad/s), is dropped for the reference's
    max_guess_tilt: float = 0.6
    max_guess_rate: float = 20.0


def rpy_to_rotmat(rpy: np.ndarray) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) of one (3,) or many (..., 3) roll-pitch-yaw triples (the inverse
    of models.rotmat_to_rpy)."""
    rpy = np.asarray(rpy, dtype=float)
    cr, sr = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    cp, sp = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cy, sy = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -sp, cp * sr, cp * cr
    return R


@dataclass
class NonlinearMPC(ConvexMPC):
    """ConvexMPC's interface and contact rows over the nonlinear single rigid body."""

    nonlinear: NonlinearMPCConfig = field(default_factory=NonlinearMPCConfig)
    reads_next_position = True       # its lever arms follow the predicted CoM (feet_per_step)

    def __post_init__(self):
        super().__post_init__()
        nl = self.nonlinear
        if nl.iterations < 1:
            raise ValueError("NonlinearMPCConfig.iterations must be at least 1")
        if nl.state_guess not in ("shifted", "reference"):
            raise ValueError(f"unknown state_guess {nl.state_guess!r}; use 'shifted' or 'reference'")
        from .srb_model import HorizonModel, Structure, require_casadi
        require_casadi()             # here, not with the package; missing, a UserError says how to install it
        self._structure_type, self._model_type = Structure, HorizonModel
        self._models: dict = {}
        self._guess = None           # the last plan's predicted states (N, 18)
        weights = np.array(self.config.q_weights if nl.q_weights is None else nl.q_weights, dtype=float)
        weights[0:2] = np.maximum(weights[0:2], nl.min_roll_pitch_weight)
        self.q_out = np.tile(weights, self.config.horizon)
        self.substeps = max(1, math.ceil(self.config.dt / nl.max_integration_dt - 1e-9))
        self._condensing: dict = {}

    def _native_core(self, c: MPCConfig):
        return None                  # the convex MPC's compiled core builds the convex QP only

    def reset(self) -> None:
        """Forget the warm start and the state guess, so a new run does not depend on the last."""
        self._warm = None
        self._guess = None

    @property
    def native(self) -> bool:
        """Is the horizon model compiled? (Known once a solve has built it for a set of feet.)"""
        return any(m.compiled for m in self._models.values())

    def model_for(self, flat: tuple):
        """The horizon model for feet of these kinds (built, or loaded from the cache, on first use)."""
        m = self._models.get(flat)
        if m is None:
            s = self._structure_type(self.config.horizon, flat, self.substeps)
            m = self._models[flat] = self._model_type(s, self.nonlinear.backend)
        return m

    # --- solve ---------------------------------------------------------------------------------
    def solve(self, x0: np.ndarray, x_ref: np.ndarray, contacts: list[Contact], schedule: np.ndarray,
              com: np.ndarray, inertia_world: np.ndarray) -> MPCSolution:
        """As ConvexMPC.solve: x0 (13,), x_ref (horizon, 13), schedule (horizon, n_feet) bool,
        com the CoM (x0[3:6] is the state's), inertia_world about the CoM in world axes."""
        t0 = time.perf_counter()
        c = self.config
        N = c.horizon
        n_feet = len(contacts)
        lay = self._layout(schedule, contacts)
        if lay.nu == 0:
            return self._no_plan(n_feet, t0, True, "flight")
        flat = tuple(f.flat for f in contacts)
        model = self.model_for(flat)
        cond = self._condensing_for(lay, schedule, flat)

        # the model's arguments, in CasADi's column-major order (srb_model.HorizonModel)
        R0 = rpy_to_rotmat(x0[0:3])
        w_body = R0.T @ x0[6:9]
        z0 = np.concatenate((x0[3:6], x0[9:12], R0.T.reshape(-1), w_body))
        I_body = R0.T @ inertia_world @ R0
        I_body_inv = _inv3(I_body)
        feet = feet_per_step(contacts, schedule)
        consts = np.array([self.mass, c.dt, GRAVITY])
        R_refs = rpy_to_rotmat(x_ref[:, 0:3]).transpose(0, 2, 1)
        y_ref = np.zeros((N, 12))
        y_ref[:, 3:12] = x_ref[:, 3:12]
        y_ref = y_ref.reshape(-1)
        G, h, lb, ub = self._constraints(lay, contacts)

        U_bar = self._linearisation_point(lay)
        Z_guess = self._state_guess(z0, x_ref, R_refs)
        for _ in range(self.nonlinear.iterations):
            U_step = np.zeros((N, model.structure.nu_step))
            U_step.reshape(-1)[cond.step_index] = U_bar
            F, A, B, Y, C = model(Z_guess, U_step, cond.flags, feet, I_body.T, I_body_inv.T, consts, R_refs)
            if not (np.isfinite(F).all() and np.isfinite(A).all() and np.isfinite(B).all()):
                self.failures += 1
                self._guess = None
                return self._no_plan(n_feet, t0, False, "the model is not finite")
            S, s = self._condense(A, B, F - Z_guess[1:], U_bar, cond, lay.nu)
            J = np.matmul(C, S).reshape(-1, lay.nu)
            r = Y.reshape(-1) + np.einsum("kij,kj->ki", C, s).reshape(-1) - y_ref
            QJ = J * self.q_out[:, None]
            H = J.T @ QJ
            g = QJ.T @ r
            H[lay.diagonal] += lay.rdiag
            g -= lay.rdiag * lay.f_nominal
            U, status = self._run_qp(H, g, G, h, lb, ub, U_bar)
            if U is None:
                self._guess = None            # the next solve linearises at the reference
                return self._no_plan(n_feet, t0, False, status)
            Z_guess[1:] = _on_rotations(Z_guess[1:] + S @ U + s)
            U_bar = U

        # the plan per (step, foot), as the convex MPC stores it (forces, then a sole's moment)
        full = np.zeros((N, n_feet, 6))
        full[lay.block_step[:, None], lay.block_foot[:, None], lay.block_entry] = U[lay.block_cols]
        self._warm = (full, schedule.copy())
        self._guess = Z_guess[1:].copy()
        plan, moment_plan = np.ascontiguousarray(full[:, :, :3]), np.ascontiguousarray(full[:, :, 3:])
        return self._planned(plan, moment_plan, self._predicted(Z_guess[1:]), t0, status)

    # --- pieces ----------------------------------------------------------------------------------
    def _linearisation_point(self, lay) -> np.ndarray:
        """The last plan shifted by one step: block (k, foot) takes the plan's (k + 1, foot) where
        that foot was down then, else the weight shared over the feet down at step k."""
        U = lay.f_nominal.copy()
        if self._warm is not None:
            full, was_down = self._warm
            (k1, inside), feet = lay.shift, lay.block_foot
            take = inside & was_down[k1, feet]
            if take.any():
                U[lay.block_cols[take]] = full.reshape(-1)[lay.warm_source[take]]
        return U

    def _condensing_for(self, lay, schedule: np.ndarray, flat: tuple) -> "_Condensing":
        """Per contact pattern: where each QP variable sits in the model's per-step inputs, and
        which columns each step adds (the layout's blocks are ordered by step)."""
        key = id(lay)
        cond = self._condensing.get(key)
        if cond is not None and cond.layout is lay:
            return cond
        N, n_feet = schedule.shape
        sizes = [6 if f else 3 for f in flat]
        foot_offset = np.r_[0, np.cumsum(sizes)].astype(int)
        nu_step = int(foot_offset[-1])
        step_index = np.zeros(lay.nu, dtype=int)
        steps = []
        for k in range(N):
            qcols, bcols = [], []
            for kk, i, off, size in lay.blocks:
                if kk == k:
                    qcols.extend(range(off, off + size))
                    bcols.extend(range(foot_offset[i], foot_offset[i] + size))
            qcols, bcols = np.array(qcols, dtype=int), np.array(bcols, dtype=int)
            step_index[qcols] = k * nu_step + bcols
            end = int(qcols.max()) + 1 if len(qcols) else (steps[-1][2] if steps else 0)
            steps.append((qcols, bcols, end))
        flags = np.ascontiguousarray(schedule, dtype=float)
        if len(self._condensing) >= 512:
            self._condensing.clear()
        cond = self._condensing[key] = _Condensing(lay, step_index, steps, flags)
        return cond

    def _state_guess(self, z0: np.ndarray, x_ref: np.ndarray, R_refs: np.ndarray) -> np.ndarray:
        """(N + 1, 18): the measured state, then the last plan's predicted states shifted by one
        step (its last repeated), or where there is none the reference's."""
        N = self.config.horizon
        Z = np.empty((N + 1, 18))
        Z[0] = z0
        shifted = self._guess is not None and self.nonlinear.state_guess == "shifted"
        if shifted and self._plausible(self._guess, R_refs):
            Z[1:N] = self._guess[1:]
            Z[N] = self._guess[-1]
        else:
            R = R_refs.transpose(0, 2, 1)                        # the references' rotations
            Z[1:, 0:3], Z[1:, 3:6] = x_ref[:, 3:6], x_ref[:, 9:12]
            Z[1:, 6:15] = R_refs.reshape(N, 9)                   # column-major: the transposes' rows
            Z[1:, 15:18] = np.einsum("kji,kj->ki", R, x_ref[:, 6:9])    # R^T omega
        return Z

    def _plausible(self, guess: np.ndarray, R_refs: np.ndarray) -> bool:
        """Is a shifted guess near enough the reference to linearise at (a plan whose prediction
        tumbled would carry its tumble into the next solve's model)?"""
        nl = self.nonlinear
        if not np.isfinite(guess).all() or np.abs(guess[:, 15:18]).max() > nl.max_guess_rate:
            return False
        # cos of the angle between guess and reference: (trace(R_ref^T R) - 1) / 2, both column-major
        cos = (np.einsum("kij,kij->k", R_refs.reshape(-1, 3, 3), guess[:, 6:15].reshape(-1, 3, 3)) - 1.0) / 2.0
        return bool(cos.min() >= math.cos(nl.max_guess_tilt))

    @staticmethod
    def _condense(A, B, d, U_bar, cond: "_Condensing", nu: int):
        """dz_{k+1} = A_k dz_k + B_k (u_k - u_bar_k) + d_k from dz_0 = 0, as dz_k = S_k U + s_k:
        S (N, 18, nu), s (N, 18)."""
        N, nz = A.shape[0], A.shape[1]
        S_all = np.zeros((N, nz, nu))
        s_all = np.zeros((N, nz))
        S = np.zeros((nz, nu))
        s = np.zeros(nz)
        for k, (qcols, bcols, end) in enumerate(cond.steps):
            if end:
                S[:, :end] = A[k] @ S[:, :end]
            s = A[k] @ s + d[k]
            if len(qcols):
                Bk = B[k][:, bcols]
                S[:, qcols] = Bk
                s -= Bk @ U_bar[qcols]
            S_all[k] = S
            s_all[k] = s
        return S_all, s_all

    @staticmethod
    def _predicted(Z) -> np.ndarray:
        """The plan's predicted states (N, 13) in the convex MPC's layout."""
        from stridelab.models import rotmat_to_rpy
        N = Z.shape[0]
        R = Z[:, 6:15].reshape(N, 3, 3).transpose(0, 2, 1)       # column-major per step
        out = np.empty((N, 13))
        out[:, 0:3] = rotmat_to_rpy(R)
        out[:, 3:6] = Z[:, 0:3]
        out[:, 6:9] = np.einsum("kij,kj->ki", R, Z[:, 15:18])
        out[:, 9:12] = Z[:, 3:6]
        out[:, 12] = -GRAVITY
        return out


def feet_per_step(contacts: list[Contact], schedule: np.ndarray) -> np.ndarray:
    """(N, n_feet, 3): where each foot pushes from at each step of the horizon. A foot down now
    pushes from its `position` until it lands again after a lift-off; a foot in the air lands at
    `position` and pushes from there until its second landing. After that landing the foot is at
    its `next_position`, where the contact gives one."""
    N, n_feet = schedule.shape
    out = np.empty((N, n_feet, 3))
    out[:] = np.array([f.position for f in contacts], dtype=float)
    for i, f in enumerate(contacts):
        if f.next_position is None:
            continue
        down = schedule[:, i]
        landings = np.cumsum(np.r_[False, down[1:] & ~down[:-1]])
        out[landings >= (1 if down[0] else 2), i] = f.next_position
    return out


def _on_rotations(Z: np.ndarray) -> np.ndarray:
    """States (n, 18) with each rotation block replaced by the nearest rotation (polar factor)."""
    n = Z.shape[0]
    R = Z[:, 6:15].reshape(n, 3, 3)
    u, _, vt = np.linalg.svd(R)
    P = u @ vt
    if (np.linalg.det(P) < 0).any():           # a reflection: flip the weakest axis
        bad = np.linalg.det(P) < 0
        u[bad, :, -1] *= -1
        P = u @ vt
    Z[:, 6:15] = P.reshape(n, 9)
    return Z


@dataclass
class _Condensing:
    layout: object
    step_index: np.ndarray     # each QP variable's index in the model's (N, nu_step) inputs
    steps: list                # per step: (QP columns it adds, their model input columns, end)
    flags: np.ndarray          # (N, n_feet) planned contact as 0/1


def make_mpc(kind: str, mass: float, config: MPCConfig, nonlinear: NonlinearMPCConfig | None = None) -> ConvexMPC:
    """The controller's MPC by name: "convex" (ConvexMPC) or "nonlinear" (NonlinearMPC)."""
    if kind == "convex":
        return ConvexMPC(mass, config)
    if kind == "nonlinear":
        return NonlinearMPC(mass, config, nonlinear or NonlinearMPCConfig())
    raise UserError(f"unknown MPC {kind!r}; choose one of {', '.join(MPC_KINDS)}")
