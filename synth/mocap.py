"""A motion-capture skeleton in motion, as every motion file reader delivers it.

BVH (`synth.bvh`) and ASF/AMC (`synth.asf_amc`) both read into `MocapMotion`: a joint
tree with rest offsets, per-frame local rotations and translations, resampled onto a
uniform time grid. Retargeting needs no unit: it transfers rotations, and scales the
root's path by the ratio of leg lengths. A known unit only converts lengths to metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.skeleton_geometry import interpolate_frames

UNITS: dict[str, float] = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "inch": 0.0254}
# Longest run of unusable frames (NaN / inf) that is bridged by interpolation, seconds.
MAX_GAP_S = 0.5
MOTION_SUFFIXES = (".bvh", ".bvh.gz", ".amc", ".amc.gz")


class MotionFileError(ValueError):
    """A motion file that cannot be read; the message names the file (and line or frame)."""


@dataclass(frozen=True, eq=False)
class MocapMotion:
    names: tuple[str, ...]
    parents: tuple[int, ...]  # -1 for a root; parents come before their children
    # Lengths are in metres when the file's unit is known (`scale_to_m` is set), else in
    # the file's own unit.
    offsets: np.ndarray  # (J, 3) rest offset from the parent
    end_sites: dict[int, np.ndarray]  # joint index -> (3,) offset of its tip
    rotations: np.ndarray  # (T, J, 3, 3) local rotations
    positions: np.ndarray  # (T, J, 3) local translations
    fps: float
    source_fps: float
    unit: str | None  # the file's length unit ("cm", "inch/0.45", ...); None: not known
    scale_to_m: float | None  # metres per file unit; None when the unit is not known

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """(T, J, 3, 3) global rotations and (T, J, 3) global positions, in one pass."""
        rot = np.empty_like(self.rotations)
        pos = np.empty_like(self.positions)
        for j, p in enumerate(self.parents):
            if p < 0:
                rot[:, j] = self.rotations[:, j]
                pos[:, j] = self.positions[:, j]
            else:
                rot[:, j] = rot[:, p] @ self.rotations[:, j]
                pos[:, j] = pos[:, p] + np.einsum("tab,tb->ta", rot[:, p], self.positions[:, j])
        return rot, pos

    def global_rotations(self) -> np.ndarray:
        """(T, J, 3, 3) joint orientations in the file's world frame."""
        return self.forward_kinematics()[0]

    def global_positions(self) -> np.ndarray:
        """(T, J, 3) joint positions in the file's world frame."""
        return self.forward_kinematics()[1]

    def end_site_positions(self) -> dict[int, np.ndarray]:
        """Joint index -> (T, 3) position of its End Site (the tip)."""
        rot, pos = self.forward_kinematics()
        return {j: pos[:, j] + rot[:, j] @ off for j, off in self.end_sites.items()}

    def rest_positions(self) -> np.ndarray:
        """(J, 3) joint positions of the zero-rotation rest pose, from the offsets."""
        rest = np.zeros((len(self.names), 3))
        for j, p in enumerate(self.parents):
            rest[j] = self.offsets[j] if p < 0 else rest[p] + self.offsets[j]
        return rest


def read_motion(path: str | Path, asf: str | Path | None = None, fps: float | None = 30.0,
                unit: str | None = None) -> MocapMotion:
    """A `.bvh` / `.bvh.gz`, or an `.amc` / `.amc.gz` with its skeleton `asf`."""
    path = Path(path)
    name = path.name.lower()
    if name.endswith((".amc", ".amc.gz")):
        from synth.asf_amc import read_asf_amc

        if asf is None:
            raise MotionFileError(f"{path.name}: an AMC motion needs its skeleton: give the .asf file too")
        return read_asf_amc(asf, path, fps=fps, unit=unit)
    if asf is not None:
        raise MotionFileError(f"{path.name}: an .asf skeleton goes with an .amc motion, not a BVH file")
    if name.endswith((".bvh", ".bvh.gz")):
        from synth.bvh import read_bvh

        return read_bvh(path, fps=fps, unit=unit)
    raise MotionFileError(f"{path.name}: not a motion file this toolkit reads (expected one of "
                          f"{', '.join(MOTION_SUFFIXES)})")


def check_unit(unit: str | None, src: str) -> float | None:
    """Metres per unit of an explicit `unit=` override (None: keep the file's unit)."""
    if unit is None:
        return None
    if unit not in UNITS:
        raise MotionFileError(f"{src}: unknown unit {unit!r}; use one of {', '.join(UNITS)}")
    return UNITS[unit]


def usable_frames(rotations: np.ndarray, positions: np.ndarray, source_fps: float, src: str,
                  error: type[MotionFileError] = MotionFileError) -> np.ndarray:
    """(T,) mask of the frames whose values are all finite. Raises when none are, or when
    a run of unusable frames is longer than MAX_GAP_S (too long to bridge)."""
    good = np.isfinite(rotations).all(axis=(1, 2, 3)) & np.isfinite(positions).all(axis=(1, 2))
    if not good.any():
        raise error(f"{src}: no frame holds only numbers (every frame has NaN or inf)")
    bad = np.flatnonzero(~good)
    if len(bad):
        runs = np.split(bad, np.flatnonzero(np.diff(bad) > 1) + 1)
        longest = max(runs, key=len)
        if len(longest) > MAX_GAP_S * source_fps:
            raise error(
                f"{src}: frames {longest[0] + 1}-{longest[-1] + 1} hold NaN or inf values; at most {MAX_GAP_S} s "
                f"({int(MAX_GAP_S * source_fps)} frames) can be bridged")
    return good


def resample(rotations: np.ndarray, positions: np.ndarray, good: np.ndarray, source_fps: float,
             fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames at k / fps over the clip's duration from the `good` (T,) source frames:
    slerp for rotations, linear for positions. Unusable frames are bridged from their
    neighbours; an output frame that falls on a good source frame copies it bit-exact."""
    T = len(rotations)
    if good.all() and fps == source_fps:
        return rotations, positions
    kept = np.flatnonzero(good)
    if len(kept) == 1:
        n = int(np.floor((T - 1) * fps / source_fps + 1e-9)) + 1
        return np.repeat(rotations[kept], n, axis=0), np.repeat(positions[kept], n, axis=0)
    first, last = kept[0], kept[-1]  # leading / trailing unusable frames are dropped
    n = int(np.floor((last - first) * fps / source_fps + 1e-9)) + 1
    u = first + np.arange(n) * (source_fps / fps)  # fractional source frame of each output frame
    k = np.clip(np.searchsorted(kept, u + 1e-9, side="right") - 1, 0, len(kept) - 2)
    i0, i1 = kept[k], kept[k + 1]
    w = (u - i0) / (i1 - i0)
    w[np.abs(w) < 1e-9] = 0.0  # on a good source frame: copy it exactly
    over = w >= 1.0 - 1e-9  # on the last frame
    i0, w = np.where(over, i1, i0), np.where(over, 0.0, w)

    pos = positions[i0] * (1 - w)[:, None, None] + positions[i1] * w[:, None, None]
    return interpolate_frames(rotations, i0, i1, w), pos
