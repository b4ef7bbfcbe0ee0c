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
  name: reference           # stand (PD hold of default_qpos) | reference | policy / residual (policy_path)
  gait: walk                # the T1's stepping gait from its spec (1.2 s period, trunk at 0.62 m)
  # From the PD-held prepare pose the CoM is ~6 cm ahead of the soles; the reference controller
  # first re-centres it in double support (~0.7 s), settles 1 s, then steps (control/reference.py,
  # biped_recentre_share).
  control_dt: 0.002         # the reference controller ticks with the 500 Hz commands; a policy runs at 0.02
  policy_path: null
  filter_targets: false     # low-pass joint targets 0.8 old + 0.2 new (policies)

command:                    # the velocity command unless --vx/--vy/--yaw-rate, --commands or --keyboard
  vx: 0.3
  vy: 0.0
  yaw_rate: 0.0

safety:
  max_roll_rad: 1.0
  max_pitch_rad: 1.0
  stale_s: 0.05
  joint_limit_margin_rad: 0.1
