"""A job's scene frames on one playback clock, with the tool path they trace.

Sim time is the worker's clock. A job resumed after a lost worker restarts that clock at its last
finished step, so stored times can jump back; the timeline's own clock never does (a jump back
counts as one frame interval), which keeps the slider monotonic.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

FRAME_DT = 0.1  # s between recorded frames (the worker records about 10 per simulated second)


@dataclass
class Frame:
    """One stored scene frame as the viewer uses it."""

    seq: int
    step_index: int | None
    sim_time: float
    joints: list[float]
    parts: dict[str, dict[str, list[float]]]
    tool: np.ndarray  # cup tip in the world, from forward kinematics
    wall: float | None = None  # Unix time the worker recorded it (None in older jobs)
    fingers: list[float] = field(default_factory=list)  # the jaws' finger joints (none: cup)


@dataclass
class Timeline:
    """Frames in seq order and their playback times (seconds from the first frame)."""

    frames: list[Frame] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    @property
    def last_seq(self) -> int:
        """The seq of the newest frame (0 when empty)."""
        return self.frames[-1].seq if self.frames else 0

    @property
    def duration(self) -> float:
        """Playback time of the newest frame."""
        return self.times[-1] if self.times else 0.0

    def extend(self, rows: list[Any], tool_point: Callable[[list[float]], np.ndarray]) -> int:
        """Append stored SceneFrame rows (seq order); returns how many were new."""
        added = 0
        for row in rows:
            if row.seq <= self.last_seq:
                continue
            data = row.data or {}
            joints = list(data.get("joints", []))
            frame = Frame(row.seq, row.step_index, row.sim_time, joints,
                          dict(data.get("parts", {})), tool_point(joints), data.get("wall"),
                          list(data.get("fingers", [])))
            if self.frames:
                step = row.sim_time - self.frames[-1].sim_time
                self.times.append(self.times[-1] + (step if step > 0 else FRAME_DT))
            else:
                self.times.append(0.0)
            self.frames.append(frame)
            added += 1
        return added

    def index_at(self, t: float) -> int:
        """The last frame at or before playback time t (0 when empty)."""
        if not self.frames:
            return 0
        return max(0, bisect.bisect_right(self.times, t + 1e-9) - 1)

    def path_segments(self, upto: int | None = None) -> dict[int | None, np.ndarray]:
        """The tool path per step as (N, 2, 3) line segments, from frames [0, upto]."""
        end = len(self.frames) if upto is None else min(upto + 1, len(self.frames))
        out: dict[int | None, list[np.ndarray]] = {}
        for a, b in zip(self.frames[:end], self.frames[1:end], strict=False):
            if np.linalg.norm(b.tool - a.tool) > 1e-4:
                out.setdefault(b.step_index, []).append(np.stack([a.tool, b.tool]))
        return {k: np.asarray(v) for k, v in out.items()}
