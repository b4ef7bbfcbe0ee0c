"""The deploy runner and the simulator bridge: modes, safety trips, effort limits, configs, the
bridge's clock, home-pose hold, exit and fall reporting, and the command lines.

In-process tests step the bridge and the runner alternately on simulated time (deterministic);
DDS tests run the bridge as a real process on a random domain over loopback, the runner here.
"""
import json
import random
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from stridelab.control.base import Controller
from stridelab.models import JointCommand, UserError
from stridelab.sdk.bridge import Bridge
from stridelab.sdk.channels import make_channel_factory
from stridelab.sdk.deploy import MODE_CUSTOM, MODE_DAMPING, DeployRunner, load_deploy_config

N_MOTOR = 7


def lockstep(config, seconds, controller=None, before=None, latency=0.0):
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True, latency=latency)
    runner = DeployRunner(config, factory, controller=controller, clock=lambda: bridge.sim.t)
    if before is not None:
        before(runner)
    try:
        bridge.publish_initial()
        while bridge.sim.t < seconds:
            runner.tick()
            bridge.tick()
    finally:
        runner.close()
        bridge.close()
    return bridge, runner


def check_effort(log):
    """Every logged LowCmd within the effort limits at the LowState it was computed from."""
    eff = log["effort"]
    n = len(eff)
    cmds = log["low_cmd"][:, 3:].reshape(-1, n, N_MOTOR)
    states = log["low_state"][:, 12:12 + N_MOTOR * n].reshape(-1, n, N_MOTOR)
    q_des, dq_des, tau, kp, kd = (cmds[:, :, i] for i in (1, 2, 3, 4, 5))
    q, dq = states[:, :, 1], states[:, :, 2]
    assert np.all(np.abs(tau) <= eff + 1e-9)
    assert np.all(kp >= 0) and np.all(kd >= 0)
    pred = tau + kp * (q_des - q) + kd * (dq_des - dq)
    ok = np.isfinite(pred)
    assert np.all(np.abs(pred[ok]) <= eff[None].repeat(len(pred), 0)[ok] + 1e-6)


def stand_config(name="littledog"):
    """A ready config with the `stand` controller (PD hold of the default pose): the mode and fault
    tests need a controller that cannot itself be the reason for a trip."""
    import yaml
    from stridelab.sdk.deploy import CONFIG_DIR
    raw = yaml.safe_load((CONFIG_DIR / f"{name}.yaml").read_text())
    raw["controller"] = {"name": "stand", "control_dt": raw["common"]["dt"]}
    raw.pop("command", None)
    return load_deploy_config(raw)


@pytest.mark.parametrize("name", ["littledog", "t1_retracted"])
def test_prepare_then_stand_in_custom_mode(name):
    config = stand_config(name)
    bridge, runner = lockstep(config, config.prepare_duration_s + 2.0)
    log = runner.log_arrays()
    assert runner.safety_trips == []
    assert runner.mode == MODE_CUSTOM
    assert bridge.sim.fell() is None
    custom = log["mode"] == MODE_CUSTOM
    assert custom.sum() * config.command_dt >= 1.9          # about 2 s standing in custom mode
    q_end = bridge.sim.state().q
    assert np.max(np.abs(q_end - config.default_qpos)) < 0.1  # the ramp reached the default pose
    rpy = log["low_state"][custom][:, 3:5]
    assert np.max(np.abs(rpy)) < 0.3                          # fall status from the IMU, as a robot would
    check_effort(log)


class Greedy(Controller):
    """Asks for far more torque than the motors have."""

    control_dt = 0.002

    def __init__(self, q, n):
        self.q, self.n = q, n

    def act(self, state, command):
        return JointCommand.hold(self.q + 2.0, np.full(self.n, 500.0), np.full(self.n, 5.0), np.full(self.n, 50.0))


def test_commands_are_clipped_to_the_effort_limits(tmp_path):
    config = stand_config()
    greedy = Greedy(config.default_qpos, config.robot.spec.n_joints)
    _, runner = lockstep(config, config.prepare_duration_s + 0.1, controller=greedy)
    assert runner.clip_events.sum() > 0
    path = runner.save_log(tmp_path / "log.npz")
    log = dict(np.load(path))
    assert log["clipped"].any()
    check_effort(log)


