"""Feet on the floor: contact-aware root correction for any motion on an identity.

Vertical: at frames where a foot is in contact (its sole is the lowest point and it
barely moves), the root moves so that sole touches z = 0; between contacts (jumps,
flight in running) the correction is interpolated, and never lets a sole sink below
the floor. Horizontal, for sources without a root trajectory of their own (the
procedural one): the body travels so that the stance foot stays where it was planted.
"""

from __future__ import annotations

import numpy as np
import torch

from body import skeleton
from body.models.anny_model import AnnyBody
from synth.motion import Motion

# A foot is in contact while its sole is within this of the lower sole and it moves
# horizontally slower than CONTACT_SPEED (metres per second).
CONTACT_BAND_M = 0.03
CONTACT_SPEED = 0.6
_FEET = {side: [skeleton.INDEX[f"{side}_ankle"], skeleton.INDEX[f"{side}_toe"]] for side in ("left", "right")}
_CHUNK = 512


def pose_sequence(body: AnnyBody, shape: torch.Tensor, motion: Motion, with_soles: bool = False):
    """Keypoints (T, 56, 3), and sole heights (T, 2) when asked, of `motion` on `shape (1, 6)`."""
    keypoints, soles = [], []
    rotations = torch.as_tensor(motion.rotations, dtype=torch.float32)
    translation = torch.as_tensor(motion.translation, dtype=torch.float32)
    with torch.no_grad():
        for a in range(0, len(motion), _CHUNK):
            out = body(shape, rotations[a : a + _CHUNK], translation[a : a + _CHUNK], with_vertices=False,
                       with_soles=with_soles)
            keypoints.append(out.keypoints)
            if with_soles:
                soles.append(out.sole_heights)
    keypoints = torch.cat(keypoints).double().numpy()
    return (keypoints, torch.cat(soles).double().numpy()) if with_soles else keypoints


def ground_motion(body: AnnyBody, shape: torch.Tensor, motion: Motion, plant_horizontal: bool = False) -> Motion:
    """`motion` with its root translation corrected so the feet meet the floor."""
    keypoints, soles = pose_sequence(body, shape, motion, with_soles=True)
    feet_xy = np.stack([keypoints[:, idx, :2].mean(axis=1) for idx in _FEET.values()], axis=1)  # (T, 2, 2)
    lowest = soles.min(axis=1)
    translation = motion.translation.copy()

    if plant_horizontal:
        # The lower foot is the stance foot; undo its horizontal slip frame by frame.
        stance = np.argmin(soles, axis=1)
        frames = np.arange(1, len(motion))
        slip = feet_xy[frames, stance[1:]] - feet_xy[frames - 1, stance[1:]]
        translation[1:, :2] -= np.cumsum(slip, axis=0)
        contact = np.ones(len(motion), dtype=bool)
    else:
        speed = np.zeros_like(soles)
        speed[1:] = np.linalg.norm(np.diff(feet_xy, axis=0), axis=-1) * motion.fps
        near = soles - lowest[:, None] < CONTACT_BAND_M
        contact = (near & (speed < CONTACT_SPEED)).any(axis=1)
        if not contact.any():
            contact[:] = True

    frames = np.arange(len(motion))
    lift = np.interp(frames, frames[contact], -lowest[contact])
    translation[:, 2] += np.maximum(lift, -lowest)
    return Motion(motion.rotations, translation, motion.fps)
