# Deploy config: Ji-Dog, 8 joints (8 joints). Shaped like Booster's T1.yaml (common / prepare sections of
# per-joint lists); read by stridelab.sdk.deploy.load_deploy_config. Every list follows `joints`.
# Gains and poses are the robot spec's (models/jidog8/jidog8.toml): train with the gains you deploy with.
robot: jidog8
variant: null
joints: [FL_hip, FL_knee, FR_hip, FR_knee, HL_hip, HL_knee, HR_hip, HR_knee]

common:
  dt: 0.002                 # command period: 500 Hz LowCmd
  sync_to_state: true       # tick on each new LowState (see DeployRunner.run)
  stiffness: [80, 80, 80, 80, 80, 80, 80, 80]
  damping: [2, 2, 2, 2, 2, 2, 2, 2]
  default_qpos: [0.8, -1.6, 0.8, -1.6, 0.8, -1.6, 0.8, -1.6]

prepare:                    # ramp from the measured pose to default_qpos over duration_s
  duration_s: 1.0
  stiffness: [80, 80, 80, 80, 80, 80, 80, 80]
  damping: [2, 2, 2, 2, 2, 2, 2, 2]
  default_qpos: [0.8, -1.6, 0.8, -1.6, 0.8, -1.6, 0.8, -1.6]

damping_mode:               # zero stiffness, these damping gains (start, exit, safety trips)
  damping: [2, 2, 2, 2, 2, 2, 2, 2]

controller:
  name: reference           # stand (PD hold of default_qpos) | reference (gait -> MPC -> WBC behind the
                            # IMU + leg-kinematics Kalman filter) | policy / residual (a TorchScript
                            # export, policy_path; its layout is checked against the robot)
  gait: trot                # the spec's nominal trot speed below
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
