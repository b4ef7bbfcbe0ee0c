<!-- Boston Dynamics LittleDog, written for stridelab from the published numbers in FACTS.md
     (geometry, masses, body inertia and joint limits of the public LittleDog description).
     Link inertias other than the body's are computed from the link shapes; armature, damping and
     the motors' effort limit are assumptions recorded in littledog.toml. Primitive geometry only. -->
<mujoco model="littledog">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <joint armature="0.0005" damping="0.005"/>
    <motor ctrllimited="true"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
    <default class="collision">
      <geom contype="1" conaffinity="0" group="3" density="0" rgba="0.6 0.6 0.6 0.3" friction="1.0 0.005 0.0001"/>
    </default>
    <default class="foot">
      <geom contype="1" conaffinity="0" group="2" density="0" rgba="0.1 0.1 0.1 1" friction="1.0 0.005 0.0001" condim="3"/>
    </default>
  </default>
  <worldbody>
  <body name="body" pos="0 0 0.1457">
    <freejoint name="root"/>
    <inertial pos="0 0 0" mass="1.8" diaginertia="0.001625 0.009178 0.008794"/>
    <geom class="visual" type="box" size="0.125 0.045 0.03" rgba="0.85 0.85 0.88 1"/>
    <geom class="visual" type="box" size="0.03 0.03 0.012" pos="0.0 0 0.04" rgba="0.2 0.2 0.22 1"/>
    <geom name="body_collision" class="collision" type="box" size="0.125 0.045 0.03"/>
    <site name="imu" pos="0 0 0" size="0.005"/>
    <body name="FL_hip" pos="0.10100 0.03625 0">
      <joint name="FL_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
      <inertial pos="0 0.0118 0" mass="0.0623" diaginertia="1.2e-5 1.0e-5 1.2e-5"/>
      <geom class="visual" type="cylinder" size="0.012 0.012" pos="0 0.0118 0" zaxis="0 1 0" rgba="0.25 0.25 0.28 1"/>
      <body name="FL_thigh" pos="0 0.0236 0">
        <joint name="FL_hip_pitch" axis="0 1 0" range="-3.5 2.4"/>
        <inertial pos="0 0 -0.03755" mass="0.1279" diaginertia="6.33e-5 6.33e-5 6.4e-6"/>
        <geom class="visual" type="capsule" size="0.010" fromto="0 0 0 0 0 -0.0751" rgba="0.8 0.55 0.15 1"/>
        <body name="FL_shank" pos="0 0 -0.0751">
          <joint name="FL_knee" axis="0 1 0" range="-3.1 1.0"/>
          <inertial pos="-0.01325 0 -0.04925" mass="0.0464" diaginertia="4.1e-5 4.1e-5 1.5e-6"/>
          <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 -0.0265 0 -0.0985" rgba="0.25 0.25 0.28 1"/>
          <geom name="FL_shin" class="collision" type="capsule" size="0.012" fromto="0 0 0 -0.0234 0 -0.0869"/>
          <geom name="FL_foot" class="foot" type="sphere" size="0.0103" pos="-0.0265 0 -0.0985"/>
          <site name="FL_foot" pos="-0.0265 0 -0.0985" size="0.004"/>
        </body>
      </body>
    </body>
    <body name="FR_hip" pos="0.10100 -0.03625 0">
      <joint name="FR_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
      <inertial pos="0 -0.0118 0" mass="0.0623" diaginertia="1.2e-5 1.0e-5 1.2e-5"/>
      <geom class="visual" type="cylinder" size="0.012 0.012" pos="0 -0.0118 0" zaxis="0 1 0" rgba="0.25 0.25 0.28 1"/>
      <body name="FR_thigh" pos="0 -0.0236 0">
        <joint name="FR_hip_pitch" axis="0 1 0" range="-3.5 2.4"/>
        <inertial pos="0 0 -0.03755" mass="0.1279" diaginertia="6.33e-5 6.33e-5 6.4e-6"/>
        <geom class="visual" type="capsule" size="0.010" fromto="0 0 0 0 0 -0.0751" rgba="0.8 0.55 0.15 1"/>
        <body name="FR_shank" pos="0 0 -0.0751">
          <joint name="FR_knee" axis="0 1 0" range="-3.1 1.0"/>
          <inertial pos="-0.01325 0 -0.04925" mass="0.0464" diaginertia="4.1e-5 4.1e-5 1.5e-6"/>
          <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 -0.0265 0 -0.0985" rgba="0.25 0.25 0.28 1"/>
          <geom name="FR_shin" class="collision" type="capsule" size="0.012" fromto="0 0 0 -0.0234 0 -0.0869"/>
          <geom name="FR_foot" class="foot" type="sphere" size="0.0103" pos="-0.0265 0 -0.0985"/>
          <site name="FR_foot" pos="-0.0265 0 -0.0985" size="0.004"/>
        </body>
      </body>
    </body>
    <body name="HL_hip" pos="-0.10100 0.03625 0">
      <joint name="HL_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
      <inertial pos="0 0.0118 0" mass="0.0623" diaginertia="1.2e-5 1.0e-5 1.2e-5"/>
      <geom class="visual" type="cylinder" size="0.012 0.012" pos="0 0.0118 0" zaxis="0 1 0" rgba="0.25 0.25 0.28 1"/>
      <body name="HL_thigh" pos="0 0.0236 0">
        <joint name="HL_hip_pitch" axis="0 1 0" range="-2.4 3.5"/>
        <inertial pos="0 0 -0.03755" mass="0.1279" diaginertia="6.33e-5 6.33e-5 6.4e-6"/>
        <geom class="visual" type="capsule" size="0.010" fromto="0 0 0 0 0 -0.0751" rgba="0.8 0.55 0.15 1"/>
        <body name="HL_shank" pos="0 0 -0.0751">
          <joint name="HL_knee" axis="0 1 0" range="-1.0 3.1"/>
          <inertial pos="0.01325 0 -0.04925" mass="0.0464" diaginertia="4.1e-5 4.1e-5 1.5e-6"/>
          <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0.0265 0 -0.0985" rgba="0.25 0.25 0.28 1"/>
          <geom name="HL_shin" class="collision" type="capsule" size="0.012" fromto="0 0 0 0.0234 0 -0.0869"/>
          <geom name="HL_foot" class="foot" type="sphere" size="0.0103" pos="0.0265 0 -0.0985"/>
          <site name="HL_foot" pos="0.0265 0 -0.0985" size="0.004"/>
        </body>
      </body>
    </body>
    <body name="HR_hip" pos="-0.10100 -0.03625 0">
      <joint name="HR_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
      <inertial pos="0 -0.0118 0" mass="0.0623" diaginertia="1.2e-5 1.0e-5 1.2e-5"/>
      <geom class="visual" type="cylinder" size="0.012 0.012" pos="0 -0.0118 0" zaxis="0 1 0" rgba="0.25 0.25 0.28 1"/>
      <body name="HR_thigh" pos="0 -0.0236 0">
        <joint name="HR_hip_pitch" axis="0 1 0" range="-2.4 3.5"/>
        <inertial pos="0 0 -0.03755" mass="0.1279" diaginertia="6.33e-5 6.33e-5 6.4e-6"/>
        <geom class="visual" type="capsule" size="0.010" fromto="0 0 0 0 0 -0.0751" rgba="0.8 0.55 0.15 1"/>
        <body name="HR_shank" pos="0 0 -0.0751">
          <joint name="HR_knee" axis="0 1 0" range="-1.0 3.1"/>
          <inertial pos="0.01325 0 -0.04925" mass="0.0464" diaginertia="4.1e-5 4.1e-5 1.5e-6"/>
          <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0.0265 0 -0.0985" rgba="0.25 0.25 0.28 1"/>
          <geom name="HR_shin" class="collision" type="capsule" size="0.012" fromto="0 0 0 0.0234 0 -0.0869"/>
          <geom name="HR_foot" class="foot" type="sphere" size="0.0103" pos="0.0265 0 -0.0985"/>
          <site name="HR_foot" pos="0.0265 0 -0.0985" size="0.004"/>
        </body>
      </body>
    </body>  </body>
  </worldbody>
  <actuator>
    <motor name="FL_hip_roll" joint="FL_hip_roll" ctrlrange="-3 3"/>
    <motor name="FL_hip_pitch" joint="FL_hip_pitch" ctrlrange="-3 3"/>
    <motor name="FL_knee" joint="FL_knee" ctrlrange="-3 3"/>
    <motor name="FR_hip_roll" joint="FR_hip_roll" ctrlrange="-3 3"/>
    <motor name="FR_hip_pitch" joint="FR_hip_pitch" ctrlrange="-3 3"/>
    <motor name="FR_knee" joint="FR_knee" ctrlrange="-3 3"/>
    <motor name="HL_hip_roll" joint="HL_hip_roll" ctrlrange="-3 3"/>
    <motor name="HL_hip_pitch" joint="HL_hip_pitch" ctrlrange="-3 3"/>
    <motor name="HL_knee" joint="HL_knee" ctrlrange="-3 3"/>
    <motor name="HR_hip_roll" joint="HR_hip_roll" ctrlrange="-3 3"/>
    <motor name="HR_hip_pitch" joint="HR_hip_pitch" ctrlrange="-3 3"/>
    <motor name="HR_knee" joint="HR_knee" ctrlrange="-3 3"/>
  </actuator>
  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="0 0 0.14565 1 0 0 0  0.1 1.0 -1.55  -0.1 1.0 -1.55  0.1 -1.0 1.55  -0.1 -1.0 1.55"/>
  </keyframe>
</mujoco>
