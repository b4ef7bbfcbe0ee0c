"""The single rigid body of the nonlinear MPC, in CasADi: its exact rotation dynamics over the
horizon, linearised where the SQP needs it, compiled to C once and cached.

State z (18): p (3, CoM, world), v (3, world), R (9, body to world, column-major), w (3, body):

    p' = v                         v' = sum_i c_i f_i / m + [0, 0, -g]
    R' = R [w]x                    w' = I_b^-1 (R^T sum_i c_i ((foot_i - p) x f_i + m_i) - w x I_b w)

with c_i the planned contact of foot i at the step (0 or 1), f_i its force and m_i its moment
(flat feet only), both in world axes and held over the step; I_b is the inertia in body axes, so
the world inertia turns with the body and the gyroscopic term is kept. Nothing is linearised in
the model: the lever arms follow the CoM, and the attitude is a rotation matrix, free of the yaw
linearisation and of Euler angles' singularities. One MPC step (dt) is integrated by classic
Runge-Kutta 4 in `substeps` equal parts.

The horizon function takes a guess of the states z_0..z_N (z_0 the measured state) and the
inputs u_0..u_{N-1}, and gives per step k, as multiple shooting does: F_k = z_{k+1} integrated
from the guess z_k, its Jacobians A_k = dF/dz_k and B_k = dF/du_k, and the cost's outputs
y = [e_R, p, R w, v] at the guess z_{k+1} with their Jacobian C = dy/dz, where
e_R = vee(R_ref^T R - R^T R_ref) / 2 is the attitude error in the reference's axes (roll, pitch
and yaw errors for small errors). Linearising each step at its own guess, rather than along one
integration from z_0 (single shooting), keeps an unstable body (a bound pitching over its front
feet) from tumbling the linearisation point within the horizon. One call gives the horizon.

Compiled: CasADi writes the function as C, the machine's C compiler builds it into a cache (the
compiled cores' cache, models/compiled.py: STRIDELAB_NATIVE=0, STRIDELAB_NATIVE_BUILD and
STRIDELAB_NATIVE_CACHE apply), keyed by the model's structure, this file, CasADi's version, the
compiler and the CPU; the pure-CasADi function (CasADi's virtual machine, 3-6x slower) runs
until then or where no compiler is found.
"""
from __future__ import annotations

import hashlib
import logging
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stridelab.models.compiled import build_mode, cache_root, enabled

log = logging.getLogger(__name__)

NZ, NY = 18, 12
C_FLAGS = ["-O2", "-march=native", "-shared", "-fPIC", "-w"]
BUILD_GRACE_S = 300.0      # a source this young without its library: another process compiles it
_announced = False


@dataclass(frozen=True)
class Structure:
    """What fixes the horizon function's code: the horizon, which feet are flat (they carry a moment),
    and the Runge-Kutta substeps per step."""

    horizon: int
    flat: tuple
    substeps: int

    @property
    def input_sizes(self) -> list[int]:
        return [6 if f else 3 for f in self.flat]

    @property
    def nu_step(self) -> int:
        return sum(self.input_sizes)

    @property
    def name(self) -> str:
        feet = "".join("f" if f else "p" for f in self.flat)
        # "_k": the feet's positions are per step (a name of its own, so a cached library built
        # for one position per foot is never loaded for this signature)
        return f"srb_horizon_n{self.horizon}_{feet}_s{self.substeps}_k"

    def output_size(self) -> int:
        N, nu = self.horizon, self.nu_step
        return N * (NZ + NZ * NZ + NZ * nu + NY + NY * NZ)


def require_casadi():
    """The casadi module, or a UserError saying how to install it."""
    try:
        import casadi
    except ImportError:
        from stridelab.models import UserError
        raise UserError("the nonlinear MPC needs CasADi, which is not installed; "
                        "install it with `pip install casadi` (or `pip install -e .`)") from None
    return casadi


