"""A trajectory file in the TUM format, and poses at other times than its own.

TUM (what ORB-SLAM, OpenVINS, Basalt and the TUM RGB-D tools write): one pose per line,
`timestamp tx ty tz qx qy qz qw`, seconds and metres, the pose of the tracked frame in
the world (body-to-world, Hamilton quaternion with w last); `#` starts a comment.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


_EDGE_S = 1e-4


class TrajectoryError(ValueError):
    """A malformed trajectory, or times it cannot give poses for; the message says where."""


@dataclass(frozen=True)
class Trajectory:
    timestamps: np.ndarray  # (N,) seconds, increasing
    poses: np.ndarray  # (N, 4, 4) body-to-world

    def covers(self, times: np.ndarray) -> np.ndarray:
        """(T,) bool: the time lies within the trajectory."""
        return (times >= self.timestamps[0] - _EDGE_S) & (times <= self.timestamps[-1] + _EDGE_S)

    def at(self, times: np.ndarray, max_gap: float) -> np.ndarray:
        """(T,) times -> (T, 4, 4) poses, interpolated between the two samples around each
        time (linear position, spherical rotation). A time outside the trajectory, or
        between samples more than `max_gap` seconds apart, is an error."""
        from scipy.spatial.transform import Rotation, Slerp

        times = np.asarray(times, dtype=np.float64)
        # a time a hair beyond either end is that end: nanosecond stamps near 1.7e18 keep
        # only about 0.3 microseconds as float64 seconds
        first, last = self.timestamps[0], self.timestamps[-1]
        if not self.covers(times).all():
            k = int(np.argmax(~self.covers(times)))
            raise TrajectoryError(f"t = {times[k]:.6f} s is outside the trajectory ({first:.6f} to {last:.6f} s)")
        times = np.clip(times, first, last)
        after = np.clip(np.searchsorted(self.timestamps, times), 1, len(self.timestamps) - 1)
        gaps = self.timestamps[after] - self.timestamps[after - 1]
        if (gaps > max_gap).any():
            k = int(np.argmax(gaps > max_gap))
            raise TrajectoryError(f"t = {times[k]:.6f} s falls in a {gaps[k]:.3f} s gap of the trajectory (more "
                                  f"than {max_gap} s: tracking was lost there; --max-gap allows longer ones)")
        out = np.tile(np.eye(4), (len(times), 1, 1))
        if len(self.timestamps) == 1:
            out[:] = self.poses[0]
            return out
        w = (times - self.timestamps[after - 1]) / gaps
        out[:, :3, 3] = (1 - w)[:, None] * self.poses[after - 1, :3, 3] + w[:, None] * self.poses[after, :3, 3]
        out[:, :3, :3] = Slerp(self.timestamps, Rotation.from_matrix(self.poses[:, :3, :3]))(times).as_matrix()
        return out


def load_tum(path: str | Path) -> Trajectory:
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise TrajectoryError(f"{path}: cannot read ({e})") from None
    rows = []
    for n, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].replace(",", " ").strip()
        if not line:
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            values = []
        if len(values) != 8 or not np.isfinite(values).all():
            raise TrajectoryError(f"{path}:{n}: expected 8 numbers `timestamp tx ty tz qx qy qz qw`, got {line!r}")
        rows.append(values)
    if not rows:
        raise TrajectoryError(f"{path}: no poses")
    data = np.array(rows)
    if (np.diff(data[:, 0]) <= 0).any():
        k = int(np.argmax(np.diff(data[:, 0]) <= 0)) + 1
        raise TrajectoryError(f"{path}: pose {k + 1} (t = {data[k, 0]:.6f} s): timestamps must increase")
    norms = np.linalg.norm(data[:, 4:], axis=1)
    if (np.abs(norms - 1) > 1e-2).any():
        raise TrajectoryError(f"{path}: pose {int(np.argmax(np.abs(norms - 1) > 1e-2)) + 1}: the quaternion "
                              "qx qy qz qw is not of unit length")
    from scipy.spatial.transform import Rotation

    poses = np.tile(np.eye(4), (len(data), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(data[:, 4:] / norms[:, None]).as_matrix()
    poses[:, :3, 3] = data[:, 1:4]
    return Trajectory(data[:, 0], poses)
