"""Finger capture from a hand-only BVH (the ManipNet layout) spliced onto a body motion.

Finger rotations are taken relative to the captured wrist, carried into the Anny hand's
reference frame (matched on the wrist-to-middle-knuckle direction and the knuckle line),
corrected per bone like the body retargeting, and then ride on the body's own wrist.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import torch

from body.models.anny_model import AnnyBody
from synth.mocap import MocapMotion
from synth.joint_map import map_skeleton
from synth.motion import Motion
from synth.skeleton_geometry import frame, smallest_rotation

FINGER_NUMBER = {"thumb": 1, "index": 2, "middle": 3, "ring": 4, "pinky": 5}
_JOINT_NUMBER = {"cmc": 1, "mcp": 2, "ip": 3}  # thumb
_FINGER_JOINT_NUMBER = {"mcp": 1, "pip": 2, "dip": 3}
_NEXT = {"cmc": "mcp", "mcp": "ip", "pip": "dip"}  # thumb cmc->mcp->ip; fingers mcp->pip->dip


def hand_side(path: str | Path) -> str:
    """'left' or 'right' from the file name (ManipNet: ..._leftHand.bvh.gz)."""
    name = Path(path).name.lower()
    sides = [s for s in ("left", "right") if re.search(s, name)]
    if len(sides) != 1:
        raise ValueError(f"{path}: cannot tell which hand this is; its name must contain 'left' or 'right'")
    return sides[0]


def _anny_bone(canonical: str, suffix: str) -> str:
    finger, joint = canonical.split("_")
    number = (_JOINT_NUMBER if finger == "thumb" else _FINGER_JOINT_NUMBER)[joint]
    return f"finger{FINGER_NUMBER[finger]}-{number}.{suffix}"


def splice_hand(body: AnnyBody, shape: torch.Tensor, motion: Motion, hand: MocapMotion, side: str) -> Motion:
    """`motion` with the fingers of its `side` hand replaced by the captured ones. The
    capture loops (back and forth) when it is shorter than the motion."""
    joint_map = map_skeleton(hand.names, hand.parents)
    if joint_map.kind != "hand":
        raise ValueError("--hand-bvh must be a hand-only skeleton (wrist and fingers)")
    s = "L" if side == "left" else "R"
    last = {c: hand.names.index(src[-1]) for c, src in joint_map.joints.items()}
    first = {c: hand.names.index(src[0]) for c, src in joint_map.joints.items()}
    rest = hand.rest_positions()
    bone = {n: i for i, n in enumerate(body.joint_names)}
    heads = body.reference_bone_heads(shape)[0].double().numpy()

    def anny_head(c: str) -> np.ndarray:
        return heads[bone["wrist." + s]] if c == "wrist" else heads[bone[_anny_bone(c, s)]]

    # the capture's wrist frame -> the Anny hand's reference frame
    capture = frame(rest[first["middle_mcp"]] - rest[first["wrist"]], rest[first["index_mcp"]] - rest[first["pinky_mcp"]])
    anny = frame(anny_head("middle_mcp") - anny_head("wrist"), anny_head("index_mcp") - anny_head("pinky_mcp"))
    if capture is None:
        raise ValueError("the hand capture's knuckles are in line with its wrist: cannot tell how the hand is turned")
    M = anny @ capture.T

    G = hand.global_rotations()
    relative = np.swapaxes(G[:, [last["wrist"]]], -1, -2) @ G  # (T, J, 3, 3) relative to the wrist
    steps = np.concatenate([np.arange(len(G)), np.arange(len(G) - 2, 0, -1)]) if len(G) > 1 else np.zeros(1, int)
    frames = steps[np.arange(len(motion)) % len(steps)]
    relative = relative[frames]

    rotations = motion.rotations.copy()
    # world deltas of the body's bones, to put the fingers on the body's wrist
    parents = body.anny.bone_parents
    delta = rotations.copy()
    for j in range(1, len(parents)):
        delta[:, j] = delta[:, parents[j]] @ rotations[:, j]
    for finger in FINGER_NUMBER:
        q = np.eye(3)
        for joint in (("cmc", "mcp", "ip") if finger == "thumb" else ("mcp", "pip", "dip")):
            c = f"{finger}_{joint}"
            nxt = _NEXT.get(joint) if finger == "thumb" or joint != "mcp" else "pip"
            if nxt and f"{finger}_{nxt}" in first:
                d_capture = M @ (rest[first[f"{finger}_{nxt}"]] - rest[first[c]])
                d_anny = anny_head(f"{finger}_{nxt}") - anny_head(c)
                if np.linalg.norm(d_capture) > 1e-6:
                    q = smallest_rotation(q @ d_anny, d_capture) @ q
            j = bone[_anny_bone(c, s)]
            delta[:, j] = delta[:, bone["wrist." + s]] @ (M @ relative[:, last[c]] @ M.T) @ q
            rotations[:, j] = np.swapaxes(delta[:, parents[j]], -1, -2) @ delta[:, j]
    return Motion(rotations, motion.translation, motion.fps)
