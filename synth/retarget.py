"""Motion capture (BVH, ASF/AMC) onto the Anny body of any identity.

Only rotations transfer, so the keypoints keep the identity's own bone lengths. For each
mapped bone the world rotation relative to the BVH rest pose is applied to the Anny bone
after a fixed rest correction `Q` that turns the Anny reference bone onto the BVH rest
bone: the hips and chest get a full frame (bone direction plus the left-right axis of
their thighs or shoulders); every other bone turns its parent's correction by the
smallest rotation that matches its own direction, so twists stay consistent down the
chain; the head, whose rest pose no file pins down, faces where the chest faces on
average over the clip. Bones the BVH does not drive (twist bones, extra spine segments) follow their
parent. The root path is scaled by the ratio of leg lengths; the feet are then put on
the floor by `synth.grounding`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from scipy.spatial.transform import Rotation

from body.models.anny_model import AnnyBody
from synth.bvh import read_bvh
from synth.grounding import ground_motion
from synth.hands import hand_side, splice_hand
from synth.joint_map import JointMap, load_mapping, map_skeleton
from synth.mocap import MocapMotion, MotionFileError, read_motion
from synth.motion import Motion
from synth.skeleton_geometry import frame, smallest_rotation

# canonical joint -> Anny bone it drives
ANNY_BONE = {
    "hips": "root",
    "spine": "spine05",
    "chest": "spine02",
    "neck": "neck01",
    "head": "head",
    **{
        f"{side}_{part}": f"{bone}.{s}"
        for side, s in (("left", "L"), ("right", "R"))
        for part, bone in (
            ("clavicle", "clavicle"),
            ("upper_arm", "upperarm01"),
            ("forearm", "lowerarm01"),
            ("hand", "wrist"),
            ("thigh", "upperleg01"),
            ("shin", "lowerleg01"),
            ("foot", "foot"),
        )
    },
}
# canonical joint -> the canonical joint its bone points to (its direction)
CHILD = {
    "hips": "chest",  # Anny's lowest spine bone starts at the root itself
    "spine": "chest",
    "chest": "neck",
    "neck": "head",
    **{
        f"{side}_{a}": f"{side}_{b}"
        for side in ("left", "right")
        for a, b in (("clavicle", "upper_arm"), ("upper_arm", "forearm"), ("forearm", "hand"),
                     ("thigh", "shin"), ("shin", "foot"), ("foot", "toe"))
    },
}
# canonical joint -> its canonical parent
PARENT = {
    "spine": "hips",
    "chest": "spine",
    "neck": "chest",
    "head": "neck",
    **{
        f"{side}_{a}": (b if b in ("chest", "hips") else f"{side}_{b}")
        for side in ("left", "right")
        for a, b in (("clavicle", "chest"), ("upper_arm", "clavicle"), ("forearm", "upper_arm"), ("hand", "forearm"),
                     ("thigh", "hips"), ("shin", "thigh"), ("foot", "shin"), ("toe", "foot"))
    },
}
# bones whose rest frame is fixed by a left-right pair of children
LATERAL = {"hips": ("left_thigh", "right_thigh"), "chest": ("left_upper_arm", "right_upper_arm")}


def _world_axes(pos: np.ndarray, index: dict[str, int]) -> np.ndarray:
    """(3, 3) rotation from the file's world axes to the project's, from the source's
    (T, J, 3) joint positions: its up (mean hips to head) becomes +Z, and the first
    frame's left (thighs) becomes +X."""
    up = (pos[:, index["head"]] - pos[:, index["hips"]]).mean(axis=0)
    left = pos[0, index["left_thigh"]] - pos[0, index["right_thigh"]]
    axes = frame(up, left)
    if axes is None:
        raise MotionFileError("cannot tell up from left in this skeleton: its head is not above its hips, "
                              "or its thighs are at one place")
    return axes.T