def test_effort_clip_with_zero_kp_and_tau_ff_at_the_limit():
    """kp = 0, tau_ff just under the effort limit and damping of the same sign: kd goes to 0 (an
    unsigned ratio left a small kd that pushed the torque past the limit)."""
    config = stand_config()
    runner = DeployRunner(config, make_channel_factory("inprocess"), controller=Greedy(config.default_qpos, 12))
    from stridelab.sdk.messages import low_state_from_robot_state
    from stridelab.envs.simulator import Simulator
    low = low_state_from_robot_state(Simulator(config.robot).reset(), config.robot)
    runner._set_low(low, low.to_array())
    n, eff = runner.n, runner.effort
    dq = np.array([m.dq for m in low.motor_state_serial])
    cmd = JointCommand(low.q(), dq + 1.0, 0.9995 * eff, np.zeros(n), np.full(n, 2.0))
    safe, changed = runner.make_safe(cmd)
    torque = safe.tau_ff + safe.kp * (safe.q_des - low.q()) + safe.kd * (safe.dq_des - dq)
    assert changed and np.all(np.abs(torque) <= eff + 1e-9)
    assert np.allclose(safe.kd, 0.0)
    runner.close()


def base_config():
    import yaml
    from stridelab.sdk.deploy import CONFIG_DIR
    return yaml.safe_load((CONFIG_DIR / "littledog.yaml").read_text())


def test_config_errors_are_clear(tmp_path):
    raw = base_config()
    raw["joints"] = ["FL_hip_roll_x"] + raw["joints"][1:]
    with pytest.raises(UserError, match="FL_hip_roll_x are not joints of littledog"):
        load_deploy_config(raw)
    raw = base_config()
    raw["common"]["stiffness"] = raw["common"]["stiffness"][:-1]
    with pytest.raises(UserError, match=r"common.stiffness has 11 values .*expected 12, given 11"):
        load_deploy_config(raw)
    raw = base_config()
    raw["prepare"]["damping"] = raw["prepare"]["damping"] + [0.1]
    with pytest.raises(UserError, match="prepare.damping has 13 values"):
        load_deploy_config(raw)
    raw = base_config()
    raw["controller"] = {"name": "policy", "policy_path": str(tmp_path / "nope.pt")}
    with pytest.raises(UserError, match="policy file .*nope.pt.* not found"):
        load_deploy_config(raw)
    raw["controller"] = {"name": "policy"}
    with pytest.raises(UserError, match="needs controller.policy_path"):
        load_deploy_config(raw)
    policy = tmp_path / "policy.pt"
    policy.write_bytes(b"not a policy")
    raw["controller"] = {"name": "residual", "policy_path": str(policy)}
    config = load_deploy_config(raw)
    with pytest.raises(UserError, match="is not a policy exported by `stridelab export`"):
        DeployRunner(config, make_channel_factory("inprocess"))
    raw["controller"] = {"name": "reference", "gait": "gallop"}
    with pytest.raises(UserError, match="controller.gait: unknown gait 'gallop'"):
        load_deploy_config(raw)
    raw["controller"] = {"name": "mpc9000"}
    with pytest.raises(UserError, match="controller.name is 'mpc9000'"):
        load_deploy_config(raw)
    with pytest.raises(UserError, match="not found"):
        load_deploy_config(tmp_path / "missing.yaml")


# --------------------------------------------------------------------------------------------
# DDS: the bridge as a real process


