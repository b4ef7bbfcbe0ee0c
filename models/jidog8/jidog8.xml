<!-- Ji-Dog, 8-joint version, written for stridelab from the proportions in FACTS.md ("Ji-Dog").
     Ji-Dog has no hardware: the published description is in simulator units (body 1.0 x 2.0 x 0.5,
     legs 0.2 x 0.2 x 0.5 at (+-0.55, +-0.5, 0.25), long side along y). Here it is turned so the long
     side is x (stridelab: x forward, z up) and scaled at 0.3 m per unit; each leg is split into a thigh
     and a shank (0.16 m each) on two fore-aft joints. Masses, lengths, the foot sphere, armature,
     damping and the effort limit are design parameters recorded in jidog8.toml. Every inertia is
     computed from the box shapes (Ixx = m (b^2 + c^2) / 12, ...). Primitive geometry only. -->
<mujoco model="jidog8">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <joint armature="0.01" damping="0.5"/>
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
  <!-- Body: 0.6 (x) x 0.3 (y) x 0.15 (z) m box, 8 kg, origin at the box centre. -->
  <body name="body" pos="0 0 0.252946">
    <freejoint name="root"/>
    <inertial pos="0 0 0" mass="8.0" diaginertia="0.075 0.255 0.3"/>
    <geom class="visual" type="box" size="0.3 0.15 0.075" rgba="0.2 0.45 0.75 1"/>
    <geom class="visual" type="box" size="0.04 0.1 0.01" pos="0.26 0 0.075" rgba="0.9 0.9 0.92 1"/>
    <geom name="body_collision" class="collision" type="box" size="0.3 0.15 0.075"/>
    <site name="imu" pos="0 0 0" size="0.01"/>
    <!-- Legs: hip axis (y) at the body's mid-height, at x = +-0.15, y = +-0.165 (0.5 and 0.55 units).
         Thigh 0.06 x 0.06 x 0.16 m, 0.3 kg; shank 0.16 m, 0.2 kg, foot sphere r 0.03 centred at its tip.
         Positive hip swings the knee backward; the knee range [-2.6, 0] bends every knee one way only,
         its apex pointing backward (all four legs alike). -->
    <body name="FL_thigh" pos="0.150 0.165 0">
      <joint name="FL_hip" axis="0 1 0" range="-1.2 1.2"/>
      <inertial pos="0 0 -0.08" mass="0.3" diaginertia="0.00073 0.00073 0.00018"/>
      <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.85 0.55 0.15 1"/>
      <body name="FL_shank" pos="0 0 -0.16">
        <joint name="FL_knee" axis="0 1 0" range="-2.6 0"/>
        <inertial pos="0 0 -0.08" mass="0.2" diaginertia="0.000486667 0.000486667 0.00012"/>
        <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.25 0.25 0.28 1"/>
        <geom name="FL_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.16"/>
        <site name="FL_foot" pos="0 0 -0.16" size="0.01"/>
      </body>
    </body>
    <body name="FR_thigh" pos="0.150 -0.165 0">
      <joint name="FR_hip" axis="0 1 0" range="-1.2 1.2"/>
      <inertial pos="0 0 -0.08" mass="0.3" diaginertia="0.00073 0.00073 0.00018"/>
      <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.85 0.55 0.15 1"/>
      <body name="FR_shank" pos="0 0 -0.16">
        <joint name="FR_knee" axis="0 1 0" range="-2.6 0"/>
        <inertial pos="0 0 -0.08" mass="0.2" diaginertia="0.000486667 0.000486667 0.00012"/>
        <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.25 0.25 0.28 1"/>
        <geom name="FR_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.16"/>
        <site name="FR_foot" pos="0 0 -0.16" size="0.01"/>
      </body>
    </body>
    <body name="HL_thigh" pos="-0.150 0.165 0">
      <joint name="HL_hip" axis="0 1 0" range="-1.2 1.2"/>
      <inertial pos="0 0 -0.08" mass="0.3" diaginertia="0.00073 0.00073 0.00018"/>
      <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.85 0.55 0.15 1"/>
      <body name="HL_shank" pos="0 0 -0.16">
        <joint name="HL_knee" axis="0 1 0" range="-2.6 0"/>
        <inertial pos="0 0 -0.08" mass="0.2" diaginertia="0.000486667 0.000486667 0.00012"/>
        <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.25 0.25 0.28 1"/>
        <geom name="HL_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.16"/>
        <site name="HL_foot" pos="0 0 -0.16" size="0.01"/>
      </body>
    </body>
    <body name="HR_thigh" pos="-0.150 -0.165 0">
      <joint name="HR_hip" axis="0 1 0" range="-1.2 1.2"/>
      <inertial pos="0 0 -0.08" mass="0.3" diaginertia="0.00073 0.00073 0.00018"/>
      <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.85 0.55 0.15 1"/>
      <body name="HR_shank" pos="0 0 -0.16">
        <joint name="HR_knee" axis="0 1 0" range="-2.6 0"/>
        <inertial pos="0 0 -0.08" mass="0.2" diaginertia="0.000486667 0.000486667 0.00012"/>
        <geom class="visual" type="box" size="0.03 0.03 0.08" pos="0 0 -0.08" rgba="0.25 0.25 0.28 1"/>
        <geom name="HR_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.16"/>
        <site name="HR_foot" pos="0 0 -0.16" size="0.01"/>
      </body>
    </body>
  </body>
  </worldbody>
  <actuator>
    <motor name="FL_hip" joint="FL_hip" ctrlrange="-25 25"/>
    <motor name="FL_knee" joint="FL_knee" ctrlrange="-25 25"/>
    <motor name="FR_hip" joint="FR_hip" ctrlrange="-25 25"/>
    <motor name="FR_knee" joint="FR_knee" ctrlrange="-25 25"/>
    <motor name="HL_hip" joint="HL_hip" ctrlrange="-25 25"/>
    <motor name="HL_knee" joint="HL_knee" ctrlrange="-25 25"/>
    <motor name="HR_hip" joint="HR_hip" ctrlrange="-25 25"/>
    <motor name="HR_knee" joint="HR_knee" ctrlrange="-25 25"/>
  </actuator>
  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>
  <keyframe>
    <!-- hip 0.8, knee -1.6: each foot straight under its hip, 2 x 0.16 cos(0.8) + 0.03 = 0.252946 m. -->
    <key name="home" qpos="0 0 0.252946 1 0 0 0  0.8 -1.6  0.8 -1.6  0.8 -1.6  0.8 -1.6"/>
  </keyframe>
</mujoco>