def _bone_direction(rest: np.ndarray, first: dict[str, int], c: str, tol: float) -> tuple[str, np.ndarray] | None:
    """(child, direction) of canonical joint `c` in the rest pose: towards its CHILD, or,
    when that sits at the same place (CMU's `Neck` at `Spine1`), the CHILD's CHILD."""
    child = CHILD.get(c)
    while child is not None and child in first:
        d = rest[first[child]] - rest[first[c]]
        if np.linalg.norm(d) > tol:
            return child, d
        child = CHILD.get(child)
    return None


def retarget(body: AnnyBody, shape: torch.Tensor, source: MocapMotion, joint_map: JointMap) -> Motion:
    """Local-ref rotations (T, 104, 3, 3) and root translation driving Anny (`shape`
    (1, 6)) like the source skeleton, before grounding. Needs no unit: rotations carry
    over, and the root path is scaled by the ratio of leg lengths."""
    if joint_map.kind != "body":
        raise ValueError("a hand-only skeleton gives finger motion; use it as --hand-bvh")
    index = {c: source.names.index(src[-1]) for c, src in joint_map.joints.items()
             if c in ANNY_BONE or c.endswith("toe")}
    first = {c: source.names.index(src[0]) for c, src in joint_map.joints.items()}
    global_rotations, global_positions = source.forward_kinematics()
    C = _world_axes(global_positions, index)
    rest_src = source.rest_positions() @ C.T
    leg = _leg_length(lambda c: rest_src[first[c]])
    if not leg > 0:
        raise MotionFileError("the skeleton's legs have no length (hip, knee and ankle at one place)")
    tol = 1e-3 * leg  # lengths below this are joints at one place, in any unit
    heads = body.reference_bone_heads(shape)[0].double().numpy()
    bone = {n: i for i, n in enumerate(body.joint_names)}
    anny_head = {c: heads[bone[b]] for c, b in ANNY_BONE.items()}
    anny_head.update({f"{s}_toe": heads[[bone[f"toe{k}-1.{s[0].upper()}"] for k in range(1, 6)]].mean(0)
                      for s in ("left", "right")})

    Q: dict[str, np.ndarray] = {}
    for c in ANNY_BONE:  # parents come before children in ANNY_BONE's order
        if c not in index:
            continue
        pointing = _bone_direction(rest_src, first, c, tol)
        if c in LATERAL and pointing and all(k in index for k in LATERAL[c]):
            child, d_src = pointing
            a, b = LATERAL[c]
            src_frame = frame(d_src, rest_src[first[a]] - rest_src[first[b]])
            if src_frame is not None:
                Q[c] = src_frame @ frame(anny_head[child] - anny_head[c], anny_head[a] - anny_head[b]).T
                continue
        parent = PARENT.get(c)
        while parent is not None and parent not in Q:
            parent = PARENT.get(parent)
        q = Q.get(parent, np.eye(3))
        if pointing and pointing[0] in anny_head:
            child, d_src = pointing
            q = smallest_rotation(q @ (anny_head[child] - anny_head[c]), d_src) @ q
        Q[c] = q

    G = np.einsum("ab,tjbc,dc->tjad", C, global_rotations, C)  # world deltas from the rest
    if "head" in Q and "chest" in Q:
        # A rest pose says nothing about where its head looks, and the head sets the
        # camera view: on average over the clip, the head faces where the chest faces.
        on_chest = np.swapaxes(G[:, index["chest"]], -1, -2) @ G[:, index["head"]]
        Q["head"] = Rotation.from_matrix(on_chest).mean().as_matrix().T @ Q["chest"]
    frames = len(G)
    delta = np.tile(np.eye(3), (frames, len(body.joint_names), 1, 1))
    driven = {bone[ANNY_BONE[c]]: G[:, index[c]] @ Q[c] for c in Q}
    parents = body.anny.bone_parents
    for j in range(len(body.joint_names)):  # Anny lists parents before children
        if j in driven:
            delta[:, j] = driven[j]
        elif parents[j] >= 0:
            delta[:, j] = delta[:, parents[j]]
    local = delta.copy()
    for j in range(1, len(body.joint_names)):
        local[:, j] = np.swapaxes(delta[:, parents[j]], -1, -2) @ delta[:, j]

    hips = global_positions[:, index["hips"]] @ C.T
    ratio = _leg_length(anny_head.__getitem__) / leg
    return Motion(local, ratio * (hips - hips[0]), source.fps)