def start_bridge(domain, *extra):
    cmd = [sys.executable, "-m", "stridelab.sdk.bridge", "--robot", "littledog", "--transport", "dds",
           "--domain", str(domain), "--seconds", "20", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def stop(proc):
    if proc.poll() is None:
        proc.kill()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass


def dds_runner():
    pytest.importorskip("cyclonedds")
    domain = random.randint(20, 200)
    return domain, DeployRunner(stand_config(), make_channel_factory("dds", domain_id=domain))


def test_dds_killed_bridge_trips_stale_and_commands_stay_in_limits():
    domain, runner = dds_runner()
    proc = start_bridge(domain)
    killed = {}

    def kill():
        killed["t"] = time.monotonic()
        proc.send_signal(signal.SIGKILL)

    timer = threading.Timer(0, kill)
    try:
        runner.wait_for_state(15.0)
        timer = threading.Timer(1.5, kill)
        timer.start()
        summary = runner.run(5.0, stop_after_trip_s=0.2)
    finally:
        timer.cancel()
        stop(proc)
        runner.close()
    trips = summary["safety_trips"]
    assert len(trips) == 1 and "stale" in trips[0]["reason"], trips
    assert trips[0]["state_age_s"] < 0.1
    trip_abs = runner._t0 + trips[0]["time_s"]
    print(f"kill -> trip {1000 * (trip_abs - killed['t']):.1f} ms; last LowState -> trip "
          f"{1000 * trips[0]['state_age_s']:.1f} ms")
    assert trip_abs - killed["t"] < 0.1
    log = runner.log_arrays()
    after = log["t"] >= trips[0]["time_s"]
    assert np.all(log["mode"][after] == MODE_DAMPING)
    assert trips[0]["mode"] == "custom"
    # the bridge applied the runner's LowCmds over DDS: the last state before the kill stands at the default pose
    last = log["low_state"][after][0, 12:].reshape(-1, N_MOTOR)[:, 1]
    assert np.max(np.abs(last - runner.config.default_qpos)) < 0.1
    check_effort(log)


@pytest.mark.parametrize("flag, reason", [("--freeze-after", "stale"), ("--nan-after", "NaN")])
def test_dds_frozen_or_nan_low_state_trips(flag, reason):
    domain, runner = dds_runner()
    proc = start_bridge(domain, flag, "600")   # 1.2 s of good LowStates first
    try:
        runner.wait_for_state(15.0)
        summary = runner.run(5.0, stop_after_trip_s=0.1)
    finally:
        stop(proc)
        runner.close()
    trips = summary["safety_trips"]
    assert len(trips) == 1 and reason in trips[0]["reason"], trips
    print(f"{flag}: last fresh LowState -> trip {1000 * trips[0]['state_age_s']:.1f} ms")
    assert trips[0]["state_age_s"] < 0.1
    check_effort(runner.log_arrays())


@pytest.mark.parametrize("fault, reason", [("stop", "stale"), ("freeze", "stale"), ("nan", "NaN")])
def test_inprocess_threads_trip_like_dds(fault, reason):
    """The same fault checks without DDS: the bridge in its own thread at wall-clock pace."""
    config = stand_config()
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, nan_after=400 if fault == "nan" else None,
                    freeze_after=400 if fault == "freeze" else None)
    runner = DeployRunner(config, factory)
    halt = threading.Event()
    thread = threading.Thread(target=bridge.run, kwargs={"seconds": 10.0, "stop": halt}, daemon=True)
    timer = threading.Timer(0.8, halt.set) if fault == "stop" else None
    try:
        thread.start()
        runner.wait_for_state(5.0)
        if timer:
            timer.start()
        summary = runner.run(3.0, stop_after_trip_s=0.1)
    finally:
        if timer:
            timer.cancel()
        halt.set()
        thread.join(timeout=5)
        runner.close()
        bridge.close()
    trips = summary["safety_trips"]
    assert len(trips) == 1 and reason in trips[0]["reason"], trips
    assert trips[0]["state_age_s"] < 0.1
    assert bridge.commands_applied > 0
    check_effort(runner.log_arrays())


# --------------------------------------------------------------------------------------------
# the reference controller behind the estimator, commands, and bad input at the command line


def test_reference_trot_in_process_on_the_estimate():
    """The in-process transport, lock-step: the LittleDog config trots on what a robot reports; the
    deploy JSON's distance (estimator) agrees with the bridge's ground truth over the same window."""
    config = load_deploy_config("littledog")
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 3.0:
            runner.tick()
            bridge.tick()
        runner.shutdown()
        bridge.tick()
    finally:
        runner.close()
        bridge.close()
    est, truth = runner.summary(), bridge.ground_truth()
    print(f"estimator {est['distance_m']:.3f} m, truth {truth['distance_m']:.3f} m, mean vx {truth['mean_vx']:.3f}")
    assert est["safety_trips"] == [] and not est["fell"] and not truth["fell"]
    assert truth["seconds"] == pytest.approx(3.0, abs=0.01)
    assert truth["mean_vx"] == pytest.approx(0.3, rel=0.15)            # it trots at the config's 0.3 m/s
    assert est["distance_m"] == pytest.approx(truth["distance_m"], rel=0.08)
    for key in ("fell", "distance_m", "mean_vx", "mean_vy", "mean_yaw_rate", "velocity_rmse", "vx_tracking_error",
                "min_stability_margin_m", "mpc_solve_ms_median", "wbc_solve_ms_p99", "qp_failures", "safety_trips"):
        assert key in est, key
    check_effort(runner.log_arrays())


