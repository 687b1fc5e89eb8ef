"""ASF/AMC reader (Acclaim, the CMU database's own format) -> `MocapMotion`.

ASF holds the skeleton: `:units`, `:root` (the order of the AMC root values and the
Euler order of its orientation), `:bonedata` (per bone a unit `direction` and a `length`
in world axes at rest, an `axis` "a b c ORDER" fixing the bone's local frame, and its
`dof`), and `:hierarchy`. AMC holds one line per bone per frame with its dof values.

Semantics, fixed here once:

- Euler angles are applied in the order listed, about fixed axes: `axis 10 20 30 XYZ`
  is C = Rz(30) @ Ry(20) @ Rx(10), dof `rx ry rz` is M = Rz @ Ry @ Rx (the `Zrotation
  Yrotation Xrotation` of CMU's BVH conversions).
- A bone's world rotation is parent_world @ C @ M @ C^-1; the root's is
  C_root @ M_root @ C_root^-1 and its position the AMC translation.
- As a joint tree, each bone becomes the joint at its start (the end of its parent), so
  its rest offset is its parent's `direction * length`; a leaf's own vector is its end
  site. The rest pose is ASF's: all dof values zero.
- Units: `:units length L` is CMU's convention that one file unit is 1/L inch; `angle`
  deg or rad (an AMC `:RADIANS` / `:DEGREES` line overrides it). AMC has no frame rate:
  `source_fps` (CMU: 120).
"""

from __future__ import annotations

import gzip
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from synth.mocap import MocapMotion, MotionFileError, check_unit, resample, usable_frames
from synth.skeleton_geometry import axis_rotations

_AXES = {"x": 0, "y": 1, "z": 2}
INCH_M = 0.0254


class AsfAmcError(MotionFileError):
    """A malformed ASF or AMC file; the message names the file and the line."""


@dataclass
class _Bone:
    name: str
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 0.0
    axis: tuple[tuple[float, float, float], str] = ((0.0, 0.0, 0.0), "XYZ")
    dof: tuple[str, ...] = ()  # e.g. ("rx", "ry", "rz"); the root's: "tx" ... "rz"


@dataclass
class _Asf:
    bones: dict[str, _Bone]
    children: dict[str, list[str]]
    length: float | None  # `:units length`
    degrees: bool
    root_position: np.ndarray  # (3,) the root's rest position (`:root position`)


def read_asf_amc(asf: str | Path, amc: str | Path, fps: float | None = 30.0, unit: str | None = None,
                 source_fps: float = 120.0) -> MocapMotion:
    """The motion of `amc` on the skeleton of `asf`, resampled to `fps` (None: `source_fps`)."""
    asf, amc = Path(asf), Path(amc)
    if fps is not None and not fps > 0:
        raise AsfAmcError(f"{amc.name}: fps must be positive, got {fps}")
    skeleton = _parse_asf(_lines(asf), asf.name)
    scale = check_unit(unit, asf.name)
    if unit is None and skeleton.length:
        unit, scale = f"inch/{skeleton.length:g}", INCH_M / skeleton.length
    values, degrees = _parse_amc(_lines(amc), amc.name, skeleton)

    order = ["root"]  # parents before children
    for name in order:
        order += skeleton.children.get(name, [])
    index = {n: i for i, n in enumerate(order)}
    parents = [-1] + [next(index[p] for p, cs in skeleton.children.items() if n in cs) for n in order[1:]]
    bones = [skeleton.bones[n] for n in order]
    vectors = np.array([b.direction * b.length for b in bones])
    offsets = np.zeros((len(order), 3))
    offsets[1:] = vectors[parents[1:]]  # the root is a point (no vector): its children start at it
    offsets[0] = skeleton.root_position
    end_sites = {j: vectors[j] for j in range(1, len(order)) if not skeleton.children.get(order[j])}

    T = len(next(iter(values.values()))) if values else 0
    rotations = np.empty((T, len(order), 3, 3))
    positions = np.broadcast_to(offsets, (T, len(order), 3)).copy()
    to_rad = np.pi / 180.0 if (skeleton.degrees if degrees is None else degrees) else 1.0
    for j, bone in enumerate(bones):
        v = values.get(bone.name, np.zeros((T, len(bone.dof))))
        rotated = [(d, v[:, k]) for k, d in enumerate(bone.dof) if d[0] == "r"]
        M = _compose([(_AXES[d[1]], a * to_rad) for d, a in rotated], T)
        angles, axis_order = bone.axis
        C = _compose([(_AXES[a.lower()], np.full(1, np.deg2rad(x) if skeleton.degrees else x))
                      for a, x in zip(axis_order, angles)], 1)[0]
        rotations[:, j] = C @ M @ C.T
        for k, d in enumerate(bone.dof):
            if d[0] == "t":
                positions[:, j, _AXES[d[1]]] = v[:, k]
    good = usable_frames(rotations, positions, source_fps, amc.name, AsfAmcError)
    rotations, positions = resample(rotations, positions, good, source_fps, fps or source_fps)
    k = scale or 1.0
    return MocapMotion(
        names=tuple(order), parents=tuple(parents), offsets=offsets * k,
        end_sites={j: v * k for j, v in end_sites.items()}, rotations=rotations, positions=positions * k,
        fps=float(fps or source_fps), source_fps=float(source_fps), unit=unit, scale_to_m=scale,
    )