def build_horizon(s: Structure):
    """The horizon as a CasADi Function:

        (Z_guess (18, N + 1), U (nu_step, N), c (n_feet, N), feet (3, n_feet N), I_b (3, 3),
         I_b^-1 (3, 3), [m, dt, g], R_ref (3, 3 N))  ->  one vector [F, A, B, Y, C], each block
         per step k column-major: F (18, N), A (18, 18 N), B (18, nu_step N), Y (12, N), C (12, 18 N).
    Step k's feet are columns k n_feet .. (k + 1) n_feet - 1 of `feet`: a foot that lands again
    within the horizon pushes from its new place."""
    ca = require_casadi()
    n_feet = len(s.flat)
    sizes = s.input_sizes
    offsets = np.r_[0, np.cumsum(sizes)].astype(int)
    SX = ca.SX

    z = SX.sym("z", NZ)
    u = SX.sym("u", s.nu_step)
    c = SX.sym("c", n_feet)
    feet = SX.sym("feet", 3, n_feet)
    Ib = SX.sym("Ib", 3, 3)
    Ib_inv = SX.sym("Ib_inv", 3, 3)
    consts = SX.sym("consts", 3)            # mass, dt, gravity
    mass, dt, g = consts[0], consts[1], consts[2]

    def hat(w):
        return ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))

    def derivative(x):
        p, v, R, w = x[0:3], x[3:6], ca.reshape(x[6:15], 3, 3), x[15:18]
        force = SX.zeros(3)
        torque = SX.zeros(3)
        for i in range(n_feet):
            o = int(offsets[i])
            f = c[i] * u[o:o + 3]
            force += f
            torque += ca.cross(feet[:, i] - p, f)
            if s.flat[i]:
                torque += c[i] * u[o + 3:o + 6]
        dv = force / mass - ca.vertcat(0, 0, g)
        dR = R @ hat(w)
        dw = Ib_inv @ (R.T @ torque - ca.cross(w, Ib @ w))
        return ca.vertcat(v, dv, ca.reshape(dR, 9, 1), dw)

    x = z
    h = dt / s.substeps
    for _ in range(s.substeps):
        k1 = derivative(x)
        k2 = derivative(x + h / 2 * k1)
        k3 = derivative(x + h / 2 * k2)
        k4 = derivative(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    step = ca.Function("srb_step", [z, u, c, feet, Ib, Ib_inv, consts],
                       [x, ca.densify(ca.jacobian(x, z)), ca.densify(ca.jacobian(x, u))])
    # the cost's outputs at a state, and their Jacobian
    R_ref = SX.sym("R_ref", 3, 3)
    Rs = ca.reshape(z[6:15], 3, 3)
    E = R_ref.T @ Rs
    e = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    y = ca.vertcat(e, z[0:3], Rs @ z[15:18], z[3:6])
    outputs = ca.Function("srb_outputs", [z, R_ref], [y, ca.densify(ca.jacobian(y, z))])

    MX = ca.MX
    N = s.horizon
    Zg = MX.sym("Z_guess", NZ, N + 1)
    U = MX.sym("U", s.nu_step, N)
    cs = MX.sym("c", n_feet, N)
    feet_m = MX.sym("feet", 3, n_feet * N)
    Ib_m, Ib_inv_m = MX.sym("Ib", 3, 3), MX.sym("Ib_inv", 3, 3)
    consts_m = MX.sym("consts", 3)
    R_refs = MX.sym("R_ref", 3, 3 * N)
    blocks = [[] for _ in range(5)]
    for k in range(N):
        out = step(Zg[:, k], U[:, k], cs[:, k], feet_m[:, k * n_feet:(k + 1) * n_feet], Ib_m, Ib_inv_m, consts_m)
        out = (*out, *outputs(Zg[:, k + 1], R_refs[:, 3 * k:3 * k + 3]))
        for b, o in zip(blocks, out):
            b.append(ca.vec(o))
    flat_out = ca.vertcat(*[ca.vertcat(*b) for b in blocks])
    return ca.Function(s.name, [Zg, U, cs, feet_m, Ib_m, Ib_inv_m, consts_m, R_refs], [flat_out])


def _cpu() -> str:
    try:
        return next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor()


def _compiler() -> list[str]:
    return shlex.split(os.environ.get("CC", "cc"))


def library_path(s: Structure) -> Path:
    """Where this structure's compiled horizon function is cached."""
    import casadi
    key = hashlib.sha256("\n".join([Path(__file__).read_text(), s.name, casadi.__version__, *_compiler(),
                                    *C_FLAGS, _cpu()]).encode()).hexdigest()[:16]
    return cache_root() / f"{s.name}-{key}.so"


def _compile(source: Path, target: Path, background: bool) -> str:
    """Compile `source` into `target` through a temporary file (a killed build leaves nothing
    half-written); '' when done or started, else why not."""
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so.tmp")
    os.close(fd)
    cmd = [*_compiler(), *C_FLAGS, str(source), "-o", tmp, "-lm"]
    if background:
        script = f"{shlex.join(cmd)} && mv -f {shlex.quote(tmp)} {shlex.quote(str(target))}; rm -f {shlex.quote(tmp)}"
        try:
            subprocess.Popen(["nice", "-n", "10", "sh", "-c", script], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError as exc:
            os.unlink(tmp)
            return str(exc)
        return ""
    try:
        done = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        os.unlink(tmp)
        return f"no C compiler ({exc})"
    if done.returncode != 0:
        os.unlink(tmp)
        return f"the C compiler failed: {done.stderr.strip()[-300:]}"
    os.replace(tmp, target)
    return ""


class HorizonModel:
    """The horizon function for one structure: compiled where it is built (`compiled` True),
    else CasADi's own evaluation. Call it with numpy arrays; it returns (F, A, B, Y, C) as
    arrays of shape (N, 18), (N, 18, 18), (N, 18, nu_step), (N, 12), (N, 12, 18)."""

    def __init__(self, s: Structure, backend: str = "auto"):
        if backend not in ("auto", "compiled", "casadi"):
            raise ValueError(f"unknown nonlinear MPC backend {backend!r}; use 'auto', 'compiled' or 'casadi'")
        ca = require_casadi()
        self.structure = s
        self.compiled = False
        self.why_not = ""
        self.function = None
        if backend != "casadi":
            self.function, self.why_not = self._load_compiled(ca, s)
            self.compiled = self.function is not None
            if backend == "compiled" and not self.compiled:
                raise RuntimeError(f"the compiled nonlinear MPC model is not available: {self.why_not}")
        if self.function is None:
            self.function = build_horizon(s)
        N, nu = s.horizon, s.nu_step
        sizes = [N * NZ, N * NZ * NZ, N * NZ * nu, N * NY, N * NY * NZ]
        self._splits = np.cumsum(sizes)[:-1]
        self._shapes = [(N, NZ), (N, NZ, NZ), (N, nu, NZ), (N, NY), (N, NZ, NY)]

    @staticmethod
    def _load_compiled(ca, s: Structure):
        global _announced
        if not enabled():
            return None, "disabled by STRIDELAB_NATIVE=0"
        try:
            target = library_path(s)
            source = target.with_suffix(".c")
            if not target.exists() and build_mode() == "background" and source.exists() \
                    and time.time() - source.stat().st_mtime < BUILD_GRACE_S:
                return None, "it is being compiled in the background"      # by another process
            if not target.exists():
                function = build_horizon(s)
                cg = ca.CodeGenerator(f"{s.name}.c", {"with_header": False})
                cg.add(function)
                with tempfile.TemporaryDirectory(dir=target.parent) as tmp:   # whole, or not at all
                    cg.generate(tmp + os.sep)
                    os.replace(Path(tmp) / f"{s.name}.c", source)
                background = build_mode() == "background"
                why = _compile(source, target, background)
                if why:
                    return None, why
                if background:
                    if not _announced:
                        _announced = True
                        print(f"stridelab: compiling the nonlinear MPC's model in the background ({target.name}); "
                              f"this run uses the pure-CasADi model (the same numbers, more slowly)",
                              file=sys.stderr, flush=True)
                    return None, "it is being compiled in the background"
            return _CompiledHorizon(target, s), ""
        except (OSError, RuntimeError) as exc:
            log.warning("stridelab: the compiled nonlinear MPC model is not available (%s); using CasADi's own", exc)
            return None, str(exc)

    def __call__(self, Z_guess, U, c, feet, Ib, Ib_inv, consts, R_refs):
        """The horizon at a guess; each argument in CasADi's column-major layout, as a C-ordered
        array (Z_guess: (N + 1, 18), U: (N, nu_step), c: (N, n_feet), feet: (N, n_feet, 3), Ib and
        Ib_inv transposed, R_refs: (N, 3, 3) of the references' transposes)."""
        args = (Z_guess, U, c, feet, Ib, Ib_inv, consts, R_refs)
        if self.compiled:
            flat = self.function(args)
        else:
            s = self.structure
            N, n_feet = s.horizon, len(s.flat)
            flat = np.asarray(self.function(Z_guess.reshape(N + 1, NZ).T, U.reshape(N, -1).T, c.reshape(N, n_feet).T,
                                            feet.reshape(N * n_feet, 3).T, Ib.reshape(3, 3).T,
                                            Ib_inv.reshape(3, 3).T, consts,
                                            R_refs.reshape(N, 3, 3).transpose(2, 0, 1).reshape(3, 3 * N))).reshape(-1)
        # each block is stored column-major per step: transposing the trailing axes gives (rows, cols)
        Z, A, B, Y, C = (part.reshape(shape) for part, shape in zip(np.split(flat, self._splits), self._shapes))
        return Z, A.transpose(0, 2, 1), B.transpose(0, 2, 1), Y, C.transpose(0, 2, 1)


class _CompiledHorizon:
    """The compiled horizon function called through its C interface (CasADi's calling convention:
    argument and result pointer arrays and work buffers), on numpy buffers: a call costs the
    model's arithmetic and a few microseconds, where CasADi's own wrapper converts every
    argument and the result through its matrix type (0.4 ms for the result alone)."""

    def __init__(self, path: Path, s: Structure):
        import ctypes
        lib = ctypes.CDLL(str(path))
        if lib[f"{s.name}_casadi_int_size"]() != 8 or lib[f"{s.name}_casadi_real_size"]() != 8:
            raise RuntimeError(f"{path.name}: unexpected casadi_int or casadi_real size")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        lib[f"{s.name}_work"](*(ctypes.byref(x) for x in sizes))
        n_arg, n_res, n_iw, n_w = (int(x.value) for x in sizes)
        self._fn = lib[s.name]
        self._fn.restype = ctypes.c_int
        self._arg = (ctypes.c_void_p * max(n_arg, 8))()
        self._res = (ctypes.c_void_p * max(n_res, 1))()
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        self._out = np.zeros(s.output_size())
        self._res[0] = self._out.ctypes.data
        self._keep = lib
        self._call_args = (self._arg, self._res, ctypes.c_void_p(self._iw.ctypes.data),
                           ctypes.c_void_p(self._w.ctypes.data), ctypes.c_int(0))

    def __call__(self, args) -> np.ndarray:
        held = [np.ascontiguousarray(a, dtype=float) for a in args]     # alive through the call
        for i, a in enumerate(held):
            self._arg[i] = a.ctypes.data
        if self._fn(*self._call_args) != 0:
            raise RuntimeError("the compiled horizon function failed")
        return self._out.copy()