def test_command_schedule_and_keyboard(tmp_path):
    from stridelab.models import Command
    from stridelab.sdk.deploy import KeyboardCommands, load_commands

    config = stand_config()
    spec = config.robot.spec
    path = tmp_path / "cmds.toml"
    path.write_text("[[command]]\nt = 0.5\nvx = 0.1\n\n[[command]]\nt = 0.8\nyaw_rate = 0.2\n")
    schedule = load_commands(path, spec, Command())
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    seen = []
    runner = DeployRunner(config, factory, command=schedule, clock=lambda: bridge.sim.t)
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 1.0:
            runner.tick()
            bridge.tick()
            seen.append((runner.command.vx, runner.command.yaw_rate))
    finally:
        runner.close()
        bridge.close()
    assert seen[0] == (0.0, 0.0) and (0.1, 0.0) in seen and seen[-1] == (0.1, 0.2)
    assert seen.index((0.1, 0.0)) * config.command_dt == pytest.approx(config.prepare_duration_s + 0.5, abs=0.01)

    messages = []
    keys = KeyboardCommands(spec, Command(), stream=iter([]), echo=messages.append)
    assert keys.apply("ww").vx == pytest.approx(0.1)
    assert keys.apply("a q").vy == pytest.approx(0.05) and keys(0.0).yaw_rate == pytest.approx(0.1)
    assert keys.apply("0.2 0 -0.3") == Command(0.2, 0.0, -0.3)
    assert keys.apply("x") == Command()
    before = keys.current
    assert keys.apply("99 0 0") == before and "beyond" in messages[-1]          # refused, kept
    assert keys.apply("z") == before and "unknown key" in messages[-1]


