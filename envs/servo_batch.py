"""Servo-held physics steps for a batch of Simulators of one robot, and what they leave, as rows.

    batch = ServoBatch(envs[0].sim)
    rows = batch.step([env.sim for env in envs], q_des, kp, kd, n)   # K x nu each; n physics steps
    rows.qpos[k], rows.contact[k], ...        # env k's state after them

What `Simulator.step_servo(q_des[k], kp[k], kd[k], n, check_every=n)` does for each env (a
direct position policy's step: envs/locomotion_env.py's advance_servo), and then the reads the env
makes of each: Simulator.state's fields, the feet's sites and the bad ground contacts. The native
core (servo_core.cpp, built on first use like the controllers' cores: models/compiled.py) runs all
K envs in one call; the Python below does it env by env and stays the reference: the same bits
(tests/test_servo_batch.py). On the LittleDog direct env the per-env Python around MuJoCo's steps
was about a third of a policy step's time.

Where the core cannot run (not built, STRIDELAB_NATIVE=0, `backend="python"`, or a step in which
an env has a timed impulse running, which ends on its own physics step) the step goes through
the Python path, with the same results.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stridelab.models.compiled import CompiledCore

from .simulator import Simulator

SOURCE = Path(__file__).with_name("servo_core.cpp")

_CORE = CompiledCore("_servo_core", "stridelab.envs", SOURCE, [], what="the native servo-batch core",
                     fallback="which costs the direct envs' policy step ~20% more", needs_mujoco=True)

# the core's loader, as this module's API: load() -> module or None, why_unavailable(), reset()
load, why_unavailable, reset = _CORE.load, _CORE.why_unavailable, _CORE.reset

BACKENDS = ("auto", "native", "python")


@dataclass
class ServoRows:
    """The envs after a batch step, one row each: MjData's qpos, qvel, sensordata and
    actuator_force (the torques applied in the last physics step), the feet's site positions
    (K x feet x 3), foot contact and normal force (Simulator.foot_contacts), the count of bad
    ground contacts (Simulator.bad_contact_count) and the simulation time."""

    qpos: np.ndarray
    qvel: np.ndarray
    sensordata: np.ndarray
    tau: np.ndarray
    feet: np.ndarray
    contact: np.ndarray
    force: np.ndarray
    bad: np.ndarray
    time: np.ndarray

    @classmethod
    def empty(cls, k: int, sim: Simulator) -> "ServoRows":
        m, nf = sim.model, len(sim.robot.foot_site_ids)
        return cls(qpos=np.empty((k, m.nq)), qvel=np.empty((k, m.nv)), sensordata=np.empty((k, m.nsensordata)),
                   tau=np.empty((k, m.nu)), feet=np.empty((k, nf, 3)), contact=np.empty((k, nf), dtype=bool),
                   force=np.empty((k, nf)), bad=np.empty(k, dtype=np.int64), time=np.empty(k))


class ServoBatch:
    """Steps Simulators of one robot and terrain (`like`'s: their geoms, feet and ground contacts
    are read with its tables), without a command delay, together."""

    def __init__(self, like: Simulator, backend: str = "auto"):
        if backend not in BACKENDS:
            raise ValueError(f"unknown servo batch backend {backend!r}; use one of {', '.join(BACKENDS)}")
        self.layout = like.layout_key
        self._core = None
        if backend != "python":
            module = load()
            if module is None and backend == "native":
                raise RuntimeError(f"the native servo-batch core is not available: {why_unavailable()}")
            if module is not None:
                self._core = module.ServoBatch([int(i) for i in like.robot.foot_site_ids],
                                               [int(i) for i in like._foot_of_geom],
                                               like._is_ground.astype(np.uint8).tolist(),
                                               np.asarray(like._bad_pair, dtype=np.uint8).ravel().tolist(),
                                               bool(like._pyramidal))

    @property
    def native(self) -> bool:
        return self._core is not None

    def step(self, sims: list[Simulator], q_des: np.ndarray, kp: np.ndarray, kd: np.ndarray, n: int) -> ServoRows:
        """Each sims[k] holds the PD command (q_des[k], kp[k], kd[k]) for n physics steps, falls
        checked once at the end (Simulator.step_servo with check_every=n); returns the rows."""
        for sim in sims:
            if sim.layout_key != self.layout:
                raise ValueError(f"a ServoBatch for {self.layout} cannot step a Simulator of {sim.layout_key}")
            if sim.delay_steps:
                raise ValueError("step_servo has no command delay; use Simulator.step()")
        rows = ServoRows.empty(len(sims), sims[0])
        if self._core is None or any(sim._impulse_until >= 0 for sim in sims):
            for k, sim in enumerate(sims):
                sim.step_servo(q_des[k], kp[k], kd[k], n, check_every=n)
                self._read(sim, rows, k)
            return rows
        for sim in sims:
            if not sim._servo:
                sim._servo_mode()
        models, datas = np.array([sim.mj_addresses for sim in sims], dtype=np.int64).T
        q_des, kp, kd = (np.ascontiguousarray(a, dtype=float) for a in (q_des, kp, kd))
        self._core.step(models, datas, kp * q_des, kp, kd, int(n), rows.qpos, rows.qvel, rows.sensordata,
                        rows.tau, rows.feet, rows.contact, rows.force, rows.bad, rows.time)
        poses = rows.qpos[:, :7].tolist()
        for k, sim in enumerate(sims):
            sim._servo_gains = None         # the core wrote them: the Python path sets its own again
            sim.last_tau = rows.tau[k]
            sim._update_fall(n, pose=poses[k], bad=int(rows.bad[k]))
        return rows

    @staticmethod
    def _read(sim: Simulator, rows: ServoRows, k: int) -> None:
        d = sim.data
        rows.qpos[k], rows.qvel[k], rows.sensordata[k], rows.tau[k] = d.qpos, d.qvel, d.sensordata, sim.last_tau
        rows.feet[k] = d.site_xpos[sim.robot.foot_site_ids]
        rows.contact[k], rows.force[k] = sim.foot_contacts()
        rows.bad[k], rows.time[k] = sim.bad_contact_count(), d.time
