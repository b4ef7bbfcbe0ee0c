"""The MPC in a process of its own, for loops on a real clock (the deploy runner).

A 500 Hz loop has 2 ms per tick. A T1 tick takes ~1.2 ms, plus ~2 ms on the ticks that solve the
MPC, so inline every solve made the runner miss a LowState. A thread does not help: numpy's small
operations and DAQP hold the GIL (measured: a thread solving QPs beside a Python loop took the
sum of both times), so a solve in a thread only slows the ticks it overlaps. A process runs on
another core: the controller sends the problem (ConvexMPC.solve's arguments, a few kB) and takes
the plan on the first tick after it is back (ReferenceController, `ReferenceConfig.mpc_worker`).

    worker = MPCWorker(mpc, n_feet)  # a copy of `mpc` solves in the child; returns once it is up
    worker.submit(problem, limits)   # ConvexMPC.solve(*problem) with these ContactLimits
    reply = worker.poll()            # None while solving, else ("ok", MPCSolution) or ("error", text)
    worker.close()

The child is a fresh interpreter (`python -m stridelab.mpc.worker`, talking over two pipes): a
fork would copy the runner's DDS threads in whatever state they are, and multiprocessing's "spawn"
re-runs the user's main script in the child. If the child dies, `poll` and `submit` raise
WorkerGone and the controller solves inline.
"""
from __future__ import annotations

import copy
import dataclasses
import os
import subprocess
import sys
from multiprocessing.connection import Connection

import numpy as np

from stridelab.models.contact import ContactLimits

from .convex_mpc import Contact, ConvexMPC, MPCSolution


class WorkerGone(RuntimeError):
    """The worker process has stopped (crashed or killed)."""


class _Wire:
    """Problems and plans as flat float64 buffers of a fixed layout (horizon N, nf feet): pickling
    the same arrays and dataclasses took 0.25 ms a problem on a T1, a tenth of a tick."""

    _LIMITS = [f.name for f in dataclasses.fields(ContactLimits)]

    def __init__(self, horizon: int, n_feet: int):
        self.N, self.nf = horizon, n_feet

    def problem(self, problem: tuple, limits: ContactLimits) -> bytes:
        x0, x_ref, contacts, schedule, com, inertia = problem
        parts = [x0, x_ref.ravel(), np.array([c.position for c in contacts]).ravel(),
                 [c.yaw for c in contacts], [float(c.flat) for c in contacts], schedule.ravel(), com,
                 inertia.ravel(), [getattr(limits, k) for k in self._LIMITS]]
        return b"P" + np.concatenate([np.asarray(a, dtype=float).ravel() for a in parts]).tobytes()

    def read_problem(self, data: bytes) -> tuple[tuple, ContactLimits]:
        N, nf = self.N, self.nf
        v = np.frombuffer(data, dtype=float, offset=1)
        sizes = (13, N * 13, nf * 3, nf, nf, N * nf, 3, 9, len(self._LIMITS))
        x0, x_ref, pos, yaw, flat, sched, com, inertia, lim = np.split(v.copy(), np.cumsum(sizes)[:-1])
        pos = pos.reshape(nf, 3)
        contacts = [Contact(pos[i], flat=bool(flat[i]), yaw=float(yaw[i])) for i in range(nf)]
        limits = ContactLimits(**dict(zip(self._LIMITS, lim.tolist())))
        return (x0, x_ref.reshape(N, 13), contacts, sched.reshape(N, nf) > 0.5, com, inertia.reshape(3, 3)), limits

    def solution(self, sol: MPCSolution) -> bytes:
        N, nf = self.N, self.nf
        planned = sol.force_plan is not None
        head = np.array([float(sol.ok), sol.solve_ms, float(planned)])
        fp = sol.force_plan if planned else np.zeros((N, nf, 3))
        mp = sol.moment_plan if planned else np.zeros((N, nf, 3))
        block = np.concatenate([head, sol.forces.ravel(), sol.moments.ravel(), sol.predicted.ravel(), fp.ravel(), mp.ravel()])
        return b"S" + block.tobytes() + sol.status.encode()

    def read_solution(self, data: bytes) -> MPCSolution:
        N, nf = self.N, self.nf
        sizes = (3, nf * 3, nf * 3, N * 13, N * nf * 3, N * nf * 3)
        n = sum(sizes)
        v = np.frombuffer(data, dtype=float, count=n, offset=1).copy()
        head, f, m, pred, fp, mp = np.split(v, np.cumsum(sizes)[:-1])
        sol = MPCSolution(f.reshape(nf, 3), m.reshape(nf, 3), pred.reshape(N, 13), float(head[1]), bool(head[0]),
                          data[1 + 8 * n:].decode())
        if head[2]:
            sol.force_plan, sol.moment_plan = fp.reshape(N, nf, 3), mp.reshape(N, nf, 3)
        return sol


