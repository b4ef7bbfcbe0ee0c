"""The default reward for learning from scratch (envs/rewards.py "locomotion"): it pays for standing
and walking, never for falling early; its kernels do not pay a slow command for standing still;
its terms follow the direct policy's phase clock; and the command sampling it is trained under."""
import numpy as np
import pytest

from stridelab.envs import make
from stridelab.envs.rewards import REWARD_SETS, StepInfo, compute_reward, tracking_lin_vel, tracking_sigma


def episode_return(env, action, seed=0) -> tuple[float, float, bool]:
    env.reset(seed=seed)
    ret, done, info = 0.0, False, {}
    while not done:
        _, r, term, trunc, info = env.step(action)
        ret += r
        done = term or trunc
    return ret, env.sim.t, bool(info.get("fell"))


@pytest.mark.parametrize("command", [[0.3, 0.0, 0.0], [0.0, 0.0, 0.0], None])
def test_standing_ten_seconds_beats_falling_at_half_a_second(command):
    env = make("littledog", "direct", command=command)
    assert env.reward_set == "locomotion"
    stand, t_stand, fell_stand = episode_return(env, np.zeros(12))
    # all hip pitches at the end of their range: LittleDog tips over within about half a second
    fall, t_fall, fell = episode_return(env, np.tile([0.0, 1.0, 0.0], 4))
    assert not fell_stand and t_stand == pytest.approx(10.0)
    assert fell and t_fall < 0.6
    assert stand > fall + 1.0, (stand, fall)


def test_every_step_pays_at_least_nothing_and_weights_are_per_second():
    """The clipped total: a flailing step earns 0, not less; at half the policy step each step
    pays half as much, so a second of control is worth the same."""
    rng = np.random.default_rng(0)
    for dt in (0.02, 0.01):
        env = make("littledog", "direct", policy_dt=dt, command=[0.3, 0.0, 0.0])
        env.reset(seed=1)
        steps, rewards, unclipped = int(0.3 / dt), [], []
        for _ in range(steps):
            _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 12))
            rewards.append(r)
            unclipped.append(sum(info["reward_terms"].values()))    # the terms are logged unclipped
            if term:
                break
        assert min(rewards) >= 0.0 and min(unclipped) < 0.0
    # the same step scores weight * dt: compare one StepInfo under two step lengths
    info = _info(vel=[0.3, 0.0, 0.0], cmd=[0.3, 0.0, 0.0])
    w = REWARD_SETS["locomotion"]
    r20, _ = compute_reward(w, info, per_second=True, clip_min=0.0)
    info.dt = 0.01
    r10, _ = compute_reward(w, info, per_second=True, clip_min=0.0)
    assert float(r20) == pytest.approx(2 * float(r10)) and float(r20) > 0


def _info(vel, cmd, contact=(True,) * 4, swing=(False,) * 4) -> StepInfo:
    z3, z12 = np.zeros(3), np.zeros(12)
    return StepInfo(vel=np.array(vel, float), cmd=np.array(cmd, float), lin_vel_z=0.0, ang_vel_xy=np.zeros(2),
                    gravity_xy=np.zeros(2), rotation=np.eye(3), height=0.1457, height_target=0.1457, tau=z12,
                    tau_max=np.full(12, 3.0), dq=z12, ddq=z12, base_acc=z3, action=z12, last_action=z12, q=z12,
                    q_low=z12 - 1, q_high=z12 + 1, collisions=0, contact=np.array(contact),
                    swing_planned=np.array(swing), feet_vel=np.zeros((4, 3)), feet_yaw_err=np.zeros(4),
                    feet_roll=np.zeros(4), feet_distance=0.0, feet_distance_ref=0.0, fell=False, dt=0.02,
                    sigma=tracking_sigma(0.5, 0.3, 1.5))


def test_a_slow_command_is_not_paid_for_standing_still():
    walking = float(tracking_lin_vel(_info([0.1, 0.0, 0.0], [0.1, 0.0, 0.0])))
    standing_slow = float(tracking_lin_vel(_info([0.0, 0.0, 0.0], [0.1, 0.0, 0.0])))
    standing_nominal = float(tracking_lin_vel(_info([0.0, 0.0, 0.0], [0.3, 0.0, 0.0])))
    near = float(tracking_lin_vel(_info([0.13, 0.0, 0.0], [0.1, 0.0, 0.0])))
    assert walking == 1.0
    assert standing_slow < 0.6 and standing_nominal < 0.01
    assert near > 0.9          # 0.03 m/s off a 0.1 m/s command still pays most of the kernel
    # legged_gym's fixed sigma 0.25 would pay standing still under 0.1 m/s 96%
    assert np.exp(-0.1 ** 2 / 0.25) > 0.95


