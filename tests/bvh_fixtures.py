"""Small BVH files for the tests, written as text: a writer, a humanoid template that any
naming scheme renames, and a ManipNet-like hand."""

from __future__ import annotations

import gzip
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ZXY = ("Zrotation", "Xrotation", "Yrotation")


@dataclass(frozen=True)
class Joint:
    name: str
    parent: str | None
    offset: tuple[float, float, float]
    channels: tuple[str, ...] = ZXY
    end_site: tuple[float, float, float] | None = None


def bvh_text(
    joints: list[Joint],
    motion: dict[str, np.ndarray] | None = None,
    n_frames: int = 2,
    frame_time: float = 1 / 30,
    newline: str = "\n",
    indent: str = "  ",
) -> str:
    """BVH text; `motion` maps a joint name to its (T, n_channels) values (zeros if absent)."""
    motion = motion or {}
    if motion:
        n_frames = len(next(iter(motion.values())))
    children: dict[str | None, list[Joint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    lines, order = ["HIERARCHY"], []

    def emit(j: Joint, depth: int) -> None:
        pad = indent * depth
        order.append(j)
        lines.append(f"{pad}{'ROOT' if j.parent is None else 'JOINT'} {j.name}")
        lines.append(pad + "{")
        lines.append(f"{pad}{indent}OFFSET {' '.join(repr(float(v)) for v in j.offset)}")
        lines.append(f"{pad}{indent}CHANNELS {len(j.channels)} {' '.join(j.channels)}".rstrip())
        for c in children.get(j.name, []):
            emit(c, depth + 1)
        if j.end_site is not None:
            inner = pad + indent
            end = ' '.join(repr(float(v)) for v in j.end_site)
            lines.extend([f"{inner}End Site", inner + "{", f"{inner}{indent}OFFSET {end}", inner + "}"])
        lines.append(pad + "}")

    emit(children[None][0], 0)
    values = np.concatenate(
        [np.asarray(motion.get(j.name, np.zeros((n_frames, len(j.channels)))), dtype=float) for j in order], axis=1
    )
    lines += ["MOTION", f"Frames: {n_frames}", f"Frame Time: {frame_time:.7f}"]
    lines += [" ".join(repr(float(v)) for v in row) for row in values]
    return newline.join(lines) + newline


def write_bvh(path: Path, joints: list[Joint], gz: bool = False, **kwargs) -> Path:
    data = bvh_text(joints, **kwargs).encode()
    path.write_bytes(gzip.compress(data) if gz else data)
    return path


def _humanoid_template() -> list[tuple[str, str | None, tuple[float, float, float]]]:
    """(key, parent key, offset in metres): Y up, T-pose, +X is the left side."""
    t = [
        ("root", None, (0.0, 0.0, 0.0)),
        ("hips", "root", (0.0, 0.95, 0.0)),
        ("pelvis", "hips", (0.0, -0.02, 0.0)),
        ("spine", "hips", (0.0, 0.10, 0.0)),
        ("chest", "spine", (0.0, 0.20, 0.0)),
        ("neck", "chest", (0.0, 0.22, 0.0)),
        ("head", "neck", (0.0, 0.10, 0.0)),
    ]
    for side, x in (("left", 1.0), ("right", -1.0)):
        t += [
            (f"{side}_clavicle", "chest", (0.04 * x, 0.18, 0.0)),
            (f"{side}_upper_arm", f"{side}_clavicle", (0.15 * x, 0.0, 0.0)),
            (f"{side}_forearm", f"{side}_upper_arm", (0.28 * x, 0.0, 0.0)),
            (f"{side}_hand", f"{side}_forearm", (0.25 * x, 0.0, 0.0)),
            (f"{side}_buttock", "pelvis", (0.05 * x, 0.0, 0.0)),
            (f"{side}_thigh", f"{side}_buttock", (0.04 * x, -0.05, 0.0)),
            (f"{side}_shin", f"{side}_thigh", (0.0, -0.42, 0.0)),
            (f"{side}_foot", f"{side}_shin", (0.0, -0.42, 0.0)),
            (f"{side}_toe", f"{side}_foot", (0.0, -0.06, 0.13)),
        ]
        for finger, z in (("thumb", 0.03), ("index", 0.02), ("middle", 0.0), ("ring", -0.02), ("pinky", -0.04)):
            joints = ("cmc", "mcp", "ip") if finger == "thumb" else ("mcp", "pip", "dip")
            lengths = (0.03, 0.04, 0.03) if finger == "thumb" else (0.09, 0.045, 0.025)
            parent = f"{side}_hand"
            for j, length in zip(joints, lengths):
                t.append((f"{side}_{finger}_{j}", parent, (length * x, 0.0, z if parent.endswith("hand") else 0.0)))
                parent = f"{side}_{finger}_{j}"
    return t


HUMANOID = _humanoid_template()


def humanoid(names: dict[str, str | list[str]], scale: float = 1.0) -> list[Joint]:
    """The template with its keys renamed; a key missing from `names` is left out (its
    children hang from the nearest kept ancestor), a list of names splits a key into parts
    (the extra parts at zero offset). The root gets 6 channels, leaves an End Site."""
    offsets = {k: tuple(scale * v for v in o) for k, _, o in HUMANOID}
    parent_of = {k: p for k, p, _ in HUMANOID}
    kept = [k for k, _, _ in HUMANOID if k in names]
    inner = set()  # kept keys with a kept descendant
    for k in kept:
        up = parent_of[k]
        while up is not None:
            inner.add(up)
            up = parent_of[up]
    last_part: dict[str | None, str | None] = {None: None}
    joints = []
    for key in kept:
        up = parent_of[key]
        while up is not None and up not in names:
            up = parent_of[up]
        parts = [names[key]] if isinstance(names[key], str) else list(names[key])
        parent = last_part[up]
        for i, part in enumerate(parts):
            tip = tuple(0.4 * v for v in offsets[key]) if key not in inner and i == len(parts) - 1 else None
            offset = offsets[key] if i == 0 else (0.0, 0.0, 0.0)
            joints.append(Joint(part, parent, offset, ROOT_CHANNELS if parent is None else ZXY, tip))
            parent = part
        last_part[key] = parent
    return joints


def sided(table: dict[str, str | list[str]], left: str, right: str) -> dict[str, str | list[str]]:
    """Expand `{S}` in names of `{side}_...` keys into the scheme's side token."""
    out: dict[str, str | list[str]] = {}
    for key, value in table.items():
        if not key.startswith("{side}_"):
            out[key] = value
            continue
        for side, token in (("left", left), ("right", right)):
            names = [value] if isinstance(value, str) else value
            filled = [n.replace("{S}", token) for n in names]
            out[key.replace("{side}", side)] = filled[0] if isinstance(value, str) else filled
    return out


def manipnet_hand(scale: float = 1.0) -> list[Joint]:
    """A ManipNet-layout hand (WRIST root, thumb CMC split into FE/AA parts), metres * scale."""
    joints = [Joint("WRIST", None, (0.0, 0.0, 0.0), ROOT_CHANNELS[:3] + ("Yrotation", "Xrotation", "Zrotation"))]

    def chain(names: list[str], offsets: list[tuple[float, float, float]]) -> None:
        parent = "WRIST"
        for i, (n, o) in enumerate(zip(names, offsets)):
            tip = (0.02 * scale, 0.0, 0.0) if i == len(names) - 1 else None
            joints.append(Joint(n, parent, tuple(scale * v for v in o), ("Yrotation", "Xrotation", "Zrotation"), tip))
            parent = n

    chain(
        ["THUMB_CMC_FE", "THUMB_CMC_AA", "THUMB_MCP_FE", "THUMB_IP_FE"],
        [(0.025, 0.0, 0.02), (0.0, 0.0, 0.0), (0.045, 0.0, 0.0), (0.03, 0.0, 0.0)],
    )
    for finger, z in (("INDEX", 0.02), ("MIDDLE", 0.0), ("RING", -0.02), ("PINKY", -0.04)):
        chain(
            [f"{finger}_MCP", f"{finger}_PIP_FE", f"{finger}_DIP_FE"],
            [(0.09, 0.0, z), (0.045, 0.0, 0.0), (0.025, 0.0, 0.0)],
        )
    return joints


# -- CMU: one skeleton as ASF bones, written as ASF/AMC and in CMU's BVH dialects ------

CMU_UNIT_M = 0.0254 / 0.45  # CMU's length unit: 1/0.45 inch
ZYX = ("Zrotation", "Yrotation", "Xrotation")


@dataclass(frozen=True)
class AsfBone:
    name: str
    parent: str  # "root" for the bones at the root
    vector: tuple[float, float, float]  # direction * length, metres, Y up, +X left, facing +Z
    axis: tuple[float, float, float]  # ASF `axis`, degrees, XYZ
    dof: tuple[str, ...]


def cmu_bones(thorax_m: float = 0.11, arms_down_deg: float = 0.0) -> list[AsfBone]:
    """A CMU-like skeleton; `thorax_m=0` puts the neck and both clavicles at the thorax's
    start, as CMU's MotionBuilder-style BVH conversion does (`Neck` at `Spine1`);
    `arms_down_deg` lowers the arms of the rest pose from a T-pose to an A-pose."""
    rxyz = ("rx", "ry", "rz")
    sides = (("l", 1.0), ("r", -1.0))
    legs = [
        bone
        for s, x in sides
        for bone in (
            AsfBone(f"{s}hipjoint", "root", (0.09 * x, -0.09, 0.04), (0, 0, 0), ()),
            AsfBone(f"{s}femur", f"{s}hipjoint", (0.14 * x, -0.39, 0.0), (0, 0, 20 * x), rxyz),
            AsfBone(f"{s}tibia", f"{s}femur", (0.14 * x, -0.40, 0.0), (0, 0, 20 * x), ("rx",)),
            AsfBone(f"{s}foot", f"{s}tibia", (0.01 * x, -0.03, 0.11), (-90, 0, 20 * x), ("rx", "rz")),
            AsfBone(f"{s}toes", f"{s}foot", (0.0, 0.0, 0.05), (-90, 0, 20 * x), ("rx",)),
        )
    ]
    spine = [
        AsfBone("lowerback", "root", (0.0, 0.11, -0.01), (0, 0, 0), rxyz),
        AsfBone("upperback", "lowerback", (0.0, 0.11, 0.0), (0, 0, 0), rxyz),
        AsfBone("thorax", "upperback", (0.0, thorax_m, 0.0), (0, 0, 0), rxyz),
        AsfBone("lowerneck", "thorax", (0.0, 0.09, 0.01), (0, 0, 0), rxyz),
        AsfBone("upperneck", "lowerneck", (0.0, 0.08, 0.0), (0, 0, 0), rxyz),
        AsfBone("head", "upperneck", (0.0, 0.09, 0.0), (0, 0, 0), rxyz),
    ]
    arms = [
        bone
        for s, x in sides
        for bone in (
            AsfBone(f"{s}clavicle", "thorax", (0.15 * x, 0.04, 0.0), (0, 0, 0), ("ry", "rz")),
            AsfBone(f"{s}humerus", f"{s}clavicle", (0.28 * x, 0.0, 0.0), (180, -30 * x, -90 * x), rxyz),
            AsfBone(f"{s}radius", f"{s}humerus", (0.25 * x, 0.0, 0.0), (180, -30 * x, -90 * x), ("rx",)),
            AsfBone(f"{s}wrist", f"{s}radius", (0.05 * x, 0.0, 0.0), (0, 90 * x, 90 * x), ("ry",)),
            AsfBone(f"{s}hand", f"{s}wrist", (0.07 * x, 0.0, 0.0), (0, 90 * x, 90 * x), ("rx", "rz")),
            AsfBone(f"{s}fingers", f"{s}hand", (0.04 * x, 0.0, 0.0), (0, 90 * x, 90 * x), ("rx",)),
            AsfBone(f"{s}thumb", f"{s}wrist", (0.02 * x, 0.0, 0.02), (-90, 45 * x, 0), ("rx", "rz")),
        )
    ]
    a = np.radians(arms_down_deg)
    for k, b in enumerate(arms):
        if not b.name.endswith("clavicle"):
            x, y, z = b.vector
            side = 1.0 if b.name[0] == "l" else -1.0
            arms[k] = AsfBone(b.name, b.parent, (x * np.cos(a) + side * y * np.sin(a),
                                                 y * np.cos(a) - side * x * np.sin(a), z), b.axis, b.dof)
    return legs + spine + arms


CMU_BONES = cmu_bones()
# ASF bone -> joint name, per BVH dialect (each bone is the joint at its start)
CMU_DIALECTS = {
    "motionbuilder": {"root": "Hips", "lhipjoint": "LHipJoint", "lfemur": "LeftUpLeg", "ltibia": "LeftLeg",
                      "lfoot": "LeftFoot", "ltoes": "LeftToeBase", "lowerback": "LowerBack", "upperback": "Spine",
                      "thorax": "Spine1", "lowerneck": "Neck", "upperneck": "Neck1", "head": "Head",
                      "lclavicle": "LeftShoulder", "lhumerus": "LeftArm", "lradius": "LeftForeArm",
                      "lwrist": "LeftHand", "lhand": "LeftFingerBase", "lfingers": "LeftHandIndex1",
                      "lthumb": "LThumb"},
    "original": {"root": "Hips", "lhipjoint": "LHipJoint", "lfemur": "LeftHip", "ltibia": "LeftKnee",
                 "lfoot": "LeftAnkle", "ltoes": "LeftToe", "lowerback": "lowerback", "upperback": "Chest",
                 "thorax": "Chest2", "lowerneck": "lowerneck", "upperneck": "Neck", "head": "Head",
                 "lclavicle": "LeftCollar", "lhumerus": "LeftShoulder", "lradius": "LeftElbow",
                 "lwrist": "LeftWrist", "lhand": "lhand", "lfingers": "LFingers", "lthumb": "LThumb"},
}
# the same skeleton written by another converter: `LeftFingerBase, LFingers, LThumb`
CMU_DIALECTS["motionbuilder_lfingers"] = CMU_DIALECTS["motionbuilder"] | {"lfingers": "LFingers"}


def cmu_joint_name(dialect: str, bone: str) -> str:
    names = CMU_DIALECTS[dialect]
    if bone in names:
        return names[bone]
    left = names["l" + bone[1:]]  # the right side mirrors the left: Left* / L* / l*
    if left.startswith("Left"):
        return "Right" + left[4:]
    return ("R" if left[0] == "L" else "r") + left[1:]


def cmu_walk(frames: int, fps: float) -> dict[str, np.ndarray]:
    """ASF bone -> (T, n_dof) values in degrees (root: tx ty tz in CMU units, rx ry rz):
    strides with swinging legs and arms, a little turn and lean; frame 0 is the rest pose
    with the root at its standing height."""
    t = np.arange(frames) / fps
    s = np.sin(2 * np.pi * t)
    zero = np.zeros(frames)
    hip_height = 0.93 / CMU_UNIT_M
    values = {"root": np.stack([0.5 * s, hip_height + zero, 20 * t, 4 * s, 10 * t, zero], axis=1)}
    values["lowerback"] = np.stack([6 * s, zero, zero], axis=1)
    for side, sign in (("l", 1.0), ("r", -1.0)):
        values[f"{side}femur"] = np.stack([-30 * sign * s, zero, zero], axis=1)
        values[f"{side}tibia"] = (40 * np.clip(sign * s, 0, None))[:, None]
        values[f"{side}humerus"] = np.stack([25 * sign * s, zero, -50 * sign * np.abs(s)], axis=1)
        values[f"{side}radius"] = (30 * np.abs(s))[:, None]
    return values


def asf_text(bones: list[AsfBone] = CMU_BONES) -> str:
    lines = [":version 1.10", ":name VICON", ":units", "  mass 1.0", "  length 0.45", "  angle deg",
             ":root", "   order TX TY TZ RX RY RZ", "   axis XYZ", "   position 0 0 0", "   orientation 0 0 0",
             ":bonedata"]
    for k, b in enumerate(bones, 1):
        v = np.asarray(b.vector) / CMU_UNIT_M
        length = float(np.linalg.norm(v))
        lines += ["  begin", f"     id {k}", f"     name {b.name}",
                  f"     direction {' '.join(repr(float(x)) for x in v / length)}", f"     length {length!r}",
                  f"     axis {' '.join(repr(float(a)) for a in b.axis)} XYZ"]
        if b.dof:
            lines += [f"    dof {' '.join(b.dof)}", "    limits " + "\n           ".join("(-180.0 180.0)" for _ in b.dof)]
        lines.append("  end")
    children: dict[str, list[str]] = {}
    for b in bones:
        children.setdefault(b.parent, []).append(b.name)
    lines += [":hierarchy", "  begin"] + [f"    {p} {' '.join(cs)}" for p, cs in children.items()] + ["  end"]
    return "\n".join(lines) + "\n"


def amc_text(values: dict[str, np.ndarray], bones: list[AsfBone] = CMU_BONES) -> str:
    frames = len(values["root"])
    order = ["root"] + [b.name for b in bones if b.dof]
    dof = {b.name: len(b.dof) for b in bones} | {"root": 6}
    lines = ["#!OML:ASF test.asf", ":FULLY-SPECIFIED", ":DEGREES"]
    for t in range(frames):
        lines.append(str(t + 1))
        for name in order:
            row = values.get(name, np.zeros((frames, dof[name])))[t]
            lines.append(f"{name} {' '.join(repr(float(v)) for v in row)}")
    return "\n".join(lines) + "\n"


def _euler_xyz(degrees: np.ndarray, axes: str) -> np.ndarray:
    """(T, 3, 3) rotations of the ASF convention: the listed axes applied in order."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler(axes.lower(), degrees, degrees=True).as_matrix()  # lower case: extrinsic


def cmu_bvh_text(dialect: str, values: dict[str, np.ndarray], fps: float, bones: list[AsfBone] = CMU_BONES) -> str:
    """The ASF/AMC motion as CMU's converters write BVH: the joint at each bone's start,
    offsets in CMU units, `Zrotation Yrotation Xrotation` on every joint, an End Site
    with zero offset where a converter leaves it so."""
    from scipy.spatial.transform import Rotation

    frames = len(values["root"])
    joints = [Joint(cmu_joint_name(dialect, "root"), None, (0.0, 0.0, 0.0), ROOT_CHANNELS[:3] + ZYX)]
    by_name = {b.name: b for b in bones}
    has_child = {b.parent for b in bones}
    motion = {}
    root = values["root"]
    local = Rotation.from_euler("xyz", root[:, 3:], degrees=True).as_matrix()
    motion[joints[0].name] = np.concatenate(
        [root[:, :3], Rotation.from_matrix(local).as_euler("ZYX", degrees=True)], axis=1)
    for b in bones:
        parent = by_name.get(b.parent)
        offset = tuple(np.asarray(parent.vector) / CMU_UNIT_M) if parent else (0.0, 0.0, 0.0)
        tip = None if b.name in has_child else (tuple(np.asarray(b.vector) / CMU_UNIT_M) if b.name != "lthumb"
                                                 and b.name != "rthumb" else (0.0, 0.0, 0.0))
        name = cmu_joint_name(dialect, b.name)
        joints.append(Joint(name, cmu_joint_name(dialect, b.parent), offset, ZYX, tip))
        C = _euler_xyz(np.asarray(b.axis, dtype=float)[None], "XYZ")[0]
        dof_values = values.get(b.name, np.zeros((frames, len(b.dof))))
        M = np.broadcast_to(np.eye(3), (frames, 3, 3))
        for k, d in enumerate(b.dof):
            M = _euler_xyz(dof_values[:, k : k + 1], d[1]) @ M
        motion[name] = Rotation.from_matrix(C @ M @ C.T).as_euler("ZYX", degrees=True)
    return bvh_text(joints, motion=motion, frame_time=1.0 / fps)
