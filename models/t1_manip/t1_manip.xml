<!-- Booster T1 with 7-DoF manipulation arms and hands (the thesis robot), written for stridelab.
     Legs, waist, trunk and head as models/t1/t1.xml (published numbers, FACTS.md); the arms are
     the project's design (no numbers are published): masses, lengths, limits and torques are
     assumptions recorded in t1_manip.toml. Inertias from the link shapes. Primitive geometry only. -->
<mujoco model="t1_manip">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <motor ctrllimited="true"/>
    <!-- Joint classes: armature (reflected rotor inertia) and viscous damping, see the spec's assumptions. -->
    <default class="leg"><joint armature="0.03" damping="0.8"/></default>
    <default class="ankle"><joint armature="0.02" damping="0.5"/></default>
    <default class="waist"><joint armature="0.03" damping="0.8"/></default>
    <default class="arm"><joint armature="0.01" damping="0.2"/></default>
    <default class="wrist"><joint armature="0.005" damping="0.1"/></default>
    <default class="head"><joint armature="0.005" damping="0.1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" density="0"/></default>
    <default class="collision"><geom contype="1" conaffinity="0" group="3" density="0" rgba="0.6 0.6 0.6 0.3" friction="1.0 0.005 0.0001"/></default>
    <default class="foot"><geom contype="1" conaffinity="0" group="2" density="0" rgba="0.1 0.1 0.1 1" friction="1.0 0.005 0.0001" condim="3"/></default>
  </default>
  <worldbody>
    <body name="trunk" pos="0 0 0.6670725">
      <freejoint name="root"/>
      <inertial pos="0.055 0 0.105" mass="11.7" diaginertia="0.13884 0.1248 0.06396"/>  <!-- 11.7 kg at the published CoM; inertia of a uniform 0.16 x 0.20 x 0.32 m box -->
      <geom class="visual" type="box" size="0.08 0.1 0.16" pos="0.055 0 0.09" rgba="0.88 0.88 0.9 1"/>
      <geom class="visual" type="box" size="0.02 0.07 0.06" pos="0.14 0 0.12" rgba="0.22 0.22 0.25 1"/>
      <geom name="trunk_col" class="collision" type="box" size="0.08 0.1 0.16" pos="0.055 0 0.09"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- head: yaw at (0.0625, 0, 0.243); pitch 0.05 m above it (assumed) -->
      <body name="head_yaw_link" pos="0.0625 0 0.243">
        <joint name="head_yaw" class="head" axis="0 0 1" range="-1.01 1.01"/>
        <inertial pos="0 0 0.025" mass="0.444" diaginertia="0.0001924 0.0001924 0.0001998"/>  <!-- neck: cylinder r 0.03, length 0.05 (z) -->
        <geom class="visual" type="cylinder" size="0.03 0.025" pos="0 0 0.025" rgba="0.22 0.22 0.25 1"/>
        <body name="head_pitch_link" pos="0 0 0.05">
          <joint name="head_pitch" class="head" axis="0 1 0" range="0.31 0.82"/>
          <inertial pos="0.01 0 0.05" mass="0.631" diaginertia="0.00141449 0.00105167 0.00141449"/>  <!-- head: box 0.10 x 0.13 x 0.10 -->
          <geom class="visual" type="box" size="0.05 0.065 0.05" pos="0.01 0 0.05" rgba="0.88 0.88 0.9 1"/>
          <geom class="visual" type="box" size="0.005 0.05 0.02" pos="0.06 0 0.055" rgba="0.22 0.22 0.25 1"/>
          <geom name="head_col" class="collision" type="box" size="0.05 0.065 0.05" pos="0.01 0 0.05"/>
        </body>
      </body>
      <!-- left 7-DoF manipulation arm (zero = hanging straight down) -->
      <body name="L_shoulder_pitch_link" pos="0.0575 0.1063 0.219">
        <joint name="L_shoulder_pitch" class="arm" axis="0 1 0" range="-3.28 1.19"/>
        <inertial pos="0 0.025 0" mass="0.6" diaginertia="0.00042 0.00048 0.00042"/>  <!-- shoulder pitch motor: cylinder r 0.04, length 0.06 (y) -->
        <geom class="visual" type="cylinder" size="0.04 0.03" pos="0 0.025 0" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
        <body name="L_shoulder_roll_link" pos="0 0.047 0">
          <joint name="L_shoulder_roll" class="arm" axis="1 0 0" range="-0.2 3"/>
          <inertial pos="0 0 -0.03" mass="0.4" diaginertia="0.0002425 0.0002425 0.000245"/>  <!-- shoulder roll/yaw motors: cylinder r 0.035, length 0.06 (z) -->
          <geom class="visual" type="cylinder" size="0.035 0.03" pos="0 0 -0.03" rgba="0.88 0.88 0.9 1"/>
          <body name="L_upper_arm" pos="0 0 -0.06">
            <joint name="L_shoulder_yaw" class="arm" axis="0 0 1" range="-2.6 2.6"/>
            <inertial pos="0 0 -0.11" mass="1.5" diaginertia="0.00665 0.00665 0.0012"/>  <!-- upper arm: cylinder r 0.04, length 0.22 (z) -->
            <geom class="visual" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.22" rgba="0.88 0.88 0.9 1"/>
            <geom name="L_upper_arm_col" class="collision" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.22"/>
            <body name="L_forearm" pos="0 0 -0.22">
              <joint name="L_elbow_pitch" class="arm" axis="0 1 0" range="-2.4 0.05"/>
              <inertial pos="0 0 -0.06" mass="1.2" diaginertia="0.0018075 0.0018075 0.000735"/>  <!-- elbow motor and forearm: cylinder r 0.035, length 0.12 (z) -->
              <geom class="visual" type="cylinder" size="0.04 0.03" pos="0 0 0" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
              <geom class="visual" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.12" rgba="0.88 0.88 0.9 1"/>
              <geom name="L_forearm_col" class="collision" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.26"/>
              <body name="L_wrist_yaw_link" pos="0 0 -0.12">
                <joint name="L_wrist_yaw" class="wrist" axis="0 0 1" range="-2.6 2.6"/>
                <inertial pos="0 0 -0.07" mass="0.3" diaginertia="0.0005575 0.0005575 0.000135"/>  <!-- lower forearm: cylinder r 0.03, length 0.14 (z) -->
                <geom class="visual" type="capsule" size="0.03" fromto="0 0 0 0 0 -0.14" rgba="0.88 0.88 0.9 1"/>
                <body name="L_wrist_pitch_link" pos="0 0 -0.14">
                  <joint name="L_wrist_pitch" class="wrist" axis="0 1 0" range="-1.2 1.2"/>
                  <inertial pos="0 0 -0.01" mass="0.2" diaginertia="5.33333e-05 5.33333e-05 5.33333e-05"/>  <!-- wrist block: box 0.04 x 0.04 x 0.04 -->
                  <geom class="visual" type="box" size="0.02 0.02 0.02" pos="0 0 -0.01" rgba="0.22 0.22 0.25 1"/>
                  <body name="L_hand" pos="0 0 -0.02">
                    <joint name="L_wrist_roll" class="wrist" axis="1 0 0" range="-1 1"/>
                    <inertial pos="0 0 -0.06" mass="0.6" diaginertia="0.00078125 0.00104 0.00038125"/>  <!-- hand: box 0.08 x 0.035 x 0.12 -->
                    <geom class="visual" type="box" size="0.04 0.0175 0.06" pos="0 0 -0.06" rgba="0.22 0.22 0.25 1"/>
                    <geom name="L_hand_col" class="collision" type="box" size="0.04 0.0175 0.06" pos="0 0 -0.06"/>
                    <site name="L_hand_site" pos="0 0 -0.06" size="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- right 7-DoF manipulation arm (zero = hanging straight down) -->
      <body name="R_shoulder_pitch_link" pos="0.0575 -0.1063 0.219">
        <joint name="R_shoulder_pitch" class="arm" axis="0 1 0" range="-3.28 1.19"/>
        <inertial pos="0 -0.025 0" mass="0.6" diaginertia="0.00042 0.00048 0.00042"/>  <!-- shoulder pitch motor: cylinder r 0.04, length 0.06 (y) -->
        <geom class="visual" type="cylinder" size="0.04 0.03" pos="0 -0.025 0" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
        <body name="R_shoulder_roll_link" pos="0 -0.047 0">
          <joint name="R_shoulder_roll" class="arm" axis="1 0 0" range="-3 0.2"/>
          <inertial pos="0 0 -0.03" mass="0.4" diaginertia="0.0002425 0.0002425 0.000245"/>  <!-- shoulder roll/yaw motors: cylinder r 0.035, length 0.06 (z) -->
          <geom class="visual" type="cylinder" size="0.035 0.03" pos="0 0 -0.03" rgba="0.88 0.88 0.9 1"/>
          <body name="R_upper_arm" pos="0 0 -0.06">
            <joint name="R_shoulder_yaw" class="arm" axis="0 0 1" range="-2.6 2.6"/>
            <inertial pos="0 0 -0.11" mass="1.5" diaginertia="0.00665 0.00665 0.0012"/>  <!-- upper arm: cylinder r 0.04, length 0.22 (z) -->
            <geom class="visual" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.22" rgba="0.88 0.88 0.9 1"/>
            <geom name="R_upper_arm_col" class="collision" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.22"/>
            <body name="R_forearm" pos="0 0 -0.22">
              <joint name="R_elbow_pitch" class="arm" axis="0 1 0" range="-2.4 0.05"/>
              <inertial pos="0 0 -0.06" mass="1.2" diaginertia="0.0018075 0.0018075 0.000735"/>  <!-- elbow motor and forearm: cylinder r 0.035, length 0.12 (z) -->
              <geom class="visual" type="cylinder" size="0.04 0.03" pos="0 0 0" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
              <geom class="visual" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.12" rgba="0.88 0.88 0.9 1"/>
              <geom name="R_forearm_col" class="collision" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.26"/>
              <body name="R_wrist_yaw_link" pos="0 0 -0.12">
                <joint name="R_wrist_yaw" class="wrist" axis="0 0 1" range="-2.6 2.6"/>
                <inertial pos="0 0 -0.07" mass="0.3" diaginertia="0.0005575 0.0005575 0.000135"/>  <!-- lower forearm: cylinder r 0.03, length 0.14 (z) -->
                <geom class="visual" type="capsule" size="0.03" fromto="0 0 0 0 0 -0.14" rgba="0.88 0.88 0.9 1"/>
                <body name="R_wrist_pitch_link" pos="0 0 -0.14">
                  <joint name="R_wrist_pitch" class="wrist" axis="0 1 0" range="-1.2 1.2"/>
                  <inertial pos="0 0 -0.01" mass="0.2" diaginertia="5.33333e-05 5.33333e-05 5.33333e-05"/>  <!-- wrist block: box 0.04 x 0.04 x 0.04 -->
                  <geom class="visual" type="box" size="0.02 0.02 0.02" pos="0 0 -0.01" rgba="0.22 0.22 0.25 1"/>
                  <body name="R_hand" pos="0 0 -0.02">
                    <joint name="R_wrist_roll" class="wrist" axis="1 0 0" range="-1 1"/>
                    <inertial pos="0 0 -0.06" mass="0.6" diaginertia="0.00078125 0.00104 0.00038125"/>  <!-- hand: box 0.08 x 0.035 x 0.12 -->
                    <geom class="visual" type="box" size="0.04 0.0175 0.06" pos="0 0 -0.06" rgba="0.22 0.22 0.25 1"/>
                    <geom name="R_hand_col" class="collision" type="box" size="0.04 0.0175 0.06" pos="0 0 -0.06"/>
                    <site name="R_hand_site" pos="0 0 -0.06" size="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- waist (pelvis): yaw at (0.0625, 0, -0.1155) -->
      <body name="waist" pos="0.0625 0 -0.1155">
        <joint name="waist_yaw" class="waist" axis="0 0 1" range="-1.01 1.01"/>
        <inertial pos="0 0 -0.01" mass="2.581" diaginertia="0.0145396 0.00430167 0.0145396"/>  <!-- pelvis with hip-pitch motors: box 0.10 x 0.24 x 0.10 -->
        <geom class="visual" type="box" size="0.05 0.09 0.05" pos="0 0 -0.01" rgba="0.88 0.88 0.9 1"/>
        <geom name="waist_col" class="collision" type="box" size="0.05 0.09 0.05" pos="0 0 -0.01"/>
        <!-- left leg -->
        <body name="L_hip_pitch_link" pos="0 0.106 0">
          <joint name="L_hip_pitch" class="leg" axis="0 1 0" range="-2.06 2.06"/>
          <inertial pos="0 0 -0.02" mass="1.021" diaginertia="0.00103376 0.00120606 0.00120606"/>  <!-- hip roll motor: cylinder r 0.045, length 0.09 (x) -->
          <geom class="visual" type="cylinder" size="0.045 0.035" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
          <geom class="visual" type="cylinder" size="0.045 0.045" pos="0 0 -0.02" zaxis="1 0 0" rgba="0.22 0.22 0.25 1"/>
          <body name="L_hip_roll_link" pos="0 0 -0.02">
            <joint name="L_hip_roll" class="leg" axis="1 0 0" range="-0.37 1.54"/>
            <inertial pos="0 0 -0.04" mass="0.385" diaginertia="0.000375375 0.000375375 0.000231"/>  <!-- bracket: box 0.06 x 0.06 x 0.09 -->
            <geom class="visual" type="box" size="0.03 0.03 0.045" pos="0 0 -0.04" rgba="0.88 0.88 0.9 1"/>
            <body name="L_thigh" pos="0 0 -0.081854">
              <joint name="L_hip_yaw" class="leg" axis="0 0 1" range="-1.01 1.01"/>
              <inertial pos="-0.007 0 -0.06" mass="2.166" diaginertia="0.005415 0.005415 0.0027075"/>  <!-- thigh with knee motor: cylinder r 0.05, length 0.15 (z) -->
              <geom class="visual" type="capsule" size="0.05" fromto="0 0 -0.01 -0.014 0 -0.134" rgba="0.88 0.88 0.9 1"/>
              <geom name="L_thigh_col" class="collision" type="capsule" size="0.05" fromto="0 0 -0.01 -0.014 0 -0.134"/>
              <body name="L_shank" pos="-0.014 0 -0.134">
                <joint name="L_knee" class="leg" axis="0 1 0" range="0 2.15"/>
                <inertial pos="0 0 -0.1" mass="1.75" diaginertia="0.0121333 0.0121333 0.0014"/>  <!-- shank: cylinder r 0.04, length 0.28 (z), CoM nearer the knee -->
                <geom class="visual" type="cylinder" size="0.045 0.04" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
                <geom class="visual" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.24" rgba="0.88 0.88 0.9 1"/>
                <geom name="L_shank_col" class="collision" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.22"/>
                <body name="L_ankle_cross" pos="0 0 -0.28">
                  <joint name="L_ankle_pitch" class="ankle" axis="0 1 0" range="-0.4 0.85"/>
                  <inertial pos="0 0 -0.006" mass="0.073" diaginertia="2.06833e-05 1.52083e-05 2.49417e-05"/>  <!-- cross: box 0.04 x 0.05 x 0.03 -->
                  <geom class="visual" type="box" size="0.02 0.025 0.015" pos="0 0 -0.006" rgba="0.22 0.22 0.25 1"/>
                  <body name="L_foot" pos="0 0.00025 -0.012">
                    <joint name="L_ankle_roll" class="ankle" axis="1 0 0" range="-0.42 0.78"/>
                    <inertial pos="0.01 0 -0.012" mass="0.685" diaginertia="0.000662167 0.00293003 0.00340953"/>  <!-- foot: box 0.223 x 0.10 x 0.04 -->
                    <geom class="visual" type="box" size="0.1115 0.05 0.01" pos="0.01 0 -0.02" rgba="0.22 0.22 0.25 1"/>
                    <geom class="visual" type="box" size="0.05 0.035 0.01" pos="0 0 0" rgba="0.88 0.88 0.9 1"/>
                    <geom name="L_sole" class="foot" type="box" size="0.1115 0.05 0.01" pos="0.01 0 -0.02"/>
                    <site name="L_sole" pos="0.01 0 -0.03" size="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
        <!-- right leg -->
        <body name="R_hip_pitch_link" pos="0 -0.106 0">
          <joint name="R_hip_pitch" class="leg" axis="0 1 0" range="-2.06 2.06"/>
          <inertial pos="0 0 -0.02" mass="1.021" diaginertia="0.00103376 0.00120606 0.00120606"/>  <!-- hip roll motor: cylinder r 0.045, length 0.09 (x) -->
          <geom class="visual" type="cylinder" size="0.045 0.035" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
          <geom class="visual" type="cylinder" size="0.045 0.045" pos="0 0 -0.02" zaxis="1 0 0" rgba="0.22 0.22 0.25 1"/>
          <body name="R_hip_roll_link" pos="0 0 -0.02">
            <joint name="R_hip_roll" class="leg" axis="1 0 0" range="-1.54 0.37"/>
            <inertial pos="0 0 -0.04" mass="0.385" diaginertia="0.000375375 0.000375375 0.000231"/>  <!-- bracket: box 0.06 x 0.06 x 0.09 -->
            <geom class="visual" type="box" size="0.03 0.03 0.045" pos="0 0 -0.04" rgba="0.88 0.88 0.9 1"/>
            <body name="R_thigh" pos="0 0 -0.081854">
              <joint name="R_hip_yaw" class="leg" axis="0 0 1" range="-1.01 1.01"/>
              <inertial pos="-0.007 0 -0.06" mass="2.166" diaginertia="0.005415 0.005415 0.0027075"/>  <!-- thigh with knee motor: cylinder r 0.05, length 0.15 (z) -->
              <geom class="visual" type="capsule" size="0.05" fromto="0 0 -0.01 -0.014 0 -0.134" rgba="0.88 0.88 0.9 1"/>
              <geom name="R_thigh_col" class="collision" type="capsule" size="0.05" fromto="0 0 -0.01 -0.014 0 -0.134"/>
              <body name="R_shank" pos="-0.014 0 -0.134">
                <joint name="R_knee" class="leg" axis="0 1 0" range="0 2.15"/>
                <inertial pos="0 0 -0.1" mass="1.75" diaginertia="0.0121333 0.0121333 0.0014"/>  <!-- shank: cylinder r 0.04, length 0.28 (z), CoM nearer the knee -->
                <geom class="visual" type="cylinder" size="0.045 0.04" zaxis="0 1 0" rgba="0.22 0.22 0.25 1"/>
                <geom class="visual" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.24" rgba="0.88 0.88 0.9 1"/>
                <geom name="R_shank_col" class="collision" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.22"/>
                <body name="R_ankle_cross" pos="0 0 -0.28">
                  <joint name="R_ankle_pitch" class="ankle" axis="0 1 0" range="-0.4 0.85"/>
                  <inertial pos="0 0 -0.006" mass="0.073" diaginertia="2.06833e-05 1.52083e-05 2.49417e-05"/>  <!-- cross: box 0.04 x 0.05 x 0.03 -->
                  <geom class="visual" type="box" size="0.02 0.025 0.015" pos="0 0 -0.006" rgba="0.22 0.22 0.25 1"/>
                  <body name="R_foot" pos="0 -0.00025 -0.012">
                    <joint name="R_ankle_roll" class="ankle" axis="1 0 0" range="-0.42 0.78"/>
                    <inertial pos="0.01 0 -0.012" mass="0.685" diaginertia="0.000662167 0.00293003 0.00340953"/>  <!-- foot: box 0.223 x 0.10 x 0.04 -->
                    <geom class="visual" type="box" size="0.1115 0.05 0.01" pos="0.01 0 -0.02" rgba="0.22 0.22 0.25 1"/>
                    <geom class="visual" type="box" size="0.05 0.035 0.01" pos="0 0 0" rgba="0.88 0.88 0.9 1"/>
                    <geom name="R_sole" class="foot" type="box" size="0.1115 0.05 0.01" pos="0.01 0 -0.02"/>
                    <site name="R_sole" pos="0.01 0 -0.03" size="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="head_yaw" joint="head_yaw" ctrlrange="-7 7"/>
    <motor name="head_pitch" joint="head_pitch" ctrlrange="-7 7"/>
    <motor name="L_shoulder_pitch" joint="L_shoulder_pitch" ctrlrange="-36 36"/>
    <motor name="L_shoulder_roll" joint="L_shoulder_roll" ctrlrange="-36 36"/>
    <motor name="L_shoulder_yaw" joint="L_shoulder_yaw" ctrlrange="-25 25"/>
    <motor name="L_elbow_pitch" joint="L_elbow_pitch" ctrlrange="-18 18"/>
    <motor name="L_wrist_yaw" joint="L_wrist_yaw" ctrlrange="-7 7"/>
    <motor name="L_wrist_pitch" joint="L_wrist_pitch" ctrlrange="-7 7"/>
    <motor name="L_wrist_roll" joint="L_wrist_roll" ctrlrange="-7 7"/>
    <motor name="R_shoulder_pitch" joint="R_shoulder_pitch" ctrlrange="-36 36"/>
    <motor name="R_shoulder_roll" joint="R_shoulder_roll" ctrlrange="-36 36"/>
    <motor name="R_shoulder_yaw" joint="R_shoulder_yaw" ctrlrange="-25 25"/>
    <motor name="R_elbow_pitch" joint="R_elbow_pitch" ctrlrange="-18 18"/>
    <motor name="R_wrist_yaw" joint="R_wrist_yaw" ctrlrange="-7 7"/>
    <motor name="R_wrist_pitch" joint="R_wrist_pitch" ctrlrange="-7 7"/>
    <motor name="R_wrist_roll" joint="R_wrist_roll" ctrlrange="-7 7"/>
    <motor name="waist_yaw" joint="waist_yaw" ctrlrange="-30 30"/>
    <motor name="L_hip_pitch" joint="L_hip_pitch" ctrlrange="-45 45"/>
    <motor name="L_hip_roll" joint="L_hip_roll" ctrlrange="-30 30"/>
    <motor name="L_hip_yaw" joint="L_hip_yaw" ctrlrange="-30 30"/>
    <motor name="L_knee" joint="L_knee" ctrlrange="-60 60"/>
    <motor name="L_ankle_pitch" joint="L_ankle_pitch" ctrlrange="-20 20"/>
    <motor name="L_ankle_roll" joint="L_ankle_roll" ctrlrange="-15 15"/>
    <motor name="R_hip_pitch" joint="R_hip_pitch" ctrlrange="-45 45"/>
    <motor name="R_hip_roll" joint="R_hip_roll" ctrlrange="-30 30"/>
    <motor name="R_hip_yaw" joint="R_hip_yaw" ctrlrange="-30 30"/>
    <motor name="R_knee" joint="R_knee" ctrlrange="-60 60"/>
    <motor name="R_ankle_pitch" joint="R_ankle_pitch" ctrlrange="-20 20"/>
    <motor name="R_ankle_roll" joint="R_ankle_roll" ctrlrange="-15 15"/>
  </actuator>
  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>
  <keyframe>
    <!-- trunk pitched +0.05 rad so the soles lie flat; height 0.6670725 m from forward kinematics
         (sole bottoms at z = 0); joints: head | left arm | right arm | waist | left leg | right leg -->
    <key name="home" qpos="0 0 0.6670725  0.9996875163 0 0.0249973959 0
      0 0.5   0 0.12 0 0 0 0 0   0 -0.12 0 0 0 0 0   0   -0.2 0 0 0.4 -0.25 0   -0.2 0 0 0.4 -0.25 0"/>
  </keyframe>
</mujoco>
