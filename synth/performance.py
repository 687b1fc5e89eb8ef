"""One long performance from several short motion clips of the same person.

Real capture clips are short (Bandai Namco's median is 117 frames), shorter than many
training windows and every test clip. `chain` joins clips end to end: each clip is
turned about the vertical and moved so that it starts where and facing the way the
previous one stopped, and the two overlap for a crossfade (slerp per bone, linear root
path). Feet are put back on the floor afterwards by the caller (`synth.grounding`).
"""

from __future__ import annotations

import numpy as np

from synth.motion import Motion, smoothstep
from synth.skeleton_geometry import axis_rotations, interpolate_frames

# Frames over which one clip fades into the next (a third of a second at 30 fps).
BLEND_FRAMES = 10
_ROOT = 0  # the root bone: Anny's bones come parents first


def heading(motion: Motion, frame: int) -> float:
    """Yaw (radians about +Z) of the root at `frame`: 0 facing -Y, the rest facing."""
    forward = motion.rotations[frame, _ROOT] @ np.array([0.0, -1.0, 0.0])
    return float(np.arctan2(forward[0], -forward[1]))


def turned(motion: Motion, yaw: float, shift: np.ndarray) -> Motion:
    """`motion` turned by `yaw` about the vertical, then moved horizontally by `shift` (2,)."""
    turn = axis_rotations(2, np.array([yaw]))[0]
    rotations = motion.rotations.copy()
    rotations[:, _ROOT] = turn @ rotations[:, _ROOT]
    translation = motion.translation @ turn.T
    translation[:, :2] += shift
    return Motion(rotations, translation, motion.fps)


def chain(motions: list[Motion], blend: int = BLEND_FRAMES) -> Motion:
    """The motions performed one after another, each continuing the last; `blend`
    frames of each junction are a crossfade, so the result is `blend` frames shorter per
    junction than the clips together. Clips shorter than 2 * `blend` frames are refused."""
    if not motions:
        raise ValueError("nothing to chain: no motions given")
    short = [len(m) for m in motions if len(m) < 2 * blend]
    if len(motions) > 1 and short:
        raise ValueError(f"a chained clip needs at least {2 * blend} frames; got one of {short[0]}")
    out = motions[0]
    for nxt in motions[1:]:
        start = len(out) - blend  # the first frame of the crossfade
        turn = heading(out, start) - heading(nxt, 0)
        aligned = turned(nxt, turn, np.zeros(2))
        aligned = turned(aligned, 0.0, out.translation[start, :2] - aligned.translation[0, :2])
        w = smoothstep((np.arange(blend) + 1) / (blend + 1))
        both = np.concatenate([out.rotations[start:], aligned.rotations[:blend]])
        mixed_rotations = interpolate_frames(both, np.arange(blend), np.arange(blend) + blend, w)
        mixed_translation = out.translation[start:] * (1 - w)[:, None] + aligned.translation[:blend] * w[:, None]
        out = Motion(
            np.concatenate([out.rotations[:start], mixed_rotations, aligned.rotations[blend:]]),
            np.concatenate([out.translation[:start], mixed_translation, aligned.translation[blend:]]),
            out.fps,
        )
    return out
