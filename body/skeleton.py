"""The 56-keypoint whole-body layout: the one definition every module uses.

16 body keypoints (the UnrealEgo / EgoPoseFormer joints) followed by 20 finger
keypoints of the left hand and 20 of the right. A hand's 21-keypoint MANO-order set
is its body wrist followed by its 20 finger keypoints.
"""

from __future__ import annotations

BODY_NAMES: tuple[str, ...] = (
    "head",
    "neck",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_toe",
    "right_toe",
)

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
# MANO order within a finger, proximal to distal.
FINGER_JOINTS: dict[str, tuple[str, ...]] = {
    "thumb": ("cmc", "mcp", "ip", "tip"),
    **{f: ("mcp", "pip", "dip", "tip") for f in FINGERS[1:]},
}


def _finger_names(side: str) -> tuple[str, ...]:
    return tuple(f"{side}_{f}_{j}" for f in FINGERS for j in FINGER_JOINTS[f])


LEFT_FINGER_NAMES = _finger_names("left")
RIGHT_FINGER_NAMES = _finger_names("right")

KEYPOINT_NAMES: tuple[str, ...] = BODY_NAMES + LEFT_FINGER_NAMES + RIGHT_FINGER_NAMES
NUM_KEYPOINTS = len(KEYPOINT_NAMES)  # 56
NUM_BODY = len(BODY_NAMES)  # 16
NUM_FINGER = len(LEFT_FINGER_NAMES)  # 20 per hand
INDEX: dict[str, int] = {name: i for i, name in enumerate(KEYPOINT_NAMES)}

BODY = tuple(range(NUM_BODY))
LEFT_FINGERS = tuple(range(NUM_BODY, NUM_BODY + NUM_FINGER))
RIGHT_FINGERS = tuple(range(NUM_BODY + NUM_FINGER, NUM_KEYPOINTS))
# 21-keypoint MANO-order hand sets: wrist first.
LEFT_HAND = (INDEX["left_wrist"],) + LEFT_FINGERS
RIGHT_HAND = (INDEX["right_wrist"],) + RIGHT_FINGERS
HANDS = (LEFT_HAND, RIGHT_HAND)

# The hand model's condition.
UPPER_BODY = tuple(
    INDEX[n]
    for n in (
        "head",
        "neck",
        "left_shoulder",
        "right_shoulder",
        "left_elbow",
        "right_elbow",
        "left_wrist",
        "right_wrist",
    )
)
FEET = tuple(INDEX[n] for n in ("left_ankle", "right_ankle", "left_toe", "right_toe"))


def _hand_bones(side: str) -> list[tuple[str, str]]:
    bones = []
    for f in FINGERS:
        chain = [f"{side}_wrist"] + [f"{side}_{f}_{j}" for j in FINGER_JOINTS[f]]
        bones += list(zip(chain[:-1], chain[1:]))
    return bones


def _body_bones() -> list[tuple[str, str]]:
    bones = [("neck", "head"), ("left_hip", "right_hip")]
    for s in ("left", "right"):
        bones += [
            (f"{s}_shoulder", f"{s}_elbow"),
            (f"{s}_elbow", f"{s}_wrist"),
            (f"{s}_hip", f"{s}_knee"),
            (f"{s}_knee", f"{s}_ankle"),
            (f"{s}_ankle", f"{s}_toe"),
        ]
    return bones


def _indexed(pairs: list[tuple[str, str]]) -> tuple[tuple[int, int], ...]:
    return tuple((INDEX[a], INDEX[b]) for a, b in pairs)


# Segments whose length a body keeps in every pose (parent, child): what bone lengths,
# Bone Err. and identity priors are measured on. 12 body + 2 x 20 finger segments.
BODY_BONES = _indexed(_body_bones())
HAND_BONES = _indexed(_hand_bones("left") + _hand_bones("right"))
BONES = BODY_BONES + HAND_BONES
BONE_NAMES: tuple[str, ...] = tuple(f"{KEYPOINT_NAMES[a]}-{KEYPOINT_NAMES[b]}" for a, b in BONES)

# Graph of the graph networks: the bones plus the shoulder girdle and the torso sides,
# which stretch when the shoulders shrug or the spine bends (so they are not bones).
GRAPH_EDGES = BONES + _indexed(
    [("neck", f"{s}_shoulder") for s in ("left", "right")] + [(f"{s}_shoulder", f"{s}_hip") for s in ("left", "right")]
)


def _mirror_name(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[len("left_") :]
    if name.startswith("right_"):
        return "left_" + name[len("right_") :]
    return name


# MIRROR[i] is the keypoint that i becomes under a left/right reflection.
MIRROR = tuple(INDEX[_mirror_name(n)] for n in KEYPOINT_NAMES)


def subset_edges(edges, indices) -> tuple[tuple[int, int], ...]:
    """Edges restricted to a keypoint subset, re-indexed into that subset's order."""
    position = {k: i for i, k in enumerate(indices)}
    return tuple((position[a], position[b]) for a, b in edges if a in position and b in position)
