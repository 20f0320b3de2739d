"""The robot's admittance controller (thesis section 3.2) with the 2016 program's command structure.

Per control period (10 ms): calibrate the raw wrench (kuka2016 offsets), dead zone ±a on Fx
and Fy (Fig. 18; none on Tz), apply the mode (rotation: Fy := 0; translation: Tz := 0), one
Euler step of eqs. 17–19 in the flange frame, the end-effector speed limit (section 3.1), and
the destination = MEASURED current pose + velocity × dt (``destFrame.setParent(curPose)``),
clamped to the workspace. The servo (scene.py) then executes it with its lag. A servo dead time,
if configured (identified from the real log, off by default), is applied here: each step is
taken with the velocity of that long ago.
"""

from __future__ import annotations

import math
from collections import deque

from pipeline.sim.config import RobotConfig, ServoConfig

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

    def __init__(self, cfg: RobotConfig, servo: ServoConfig | None = None):
        """``servo``: its x/y lag sets the speed limit's clamp, its dead times delay the steps
        (default: no lag, no dead time)."""
        self.cfg = cfg
        self.dt = 1.0 / cfg.control_hz
        self.vx = self.vy = self.wz = 0.0
        servo_lag_s = servo.lag_s if servo else 0.0
        # Velocities of the last steps, oldest first; each step moves by the oldest one.
        self._delayed_xy = deque([(0.0, 0.0)] * round(servo.dead_time_s * cfg.control_hz) if servo else [])
        self._delayed_yaw = deque([0.0] * round(servo.dead_time_yaw_s * cfg.control_hz) if servo else [])
        # Section 3.1 limits the END-EFFECTOR speed. The servo realizes only the fraction
        # 1 - exp(-dt/lag) of each commanded step, so the admittance velocity that would move
        # the flange at the limit is max_speed / fraction; that is where it is clamped.
        fraction = 1.0 - math.exp(-self.dt / servo_lag_s) if servo_lag_s > 0 else 1.0
        self.max_command_speed = cfg.max_speed_m_s / fraction
        # the constants of step() in one tuple: one unpack instead of a dozen attribute lookups
        self._constants = (
            cfg.dead_zone_n,
            cfg.calibration_fx,
            cfg.calibration_fy,
            cfg.b_x,
            cfg.m_x,
            cfg.b_y,
            cfg.m_y,
            cfg.c_z,
            cfg.i_z,
            *cfg.workspace_x,
            *cfg.workspace_y,
            *cfg.workspace_yaw,
        )

    def set_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Start moving: the admittance state, and the steps already under way, at this velocity."""
        self.vx, self.vy, self.wz = vx, vy, wz
        self._delayed_xy = deque([(vx, vy)] * len(self._delayed_xy))
        self._delayed_yaw = deque([wz] * len(self._delayed_yaw))

    def step(self, wrench_raw, mode: str, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """Destination (x, y, yaw) in the base frame for the measured pose ``x, y, yaw``.

        ``wrench_raw`` = [fx, fy, fz, tx, ty, tz] as the robot reports it (before calibration).
        """
        a, cal_fx, cal_fy, b_x, m_x, b_y, m_y, c_z, i_z, x_lo, x_hi, y_lo, y_hi, yaw_lo, yaw_hi = self._constants
        dt = self.dt
        fx = wrench_raw[0] + cal_fx
        fx = fx - a if fx > a else (fx + a if fx < -a else 0.0)  # dead_zone(), inlined (hot loop)
        fy = wrench_raw[1] + cal_fy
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
        vx, vy, wz = self.vx, self.vy, self.wz
        vx = vx + (fx - b_x * vx) / m_x * dt
        vy = vy + (fy - b_y * vy) / m_y * dt
        wz = wz + (tz - c_z * wz) / i_z * dt
        limit = self.max_command_speed
        if vx * vx + vy * vy > limit * limit:
            speed = math.hypot(vx, vy)
            vx, vy = vx * limit / speed, vy * limit / speed
        step_x, step_y, step_yaw = vx, vy, wz
        if self._delayed_xy:  # the dead time: step with the oldest velocity, queue this one
            self._delayed_xy.append((vx, vy))
            step_x, step_y = self._delayed_xy.popleft()
        if self._delayed_yaw:
            self._delayed_yaw.append(wz)
            step_yaw = self._delayed_yaw.popleft()
        cy, sy = math.cos(yaw), math.sin(yaw)
        dest_x = x + (cy * step_x - sy * step_y) * dt
        dest_y = y + (sy * step_x + cy * step_y) * dt
        dest_yaw = yaw + step_yaw * dt
        x_out, y_out = not x_lo <= dest_x <= x_hi, not y_lo <= dest_y <= y_hi
        if x_out or y_out:
            # the workspace stops the flange on the base axis that left it, not on the other: the
            # admittance velocity's component along that axis is zeroed (in the base frame)
            bx, by = cy * vx - sy * vy, sy * vx + cy * vy
            if x_out:
                dest_x, bx = min(max(dest_x, x_lo), x_hi), 0.0
            if y_out:
                dest_y, by = min(max(dest_y, y_lo), y_hi), 0.0
            vx, vy = cy * bx + sy * by, -sy * bx + cy * by
        if not yaw_lo <= dest_yaw <= yaw_hi:
            dest_yaw, wz = min(max(dest_yaw, yaw_lo), yaw_hi), 0.0
        self.vx, self.vy, self.wz = vx, vy, wz
        return dest_x, dest_y, dest_yaw