def write_config(tmp_path, change):
    import yaml
    raw = base_config()
    change(raw)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize("change, message", [
    (lambda r: r.__setitem__("joints", ["FL_hip_yaw"] + r["joints"][1:]), "FL_hip_yaw are not joints of littledog"),
    (lambda r: r["common"].__setitem__("damping", [0.1] * 11), "common.damping has 11 values"),
    (lambda r: r.__setitem__("controller", {"name": "policy", "policy_path": "no_such_policy.pt"}),
     "policy file .*no_such_policy.pt.* not found"),
    (lambda r: r.__setitem__("command", {"vx": 9.0}), "vx 9.0 is beyond littledog's limit"),
])
def test_deploy_cli_bad_config_is_one_line_exit_2(tmp_path, capsys, change, message):
    """Refused before any channel opens (nothing can move): one line, exit code 2."""
    import re
    from stridelab.cli import main
    path = write_config(tmp_path, change)
    code = main(["deploy", "--config", str(path), "--transport", "inprocess", "--seconds", "0.1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and re.search(message, err[0]) and err[0].startswith("stridelab deploy: error:"), err


def test_deploy_cli_bad_flags_exit_2(tmp_path, capsys):
    from stridelab.cli import main
    assert main(["deploy", "--config", "littledog", "--commands", str(tmp_path / "none.toml"),
                 "--transport", "inprocess"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["deploy", "--config", "littledog", "--vx", "5", "--transport", "inprocess"]) == 2
    assert "beyond" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["deploy", "--config", "littledog", "--commands", "a.toml", "--keyboard"])
    assert exc.value.code == 2


def run_acting_on_every_other_low_state(config, seconds, after_tick=None):
    """In-process bridge + runner; in custom mode the runner acts on every 2nd LowState only, as a
    deploy loop on a busy CPU does. Runs `seconds` of custom mode (or to a safety trip)."""
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    k = 0
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + seconds and not runner.safety_trips:
            if runner.mode != MODE_CUSTOM or k % 2 == 0:
                runner.tick()
                if after_tick is not None:
                    after_tick(runner)
            bridge.tick()
            k += 1
    finally:
        runner.close()
        bridge.close()
    return bridge, runner


def test_reference_trot_survives_a_loop_that_misses_every_other_low_state():
    """A deploy loop on a busy CPU acts on every 2nd LowState only: the gait is kept in step with
    the robot's clock (control/estimated.py), so the trot goes on (without that it breaks within
    0.7 s: a joint leaves its limits)."""
    bridge, runner = run_acting_on_every_other_low_state(load_deploy_config("littledog"), 3.0)
    truth = bridge.ground_truth()
    assert runner.safety_trips == [] and not truth["fell"]
    assert runner.controller.missed_s == pytest.approx(1.5, abs=0.05)        # half of the 3 s was missed
    assert truth["distance_m"] > 0.6                                          # still trotting (~0.26 m/s)


def test_gait_stays_on_the_robot_clock_when_states_repeat():
    """A loop that wakes twice per LowState acts on each state once: the second call returns the
    last command, so the gait phase keeps the robot's time (acting again would run it ahead)."""
    config = load_deploy_config("littledog")
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    phase0 = t0 = None
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 1.0:
            runner.tick()
            if runner.mode == MODE_CUSTOM:
                sched = runner.controller.inner.scheduler
                if phase0 is None:
                    phase0, t0 = sched.phase, bridge.sim.t
                runner.tick()                       # woke again, no new LowState
            bridge.tick()
    finally:
        runner.close()
        bridge.close()
    elapsed = bridge.sim.t - t0 - 0.002           # the last state was not acted on yet
    expected = (phase0 + elapsed / sched.gait.period) % 1.0
    assert runner.controller.repeated > 400
    assert abs((sched.phase - expected + 0.5) % 1.0 - 0.5) < 0.02
    assert runner.safety_trips == []


# prepare poses for the T1 walk test: joint -> angle (both legs; roll joints mirrored)
T1_PREPARE_POSES = {
    "config": {},                                                          # the spec's home pose
    "knees_bent": {"hip_pitch": -0.35, "knee": 0.7, "ankle_pitch": -0.4},   # CoM lower, over the soles
    "leaning_back": {"ankle_pitch": -0.15},                                 # trunk pitched back 0.1 rad
}


def t1_walk_config(pose: dict | None = None):
    """The ready t1_rested config (reference walk, 0.3 m/s), with another prepare pose if given."""
    import yaml
    from stridelab.sdk.deploy import CONFIG_DIR
    raw = yaml.safe_load((CONFIG_DIR / "t1_rested.yaml").read_text())
    q = raw["prepare"]["default_qpos"]
    for joint, angle in (pose or {}).items():
        q[raw["joints"].index("L_" + joint)] = angle
        q[raw["joints"].index("R_" + joint)] = -angle if "roll" in joint else angle
    config = load_deploy_config(raw)
    assert config.controller == "reference" and config.gait == "walk" and config.command.vx == 0.3
    return config


@pytest.mark.parametrize("pose", sorted(T1_PREPARE_POSES))
def test_t1_walks_after_the_prepare_pose(pose):
    """The T1 config (reference controller, walk at 0.3 m/s, behind the estimator) after the
    runner's PD-held prepare pose, in-process and lock-step: it re-centres, settles and walks 4.5 s
    of custom mode without a fall or a trip. From the config's pose (CoM 6 cm ahead of the soles,
    still tipping forward) the controller fell about 1 s into custom mode before it re-centred in
    double support (control/reference.py, biped_recentre_share)."""
    config = t1_walk_config(T1_PREPARE_POSES[pose])
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 4.5 and not runner.safety_trips:
            runner.tick()
            bridge.tick()
    finally:
        runner.close()
        bridge.close()
    truth = bridge.ground_truth()
    log = runner.log_arrays()
    custom = log["mode"] == MODE_CUSTOM
    assert runner.safety_trips == [] and not truth["fell"]
    assert truth["seconds"] == pytest.approx(4.5, abs=0.01)
    assert np.max(np.abs(log["low_state"][custom][:, 3:5])) < 0.3    # IMU roll and pitch
    assert runner.controller.inner.scheduler.phase != runner.controller.inner.scheduler.start_phase()  # it steps
    assert truth["distance_m"] > 0.1 and truth["mean_vx"] > 0.05      # walking forward (0.18-0.53 m, 0.11-0.19 m/s)
    check_effort(log)


@pytest.mark.parametrize("latency", [0.002, 0.004])
def test_t1_walks_20_s_behind_a_command_latency(latency):
    """The arms-retracted T1's deploy config, lock-step against a bridge that applies each LowCmd
    one or two ticks late (what a wire and a robot's motor bus add): 20 s of custom mode at
    0.3 m/s without a trip or a fall, and walking on. With the quadrupeds' trunk-attitude gains
    it pitched forward at 12.4 s (2 ms) and 15.0 s (4 ms)."""
    config = load_deploy_config("t1_retracted")
    bridge, runner = lockstep(config, 22.0, latency=latency)
    truth = bridge.ground_truth()
    assert runner.safety_trips == [] and not truth["fell"]
    assert truth["seconds"] == pytest.approx(20.0, abs=0.01)       # the whole custom window
    assert truth["distance_m"] > 3.0                                # 3.8-4.0 m measured


def test_t1_settle_is_not_advanced_by_missed_low_states():
    """A loop that acts on every 2nd LowState: the T1's gait phase stays held while it re-centres
    and settles (the estimated controller advances the gait by the missed time only once the
    controller runs it; advancing it during the settle lifted a foot of a robot still re-centring,
    which fell about 1 s into custom mode)."""
    def feet_stay_down_while_held(runner):
        if runner.mode == MODE_CUSTOM and runner.controller.inner.holds_gait_phase():
            assert runner.controller.inner.scheduler.all_in_stance()
    bridge, runner = run_acting_on_every_other_low_state(t1_walk_config(), 3.0, feet_stay_down_while_held)
    log = runner.log_arrays()
    assert runner.safety_trips == [] and not bridge.ground_truth()["fell"]
    assert np.max(np.abs(log["low_state"][log["mode"] == MODE_CUSTOM][:, 3:5])) < 0.3


def test_the_runner_calls_after_command_once_the_low_cmd_is_out():
    """A deferred MPC (ReferenceConfig.defer_mpc, on in deploy configs) is solved after the tick's
    LowCmd went out: the runner calls after_command after publishing, once per controller call."""
    config = load_deploy_config("littledog")
    assert config.defer_mpc
    events = []

    class Recorder(Controller):
        control_dt = config.control_dt

        def act(self, state, command):
            events.append("act")
            return JointCommand.hold(config.default_qpos, config.stiffness, config.damping)

        def after_command(self):
            events.append("after")

    def spy_on_publish(runner):
        publish = runner.publish
        runner.publish = lambda *args, **kw: (events.append("publish"), publish(*args, **kw))[1]

    lockstep(config, config.prepare_duration_s + 0.2, controller=Recorder(), before=spy_on_publish)
    custom = events[events.index("act"):]
    assert custom[:6] == ["act", "publish", "after"] * 2
    assert custom.count("act") == custom.count("after") > 50


def test_deploy_configs_defer_the_reference_mpc():
    from stridelab.control.estimated import gait_owner
    from stridelab.sdk.deploy import make_controller
    config = load_deploy_config("t1_rested")
    assert gait_owner(make_controller(config)).config.defer_mpc
    import yaml
    from stridelab.sdk.deploy import CONFIG_DIR
    raw = yaml.safe_load((CONFIG_DIR / "t1_rested.yaml").read_text())
    raw["controller"]["defer_mpc"] = False
    assert not gait_owner(make_controller(load_deploy_config(raw))).config.defer_mpc
    raw["controller"]["defer_mpc"] = "yes"
    with pytest.raises(UserError, match="defer_mpc must be true or false"):
        load_deploy_config(raw)


# --------------------------------------------------------------------------------------------
# the bridge as a robot: wall clock, home pose, exit on a signal, fall reporting; the command lines


def test_bridge_paces_to_the_wall_clock_unless_fast():
    robot = load_deploy_config("littledog").robot
    paced = Bridge(robot, make_channel_factory("inprocess"))
    fast = Bridge(robot, make_channel_factory("inprocess"), fast=True)
    try:
        t0 = time.monotonic()
        summary = paced.run(0.5)
        wall = time.monotonic() - t0
        fast_summary = fast.run(0.5)
    finally:
        paced.close()
        fast.close()
    print(f"0.5 s simulated: paced {wall:.3f} s wall, fast {fast_summary['wall_s']:.3f} s wall")
    assert wall >= 0.45 and summary["clock"] == "wall (paced)"
    assert fast_summary["wall_s"] < 0.4 and fast_summary["clock"] == "simulated (fast)"
    assert summary["sim_s"] == fast_summary["sim_s"] == pytest.approx(0.5)


def test_bridge_holds_the_home_pose_until_the_first_low_cmd():
    """As a robot in its prepare mode: standing on the spec's gains, not sinking in damping."""
    robot = load_deploy_config("littledog").robot
    held = Bridge(robot, make_channel_factory("inprocess"), fast=True)
    limp = Bridge(robot, make_channel_factory("inprocess"), fast=True, hold_until_command=False)
    try:
        held.run(1.0)
        limp.run(1.0)
    finally:
        held.close()
        limp.close()
    assert np.max(np.abs(held.sim.state().q - robot.spec.home)) < 0.05
    assert held.sim.fell() is None and held.sim.state().base_pos[2] > 0.12
    assert limp.sim.fell() is not None            # damping from the start: it sinks
    assert held.commands_applied == 0 and held.ground_truth()["after_custom"] is None


def test_bridge_cli_accepts_the_old_flags_and_refuses_bad_values(capsys):
    from stridelab.sdk.bridge import build_parser, main
    args = build_parser().parse_args(["--robot", "littledog", "--realtime", "--hold-until-command"])
    assert not args.fast and args.seconds is None
    assert build_parser().parse_args(["--robot", "littledog", "--fast"]).fast
    for bad in (["--seconds", "-1"], ["--command-timeout", "0"], ["--latency", "-0.1"]):
        with pytest.raises(SystemExit) as exc:
            main(["--robot", "littledog", *bad])
        assert exc.value.code == 2
    assert main(["--robot", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("stridelab bridge: error: unknown robot 'nope'") and "littledog" in err[-1]


def test_bridge_process_exits_0_on_sigint_with_its_json(tmp_path):
    out = tmp_path / "runs" / "truth.json"
    proc = subprocess.Popen([sys.executable, "-m", "stridelab.sdk.bridge", "--robot", "littledog",
                             "--transport", "inprocess", "--json", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        first = proc.stdout.readline()            # printed once the bridge runs
        assert first.startswith("bridge:") and "until Ctrl-C" in first, first
        time.sleep(0.5)
        assert proc.poll() is None                # no --seconds: it runs until stopped
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=20)
    finally:
        stop(proc)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "bridge: done" in rest
    truth = json.loads(out.read_text())
    assert truth["bridge_run"]["stopped_by"] == "SIGINT" and truth["bridge_run"]["sim_s"] > 0.2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]   # nothing else dropped in the cwd


class Limp(Controller):
    """Custom mode with zero stiffness: the robot sinks while the deploy is in control."""

    control_dt = 0.002

    def __init__(self, n):
        self.n = n

    def act(self, state, command):
        return JointCommand.damping(self.n, np.full(self.n, 0.2))


def test_a_fall_after_the_custom_window_is_not_a_fall_of_the_run():
    """The deploy ends (damping LowCmds, then none): the robot sinks below the fall height in the
    bridge's damping; the ground truth says so in `after_custom`, not as `fell`."""
    config = stand_config()
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 1.0:
            runner.tick()
            bridge.tick()
        runner.shutdown()                          # the deploy ends: damping LowCmds, then none
        runner.close()
        summary = bridge.run(3.0)
    finally:
        runner.close()
        bridge.close()
    assert bridge.sim.fell() is not None           # it did sink, after the window
    truth = bridge.ground_truth()
    assert truth["fell"] is False and truth["fall_reason"] is None
    assert truth["seconds"] == pytest.approx(1.0, abs=0.01)
    assert "no LowCmd for 0.1 s" in truth["after_custom"] and "damping" in truth["after_custom"]
    assert "below the fall height" in truth["after_custom"]
    assert "fell_any_time" not in summary


def test_a_fall_inside_the_custom_window_is_a_fall():
    config = stand_config()
    bridge, runner = lockstep(config, config.prepare_duration_s + 1.0, controller=Limp(config.robot.spec.n_joints))
    truth = bridge.ground_truth()
    assert truth["fell"] and "base height" in truth["fall_reason"]
    assert truth["after_custom"].startswith("the Custom-mode window was still open")


def test_deploy_help_lists_the_ready_configs_and_defaults(capsys):
    from stridelab.cli import main
    from stridelab.sdk.deploy import CONFIG_DIR
    names = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
    assert len(names) >= 2
    for command in ("deploy", "bridge"):
        with pytest.raises(SystemExit) as exc:
            main([command, "--help"])
        assert exc.value.code == 0
        text = capsys.readouterr().out
        assert "(default: dds)" in text if command == "deploy" else "(default: 0.1)" in text
        if command == "deploy":
            assert all(name in text for name in names), text


def test_deploy_cli_user_errors_exit_2_before_running(tmp_path, capsys):
    from stridelab.cli import main
    from stridelab.sdk.deploy import ready_configs
    cases = [(["--config", "nope"], "not found; give a path or one of: " + ", ".join(ready_configs())),
             (["--config", str(tmp_path)], "is a folder"),
             (["--config", "littledog", "--log", str(tmp_path / "x.txt")], "must end in .npz"),
             (["--config", "littledog", "--json", str(tmp_path)], "is a folder")]
    blocker = tmp_path / "file"
    blocker.write_text("")
    cases.append((["--config", "littledog", "--log", str(blocker / "run.npz")], "cannot make its folder"))
    for argv, message in cases:
        t0 = time.monotonic()
        code = main(["deploy", *argv, "--transport", "inprocess", "--seconds", "5"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and message in err[0], (argv, err)
        assert time.monotonic() - t0 < 5                       # refused before the run


def test_deploy_stops_on_sigint_with_its_json(tmp_path, capsys):
    """SIGINT (Ctrl-C) ends a deploy run as its last second does: damping, summary, JSON, exit 0."""
    import os
    from stridelab.sdk.deploy import main
    out = tmp_path / "deploy.json"
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT))
    before = signal.getsignal(signal.SIGINT)
    timer.start()
    try:
        code = main(["--config", "littledog", "--sim", "--seconds", "600", "--json", str(out)])
    finally:
        timer.cancel()
    assert code == 0 and signal.getsignal(signal.SIGINT) is before     # the handler is put back
    summary = json.loads(out.read_text())
    assert summary["stopped_by"] == "SIGINT" and summary["safety_trips"] == [] and summary["mode"] == "damping"
    assert "stopped by SIGINT" in capsys.readouterr().err


def test_freezing_the_heap_takes_the_full_collections_out_of_the_loop():
    """freeze_heap (called by Bridge.run and DeployRunner.run once set up): a full collection
    afterwards walks only what was allocated since, not the process's whole heap (here 400 000
    live objects: measured 45 ms in a deploy process, 0.4 ms frozen)."""
    import gc
    from stridelab.sdk.realtime import freeze_heap
    heap = [[i] for i in range(400_000)]

    def full_collection_s():
        t0 = time.perf_counter()
        gc.collect()
        return time.perf_counter() - t0

    try:
        live = min(full_collection_s() for _ in range(3))
        freeze_heap()
        frozen = min(full_collection_s() for _ in range(3))
        assert gc.get_freeze_count() >= len(heap)
        assert frozen < 0.2 * live
    finally:
        gc.unfreeze()
    del heap


def test_the_paced_loops_freeze_the_heap_before_they_start(monkeypatch):
    import stridelab.sdk.bridge as bridge_module
    calls = []
    monkeypatch.setattr(bridge_module, "freeze_heap", lambda: calls.append("bridge"))
    config = load_deploy_config("littledog")
    Bridge(config.robot, make_channel_factory("inprocess"), fast=True).run(seconds=0.01)
    assert calls == ["bridge"]
