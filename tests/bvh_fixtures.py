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
