"""What the Rerun viewer shows of a recording and from where: the default layout, the 3D scene, the eye, the colours.

:func:`build_blueprint` is the default layout of every recording written by
:mod:`pipeline.report.recording`: the plane on the left, the thesis' time series on the right (the
wrench, the log-likelihoods, the decision against the intent, the robot mode; thesis Figs. 29–32).
:class:`Scene` places the board and both grips (R, the robot's; H, the person's) from the trial's
poses; without ``object_pose`` (recorded trials) the board is placed from the flange pose: R at one
end, the board along the flange +x axis (thesis section 3.1: the board is 571 mm long).

The 3D view opens on an eye set from the scene (:func:`scene_eye`: both grips' whole paths, the board,
the force arrows), so all of it is in frame; every time series colour is readable on the viewer's dark
plot background.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import polars as pl
import rerun.blueprint as rrb

from pipeline.core.trial import TrialData
from pipeline.core.thesis import BOARD_LENGTH_M

BOARD_SIZE_M = (BOARD_LENGTH_M, 0.089, 0.050)  # the thesis' board: 571 x 89 x 50 mm
NOTES_ENTITY = "/notes/not_recorded"
# The 3D eye: looking at the centre of the scene's extent from this direction (robot's base frame:
# from behind-left of the robot, above), as close as keeps every corner of the extent in frame for the
# viewer's default field of view (re_view_spatial: 55° vertical) in a view EYE_ASPECT wide per unit
# height (the default layout's 3D view at 1600 x 1000 is about 0.87), with EYE_MARGIN to spare.
EYE_DIRECTION = (-0.55, -0.65, 0.75)
EYE_FOV_Y_DEG = 55.0
EYE_ASPECT = 0.8
EYE_MARGIN = 1.15
EYE_MIN_HALF_SIZE_M = 0.3

# One colour per role, reused by every view (RGBA). Time series are drawn on the viewer's dark plot
# background (PLOT_BACKGROUND, measured on a 0.41 screenshot), so every series colour keeps a contrast
# ratio of at least 3 against it (tests check), the intent the most; the 3D view is light (BACKGROUND_3D).
PLOT_BACKGROUND = (18, 18, 18)
BACKGROUND_3D = (250, 250, 250)
COLOR_ROBOT = (31, 119, 180, 255)
COLOR_PERSON = (255, 127, 14, 255)
COLOR_BOARD = (196, 164, 120, 255)
COLOR_INTENT = (235, 235, 235, 255)
COLOR_DECISION = (214, 39, 40, 255)
# Online decisions recorded on the robot, one colour each (in the order of their column names).
COLORS_ONLINE = ((148, 103, 189, 255), (23, 190, 207, 255), (188, 189, 34, 255), (247, 129, 191, 255))
COLOR_MODE = (44, 160, 44, 255)
WRENCH_COLORS = {"fx": (31, 119, 180, 255), "fy": (255, 127, 14, 255), "tz": (44, 160, 44, 255), "ty": (148, 103, 189, 255)}
WRENCH_UNITS = {"fx": "N", "fy": "N", "tz": "N·m", "ty": "N·m"}


# --------------------------------------------------------------------------------------------
# Blueprint


def build_blueprint(
    title: str = "", with_likelihoods: bool = True, eye: "Eye | None" = None, not_recorded: dict[str, str] | None = None
) -> rrb.Blueprint:
    """The default layout: the plane on the left, the thesis' time series on the right.

    ``eye`` places the 3D view's camera (from :func:`scene_eye`; ``None`` leaves it to the viewer);
    the log-likelihood view is there only ``with_likelihoods``; ``not_recorded`` (series → why, from
    :func:`pipeline.report.recording.not_recorded`) says so where the series would be: the robot-mode
    slot shows the note (``/notes/not_recorded``) instead of an empty plot, and the decision view's name
    says the intent is not recorded.
    """
    not_recorded = not_recorded or {}
    decision_axis = rrb.ScalarAxis(range=(-0.1, 1.1), zoom_lock=True)
    eye_controls = (
        None
        if eye is None
        else rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=eye.position, look_target=eye.look_target, eye_up=(0.0, 0.0, 1.0))
    )
    if "mode" in not_recorded:
        mode_view = rrb.TextDocumentView(name="Robot mode: not recorded", origin=NOTES_ENTITY)
    else:
        mode_view = rrb.TimeSeriesView(name="Robot mode (0 translation, 0.5 impedance, 1 rotation)", origin="/mode", axis_y=decision_axis)
    decision_name = "Decision vs intent (0 = translation, 1 = rotation)"
    if "intent" in not_recorded:
        decision_name = "Decisions (0 = translation, 1 = rotation); intent not recorded"
    series = [
        rrb.Horizontal(
            rrb.TimeSeriesView(name="Fx (N)", origin="/wrench/fx"),
            rrb.TimeSeriesView(name="Fy (N)", origin="/wrench/fy"),
        ),
        rrb.Horizontal(
            rrb.TimeSeriesView(name="Tz (N·m)", origin="/wrench/tz"),
            rrb.TimeSeriesView(name="Ty (N·m)", origin="/wrench/ty"),
        ),
    ]
    if with_likelihoods:
        series.append(rrb.TimeSeriesView(name="Log-likelihoods ln p(O | λ)", origin="/likelihood"))
    series.append(rrb.TimeSeriesView(name=decision_name, origin="/decision", axis_y=decision_axis))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    name=f"Plane {title}".strip(),
                    origin="/world",
                    background=BACKGROUND_3D + (255,),
                    line_grid=True,
                    eye_controls=eye_controls,
                ),
                mode_view,
                row_shares=[3, 1],
            ),
            rrb.Vertical(*series),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


# --------------------------------------------------------------------------------------------
# Pure helpers: arrays of the 3D scene


def _planar_quaternion(yaw: np.ndarray) -> np.ndarray:
    zeros = np.zeros_like(yaw)
    return np.column_stack([zeros, zeros, np.sin(yaw / 2), np.cos(yaw / 2)])


def _asof_index(sample_ns: np.ndarray, at_ns: np.ndarray) -> np.ndarray:
    """Index of the latest sample at or before each time (clipped to the first sample)."""
    return np.clip(np.searchsorted(sample_ns, at_ns, side="right") - 1, 0, len(sample_ns) - 1)


class Scene:
    """Board and grip positions, at the rate they were recorded (100 Hz) or at the frames' ticks."""

    def __init__(self, trial: TrialData | None, frames: pl.DataFrame, t0_ns: int):
        half = BOARD_SIZE_M[0] / 2
        if trial is not None and len(trial.pose):
            t_ns = trial.pose.t_ns
            robot = trial.pose.position
            yaw = trial.pose.yaw()
        else:
            t_ns = t0_ns + np.round(frames["t_s"].to_numpy() * 1e9).astype(np.int64)
            robot = np.column_stack([frames["x"].to_numpy(), frames["y"].to_numpy(), np.zeros(frames.height)])
            yaw = frames["yaw"].to_numpy()
        self.robot_t_ns = t_ns
        self.robot = robot
        if trial is not None and trial.object_pose is not None and len(trial.object_pose):
            self.board_t_ns = trial.object_pose.t_ns
            self.board_centre = trial.object_pose.position
            self.board_quaternion = trial.object_pose.orientation
            board_yaw = trial.object_pose.yaw()
        else:
            # Recorded trials: R grips one end, the board runs along the flange +x axis.
            self.board_t_ns = t_ns
            self.board_centre = robot + half * np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])
            self.board_quaternion = _planar_quaternion(yaw)
            board_yaw = yaw
        self.person = self.board_centre + half * np.column_stack([np.cos(board_yaw), np.sin(board_yaw), np.zeros_like(board_yaw)])

    def robot_at(self, at_ns: np.ndarray) -> np.ndarray:
        return self.robot[_asof_index(self.robot_t_ns, at_ns)]

    def person_at(self, at_ns: np.ndarray) -> np.ndarray:
        return self.person[_asof_index(self.board_t_ns, at_ns)]


