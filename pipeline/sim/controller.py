"""The robot's admittance controller (thesis section 3.2) with the 2016 program's command structure.

Per control period (10 ms): calibrate the raw wrench (kuka2016 offsets), dead zone ±a on Fx
and Fy (Fig. 18; none on Tz), apply the mode (rotation: Fy := 0; translation: Tz := 0), one
Euler step of eqs. 17–19 in the flange frame, the end-effector speed limit (section 3.1), and
the destination = MEASURED current pose + velocity × dt (``destFrame.setParent(curPose)``),
clamped to the workspace. The servo (scene.py) then executes it with its lag.
"""

from __future__ import annotations

import math

from .config import RobotConfig

MODES = ("impedance", "rotation", "translation")


def dead_zone(value: float, a: float) -> float:
    """Fig. 18: zero inside ±a, shifted by a outside (continuous)."""
    if value > a:
        return value - a
    if value < -a:
        return value + a
    return 0.0


class AdmittanceController:
    """State: admittance velocities (vx, vy in the flange frame, m/s; wz, rad/s)."""

    def __init__(self, cfg: RobotConfig, servo_lag_s: float = 0.0):
        self.cfg = cfg
        self.dt = 1.0 / cfg.control_hz
        self.vx = self.vy = self.wz = 0.0
        # Section 3.1 limits the END-EFFECTOR speed. The servo realizes only the fraction
        # 1 - exp(-dt/lag) of each commanded step, so the admittance velocity that would move
        # the flange at the limit is max_speed / fraction; that is where it is clamped.
        fraction = 1.0 - math.exp(-self.dt / servo_lag_s) if servo_lag_s > 0 else 1.0
        self.max_command_speed = cfg.max_speed_m_s / fraction

    def step(self, wrench_raw, mode: str, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """Destination (x, y, yaw) in the base frame for the measured pose ``x, y, yaw``.

        ``wrench_raw`` = [fx, fy, fz, tx, ty, tz] as the robot reports it (before calibration).
        """
        c, dt = self.cfg, self.dt
        a = c.dead_zone_n
        fx = wrench_raw[0] + c.calibration_fx
        fx = fx - a if fx > a else (fx + a if fx < -a else 0.0)  # dead_zone(), inlined (hot loop)
        fy = wrench_raw[1] + c.calibration_fy
        fy = fy - a if fy > a else (fy + a if fy < -a else 0.0)
        tz = wrench_raw[5]
        if mode == "rotation":
            fy = 0.0
        elif mode == "translation":
            tz = 0.0
        elif mode != "impedance":
            raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
        # eqs. 17-19: acceleration from the previous velocity, then velocity, then displacement.
        # Only the force is zeroed by a mode (as in the thesis): a velocity left from the other
        # mode decays with m/b = 0.25 s (Table 2).
        vx = self.vx + (fx - c.b_x * self.vx) / c.m_x * dt
        vy = self.vy + (fy - c.b_y * self.vy) / c.m_y * dt
        wz = self.wz + (tz - c.c_z * self.wz) / c.i_z * dt
        limit = self.max_command_speed
        if vx * vx + vy * vy > limit * limit:
            speed = math.hypot(vx, vy)
            vx, vy = vx * limit / speed, vy * limit / speed
        cy, sy = math.cos(yaw), math.sin(yaw)
        dest_x = x + (cy * vx - sy * vy) * dt
        dest_y = y + (sy * vx + cy * vy) * dt
        dest_yaw = yaw + wz * dt
        lo, hi = c.workspace_x
        if not lo <= dest_x <= hi:
            dest_x, vx, vy = min(max(dest_x, lo), hi), 0.0, 0.0
        lo, hi = c.workspace_y
        if not lo <= dest_y <= hi:
            dest_y, vx, vy = min(max(dest_y, lo), hi), 0.0, 0.0
        lo, hi = c.workspace_yaw
        if not lo <= dest_yaw <= hi:
            dest_yaw, wz = min(max(dest_yaw, lo), hi), 0.0
        self.vx, self.vy, self.wz = vx, vy, wz
        return dest_x, dest_y, dest_yaw
