# Deploy config: Booster T1, arms rested (23 joints). Shaped like Booster's T1.yaml (common / prepare sections of
# per-joint lists); read by stridelab.sdk.deploy.load_deploy_config. Every list follows `joints`.
# Gains and poses are the robot spec's (models/t1/t1.toml, variant rested): train with the gains you deploy with.
robot: t1
variant: rested
joints: [head_yaw, head_pitch, L_shoulder_pitch, L_shoulder_roll, L_elbow_pitch, L_elbow_yaw, R_shoulder_pitch, R_shoulder_roll, R_elbow_pitch, R_elbow_yaw, waist_yaw, L_hip_pitch, L_hip_roll, L_hip_yaw, L_knee, L_ankle_pitch, L_ankle_roll, R_hip_pitch, R_hip_roll, R_hip_yaw, R_knee, R_ankle_pitch, R_ankle_roll]

common:
  dt: 0.002                 # command period: 500 Hz LowCmd
  sync_to_state: true       # tick on each new LowState (see DeployRunner.run)
  stiffness: [10, 10, 20, 20, 20, 20, 20, 20, 20, 20, 200, 200, 200, 200, 200, 400, 50, 200, 200, 200, 200, 400, 50]
  damping: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 5, 5, 5, 5, 5, 4, 2, 5, 5, 5, 5, 4, 2]
  default_qpos: [0, 0.5, 0, -1.4, 0, 0, 0, 1.4, 0, 0, 0, -0.2, 0, 0, 0.4, -0.25, 0, -0.2, 0, 0, 0.4, -0.25, 0]

prepare:                    # ramp from the measured pose to default_qpos over duration_s
  duration_s: 2.0
  stiffness: [10, 10, 20, 20, 20, 20, 20, 20, 20, 20, 200, 200, 200, 200, 200, 400, 50, 200, 200, 200, 200, 400, 50]
  damping: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 5, 5, 5, 5, 5, 4, 2, 5, 5, 5, 5, 4, 2]
  default_qpos: [0, 0.5, 0, -1.4, 0, 0, 0, 1.4, 0, 0, 0, -0.2, 0, 0, 0.4, -0.25, 0, -0.2, 0, 0, 0.4, -0.25, 0]

damping_mode:               # zero stiffness, these damping gains (start, exit, safety trips)
  damping: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 5, 5, 5, 5, 5, 4, 2, 5, 5, 5, 5, 4, 2]

controller:
  name: stand               # stand (PD hold of default_qpos) | reference | policy / residual (policy_path)
  # The T1's reference controller (name: reference, gait: stand) stands when started from the home
  # keyframe at rest, but falls ~1 s after a PD-held prepare pose (pitch 0.07-0.1 rad), with ground
  # truth as with the estimator: the humanoid controller is being fixed in its own worktree. Switch
  # to it (and `gait: walk`) once it stands from there.
  control_dt: 0.002         # the reference controller ticks with the 500 Hz commands; a policy runs at 0.02
  policy_path: null
  filter_targets: false     # low-pass joint targets 0.8 old + 0.2 new (policies)

command:                    # the velocity command unless --vx/--vy/--yaw-rate, --commands or --keyboard
  vx: 0.0
  vy: 0.0
  yaw_rate: 0.0

safety:
  max_roll_rad: 1.0
  max_pitch_rad: 1.0
  stale_s: 0.05
  joint_limit_margin_rad: 0.1
