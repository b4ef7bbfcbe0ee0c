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

One solve is one Gauss-Newton SQP iteration (a real-time iteration; `iterations` > 1 iterates):

    1. linearisation point: the last plan shifted by one step (each foot's next planned force
       where it was down, else its share of the weight), held over the horizon from x0
    2. rollout: the states z_1..z_N of that plan, the per-step Jacobians A_k, B_k and the cost
       outputs y_k = [attitude error, p, omega, v] with their Jacobians C_k (one call, compiled)
    3. condensing: dy/dU by propagating S_{k+1} = A_k S_k + B_k over the forces of feet in contact
    4. one QP in the forces U: min |y(U_bar) + J (U - U_bar) - y_ref|^2_Q + |U - f_nominal|^2_R
       under the contact rows, solved from U_bar; its solution is the plan.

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
    max_integration_dt: float = 0.03  # Runge-Kutta 4 substeps per MPC step: ceil(dt / this)
    # the rollout: "compiled" (CasADi's C, built once, cached), "casadi" (CasADi's virtual
    # machine) or "auto" (compiled where it can be built, else CasADi)
    backend: str = "auto"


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

    def __post_init__(self):
        super().__post_init__()
        nl = self.nonlinear
        if nl.iterations < 1:
            raise ValueError("NonlinearMPCConfig.iterations must be at least 1")
        from .srb_model import Rollout, Structure, require_casadi
        require_casadi()             # here, not with the package; missing, a UserError says how to install it
        self._structure_type, self._rollout_type = Structure, Rollout
        self._rollouts: dict = {}
        self.q_out = np.tile(np.asarray(self.config.q_weights, dtype=float), self.config.horizon)
        self.substeps = max(1, math.ceil(self.config.dt / nl.max_integration_dt - 1e-9))
        self._condensing: dict = {}

    def _native_core(self, c: MPCConfig):
        return None                  # the convex MPC's compiled core builds the convex QP only

    @property
    def native(self) -> bool:
        """Is the rollout compiled? (Known once a solve has built it for a set of feet.)"""
        return any(r.compiled for r in self._rollouts.values())

    def rollout_for(self, flat: tuple):
        """The rollout for feet of these kinds (built, or loaded from the cache, on first use)."""
        r = self._rollouts.get(flat)
        if r is None:
            s = self._structure_type(self.config.horizon, flat, self.substeps)
            r = self._rollouts[flat] = self._rollout_type(s, self.nonlinear.backend)
        return r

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
        rollout = self.rollout_for(flat)
        cond = self._condensing_for(lay, schedule, flat)

        # the rollout's arguments, each flat in CasADi's column-major order (srb_model.Rollout)
        R0 = rpy_to_rotmat(x0[0:3])
        w_body = R0.T @ x0[6:9]
        z0 = np.concatenate((x0[3:6], x0[9:12], R0.T.reshape(-1), w_body))
        I_body = R0.T @ inertia_world @ R0
        I_body_inv = _inv3(I_body)
        feet = np.array([f.position for f in contacts], dtype=float)
        consts = np.array([self.mass, c.dt, GRAVITY])
        R_refs = rpy_to_rotmat(x_ref[:, 0:3]).transpose(0, 2, 1)
        y_ref = np.zeros((N, 12))
        y_ref[:, 3:12] = x_ref[:, 3:12]
        y_ref = y_ref.reshape(-1)
        G, h, lb, ub = self._constraints(lay, contacts)

        U_bar = self._linearisation_point(lay)
        for _ in range(self.nonlinear.iterations):
            U_step = np.zeros((N, rollout.structure.nu_step))
            U_step.reshape(-1)[cond.step_index] = U_bar
            Z, A, B, Y, C = rollout(z0, U_step, cond.flags, feet, I_body.T, I_body_inv.T, consts, R_refs)
            if not np.isfinite(Y).all():
                self.failures += 1
                return self._no_plan(n_feet, t0, False, "the model's rollout is not finite")
            J, S = self._condense(A, B, C, cond, lay.nu)
            QJ = J * self.q_out[:, None]
            H = J.T @ QJ
            g = QJ.T @ (Y.reshape(-1) - J @ U_bar - y_ref)
            H[lay.diagonal] += lay.rdiag
            g -= lay.rdiag * lay.f_nominal
            U, status = self._run_qp(H, g, G, h, lb, ub, U_bar)
            if U is None:
                return self._no_plan(n_feet, t0, False, status)
            U_lin, U_bar = U_bar, U

        # the plan per (step, foot), as the convex MPC stores it (forces, then a sole's moment)
        full = np.zeros((N, n_feet, 6))
        full[lay.block_step[:, None], lay.block_foot[:, None], lay.block_entry] = U[lay.block_cols]
        self._warm = (full, schedule.copy())
        plan, moment_plan = np.ascontiguousarray(full[:, :, :3]), np.ascontiguousarray(full[:, :, 3:])
        return self._planned(plan, moment_plan, self._predicted(Z, S, U - U_lin), t0, status)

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
        """Per contact pattern: where each QP variable sits in the rollout's per-step inputs, and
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

    @staticmethod
    def _condense(A, B, C, cond: "_Condensing", nu: int):
        """dy/dU (12 N, nu) and dz/dU per step (N, 18, nu), by S_{k+1} = A_k S_k + B_k."""
        N = A.shape[0]
        S_all = np.zeros((N, A.shape[1], nu))
        S = np.zeros((A.shape[1], nu))
        for k, (qcols, bcols, end) in enumerate(cond.steps):
            if end:
                S[:, :end] = A[k] @ S[:, :end]
            if len(qcols):
                S[:, qcols] = B[k][:, bcols]
            S_all[k] = S
        J = np.matmul(C, S_all).reshape(-1, nu)
        return J, S_all

    @staticmethod
    def _predicted(Z, S, dU) -> np.ndarray:
        """The plan's predicted states (N, 13) in the convex MPC's layout, the rollout moved by
        its sensitivities to the QP's step."""
        from stridelab.models import rotmat_to_rpy
        z = Z + S @ dU
        N = z.shape[0]
        R = z[:, 6:15].reshape(N, 3, 3).transpose(0, 2, 1)       # column-major per step
        out = np.empty((N, 13))
        out[:, 0:3] = rotmat_to_rpy(R)
        out[:, 3:6] = z[:, 0:3]
        out[:, 6:9] = np.einsum("kij,kj->ki", R, z[:, 15:18])
        out[:, 9:12] = z[:, 3:6]
        out[:, 12] = -GRAVITY
        return out


@dataclass
class _Condensing:
    layout: object
    step_index: np.ndarray     # each QP variable's index in the rollout's (N, nu_step) inputs
    steps: list                # per step: (QP columns it adds, their rollout input columns, end)
    flags: np.ndarray          # (N, n_feet) planned contact as 0/1


def make_mpc(kind: str, mass: float, config: MPCConfig, nonlinear: NonlinearMPCConfig | None = None) -> ConvexMPC:
    """The controller's MPC by name: "convex" (ConvexMPC) or "nonlinear" (NonlinearMPC)."""
    if kind == "convex":
        return ConvexMPC(mass, config)
    if kind == "nonlinear":
        return NonlinearMPC(mass, config, nonlinear or NonlinearMPCConfig())
    raise UserError(f"unknown MPC {kind!r}; choose one of {', '.join(MPC_KINDS)}")
