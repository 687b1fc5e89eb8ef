"""Combining 3D cues of one photo (MediaPipe's 3D landmarks, the lifter's shape) into the
one the fit takes (`Photo.landmarks3d`).

Both estimate the same body's shape in the photo camera's axes, each up to its own centre
and size (which the fit matches anyway), and their errors are largely independent: one is
read from the pixels, the other from the 2D keypoints alone. On the real photos with 3D
truth their mean is closer to the truth than either, yet the fits with it are worse than
with MediaPipe's alone, since the fit already has the lifter's input
(`benchmarks/enrolment_real.py --cue both`): so `--3d-cue auto` does not take it.
"""

from __future__ import annotations

import numpy as np


def mean_cue(cues: list[np.ndarray]) -> np.ndarray | None:
    """(56, 3) cues, camera axes, NaN where unknown -> (56, 3) their mean, each first moved
    and scaled to the first's centre and RMS size over the keypoints all of them give; NaN
    where any lacks one. None for no cues; a single cue is returned as it is."""
    if not cues:
        return None
    if len(cues) == 1:
        return cues[0]
    known = np.all([np.isfinite(c).all(-1) for c in cues], axis=0)  # (56,)
    out = np.full_like(cues[0], np.nan)
    if not known.any():
        return out

    def centred(cue: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        points = cue[known]
        centre = points.mean(0)
        return points - centre, centre, float(np.sqrt(np.square(points - centre).sum(-1).mean()))

    _, centre, size = centred(cues[0])
    shapes = [shape * (size / max(spread, 1e-9)) for shape, _, spread in map(centred, cues)]
    out[known] = np.mean(shapes, axis=0) + centre
    return out
