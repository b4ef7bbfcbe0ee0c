<!-- Ji-Dog, 4-joint version, written for stridelab from the proportions in FACTS.md ("Ji-Dog").
     Ji-Dog has no hardware: the published description is in simulator units (body 1.0 x 2.0 x 0.5,
     legs 0.2 x 0.2 x 0.5 at (+-0.55, +-0.5, 0.25), long side along y). Here it is turned so the long
     side is x (stridelab: x forward, z up) and scaled at 0.3 m per unit. Masses, the foot sphere,
     armature and the effort limit are design parameters recorded in jidog4.toml. Every inertia is
     computed from the box shapes (Ixx = m (b^2 + c^2) / 12, ...). Primitive geometry only. -->
<mujoco model="jidog4">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <joint armature="0.01" damping="5"/>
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
  <body name="body" pos="0 0 0.18">
    <freejoint name="root"/>
    <inertial pos="0 0 0" mass="8.0" diaginertia="0.075 0.255 0.3"/>
    <geom class="visual" type="box" size="0.3 0.15 0.075" rgba="0.2 0.45 0.75 1"/>
    <geom class="visual" type="box" size="0.04 0.1 0.01" pos="0.26 0 0.075" rgba="0.9 0.9 0.92 1"/>
    <geom name="body_collision" class="collision" type="box" size="0.3 0.15 0.075"/>
    <site name="imu" pos="0 0 0" size="0.01"/>
    <!-- Legs: hip axis (y) at the body's mid-height, at x = +-0.15, y = +-0.165 (0.5 and 0.55 units);
         0.06 x 0.06 x 0.15 m box, 0.5 kg, hanging from the hip; foot sphere r 0.03 centred at its tip. -->
    <body name="FL_leg" pos="0.15 0.165 0">
      <joint name="FL_hip" axis="0 1 0" range="-0.5236 0.5236"/>
      <inertial pos="0 0 -0.075" mass="0.5" diaginertia="0.0010875 0.0010875 0.0003"/>
      <geom class="visual" type="box" size="0.03 0.03 0.075" pos="0 0 -0.075" rgba="0.85 0.55 0.15 1"/>
      <geom name="FL_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.15"/>
      <site name="FL_foot" pos="0 0 -0.15" size="0.01"/>
    </body>
    <body name="FR_leg" pos="0.15 -0.165 0">
      <joint name="FR_hip" axis="0 1 0" range="-0.5236 0.5236"/>
      <inertial pos="0 0 -0.075" mass="0.5" diaginertia="0.0010875 0.0010875 0.0003"/>
      <geom class="visual" type="box" size="0.03 0.03 0.075" pos="0 0 -0.075" rgba="0.85 0.55 0.15 1"/>
      <geom name="FR_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.15"/>
      <site name="FR_foot" pos="0 0 -0.15" size="0.01"/>
    </body>
    <body name="HL_leg" pos="-0.15 0.165 0">
      <joint name="HL_hip" axis="0 1 0" range="-0.5236 0.5236"/>
      <inertial pos="0 0 -0.075" mass="0.5" diaginertia="0.0010875 0.0010875 0.0003"/>
      <geom class="visual" type="box" size="0.03 0.03 0.075" pos="0 0 -0.075" rgba="0.85 0.55 0.15 1"/>
      <geom name="HL_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.15"/>
      <site name="HL_foot" pos="0 0 -0.15" size="0.01"/>
    </body>
    <body name="HR_leg" pos="-0.15 -0.165 0">
      <joint name="HR_hip" axis="0 1 0" range="-0.5236 0.5236"/>
      <inertial pos="0 0 -0.075" mass="0.5" diaginertia="0.0010875 0.0010875 0.0003"/>
      <geom class="visual" type="box" size="0.03 0.03 0.075" pos="0 0 -0.075" rgba="0.85 0.55 0.15 1"/>
      <geom name="HR_foot" class="foot" type="sphere" size="0.03" pos="0 0 -0.15"/>
      <site name="HR_foot" pos="0 0 -0.15" size="0.01"/>
    </body>
  </body>
  </worldbody>
  <actuator>
    <motor name="FL_hip" joint="FL_hip" ctrlrange="-20 20"/>
    <motor name="FR_hip" joint="FR_hip" ctrlrange="-20 20"/>
    <motor name="HL_hip" joint="HL_hip" ctrlrange="-20 20"/>
    <motor name="HR_hip" joint="HR_hip" ctrlrange="-20 20"/>
  </actuator>
  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>
  <keyframe>
    <!-- Legs vertical: foot centre 0.15 m below the hip plus the 0.03 m sphere radius. -->
    <key name="home" qpos="0 0 0.18 1 0 0 0  0 0 0 0"/>
  </keyframe>
</mujoco>
