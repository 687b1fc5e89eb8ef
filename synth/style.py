"""Motion style: the way one person moves, kept across all of their motions.

Posture offsets (rotations added on top of any motion) and amplitude / tempo scalings.
Offsets use the world-aligned axes of Anny's reference pose (+X left, +Y back, +Z up);
the signs below make a positive value mean what the field name says.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import roma
import torch
from scipy.spatial.transform import Rotation

from synth.motion import Motion
from synth.skeleton_geometry import interpolate_frames

ARM_BONES = tuple(f"{b}.{s}" for b in ("upperarm01", "lowerarm01", "wrist") for s in "LR")
LEG_BONES = tuple(f"{b}.{s}" for b in ("upperleg01", "lowerleg01", "foot") for s in "LR")


@dataclass(frozen=True)
class MotionStyle:
    spine_flexion: float = 0.0  # rad, stooping forward
    head_forward: float = 0.0  # rad, neck flexed, head down and forward
    head_tilt: float = 0.0  # rad, head leaning to the person's left
    shoulder_elevation: float = 0.0  # rad, both shoulders raised
    elbow_carriage: float = 0.0  # rad, elbows held more bent
    knee_flex: float = 0.0  # rad, knees kept bent
    foot_turn_out: float = 0.0  # rad, toes turned outwards
    stance_width: float = 0.0  # rad, legs spread (hip abduction)
    arm_carriage: float = 0.0  # rad, arms held away from the body (shoulder abduction)
    finger_curl: float = 0.3  # 0 open .. 1 fist, the hands' rest curl
    arm_swing: float = 1.0  # scale of arm motion about its mean
    step: float = 1.0  # scale of leg motion (stride) about its mean
    tempo: float = 1.0  # speed of motion (2 = twice as fast)
    gesture_height: float = 0.0  # rad, how high the hands come up when talking
    # how often the person idles, gestures, walks, turns, reaches (synth.procedural.ACTIVITIES)
    activity_weights: tuple[float, ...] = (1.0, 1.5, 2.0, 0.7, 1.0)

    @classmethod
    def random(cls, rng: np.random.Generator) -> MotionStyle:
        """A style from the population the synthetic benchmark uses."""
        return cls(
            spine_flexion=float(np.clip(rng.normal(0.1, 0.15), -0.15, 0.5)),
            head_forward=float(rng.uniform(-0.15, 0.5)),
            head_tilt=float(rng.normal(0.0, 0.1)),
            shoulder_elevation=float(rng.uniform(-0.1, 0.3)),
            elbow_carriage=float(rng.uniform(0.0, 0.8)),
            knee_flex=float(rng.uniform(0.0, 0.35)),
            foot_turn_out=float(rng.uniform(-0.1, 0.5)),
            stance_width=float(rng.uniform(-0.03, 0.15)),
            arm_carriage=float(rng.uniform(-0.05, 0.3)),
            finger_curl=float(rng.uniform(0.1, 0.6)),
            arm_swing=float(rng.uniform(0.4, 1.6)),
            step=float(rng.uniform(0.7, 1.3)),
            tempo=float(rng.uniform(0.8, 1.2)),
            gesture_height=float(rng.uniform(-0.4, 0.5)),
            activity_weights=tuple(float(w) for w in rng.gamma(2.0, 1.0, size=5) * (1.0, 1.5, 2.0, 0.7, 1.0)),
        )

    def to_dict(self) -> dict[str, float | list[float]]:
        d = asdict(self)
        d["activity_weights"] = list(self.activity_weights)
        return d


def _offsets(style: MotionStyle) -> dict[str, np.ndarray]:
    """Bone -> world-aligned rotation vector of the posture offsets."""
    x, y, z = np.eye(3)
    s = style
    return {
        "spine03": 0.5 * s.spine_flexion * x,
        "spine02": 0.5 * s.spine_flexion * x,
        "neck01": s.head_forward * x - s.head_tilt * y,
        "clavicle.L": -s.shoulder_elevation * y,
        "clavicle.R": s.shoulder_elevation * y,
        "lowerarm01.L": -s.elbow_carriage * x,
        "lowerarm01.R": -s.elbow_carriage * x,
        # bent knees, with hips and ankles compensating so the torso stays upright
        "upperleg01.L": -0.5 * s.knee_flex * x + s.foot_turn_out * z - s.stance_width * y,
        "upperleg01.R": -0.5 * s.knee_flex * x - s.foot_turn_out * z + s.stance_width * y,
        "upperarm01.L": -s.arm_carriage * y,
        "upperarm01.R": s.arm_carriage * y,
        "lowerleg01.L": s.knee_flex * x,
        "lowerleg01.R": s.knee_flex * x,
        "foot.L": -0.5 * s.knee_flex * x,
        "foot.R": -0.5 * s.knee_flex * x,
    }


def retime(motion: Motion, tempo: float) -> Motion:
    """Play `motion` `tempo` times as fast, keeping its frame rate (slerp per bone)."""
    if tempo == 1.0:
        return motion
    frames = len(motion)
    source_t = np.arange(frames)
    target_t = np.arange(0.0, frames - 1 + 1e-9, tempo)
    i0 = np.minimum(np.floor(target_t + 1e-9).astype(int), frames - 1)
    i1 = np.minimum(i0 + 1, frames - 1)
    w = np.where(i1 > i0, target_t - i0, 0.0)
    w[np.abs(w) < 1e-9] = 0.0
    rotations = interpolate_frames(motion.rotations, i0, i1, w)
    translation = np.stack([np.interp(target_t, source_t, motion.translation[:, k]) for k in range(3)], axis=1)
    return Motion(rotations, translation, motion.fps)


def _scale_about_mean(rotations: np.ndarray, scale: float) -> np.ndarray:
    """(T, K, 3, 3) rotations of K bones, each pushed away from (scale > 1) or towards
    its mean over time (the chordal mean of `Rotation.mean`, for all bones in one batch)."""
    r = torch.as_tensor(rotations)
    q = roma.rotmat_to_unitquat(r)  # (T, K, 4)
    mean_q = torch.linalg.eigh(torch.einsum("tki,tkj->kij", q, q)).eigenvectors[..., -1]  # (K, 4)
    mean = roma.unitquat_to_rotmat(mean_q)[None]
    offset = roma.rotmat_to_rotvec(mean.transpose(-1, -2) @ r)
    return (mean @ roma.rotvec_to_rotmat(scale * offset)).numpy()


def apply_style(motion: Motion, style: MotionStyle, joint_names: tuple[str, ...]) -> Motion:
    """`motion` as the person of `style` performs it."""
    motion = retime(motion, style.tempo)
    rotations = motion.rotations.copy()
    index = {n: i for i, n in enumerate(joint_names)}
    for bones, scale in ((ARM_BONES, style.arm_swing), (LEG_BONES, style.step)):
        columns = [index[b] for b in bones]
        rotations[:, columns] = _scale_about_mean(rotations[:, columns], scale)
    for bone, rotvec in _offsets(style).items():
        rotations[:, index[bone]] = Rotation.from_rotvec(rotvec).as_matrix() @ rotations[:, index[bone]]
    return Motion(rotations, motion.translation, motion.fps)
