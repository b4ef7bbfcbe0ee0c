"""Adding a robot needs no change to the package: a spec file path works wherever a name does.

The robot here is written inside the test (its own MJCF and spec), unlike any built-in one: a
small two-legged-pair "crab" quadruped with sideways-splayed legs.
"""
import numpy as np

from stridelab.cli import main
from stridelab.envs import Simulator
from stridelab.models import JointCommand, load_robot

LEG = """
    <body name="{n}_hip" pos="{x} {y} 0">
      <joint name="{n}_hip" axis="1 0 0" range="-1 1"/>
      <inertial pos="0 0 -0.04" mass="0.08" diaginertia="5e-5 5e-5 5e-6"/>
      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.08"/>
      <body name="{n}_shank" pos="0 0 -0.08">
        <joint name="{n}_knee" axis="0 1 0" range="-2 2"/>
        <inertial pos="0 0 -0.04" mass="0.05" diaginertia="3e-5 3e-5 3e-6"/>
        <geom class="visual" type="capsule" size="0.006" fromto="0 0 0 0 0 -0.08"/>
        <geom name="{n}_foot" type="sphere" size="0.01" pos="0 0 -0.08" contype="1" conaffinity="0"/>
        <site name="{n}_foot" pos="0 0 -0.08"/>
      </body>
    </body>"""

MJCF = """<mujoco model="crab">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>
  <default><joint armature="0.0005" damping="0.01"/>
    <default class="visual"><geom contype="0" conaffinity="0" density="0"/></default></default>
  <worldbody>
    <body name="torso" pos="0 0 0.2">
      <freejoint/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.002 0.002 0.003"/>
      <geom name="torso" type="box" size="0.08 0.1 0.02" contype="1" conaffinity="0"/>
      <site name="imu"/>
      {legs}
    </body>
  </worldbody>
  <actuator>{motors}</actuator>
  <sensor><gyro name="imu_gyro" site="imu"/><accelerometer name="imu_acc" site="imu"/></sensor>
  <keyframe><key name="home" qpos="0 0 {h} 1 0 0 0 {joints}"/></keyframe>
</mujoco>"""


def write_crab(folder):
    legs = [("A", 0.06, 0.12), ("B", 0.06, -0.12), ("C", -0.06, 0.12), ("D", -0.06, -0.12)]
    names = [f"{n}_{j}" for n, _, _ in legs for j in ("hip", "knee")]
    (folder / "crab.xml").write_text(MJCF.format(
        legs="".join(LEG.format(n=n, x=x, y=y) for n, x, y in legs),
        motors="".join(f'<motor joint="{j}" ctrlrange="-2 2"/>' for j in names),
        h=0.17, joints=" ".join("0" for _ in names)))
    joints = ",\n".join(f'  {{ name = "{j}", home = 0.0, kp = 8.0, kd = 0.2, effort = 2.0 }}' for j in names)
    feet = ",\n".join(f'  {{ name = "{n}", site = "{n}_foot", geom = "{n}_foot", type = "point", radius = 0.01, '
                      f'joints = ["{n}_hip", "{n}_knee"] }}' for n, _, _ in legs)
    (folder / "crab.toml").write_text(f'''name = "crab"
mjcf = "crab.xml"
kind = "quadruped"
base_body = "torso"
imu_site = "imu"
nominal_base_height = 0.17
fall_height = 0.08
timestep = 0.001
joints = [
{joints}
]
feet = [
{feet}
]
''')
    return folder / "crab.toml"


def test_a_spec_path_loads_simulates_and_runs_the_cli(tmp_path, capsys):
    spec = write_crab(tmp_path)
    robot = load_robot(str(spec))
    assert robot.name == "crab" and robot.spec.n_joints == 8
    sim = Simulator(robot)
    sim.step(JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd), 1000)
    assert sim.fell() is None
    assert np.all(sim.state().foot_contact)
    assert main(["stand", "--robot", str(spec), "--seconds", "0.5"]) == 0
