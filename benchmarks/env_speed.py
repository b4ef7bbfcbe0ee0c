"""Policy steps per second of every robot's environments, and where one step's time goes.

    python benchmarks/env_speed.py [--seconds 15] [--workers 2]

Throughput (the `<robot>_<mode>` keys): rl/vector.py's BatchedVectorEnv with `--workers` worker
processes, each stepping `--envs-per-worker` envs together (envs/vector_env.py), for `--seconds`
of wall time after a warm-up;
residual envs get a zero action (the reference walking), direct envs uniform random actions (they
fall and auto-reset, as in early training). For comparison, "async_one_env_per_worker" holds
gymnasium's AsyncVectorEnv with one env per worker process (what this benchmark measured first).
Direct envs step their physics at the 2 ms control period (envs/locomotion_env.py), residual envs
at the MJCF's step (LittleDog's 1 ms, every other robot's 2 ms). "littledog_direct_physics_1ms":
the LittleDog direct env at the MJCF's 1 ms instead (config physics_dt=0.001), what `littledog_direct`
measured before the direct default became the control period; every other key runs the default.
"littledog_direct_by_envs_per_worker": the LittleDog direct env's throughput for 8 to 128 envs a
worker (a step's fixed costs, the pipe, the info merge and the wait for the slower worker, are
shared by more envs). "side_by_side_littledog_residual": one LittleDog residual env per process,
a process alone on one core and then two at once on the two cores (each one's steps per second,
and their sum over the one alone): the limit two workers meet on a machine whose two cores slow
each other down.
The target keys (`TARGETS`) are measured three times, at the start and twice at the end of the run,
and hold the median ("target_runs": all three; a target row says whether every run passes;
"target_runs_python_loop_10M_s": machine.py's fixed Python loop timed just before each run, the
machine's speed then: its hours differ by up to 1.6x).
Breakdown: one worker's batch of envs in this process, the same actions, the time split into MPC
(whole updates), WBC (whole ticks), physics (Simulator stepping; for a direct position policy the
ServoBatch call that steps the batch and reads its states back) and the rest (Python: env, observations,
rewards, gait, footholds, the controller's glue), and `physics_only_ceiling_steps_per_s`: the
throughput of `--workers` cores doing nothing but that step's physics (what no Python work can
beat). Writes benchmarks/results/env_speed.json: the
`<robot>_<mode>` keys hold steps per second; "breakdown" and "machine" the rest.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, python_loop_s, write_results  # noqa: E402

from stridelab.envs import make, make_vector  # noqa: E402
from stridelab.envs.vector_env import LocomotionVectorEnv  # noqa: E402
from stridelab.rl.vector import BatchedVectorEnv  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ROBOTS = {"littledog": ("littledog", None), "jidog4": ("jidog4", None), "jidog8": ("jidog8", None),
          "t1": ("t1", "retracted"), "t1_rested": ("t1", "rested"), "t1_manip": ("t1_manip", None)}
TARGETS = {"littledog_residual": 500, "littledog_direct": 10_000, "littledog_direct_physics_1ms": 10_000}


def actions(rng, n, dim, mode):
    return np.zeros((n, dim), np.float32) if mode == "residual" else rng.uniform(-1, 1, (n, dim)).astype(np.float32)


def throughput(robot, variant, mode, workers, seconds, per_worker: int = 0, **config) -> float:
    if per_worker:
        envs = BatchedVectorEnv([lambda: make(robot, mode, variant=variant, **config)
                                 for _ in range(workers * per_worker)], workers=workers)
    else:
        envs = make_vector(robot, mode, num_envs=workers, vectorization="async", variant=variant)
    try:
        rng = np.random.default_rng(0)
        envs.reset(seed=0)
        dim = envs.single_action_space.shape[0]
        n_envs = envs.num_envs
        for _ in range(5):
            envs.step(actions(rng, n_envs, dim, mode))
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            envs.step(actions(rng, n_envs, dim, mode))
            n += n_envs
        return n / (time.perf_counter() - t0)
    finally:
        envs.close()


def _steps_per_s_on_core(robot, variant, mode, seconds, core, start, out) -> None:
    """One env stepped on one core from `start` (a shared wall-clock time) for `seconds`."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})
    env = make(robot, mode, variant=variant)
    rng = np.random.default_rng(core)
    env.reset(seed=core)
    for _ in range(5):
        env.step(actions(rng, 1, env.act_dim, mode)[0])
    time.sleep(max(0.0, start - time.time()))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(actions(rng, 1, env.act_dim, mode)[0])
        n += 1
        if term or trunc:
            env.reset()
    out.put((core, n / (time.perf_counter() - t0)))


