"""The person's intended movement (thesis section 3.5): an attempt (which path, which way, how fast) and the
path it plans from the board's pose, with a minimum-jerk progress along it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.sim.config import ProtocolConfig

INTENT_PATHS = ("rotation", "translation", "combined")


@dataclass(frozen=True)
class Attempt:
    """One movement: ``path`` in INTENT_PATHS, ``direction`` +1 (forward, right hand) or −1 (back, left).

    ``speed``: rad/s for rotation, m/s for translation; a combined path uses ``speed`` for its
    translation and ``rotation_speed`` for its rotation. ``pause_before_s``: rest before it.
    """

    path: str
    direction: int
    hand: str
    speed: float
    pause_before_s: float
    rotation_speed: float = 0.0
    patience_s: float | None = None  # None: the subject's own patience (a task); set: a data-collection attempt
    # "self_selected": the person's own speed (``speed`` drawn around Table 21's self-selected mean);
    # "fast" / "slow": the speed they were asked for (section 4.5)
    setting: str = "self_selected"


def min_jerk(tau: float) -> float:
    """Normalised minimum-jerk position for normalised time ``tau`` in [0, 1]."""
    if tau <= 0.0:
        return 0.0
    if tau >= 1.0:
        return 1.0
    return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))


class IntendedPath:
    """Where the person wants H and the board's yaw, as a function of path progress s in [0, 1].

    Segments are translations (along the board's lateral axis at their start) and rotations
    about R. ``kinds`` name the intent of each segment; lengths are in metres of H travel so
    that one minimum-jerk profile runs over the whole path without stopping at the joints.
    """

    def __init__(self, segments: list[tuple[str, float]], r_x: float, r_y: float, yaw: float, lever: float, duration: float):
        self.lever = lever
        self.duration = duration
        self.pieces = []  # (kind, start arc, length, R x, R y, yaw at start, signed amount)
        arc = 0.0
        for kind, amount in segments:
            length = abs(amount) * (lever if kind == "rotation" else 1.0)
            self.pieces.append((kind, arc, length, r_x, r_y, yaw, amount))
            if kind == "translation":
                r_x -= math.sin(yaw) * amount
                r_y += math.cos(yaw) * amount
            else:
                yaw += amount
            arc += length
        self.total = arc
        self.end = (r_x, r_y, yaw)

    def at(self, s: float) -> tuple[float, float, float, str]:
        """H x, H y, yaw, segment intent at progress ``s``."""
        arc = s * self.total
        pieces = self.pieces
        piece = pieces[0]
        if len(pieces) > 1:
            for piece in pieces:
                if arc <= piece[1] + piece[2]:
                    break
        kind, start, length, r_x, r_y, yaw, amount = piece
        f = 0.0 if length == 0 else (arc - start) / length
        f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
        lever = self.lever
        if kind == "translation":
            d = f * amount
            r_x, r_y = r_x - math.sin(yaw) * d, r_y + math.cos(yaw) * d
        else:
            yaw = yaw + f * amount
        return r_x + lever * math.cos(yaw), r_y + lever * math.sin(yaw), yaw, kind

    def segment_start(self, arc: float) -> float:
        """Arc length at which the segment holding ``arc`` starts."""
        start = 0.0
        for _, piece_start, *_rest in self.pieces:
            if piece_start > arc:
                break
            start = piece_start
        return start

    def recenter(self, arc: float, r_x: float, r_y: float) -> None:
        """Move the segment holding ``arc`` and every later one so that it starts with the grip at ``(r_x, r_y)``."""
        for i, (_, start, length, p_x, p_y, *_rest) in enumerate(self.pieces):
            if start + length >= arc:
                dx, dy = r_x - p_x, r_y - p_y
                self.pieces[i:] = [(k, a, n, x + dx, y + dy, w, m) for k, a, n, x, y, w, m in self.pieces[i:]]
                break

    def last_segment_done(self, r_x: float, r_y: float, yaw: float, tolerance: float) -> bool:
        """Whether the board has done the final segment's own motion (within ``tolerance`` of its length).

        As :meth:`progress` counts it, but that segment alone: what an earlier segment fell short
        by (a turn the person accepted and moved on from) is not asked of the last.
        """
        last = self.pieces[-1]
        return self._piece_done(last, r_x, r_y, yaw) >= last[2] - tolerance

    def progress(
        self, r_x: float, r_y: float, yaw: float, arc: float, yaw_weight: float = 0.0, hand: tuple[float, float] | None = None
    ) -> float:
        """How far (m of H travel) the board at grip ``(r_x, r_y)``, ``yaw`` has come along the path.

        Each segment counts what the board did of that segment's own motion: a translation the
        grip R's displacement along the segment's direction, a rotation the turn of the board
        (times the lever). Only segments up to the one holding ``arc`` (the intention's own
        progress) count, each clamped to its length: a board that turned while the person meant
        to translate has not progressed, however close the hand is to its target. A translation
        keeps the board's angle: ``yaw_weight`` · lever · |turn| is taken off what it did.
        ``hand``: the board end H instead; a translation then counts H's displacement (where H
        would put the grip at the segment's planned angle), what the person holding H sees of it.
        """
        done = 0.0
        for piece in self.pieces:
            if piece[1] > arc:
                break
            done += self._piece_done(piece, r_x, r_y, yaw, yaw_weight, hand)
        return done

    def _piece_done(
        self, piece: tuple, r_x: float, r_y: float, yaw: float, yaw_weight: float = 0.0, hand: tuple[float, float] | None = None
    ) -> float:
        """What the board did of one segment's own motion, clamped to its length (see :meth:`progress`)."""
        kind, _start, length, p_x, p_y, p_yaw, amount = piece
        sign = 1.0 if amount >= 0 else -1.0
        if kind == "translation":
            if hand is not None:
                r_x, r_y = hand[0] - self.lever * math.cos(p_yaw), hand[1] - self.lever * math.sin(p_yaw)
            along = sign * (-(r_x - p_x) * math.sin(p_yaw) + (r_y - p_y) * math.cos(p_yaw))
            along -= yaw_weight * self.lever * abs(yaw - p_yaw)
        else:
            along = sign * (yaw - p_yaw) * self.lever
        return 0.0 if along < 0.0 else (length if along > length else along)


def plan_path(
    attempt: Attempt, r_x: float, r_y: float, yaw: float, protocol: ProtocolConfig, lever: float, speed_factor: float
) -> IntendedPath:
    """The intended path of ``attempt`` from the board's pose when it starts (section 3.5)."""
    d = attempt.direction
    sf = speed_factor
    if attempt.path == "translation":
        segments = [("translation", d * protocol.translation_m)]
        duration = protocol.translation_m / (attempt.speed * sf)
    elif attempt.path == "rotation":
        segments = [("rotation", d * protocol.rotation_rad)]
        duration = protocol.rotation_rad / (attempt.speed * sf)
    elif attempt.path == "combined":
        t_part = ("translation", d * protocol.translation_m)
        r_part = ("rotation", d * protocol.combined_rotation_rad)
        segments = [t_part, r_part] if d > 0 else [r_part, t_part]  # the way back is the reverse
        duration = protocol.translation_m / (attempt.speed * sf) + protocol.combined_rotation_rad / (attempt.rotation_speed * sf)
    else:
        raise ValueError(f"attempt.path must be one of {INTENT_PATHS} (got {attempt.path!r})")
    return IntendedPath(segments, r_x, r_y, yaw, lever, duration)


def min_jerk_inverse(fraction: float) -> float:
    """Normalised time at which the minimum-jerk profile reaches ``fraction`` of the path (bisection)."""
    if fraction <= 0.0:
        return 0.0
    if fraction >= 1.0:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if min_jerk(mid) < fraction:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