def _lines(path: Path) -> list[str]:
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise AsfAmcError(f"{path.name}: cannot read it ({e.strerror})") from None
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    return raw.decode("utf-8-sig", errors="replace").splitlines()


def _compose(rotations: list[tuple[int, np.ndarray]], T: int) -> np.ndarray:
    """(T, 3, 3): the axis rotations (axis, (T,) radians) applied in the order listed."""
    out = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
    for axis, angle in rotations:
        out = axis_rotations(axis, angle) @ out
    return out


def _numbers(tokens: list[str], count: int, src: str, ln: int, what: str) -> list[float]:
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        values = []
    if len(values) != count:
        raise AsfAmcError(f"{src}:{ln}: expected {what}")
    return values


def _parse_asf(lines: list[str], src: str) -> _Asf:
    bones = {"root": _Bone("root", dof=("tx", "ty", "tz", "rx", "ry", "rz"))}
    children: dict[str, list[str]] = {}
    length, degrees, root_position = None, True, np.zeros(3)
    section, bone = None, None
    for ln, line in enumerate(lines, 1):
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        key = tokens[0].lower()
        if key.startswith(":"):
            section, bone = key, None
            continue
        if section == ":units":
            if key == "length":
                length = _numbers(tokens[1:], 1, src, ln, "length L")[0]
                if not length > 0:
                    raise AsfAmcError(f"{src}:{ln}: the length unit must be positive")
            elif key == "angle":
                if tokens[1:] not in (["deg"], ["rad"]):
                    raise AsfAmcError(f"{src}:{ln}: expected angle deg or angle rad")
                degrees = tokens[1] == "deg"
        elif section == ":root":
            root = bones["root"]
            if key == "order":
                root.dof = tuple(t.lower() for t in tokens[1:])
                if sorted(root.dof) != ["rx", "ry", "rz", "tx", "ty", "tz"]:
                    raise AsfAmcError(f"{src}:{ln}: the root order must list TX TY TZ RX RY RZ once each")
            elif key == "axis":
                root.axis = (root.axis[0], _euler_order(tokens[1:], src, ln))
            elif key == "position":
                root_position = np.array(_numbers(tokens[1:], 3, src, ln, "position x y z"))
            elif key == "orientation":
                root.axis = (tuple(_numbers(tokens[1:], 3, src, ln, "orientation a b c")), root.axis[1])
        elif section == ":bonedata":
            if key == "begin":
                bone = _Bone("")
            elif key == "end":
                if bone is None or not bone.name:
                    raise AsfAmcError(f"{src}:{ln}: a bone without a name")
                if bone.name in bones:
                    raise AsfAmcError(f"{src}:{ln}: duplicate bone {bone.name!r}")
                norm = np.linalg.norm(bone.direction)
                bone.direction = bone.direction / norm if norm > 0 else bone.direction
                bones[bone.name] = bone
                bone = None
            elif bone is None:
                raise AsfAmcError(f"{src}:{ln}: {tokens[0]!r} outside a begin/end bone block")
            elif key == "name":
                bone.name = tokens[1] if len(tokens) > 1 else ""
            elif key == "direction":
                bone.direction = np.array(_numbers(tokens[1:], 3, src, ln, "direction x y z"))
            elif key == "length":
                bone.length = _numbers(tokens[1:], 1, src, ln, "length L")[0]
            elif key == "axis":
                bone.axis = (tuple(_numbers(tokens[1:4], 3, src, ln, "axis a b c ORDER")),
                             _euler_order(tokens[4:], src, ln))
            elif key == "dof":
                bone.dof = tuple(t.lower() for t in tokens[1:])
                if any(d not in ("rx", "ry", "rz", "tx", "ty", "tz", "l") for d in bone.dof):
                    raise AsfAmcError(f"{src}:{ln}: unknown dof in {' '.join(tokens[1:])}")
                if "l" in bone.dof:
                    raise AsfAmcError(f"{src}:{ln}: bone {bone.name!r}: length dof (l) is not supported")
        elif section == ":hierarchy" and key not in ("begin", "end"):
            unknown = [t for t in tokens if t not in bones]
            if unknown:
                raise AsfAmcError(f"{src}:{ln}: the hierarchy names unknown bone(s) {', '.join(unknown)}")
            children.setdefault(tokens[0], []).extend(tokens[1:])
    _check_tree(bones, children, src)
    return _Asf(bones, children, length, degrees, root_position)