def side_by_side(robot, variant, mode, seconds: float = 6.0) -> dict | None:
    """One env in one process on one core, alone and then with a second one on the other core at
    the same time: how much a second worker can add on this machine."""
    import multiprocessing as mp
    if not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2:
        return None
    cores = sorted(os.sched_getaffinity(0))[:2]
    ctx = mp.get_context("spawn")
    rates = {}
    for label, used in (("alone", cores[:1]), ("together", cores)):
        out = ctx.Queue()
        start = time.time() + 8.0          # after every process has imported and built its env
        procs = [ctx.Process(target=_steps_per_s_on_core, args=(robot, variant, mode, seconds, c, start, out))
                 for c in used]
        for p in procs:
            p.start()
        rates[label] = sorted(out.get() for _ in procs)
        for p in procs:
            p.join()
    alone = rates["alone"][0][1]
    together = [round(r, 1) for _, r in rates["together"]]
    return {"alone_steps_per_s": round(alone, 1), "together_steps_per_s": together,
            "two_process_scaling": round(sum(together) / alone, 2)}


def breakdown(robot, variant, mode, steps, per_worker: int, workers: int = 2, **config) -> dict:
    """One worker's batch (`per_worker` envs stepped together, envs/vector_env.py) in this process
    for `steps` policy steps: where the time goes."""
    envs = LocomotionVectorEnv([lambda: make(robot, mode, variant=variant, **config) for _ in range(per_worker)])
    physics = [0.0]

    def time_it(owner, name):
        inner = getattr(owner, name)

        def timed(*a, **k):
            t = time.perf_counter()
            out = inner(*a, **k)
            physics[0] += time.perf_counter() - t
            return out
        setattr(owner, name, timed)
    if envs.envs[0].fast_physics:
        # a direct position policy's physics: one ServoBatch call for the batch (envs/servo_batch.py),
        # which also reads the states back (the first env's batch steps them all)
        time_it(envs.envs[0].servo_batch, "step")
    else:
        for env in envs.envs:
            for name in ("step", "step_servo"):
                time_it(env.sim, name)
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    refs = [getattr(env.controller, "reference", None) for env in envs.envs]
    mpc0 = [len(getattr(ref, "mpc_times", [])) for ref in refs]
    wbc0 = [len(getattr(ref, "wbc_times", [])) for ref in refs]
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(actions(rng, per_worker, envs.single_action_space.shape[0], mode))
    total = time.perf_counter() - t0
    envs.close()
    mpc = sum(sum(list(getattr(ref, "mpc_times", []))[i:]) for ref, i in zip(refs, mpc0)) / 1000
    wbc = sum(sum(list(getattr(ref, "wbc_times", []))[i:]) for ref, i in zip(refs, wbc0)) / 1000
    # the WBC tick's time includes the dynamics terms; physics excludes both controller parts
    other = max(total - mpc - wbc - physics[0], 0.0)
    share = {k: round(v / total, 3) for k, v in (("mpc", mpc), ("wbc", wbc), ("physics", physics[0]),
                                                  ("python", other))}
    env_steps = steps * per_worker
    # what the workers could reach if each policy step cost its physics alone (one core each)
    ceiling = workers * env_steps / physics[0] if physics[0] > 0 else None
    return {"steps_per_s_one_process": round(env_steps / total, 1), "envs": per_worker, "share": share,
            "physics_ms_per_step": round(physics[0] / env_steps * 1e3, 3),
            "physics_only_ceiling_steps_per_s": None if ceiling is None else round(ceiling, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--envs-per-worker", type=int, default=None,
                    help="envs each worker steps (default: 4 for residual, 64 for direct envs)")
    ap.add_argument("--only", nargs="*", default=None, help="subset of robots: " + " ".join(ROBOTS))
    ap.add_argument("--out", default=str(REPO / "benchmarks/results/env_speed.json"))
    args = ap.parse_args()
    result = {"machine": machine_info(), "workers": args.workers, "seconds_each": args.seconds,
              "load_before": os.getloadavg(), "envs_per_worker": {}, "async_one_env_per_worker": {},
              "breakdown": {}, "targets": [], "target_runs": {}, "target_runs_python_loop_10M_s": {}}
    setups = {}
    loops = {}      # the machine's speed (machine.py's Python loop) just before each target run

    def measure(name, robot, variant, mode, with_async=True, **config) -> None:
        per = args.envs_per_worker or (4 if mode == "residual" else 64)
        setups[name] = (robot, variant, mode, per, config)
        if name in TARGETS:
            loops[name] = [python_loop_s()]
        result[name] = round(throughput(robot, variant, mode, args.workers, args.seconds, per_worker=per,
                                        **config), 1)
        result["envs_per_worker"][name] = per
        if with_async:
            result["async_one_env_per_worker"][name] = round(throughput(robot, variant, mode, args.workers,
                                                                         args.seconds / 3), 1)
        steps = (50 if mode == "residual" else 100) // (5 if robot.startswith("t1") else 1)
        result["breakdown"][name] = breakdown(robot, variant, mode, steps, per, workers=args.workers, **config)
        print(name, result[name], "async:", result["async_one_env_per_worker"].get(name),
              result["breakdown"][name], flush=True)

    for key, (robot, variant) in ROBOTS.items():
        if args.only and key not in args.only:
            continue
        for mode in ("residual", "direct"):
            measure(f"{key}_{mode}", robot, variant, mode)
    if not args.only or "littledog" in args.only:
        # the direct env at the MJCF's 1 ms (the default is the 2 ms control period): twice the
        # physics a policy step, and two cores doing only that physics stay below 10 000
        measure("littledog_direct_physics_1ms", "littledog", None, "direct", with_async=False, physics_dt=0.001)
        # how the direct env's throughput depends on the envs a worker steps together: each
        # step's fixed costs (the pipe, the info merge, the wait for the slower worker) are
        # shared by more envs
        result["littledog_direct_by_envs_per_worker"] = {
            per: round(throughput("littledog", None, "direct", args.workers, args.seconds / 2, per_worker=per), 1)
            for per in (8, 16, 32, 64, 128)}
        print("by envs per worker:", result["littledog_direct_by_envs_per_worker"], flush=True)
        # why two workers give less than twice one: the two cores slow each other down
        result["side_by_side_littledog_residual"] = side_by_side("littledog", None, "residual")
        print("side by side:", result["side_by_side_littledog_residual"], flush=True)
    # The target keys twice more, at the end of the run, taking turns: this machine's speed moves
    # within minutes (a run's physics-only ceiling has dropped by 40% from one key to the next),
    # so a target key holds the median of its three runs, and "target_runs" all three
    measured = [name for name in TARGETS if name in setups]
    runs = {name: [result[name]] for name in measured}
    for _ in range(2):
        for name in measured:
            robot, variant, mode, per, config = setups[name]
            loops[name].append(python_loop_s())
            runs[name].append(round(throughput(robot, variant, mode, args.workers, args.seconds, per_worker=per,
                                               **config), 1))
    for name in measured:
        result["target_runs"][name] = runs[name]
        result["target_runs_python_loop_10M_s"][name] = loops[name]
        result[name] = float(np.median(runs[name]))
        print(name, "runs:", runs[name], flush=True)
    for name, target in TARGETS.items():
        if name in result:
            result["targets"].append({"target": f"{name} >= {target} policy steps/s with {args.workers} workers "
                                                f"({result['envs_per_worker'][name]} envs each), median of 3 runs",
                                      "measured": result[name], "runs": runs[name], "pass": result[name] >= target,
                                      "every_run_passes": min(runs[name]) >= target,
                                      "physics_only_ceiling": result["breakdown"][name]["physics_only_ceiling_steps_per_s"]})
    result["load_after"] = os.getloadavg()
    write_results(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