def _leg_length(head_of) -> float:
    """Hip to knee to ankle, from a canonical joint -> position function."""
    return float(sum(np.linalg.norm(head_of(f"left_{b}") - head_of(f"left_{a}"))
                     for a, b in (("thigh", "shin"), ("shin", "foot"))))


def file_motion(
    body: AnnyBody,
    identity,
    seconds: float | None,
    clip_seed: int,
    motion_path: str | Path | None,
    asf_path: str | Path | None = None,
    mapping_path: str | Path | None = None,
    hand_bvh_path: str | Path | None = None,
    style: bool = True,
) -> Motion:
    """A motion file (BVH, or AMC with its `asf_path`) performed by `identity`, feet on
    the floor, cut to `seconds` when given. With `style` the identity's way of moving
    (tempo, posture, amplitude) and procedural fingers are laid over it; without, the
    source motion is performed as it is, on the identity's body."""
    from synth.identity import stream

    if motion_path is None:
        raise ValueError("--hand-bvh needs a body motion: give --motion as well")
    source = read_motion(motion_path, asf_path)
    mapping = load_mapping(mapping_path) if mapping_path else None
    joint_map = map_skeleton(source.names, source.parents, mapping)
    try:
        motion = retarget(body, identity.shape_tensor(), source, joint_map)
    except MotionFileError as e:
        raise MotionFileError(f"{Path(motion_path).name}: {e}") from None
    if style:
        performed = identity.perform(body, motion, stream(identity.seed, "motion", clip_seed), plant=False)
    else:
        performed = ground_motion(body, identity.shape_tensor(), motion)
    if seconds is not None:  # after the style's retiming, which changes the length
        performed = performed.window(0, int(round(seconds * performed.fps)))
    if hand_bvh_path is not None:
        performed = splice_hand(body, identity.shape_tensor(), performed, read_bvh(hand_bvh_path),
                                hand_side(hand_bvh_path))
    return performed


# The 8 limb segments a retarget must reproduce: (canonical from, to) of the source and
# (keypoint from, to) of the 56 layout, per side.
LIMB_SEGMENTS = tuple(
    ((f"{s}_{a}", f"{s}_{b}"), (f"{s}_{ka}", f"{s}_{kb}"))
    for s in ("left", "right")
    for (a, b), (ka, kb) in (
        (("upper_arm", "forearm"), ("shoulder", "elbow")),
        (("forearm", "hand"), ("elbow", "wrist")),
        (("thigh", "shin"), ("hip", "knee")),
        (("shin", "foot"), ("knee", "ankle")),
    )
)


def limb_direction_error(source: MocapMotion, joint_map: JointMap, keypoints: np.ndarray) -> float:
    """Mean angle in degrees, over frames and the 8 limb segments, between the source
    skeleton's limbs (in the project's axes) and those of `keypoints` (T, 56, 3), the
    source performed frame for frame (`style=False`)."""
    from body import skeleton

    index = {c: source.names.index(src[-1]) for c, src in joint_map.joints.items()}
    first = {c: source.names.index(src[0]) for c, src in joint_map.joints.items()}
    pos = source.global_positions()
    pos = pos[: len(keypoints)] @ _world_axes(pos, index).T
    angles = []
    for (a, b), (ka, kb) in LIMB_SEGMENTS:
        d_src = pos[:, first[b]] - pos[:, first[a]]
        d_kp = keypoints[:, skeleton.INDEX[kb]] - keypoints[:, skeleton.INDEX[ka]]
        cos = np.sum(d_src * d_kp, -1) / (np.linalg.norm(d_src, axis=-1) * np.linalg.norm(d_kp, axis=-1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return float(np.mean(angles))
