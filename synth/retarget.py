"""BVH motion onto the Anny body of any identity.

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

from body.models.anny_model import AnnyBody
from synth.bvh import BvhMotion, read_bvh
from synth.joint_map import JointMap, load_mapping, map_skeleton
from synth.motion import Motion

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


def _frame(primary: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal columns: lateral (made orthogonal), primary x lateral, primary."""
    p = primary / np.linalg.norm(primary)
    x = lateral - np.dot(lateral, p) * p
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(p, x), p], axis=1)


def _smallest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation turning direction a onto direction b."""
    from scipy.spatial.transform import Rotation

    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), np.dot(a, b)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        ortho = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return Rotation.from_rotvec(np.pi * ortho / np.linalg.norm(ortho)).as_matrix()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()


def _world_axes(bvh: BvhMotion, index: dict[str, int]) -> np.ndarray:
    """(3, 3) rotation from the file's world axes to the project's: its up (mean hips
    to head) becomes +Z, and the first frame's left (thighs) becomes +X."""
    pos = bvh.global_positions()
    up = (pos[:, index["head"]] - pos[:, index["hips"]]).mean(axis=0)
    left = pos[0, index["left_thigh"]] - pos[0, index["right_thigh"]]
    return _frame(up, left).T


def _rest_positions(bvh: BvhMotion) -> np.ndarray:
    """(J, 3) joint positions of the zero-rotation rest pose, from the offsets."""
    rest = np.zeros((len(bvh.names), 3))
    for j, p in enumerate(bvh.parents):
        rest[j] = bvh.offsets[j] if p < 0 else rest[p] + bvh.offsets[j]
    return rest


def retarget(body: AnnyBody, shape: torch.Tensor, bvh: BvhMotion, joint_map: JointMap) -> Motion:
    """Local-ref rotations (T, 104, 3, 3) and root translation driving Anny (`shape`
    (1, 6)) like the BVH skeleton, before grounding."""
    if joint_map.kind != "body":
        raise ValueError("a hand-only BVH gives finger motion; use it as --hand-bvh")
    index = {c: bvh.names.index(src[-1]) for c, src in joint_map.joints.items() if c in ANNY_BONE or c.endswith("toe")}
    first = {c: bvh.names.index(src[0]) for c, src in joint_map.joints.items()}
    C = _world_axes(bvh, index)
    rest_bvh = _rest_positions(bvh) @ C.T
    heads = body.reference_bone_heads(shape)[0].double().numpy()
    bone = {n: i for i, n in enumerate(body.joint_names)}
    anny_head = {c: heads[bone[b]] for c, b in ANNY_BONE.items()}
    anny_head.update({f"{s}_toe": heads[[bone[f"toe{k}-1.{s[0].upper()}"] for k in range(1, 6)]].mean(0)
                      for s in ("left", "right")})

    Q: dict[str, np.ndarray] = {}
    for c in ANNY_BONE:  # parents come before children in ANNY_BONE's order
        if c not in index:
            continue
        if c in LATERAL and all(k in index for k in LATERAL[c]) and CHILD[c] in first:
            a, b = LATERAL[c]
            d_bvh = rest_bvh[first[CHILD[c]]] - rest_bvh[first[c]]
            d_anny = anny_head[CHILD[c]] - anny_head[c]
            Q[c] = _frame(d_bvh, rest_bvh[first[a]] - rest_bvh[first[b]]) @ _frame(
                d_anny, anny_head[a] - anny_head[b]).T
            continue
        parent = PARENT.get(c)
        while parent is not None and parent not in Q:
            parent = PARENT.get(parent)
        q = Q.get(parent, np.eye(3))
        child = CHILD.get(c)
        if child in first and child in anny_head:
            d_bvh = rest_bvh[first[child]] - rest_bvh[first[c]]
            d_anny = anny_head[child] - anny_head[c]
            if np.linalg.norm(d_bvh) > 1e-6:
                q = _smallest_rotation(q @ d_anny, d_bvh) @ q
        Q[c] = q

    G = np.einsum("ab,tjbc,dc->tjad", C, bvh.global_rotations(), C)  # world deltas from the BVH rest
    if "head" in Q and "chest" in Q:
        # A BVH rest pose says nothing about where its head looks, and the head sets the
        # camera view: on average over the clip, the head faces where the chest faces.
        from scipy.spatial.transform import Rotation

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

    hips = bvh.global_positions()[:, index["hips"]] @ C.T
    ratio = _leg_length(anny_head.__getitem__) / _leg_length(lambda c: rest_bvh[first[c]])
    return Motion(local, ratio * (hips - hips[0]), bvh.fps)


def _leg_length(head_of) -> float:
    """Hip to knee to ankle, from a canonical joint -> position function."""
    return float(sum(np.linalg.norm(head_of(f"left_{b}") - head_of(f"left_{a}"))
                     for a, b in (("thigh", "shin"), ("shin", "foot"))))


def bvh_motion(
    body: AnnyBody,
    identity,
    seconds: float | None,
    clip_seed: int,
    bvh_path: str | Path | None,
    mapping_path: str | Path | None = None,
    hand_bvh_path: str | Path | None = None,
) -> Motion:
    """A BVH body motion performed by `identity` (its style, fingers, feet on the floor),
    cut to `seconds` when given."""
    from synth.identity import stream

    if bvh_path is None:
        raise ValueError("--hand-bvh needs a body motion: give --bvh as well")
    bvh = read_bvh(bvh_path)
    mapping = load_mapping(mapping_path) if mapping_path else None
    joint_map = map_skeleton(bvh.names, bvh.parents, mapping)
    motion = retarget(body, identity.shape_tensor(), bvh, joint_map)
    rng = stream(identity.seed, "motion", clip_seed)
    performed = identity.perform(body, motion, rng, plant=False)
    if seconds is not None:  # after the style's retiming, which changes the length
        performed = performed.window(0, int(round(seconds * performed.fps)))
    if hand_bvh_path is not None:
        from synth.hands import hand_side, splice_hand

        performed = splice_hand(body, identity.shape_tensor(), performed, read_bvh(hand_bvh_path),
                                hand_side(hand_bvh_path))
    return performed
