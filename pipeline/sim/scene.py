"""The MJCF scene: a flange moving in the horizontal plane, the board welded to it at R.

The flange has three joints (x, y, yaw) in the base frame and no vertical freedom: the thesis'
robot is stiff vertically (section 3.2), modelled here as rigid. Each joint is driven by a
position actuator whose set-point follows the control input (the SmartServo destination) as a
first-order lag (``timeconst``: MuJoCo's ``filterexact`` dynamics), tracked by a critically
damped PD of ``servo.bandwidth_hz``. The board is a child body without joints; the force and
torque sensors on its site ``grip_robot`` report the wrench the flange exerts on the board,
about R, in the board's (= flange) frame. The site stays at the flange origin R while the board
itself (geom, inertia, the person's grip ``grip_person``) hangs ``board.grip_offset_m`` below it,
so forces along the board make torques about R through physics alone. The person acts at
``grip_person`` through ``xfrc_applied`` (which, unlike ``qfrc_applied``, the sensors see); the
centre of mass lies level with H, so the loop's horizontal moment arm from it to H is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from pipeline.sim.config import SimConfig


def board_inertia(cfg: SimConfig) -> tuple[float, float, float]:
    """Principal moments (kg·m²) of the solid box about its centre, axes along (L, width, thickness)."""
    b = cfg.board
    m, L, w, h = b.mass_kg, b.length_m, b.width_m, b.thickness_m
    return (m * (w * w + h * h) / 12, m * (L * L + h * h) / 12, m * (L * L + w * w) / 12)


def servo_gains(mass: float, bandwidth_hz: float) -> tuple[float, float]:
    """kp, kv of a critically damped PD with natural frequency ``bandwidth_hz`` on ``mass``."""
    omega = 2 * math.pi * bandwidth_hz
    return mass * omega * omega, 2 * mass * omega


def build_mjcf(cfg: SimConfig) -> str:
    """MJCF text of the testbed for ``cfg``."""
    b, s = cfg.board, cfg.servo
    ixx, iyy, izz = board_inertia(cfg)
    half = b.length_m / 2
    dz = -b.grip_offset_m  # the board's axis below R; a vertical offset leaves the yaw inertia as is
    linear_mass = b.mass_kg + s.flange_mass_kg
    yaw_inertia = izz + b.mass_kg * half * half + s.flange_inertia_kg_m2
    kp_lin, kv_lin = servo_gains(linear_mass, s.bandwidth_hz)
    kp_yaw, kv_yaw = servo_gains(yaw_inertia, s.bandwidth_hz)
    lag = f' timeconst="{s.lag_s!r}"' if s.lag_s > 0 else ""
    lag_yaw = f' timeconst="{s.lag_yaw_s!r}"' if s.lag_yaw_s > 0 else ""
    fi = s.flange_inertia_kg_m2
    return f"""<mujoco model="comanipulation_board">
  <compiler angle="radian"/>
  <option timestep="{s.physics_dt_s!r}" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <body name="flange" pos="0 0 {b.height_m!r}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{s.flange_mass_kg!r}" diaginertia="{fi!r} {fi!r} {fi!r}"/>
      <body name="board">
        <inertial pos="{half!r} 0 {dz!r}" mass="{b.mass_kg!r}" diaginertia="{ixx!r} {iyy!r} {izz!r}"/>
        <geom type="box" pos="{half!r} 0 {dz!r}" size="{half!r} {b.width_m / 2!r} {b.thickness_m / 2!r}" rgba="0.7 0.5 0.3 1"/>
        <site name="grip_robot" pos="0 0 0"/>
        <site name="grip_person" pos="{b.length_m!r} 0 {dz!r}"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_x" joint="x" kp="{kp_lin!r}" kv="{kv_lin!r}"{lag}/>
    <position name="servo_y" joint="y" kp="{kp_lin!r}" kv="{kv_lin!r}"{lag}/>
    <position name="servo_yaw" joint="yaw" kp="{kp_yaw!r}" kv="{kv_yaw!r}"{lag_yaw}/>
  </actuator>
  <sensor>
    <force name="grip_force" site="grip_robot"/>
    <torque name="grip_torque" site="grip_robot"/>
  </sensor>
</mujoco>
"""


@dataclass(frozen=True)
class Scene:
    """A compiled model and the ids the loop needs."""

    model: mujoco.MjModel
    board_id: int
    substeps: int  # physics steps per control period

    def new_data(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> mujoco.MjData:
        """Fresh state at rest at flange pose (x, y, yaw), servo set-points on the pose."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = (x, y, yaw)
        data.ctrl[:] = (x, y, yaw)
        for actuator, value in enumerate((x, y, yaw)):
            address = self.model.actuator_actadr[actuator]
            if address >= 0:  # -1: no lag on that axis, so no filter state
                data.act[address] = value
        mujoco.mj_forward(self.model, data)
        return data


def build_scene(cfg: SimConfig) -> Scene:
    model = mujoco.MjModel.from_xml_string(build_mjcf(cfg))
    substeps = round(1.0 / (cfg.robot.control_hz * cfg.servo.physics_dt_s))
    return Scene(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "board"), substeps)