def _serve(inbox: Connection, outbox: Connection) -> None:
    try:
        mpc, wire = inbox.recv()           # the parent's ConvexMPC (without its history), the layout
    except EOFError:
        return
    outbox.send_bytes(b"ready")
    while True:
        try:
            msg = inbox.recv_bytes()
        except EOFError:                   # the parent has gone
            return
        if msg == b"Q":
            return
        if msg == b"R":
            mpc.reset()
            continue
        problem, limits = wire.read_problem(msg)
        mpc.config.contact = limits
        try:
            outbox.send_bytes(wire.solution(mpc.solve(*problem)))
        except Exception as exc:  # the parent counts it as a failed solve
            outbox.send_bytes(b"E" + repr(exc).encode())


class MPCWorker:
    def __init__(self, mpc: ConvexMPC, n_feet: int, start_timeout_s: float = 60.0):
        self._wire = _Wire(mpc.config.horizon, n_feet)
        proto = copy.copy(mpc)                  # its settings, none of its history
        proto._layouts, proto._warm, proto.solve_times, proto.failures = {}, None, [], 0
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        # the child imports what the parent can (a ConvexMPC subclass of the user's, say)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        self._proc = subprocess.Popen([sys.executable, "-m", "stridelab.mpc.worker", str(to_child_r), str(from_child_w)],
                                      pass_fds=(to_child_r, from_child_w), stdin=subprocess.DEVNULL, env=env)
        os.close(to_child_r)
        os.close(from_child_w)
        self._send = Connection(to_child_w, readable=False)
        self._recv = Connection(from_child_r, writable=False)
        self.busy = False
        try:
            self._send.send((proto, self._wire))
            ready = self._recv.poll(start_timeout_s) and self._recv.recv_bytes() == b"ready"
        except (OSError, EOFError):
            ready = False
        if not ready:
            self.close()
            raise WorkerGone(f"the MPC worker did not start within {start_timeout_s} s")

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def submit(self, problem: tuple, limits) -> None:
        if self.busy:
            raise RuntimeError("MPCWorker.submit while a solve is in flight")
        try:
            self._send.send_bytes(self._wire.problem(problem, limits))
        except (OSError, EOFError) as exc:
            raise WorkerGone(f"the MPC worker has stopped ({exc!r})") from None
        self.busy = True

    def poll(self, timeout: float = 0.0):
        """The reply of the solve in flight, or None while it is still solving."""
        if not self.busy:
            return None
        try:
            if not self._recv.poll(timeout):
                if self._proc.poll() is not None:
                    raise EOFError(f"exit code {self._proc.returncode}")
                return None
            reply = self._recv.recv_bytes()
        except (OSError, EOFError) as exc:
            self.busy = False
            raise WorkerGone(f"the MPC worker has stopped ({exc!r})") from None
        self.busy = False
        if reply[:1] == b"E":
            return "error", reply[1:].decode()
        return "ok", self._wire.read_solution(reply)

    def reset(self) -> None:
        """Wait for a solve in flight (its plan belongs to the old run) and forget the warm start."""
        if self.busy:
            self.poll(timeout=5.0)
            self.busy = False
        try:
            self._send.send_bytes(b"R")
        except (OSError, EOFError) as exc:
            raise WorkerGone(f"the MPC worker has stopped ({exc!r})") from None

    def close(self) -> None:
        try:
            self._send.send_bytes(b"Q")
        except (OSError, EOFError):
            pass
        try:
            self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=2.0)
        self._send.close()
        self._recv.close()


if __name__ == "__main__":
    _serve(Connection(int(sys.argv[1]), writable=False), Connection(int(sys.argv[2]), readable=False))