def test_the_kernel_width_is_a_setting_and_a_wider_one_pays_the_first_steps():
    """tracking_sigma_share widens the kernels: standing under 0.3 m/s then earns a share that
    grows with the first few cm/s of speed, where the default is flat (a gradient to follow for a
    deterministic learner); a share outside (0, 4] is a user error."""
    from stridelab.models import UserError
    wide = make("littledog", "direct", command=[0.3, 0.0, 0.0], tracking_sigma_share=0.5)
    default = make("littledog", "direct", command=[0.3, 0.0, 0.0])
    np.testing.assert_allclose(wide.tracking_sigma, 4.0 * default.tracking_sigma)

    def pay(sigma, vx):
        return float(tracking_lin_vel(StepInfo(**{**_info([vx, 0.0, 0.0], [0.3, 0.0, 0.0]).__dict__,
                                                  "sigma": sigma})))
    gain_wide = pay(wide.tracking_sigma, 0.05) - pay(wide.tracking_sigma, 0.0)
    gain_default = pay(default.tracking_sigma, 0.05) - pay(default.tracking_sigma, 0.0)
    assert gain_wide > 0.1 and gain_default < 0.02
    for bad in (0.0, -1.0, 5.0):
        with pytest.raises(UserError, match="tracking_sigma_share"):
            make("littledog", "direct", tracking_sigma_share=bad)


def test_direct_mode_rewards_follow_the_phase_clock():
    """In direct mode the gait clock plans the swings (a trot: two feet at a time), so standing
    on four feet matches half the plan under a moving command and all of it under a stand one;
    feet_swing (the T1 thesis's term) pays for a foot up during a planned swing only."""
    for command, share in (([0.3, 0.0, 0.0], 0.5), ([0.0, 0.0, 0.0], 1.0)):
        env = make("littledog", "direct", command=command, reward_weights={"feet_swing": 1.0})
        env.reset(seed=0)
        phase_terms, swing_terms = [], []
        for _ in range(50):
            _, _, _, _, info = env.step(np.zeros(12))
            phase_terms.append(info["reward_terms"]["feet_phase"])
            swing_terms.append(info["reward_terms"]["feet_swing"])
        w = REWARD_SETS["locomotion"]["feet_phase"] * env.config.policy_dt
        assert np.mean(phase_terms) == pytest.approx(share * w, rel=0.05)
        assert max(swing_terms) == 0.0      # no foot up
    terms = compute_reward({"feet_swing": 1.0, "feet_phase": 1.0},
                           _info([0, 0, 0], [0.3, 0, 0], contact=(False, True, True, False),
                                 swing=(True, False, False, True)))[1]
    assert float(terms["feet_swing"]) == 0.5 and float(terms["feet_phase"]) == 1.0


def test_direct_yaw_rate_is_the_steps_average():
    env = make("littledog", "direct", command=[0.0, 0.0, 0.5])
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    for _ in range(30):
        yaw0 = env.state.yaw
        _, _, term, _, info = env.step(rng.uniform(-0.5, 0.5, 12))
        dyaw = (env.state.yaw - yaw0 + np.pi) % (2 * np.pi) - np.pi
        assert info["vel"][2] == pytest.approx(dyaw / env.config.policy_dt, abs=1e-9)
        if term:
            break


def test_seed_sets_stay_selectable_by_name():
    for name in ("velocity_tracking", "jidog_proposal", "t1_thesis", "locomotion"):
        env = make("littledog", "direct", reward_set=name)
        assert env.weights == REWARD_SETS[name]
    assert make("littledog", "residual").reward_set == "velocity_tracking"
    assert make("jidog4", "direct").reward_set == "jidog_proposal"
    assert make("littledog", "direct", reward_set="velocity_tracking").reward_shaping == \
        {"per_second": False, "clip_min": None}


def test_direct_commands_cover_the_limits_with_slow_and_zero_ones():
    env = make("littledog", "direct")
    assert env.joystick and not make("littledog", "residual").joystick
    env.reset(seed=0)
    cmds = []
    for seed in range(400):
        env._sample_command(np.random.default_rng(seed))
        cmds.append(env.command_vec.copy())
    cmds = np.array(cmds)
    lim = env.spec_.limits
    assert np.all(np.abs(cmds[:, 0]) <= lim["max_vx"]) and np.all(np.abs(cmds[:, 1]) <= lim["max_vy"])
    assert np.all(np.abs(cmds[:, 2]) <= lim["max_yaw_rate"])
    zero = np.all(cmds == 0, axis=1).mean()
    slow_forward = np.mean((np.abs(cmds[:, 0]) < 0.15) & (cmds[:, 0] != 0) & (cmds[:, 1] == 0) & (cmds[:, 2] == 0))
    assert 0.05 < zero < 0.2 and slow_forward > 0.05
    assert cmds[:, 0].max() > 0.4 and cmds[:, 1].max() > 0.1 and cmds[:, 2].max() > 0.5
    # the policy sees its command
    obs, _ = env.reset(seed=3)
    names = env.obs_names["actor"]
    assert np.allclose([obs["actor"][names.index(f"cmd_{k}")] for k in range(3)], env.command_vec, atol=1e-6)
