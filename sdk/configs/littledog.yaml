# Deploy config: LittleDog (12 joints). Shaped like Booster's T1.yaml (common / prepare sections of
# per-joint lists); read by stridelab.sdk.deploy.load_deploy_config. Every list follows `joints`.
robot: littledog
variant: null
joints: [FL_hip_roll, FL_hip_pitch, FL_knee, FR_hip_roll, FR_hip_pitch, FR_knee, HL_hip_roll, HL_hip_pitch, HL_knee, HR_hip_roll, HR_hip_pitch, HR_knee]

common:
  dt: 0.002                 # command period: 500 Hz LowCmd
  sync_to_state: true       # tick on each new LowState (see DeployRunner.run)
  stiffness: [10, 10, 10, 10, 10, 10, 10, 10, 10, 10, 10, 10]
  damping: [0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15]
  default_qpos: [0.1, 1, -1.55, -0.1, 1, -1.55, 0.1, -1, 1.55, -0.1, -1, 1.55]

prepare:                    # ramp from the measured pose to default_qpos over duration_s
  duration_s: 1.0
  stiffness: [10, 10, 10, 10, 10, 10, 10, 10, 10, 10, 10, 10]
  damping: [0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15]
  default_qpos: [0.1, 1, -1.55, -0.1, 1, -1.55, 0.1, -1, 1.55, -0.1, -1, 1.55]

damping_mode:               # zero stiffness, these damping gains (start, exit, safety trips)
  damping: [0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15, 0.15]

controller:
  name: reference           # stand (PD hold of default_qpos) | reference (gait -> MPC -> WBC behind the
                            # IMU + leg-kinematics Kalman filter) | policy / residual (a TorchScript
                            # export, policy_path; its layout is checked against the robot)
  gait: trot                # the reference controller's gait (stand, crawl, walk, trot, pace, bound)
  control_dt: 0.002         # the reference controller ticks with the 500 Hz commands; a policy runs at 0.02
  policy_path: null
  filter_targets: false     # low-pass joint targets 0.8 old + 0.2 new (policies)

command:                    # the velocity command unless --vx/--vy/--yaw-rate, --commands or --keyboard
  vx: 0.3                   # m/s, the trot's benchmark speed (benchmarks/controller_quadruped.py)
  vy: 0.0
  yaw_rate: 0.0

safety:
  max_roll_rad: 1.0
  max_pitch_rad: 1.0
  stale_s: 0.05
  joint_limit_margin_rad: 0.1
