"""A quadruped written for the tests, unlike LittleDog: a long, narrow, heavier body on short legs
with the knees all bending backward. Nothing about it lives in the package."""
from pathlib import Path

LEG = """
    <body name="{n}_hip" pos="{x} {y} 0">
      <joint name="{n}_abduct" axis="1 0 0" range="-0.5 0.5"/>
      <inertial pos="0 0 0" mass="0.15" diaginertia="6e-5 6e-5 6e-5"/>
      <body name="{n}_thigh" pos="0 {yo} 0">
        <joint name="{n}_swing" axis="0 1 0" range="-2 2"/>
        <inertial pos="0 0 -0.05" mass="0.25" diaginertia="2.2e-4 2.2e-4 2e-5"/>
        <geom class="visual" type="capsule" size="0.014" fromto="0 0 0 0 0 -0.1"/>
        <body name="{n}_shin" pos="0 0 -0.1">
          <joint name="{n}_bend" axis="0 1 0" range="0.1 2.6"/>
          <inertial pos="0 0 -0.05" mass="0.1" diaginertia="9e-5 9e-5 5e-6"/>
          <geom class="visual" type="capsule" size="0.01" fromto="0 0 0 0 0 -0.1"/>
          <geom name="{n}_toe" type="sphere" size="0.015" pos="0 0 -0.1" contype="1" conaffinity="0" friction="1"/>
          <site name="{n}_toe" pos="0 0 -0.1"/>
        </body>
      </body>
    </body>"""

MJCF = """<mujoco model="longdog">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default><joint armature="0.002" damping="0.02"/>
    <default class="visual"><geom contype="0" conaffinity="0" density="0"/></default></default>
  <worldbody>
    <body name="chassis" pos="0 0 0.3">
      <freejoint/>
      <inertial pos="0 0 0" mass="3.0" diaginertia="0.004 0.035 0.037"/>
      <geom name="chassis" type="box" size="0.19 0.05 0.03" contype="1" conaffinity="0"/>
      <site name="imu"/>
      {legs}
    </body>
  </worldbody>
  <actuator>{motors}</actuator>
  <sensor><gyro name="imu_gyro" site="imu"/><accelerometer name="imu_acc" site="imu"/></sensor>
  <keyframe><key name="home" qpos="0 0 {h} 1 0 0 0 {joints}"/></keyframe>
</mujoco>"""

HOME = {"abduct": 0.0, "swing": -0.7, "bend": 1.4}   # knees behind the hips, feet under them


def write_longdog(folder: Path) -> Path:
    import numpy as np
    legs = [("LF", 0.17, 0.05, 0.02), ("RF", 0.17, -0.05, -0.02), ("LH", -0.17, 0.05, 0.02), ("RH", -0.17, -0.05, -0.02)]
    names = [f"{n}_{j}" for n, *_ in legs for j in ("abduct", "swing", "bend")]
    height = 0.1 * np.cos(HOME["swing"]) + 0.1 * np.cos(HOME["swing"] + HOME["bend"]) + 0.015
    (folder / "longdog.xml").write_text(MJCF.format(
        legs="".join(LEG.format(n=n, x=x, y=y, yo=yo) for n, x, y, yo in legs),
        motors="".join(f'<motor joint="{j}" ctrlrange="-6 6"/>' for j in names),
        h=f"{height:.6f}", joints=" ".join(str(HOME[j.split('_')[1]]) for j in names)))
    joints = ",\n".join(f'  {{ name = "{j}", home = {HOME[j.split("_")[1]]}, kp = 20.0, kd = 0.5, effort = 6.0 }}'
                        for j in names)
    feet = ",\n".join(f'  {{ name = "{n}", site = "{n}_toe", geom = "{n}_toe", type = "point", radius = 0.015, '
                      f'joints = ["{n}_abduct", "{n}_swing", "{n}_bend"] }}' for n, *_ in legs)
    (folder / "longdog.toml").write_text(f'''name = "longdog"
mjcf = "longdog.xml"
kind = "quadruped"
base_body = "chassis"
imu_site = "imu"
nominal_base_height = {height:.6f}
fall_height = 0.07
timestep = 0.001
joints = [
{joints}
]
feet = [
{feet}
]
[gaits.trot]
period = 0.3
duty = 0.5
nominal_vx = 0.3
[limits]
max_vx = 0.6
''')
    return folder / "longdog.toml"