def _euler_order(tokens: list[str], src: str, ln: int) -> str:
    order = tokens[0].upper() if len(tokens) == 1 else ""
    if sorted(order) != ["X", "Y", "Z"]:
        raise AsfAmcError(f"{src}:{ln}: expected an Euler order like XYZ")
    return order


def _check_tree(bones: dict[str, _Bone], children: dict[str, list[str]], src: str) -> None:
    """Every bone hangs from the root exactly once."""
    if not children:
        raise AsfAmcError(f"{src}: no :hierarchy section")
    seen, stack = {"root"}, ["root"]
    while stack:
        for c in children.get(stack.pop(), []):
            if c in seen:
                raise AsfAmcError(f"{src}: bone {c!r} appears twice in the hierarchy")
            seen.add(c)
            stack.append(c)
    loose = [b for b in bones if b not in seen]
    if loose:
        raise AsfAmcError(f"{src}: bone(s) {', '.join(loose)} are not connected to the root")


def _parse_amc(lines: list[str], src: str, skeleton: _Asf) -> tuple[dict[str, np.ndarray], bool | None]:
    """Bone -> (T, n_dof) values, and whether the file says its angles are degrees.

    Lines are only split and sorted by bone here; each bone's values are then parsed in
    one vectorised call, which is what makes a long capture quick to read.
    """
    text: dict[str, list[str]] = {b: [] for b, bone in skeleton.bones.items() if bone.dof}
    where: dict[str, list[tuple[int, int]]] = {b: [] for b in text}  # (frame, line) of each row
    degrees, frame = None, 0
    for ln, line in enumerate(lines, 1):
        head, _, rest = line.strip().partition(" ")
        if not head or head[0] == "#":
            continue
        if head[0] == ":":
            word = head.upper()
            degrees = True if word == ":DEGREES" else False if word == ":RADIANS" else degrees
        elif head.isdigit() and not rest.strip():
            frame += 1
        elif head not in text:
            what = "has no dof in the skeleton" if head in skeleton.bones else "is not in the skeleton"
            raise AsfAmcError(f"{src}:{ln}: bone {head!r} {what}")
        elif not frame:
            raise AsfAmcError(f"{src}:{ln}: bone values before the first frame number")
        else:
            text[head].append(rest)
            where[head].append((frame, ln))
    if not frame:
        raise AsfAmcError(f"{src}: no frames")
    values = {}
    for bone, rows in text.items():
        frames = np.array([f for f, _ in where[bone]], dtype=int)
        if len(frames) != frame or (frames != np.arange(1, frame + 1)).any():
            k = int(np.flatnonzero(np.bincount(frames, minlength=frame + 1)[1:] != 1)[0]) + 1
            raise AsfAmcError(f"{src}: bone {bone!r} has not exactly one line in frame {k}")
        dof = skeleton.bones[bone].dof
        try:
            flat = np.array(" ".join(rows).split(), dtype=np.float64)
        except ValueError:
            flat = np.empty(0)
        if flat.size != frame * len(dof):
            ln = next((ln for (_, ln), r in zip(where[bone], rows) if _row_is_bad(r, len(dof))), where[bone][0][1])
            raise AsfAmcError(f"{src}:{ln}: expected {len(dof)} numbers for {bone} ({' '.join(dof)})")
        values[bone] = flat.reshape(frame, len(dof))
    return values, degrees


def _row_is_bad(row: str, count: int) -> bool:
    try:
        return len([float(t) for t in row.split()]) != count
    except ValueError:
        return True
