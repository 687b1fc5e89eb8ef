"""Procedural fingers: relaxed, grasp, point and open hand shapes with smooth changes,
for body motions that come without finger capture.

A finger curls about one flexion axis per finger (perpendicular to the finger and the
palm normal, found on the identity's own reference pose), its three joints bending by
fixed fractions of their range.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from body import skeleton
from body.models.anny_model import AnnyBody
from synth.motion import Motion, smoothstep

FINGER_NUMBER = {"thumb": 1, "index": 2, "middle": 3, "ring": 4, "pinky": 5}
SIDE_SUFFIX = {"left": "L", "right": "R"}
# Flexion range (rad) of the three joints of a finger, proximal first.
JOINT_RANGE = {"thumb": (0.35, 0.7, 1.0), **{f: (1.4, 1.7, 1.1) for f in ("index", "middle", "ring", "pinky")}}
# Hand shapes as curl per finger (thumb .. pinky), 0 straight, 1 full range.
SHAPES = {
    "grasp": (0.75, 0.8, 0.85, 0.85, 0.85),
    "point": (0.7, 0.0, 0.95, 0.95, 0.95),
    "open": (0.0, 0.0, 0.0, 0.0, 0.0),
}
# The relaxed hand curls the ulnar fingers a bit more (the natural cascade).
RELAXED_CASCADE = np.array([0.6, 0.8, 0.95, 1.05, 1.15])
STATES = ("relaxed",) + tuple(SHAPES)
STATE_WEIGHTS = (0.55, 0.2, 0.1, 0.15)


def flexion_axes(body: AnnyBody, shape: torch.Tensor) -> dict[tuple[str, str], np.ndarray]:
    """(side, finger) -> world-aligned unit axis about which that finger curls."""
    with torch.no_grad():
        kp = body.rest_keypoints(shape)[0].double().numpy()
    i = skeleton.INDEX
    axes = {}
    for side in SIDE_SUFFIX:
        wrist = kp[i[f"{side}_wrist"]]
        normal = np.cross(kp[i[f"{side}_index_mcp"]] - wrist, kp[i[f"{side}_pinky_mcp"]] - wrist)
        # The palm faces the side the thumb sits on.
        palm = normal * np.sign(np.dot(kp[i[f"{side}_thumb_tip"]] - wrist, normal))
        for finger in FINGER_NUMBER:
            base = "cmc" if finger == "thumb" else "mcp"
            direction = kp[i[f"{side}_{finger}_tip"]] - kp[i[f"{side}_{finger}_{base}"]]
            axis = np.cross(direction, palm)
            axes[side, finger] = axis / np.linalg.norm(axis)
    return axes


def curl_schedule(frames: int, fps: float, rng: np.random.Generator, rest_curl: float) -> np.ndarray:
    """(T, 5) per-finger curl following a random sequence of hand shapes."""
    shapes = {"relaxed": np.clip(rest_curl * RELAXED_CASCADE, 0, 1), **{k: np.array(v) for k, v in SHAPES.items()}}
    curl = np.zeros((frames, 5))
    start, previous = 0, shapes["relaxed"]
    while start < frames:
        state = STATES[rng.choice(len(STATES), p=STATE_WEIGHTS)]
        target = shapes[state] + rng.normal(0, 0.04, 5)
        hold = int(rng.uniform(0.8, 3.0) * fps)
        blend = smoothstep(np.arange(hold) / max(1, int(0.3 * fps)))[:, None]
        curl[start : start + hold] = (previous + blend * (target - previous))[: frames - start]
        start, previous = start + hold, target
    return np.clip(curl, -0.05, 1.0)


def add_fingers(
    motion: Motion,
    joint_names: tuple[str, ...],
    axes: dict[tuple[str, str], np.ndarray],
    rng: np.random.Generator,
    rest_curl: float = 0.3,
) -> Motion:
    """`motion` with procedural finger motion on both hands (composed onto what the
    finger bones already hold)."""
    index = {n: k for k, n in enumerate(joint_names)}
    rotations = motion.rotations.copy()
    for side, suffix in SIDE_SUFFIX.items():
        curl = curl_schedule(len(motion), motion.fps, rng, rest_curl)
        for f, (finger, number) in enumerate(FINGER_NUMBER.items()):
            for joint, joint_range in enumerate(JOINT_RANGE[finger]):
                bone = index[f"finger{number}-{joint + 1}.{suffix}"]
                flex = Rotation.from_rotvec(np.outer(curl[:, f] * joint_range, axes[side, finger])).as_matrix()
                rotations[:, bone] = flex @ rotations[:, bone]
    return Motion(rotations, motion.translation, motion.fps)