@dataclass(frozen=True)
class Eye:
    """Where the 3D view's camera opens: ``position`` looking at ``look_target``; ``lo``, ``hi`` the box around
    the points it frames (for a reader; not sent to the viewer)."""

    position: tuple[float, float, float]
    look_target: tuple[float, float, float]
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


def scene_points(scene: Scene, arrow_tips: Sequence[np.ndarray] = ()) -> np.ndarray:
    """What the 3D view must show, shape (n, 3): both grips' whole paths (the board lies between them),
    the board's centre, and the tips of the force arrows up to the 99th percentile of their length (one
    spike must not shrink the rest).
    """
    points = [scene.robot, scene.person, scene.board_centre]
    for bases, tips in arrow_tips:
        bases, tips = np.asarray(bases, dtype=np.float64), np.asarray(tips, dtype=np.float64)
        length = np.linalg.norm(tips - bases, axis=1)
        keep = np.isfinite(length)
        if keep.any():
            keep &= length <= np.percentile(length[keep], 99)
            points.append(tips[keep])
    points = np.vstack(points)
    return points[np.isfinite(points).all(axis=1)]


def _eye_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.asarray(EYE_DIRECTION, dtype=np.float64)
    d = d / np.linalg.norm(d)
    right = np.cross(-d, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    return d, right, np.cross(right, -d)


def scene_eye(points: np.ndarray) -> Eye:
    """An orbital eye from EYE_DIRECTION on the scene's ``points`` (n, 3), all of them in frame.

    The look target is the middle of the points' extent across the view (their bounding box's centre,
    moved sideways and up so the extent is centred on screen). A point p (relative to the target), seen
    from distance D along the unit direction d, has depth D − p·d and offsets p·right, p·up; it is in
    frame when each offset is at most depth · tan(half field of view) in that direction. D is the least
    distance that holds for every point, times EYE_MARGIN; a scene smaller than EYE_MIN_HALF_SIZE_M is
    framed as if it were that large.
    """
    points = np.asarray(points, dtype=np.float64)
    lo, hi = points.min(axis=0), points.max(axis=0)
    d, right, up = _eye_axes()
    centre = (lo + hi) / 2
    across, upward = (points - centre) @ right, (points - centre) @ up
    centre = centre + right * (across.max() + across.min()) / 2 + up * (upward.max() + upward.min()) / 2
    rel = points - centre
    tan_v = np.tan(np.radians(EYE_FOV_Y_DEG) / 2)
    tan_h = tan_v * EYE_ASPECT
    need = rel @ d + np.maximum(np.abs(rel @ right) / tan_h, np.abs(rel @ up) / tan_v)
    distance = max(float(need.max()), EYE_MIN_HALF_SIZE_M / tan_h)
    position = centre + EYE_MARGIN * distance * d

    def rounded(v: np.ndarray) -> tuple[float, float, float]:
        return tuple(round(float(x), 6) for x in v)  # type: ignore[return-value]

    return Eye(rounded(position), rounded(centre), rounded(lo), rounded(hi))


def in_frame(eye: Eye, points: np.ndarray, aspect: float = EYE_ASPECT) -> np.ndarray:
    """Whether each point (n, 3) projects inside the view of ``eye`` (EYE_FOV_Y_DEG, ``aspect``), in front of it."""
    position, target = np.asarray(eye.position), np.asarray(eye.look_target)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points, dtype=np.float64) - position
    depth = rel @ forward
    tan_v = np.tan(np.radians(EYE_FOV_Y_DEG) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (depth > 0) & (np.abs(rel @ right) <= depth * tan_v * aspect) & (np.abs(rel @ up) <= depth * tan_v)
