"""BVH motion-capture reader: hierarchy and frames -> local rotations and translations.

Semantics, fixed here once:

- Rotation channels are degrees, applied in the order listed (intrinsic): for
  `Zrotation Xrotation Yrotation` the local rotation is R = Rz @ Rx @ Ry. Any subset and
  any order of the three axes is accepted.
- Position channels, on any joint, REPLACE the matching components of that joint's OFFSET
  (common practice for roots; exporters that key every joint's translation, like Bandai
  Namco's, repeat the offsets in them). A joint without position channels uses its OFFSET.
- A joint's local transform is translate(position) @ R; global = parent_global @ local.
- Frame rate: frame times are written rounded (0.0333333), so a rate within 0.01 % of an
  integer is taken as that integer. Output is resampled to `fps` (`synth.mocap.resample`);
  frames holding NaN or inf are bridged from their neighbours (up to `MAX_GAP_S`).
- Units: never needed; see `read_bvh` and `_detect_unit`.
"""

from __future__ import annotations

import gzip
import re
from dataclasses import dataclass
from itertools import islice
from pathlib import Path

import numpy as np

from synth.mocap import UNITS, MocapMotion, MotionFileError, check_unit, resample, usable_frames
from synth.skeleton_geometry import axis_rotations

_AXES = {"x": 0, "y": 1, "z": 2}
_CHANNEL = re.compile(r"^([xyz])(position|rotation)$", re.IGNORECASE)

# Skeleton span (see `_span`) of a plausible subject, metres: (typical, lowest, highest).
# Body: fingertip to toe along the bones, ~2 m for an adult, ~1 m for a small child.
# Hand: thumb tip to middle fingertip through the wrist, ~0.3 m (ManipNet: 0.37 m).
_BODY_SPAN = (2.0, 0.7, 3.5)
_HAND_SPAN = (0.3, 0.1, 0.6)
# The unit whose span is nearest the typical one (in log) wins unless the runner-up is
# plausible too and less than this log-distance further away.
_UNIT_MARGIN = float(np.log(1.5))
_BODY_WORDS = re.compile(r"hip|pelvis|spine|chest|neck|head|leg|thigh|knee|foot|shoulder|arm|elbow")
_FINGER_WORDS = re.compile(r"thumb|index|middle|ring|pinky|little|finger")


class BvhError(MotionFileError):
    """A malformed BVH file; the message names the file and the line or frame."""


def read_bvh(path: str | Path, fps: float | None = 30.0, unit: str | None = None) -> MocapMotion:
    """Read a `.bvh` or gzipped BVH file, resampled to `fps` (None: the file's rate).

    `unit` (one of UNITS) converts lengths to metres; by default the unit is told from
    the skeleton's size where that is unambiguous, and lengths otherwise stay in file
    units (`unit=None` on the result), which retargeting does not need.
    """
    path = Path(path)
    src = path.name
    scale = check_unit(unit, src)
    if fps is not None and not fps > 0:
        raise BvhError(f"{src}: fps must be positive, got {fps}")
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":  # gzip magic, whatever the suffix
        raw = gzip.decompress(raw)
    lines = raw.decode("utf-8-sig", errors="replace").splitlines()

    skel, motion_at = _parse_hierarchy(lines, src)
    source_fps, data = _parse_motion(lines, motion_at, sum(len(c) for c in skel.channels), src)
    if unit is None:
        unit = _detect_unit(skel)
        scale = UNITS[unit] if unit else None

    offsets = np.asarray(skel.offsets, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(offsets).all() or not all(np.isfinite(o).all() for o in skel.end_sites.values()):
        raise BvhError(f"{src}: an OFFSET holds NaN or inf")
    rotations, positions = _channels_to_transforms(skel.channels, offsets, data)
    good = usable_frames(rotations, positions, source_fps, src, BvhError)
    rotations, positions = resample(rotations, positions, good, source_fps, fps or source_fps)
    k = scale or 1.0
    return MocapMotion(
        names=tuple(skel.names),
        parents=tuple(skel.parents),
        offsets=offsets * k,
        end_sites={j: np.asarray(o, dtype=np.float64) * k for j, o in skel.end_sites.items()},
        rotations=rotations,
        positions=positions * k,
        fps=float(fps or source_fps),
        source_fps=source_fps,
        unit=unit,
        scale_to_m=scale,
    )


@dataclass
class _Skeleton:
    """The hierarchy as parsed, in file units."""

    names: list[str]
    parents: list[int]
    offsets: list[list[float] | None]
    channels: list[list[tuple[str, int]]]  # per joint: ("position" | "rotation", axis)
    end_sites: dict[int, list[float]]


def _parse_hierarchy(lines: list[str], src: str) -> tuple[_Skeleton, int]:
    """The skeleton and the index of the MOTION line."""
    skel = _Skeleton([], [], [], [], {})
    stack: list[tuple[str, int]] = []  # open blocks: ("joint" | "end", joint index)
    pending: tuple[str, int] | None = None  # the block the next "{" opens
    end_offsets: dict[int, list[float] | None] = {}  # all set once every block has closed
    seen_header = False
    for i, line in enumerate(lines):
        ln = i + 1
        tokens = line.split()
        k = 0
        while k < len(tokens):
            word = tokens[k].upper()
            if not seen_header:
                if word != "HIERARCHY":
                    raise BvhError(f"{src}:{ln}: expected HIERARCHY")
                seen_header, k = True, k + 1
                continue
            if word == "MOTION":
                if stack or pending or not skel.names:
                    raise BvhError(f"{src}:{ln}: MOTION before the hierarchy is complete")
                skel.end_sites = end_offsets
                return skel, i
            if pending and word != "{":
                raise BvhError(f"{src}:{ln}: expected {{")
            if word in ("ROOT", "JOINT"):
                if (word == "ROOT") != (not stack) or (stack and stack[-1][0] != "joint"):
                    raise BvhError(f"{src}:{ln}: unexpected {tokens[k]}")
                rest = tokens[k + 1 :]
                opens = bool(rest) and rest[-1] == "{"
                name = " ".join(rest[:-1] if opens else rest)  # names may hold spaces ("Bip01 L Thigh")
                if not name:
                    raise BvhError(f"{src}:{ln}: expected a joint name after {tokens[k]}")
                if name in skel.names:
                    raise BvhError(f"{src}:{ln}: duplicate joint name {name!r}")
                skel.names.append(name)
                skel.parents.append(stack[-1][1] if stack else -1)
                skel.offsets.append(None)
                skel.channels.append([])
                pending = ("joint", len(skel.names) - 1)
                if opens:
                    stack.append(pending)
                    pending = None
                k = len(tokens)
            elif word == "END":
                if not stack or stack[-1][0] != "joint" or k + 1 >= len(tokens) or tokens[k + 1].upper() != "SITE":
                    raise BvhError(f"{src}:{ln}: unexpected End")
                pending = ("end", stack[-1][1])
                end_offsets[pending[1]] = None
                k += 2
            elif word == "{":
                if pending is None:
                    raise BvhError(f"{src}:{ln}: unexpected {{")
                stack.append(pending)
                pending, k = None, k + 1
            elif word == "}":
                if not stack:
                    raise BvhError(f"{src}:{ln}: unbalanced }}")
                kind, j = stack.pop()
                missing = end_offsets[j] is None if kind == "end" else skel.offsets[j] is None
                if missing:
                    what = f"the End Site of {skel.names[j]!r}" if kind == "end" else repr(skel.names[j])
                    raise BvhError(f"{src}:{ln}: {what} has no OFFSET")
                k += 1
            elif word == "OFFSET":
                values = _floats(tokens[k + 1 : k + 4])
                if not stack or values is None:
                    raise BvhError(f"{src}:{ln}: expected OFFSET x y z")
                kind, j = stack[-1]
                if kind == "end":
                    end_offsets[j] = values
                else:
                    skel.offsets[j] = values
                k += 4
            elif word == "CHANNELS":
                if not stack or stack[-1][0] != "joint":
                    raise BvhError(f"{src}:{ln}: CHANNELS outside a joint")
                n = int(tokens[k + 1]) if k + 1 < len(tokens) and tokens[k + 1].isdigit() else -1
                names = tokens[k + 2 : k + 2 + n] if n >= 0 else []
                if n < 0 or len(names) != n:
                    raise BvhError(f"{src}:{ln}: expected CHANNELS n followed by n channel names")
                parsed = []
                for c in names:
                    m = _CHANNEL.match(c)
                    if m is None:
                        raise BvhError(f"{src}:{ln}: unknown channel {c!r}")
                    parsed.append((m.group(2).lower(), _AXES[m.group(1).lower()]))
                skel.channels[stack[-1][1]] = parsed
                k += 2 + n
            else:
                raise BvhError(f"{src}:{ln}: unexpected {tokens[k]!r}")
    raise BvhError(f"{src}: no MOTION section" if seen_header else f"{src}: empty file")


def _floats(tokens: list[str]) -> list[float] | None:
    if len(tokens) != 3:
        return None
    try:
        return [float(t) for t in tokens]
    except ValueError:
        return None


def _parse_motion(lines: list[str], motion_at: int, n_channels: int, src: str) -> tuple[float, np.ndarray]:
    """Source frame rate and the (T, C) channel values."""
    numbered = enumerate(lines[motion_at + 1 :], motion_at + 2)  # 1-based line numbers
    header = list(islice(((i, line) for i, line in numbered if line.strip()), 2))
    frames_m = re.match(r"^\s*frames\s*:\s*(\d+)\s*$", header[0][1], re.I) if header else None
    if frames_m is None:
        raise BvhError(f"{src}:{header[0][0] if header else motion_at + 1}: expected 'Frames: N'")
    time_m = re.match(r"^\s*frame\s+time\s*:\s*(\S+)\s*$", header[1][1], re.I) if len(header) > 1 else None
    frame_time = _float_or_none(time_m.group(1)) if time_m else None
    if frame_time is None or not frame_time > 0:
        raise BvhError(f"{src}:{header[1][0] if len(header) > 1 else header[0][0]}: expected 'Frame Time: seconds'")
    declared = int(frames_m.group(1))

    rows = [(i, line.split()) for i, line in enumerate(lines[header[1][0] :], header[1][0] + 1) if line.strip()]
    for ln, values in rows:
        if len(values) != n_channels:
            raise BvhError(f"{src}:{ln}: row has {len(values)} values, the hierarchy declares {n_channels} channels")
    if len(rows) != declared:
        raise BvhError(f"{src}: MOTION has {declared} frames declared but {len(rows)} rows")
    try:
        data = np.array([v for _, values in rows for v in values], dtype=np.float64)
    except ValueError:
        bad = next(ln for ln, values in rows if any(_float_or_none(v) is None for v in values))
        raise BvhError(f"{src}:{bad}: row holds a value that is not a number") from None

    source_fps = 1.0 / frame_time
    if abs(source_fps - round(source_fps)) <= 1e-4 * source_fps:
        source_fps = float(round(source_fps))
    return source_fps, data.reshape(declared, n_channels)


def _float_or_none(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _channels_to_transforms(
    channels: list[list[tuple[str, int]]], offsets: np.ndarray, data: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 3, 3) local rotations and (T, J, 3) local translations from the channel values."""
    T, J = len(data), len(channels)
    rotations = np.broadcast_to(np.eye(3), (T, J, 3, 3)).copy()
    positions = np.broadcast_to(offsets, (T, J, 3)).copy()
    col = 0
    for j, chans in enumerate(channels):
        for kind, axis in chans:
            if kind == "position":
                positions[:, j, axis] = data[:, col]
            else:
                rotations[:, j] = rotations[:, j] @ axis_rotations(axis, np.deg2rad(data[:, col]))
            col += 1
    return rotations, positions


def _span(skel: _Skeleton) -> float:
    """The skeleton's span in file units: the longest path along the bones between two
    joints or End Sites (the tree's diameter, bone length = |OFFSET|).

    It ignores the rotations, so a rest pose that is not a T-pose (Bandai Namco's bones all
    point along x in their own frames) does not distort it. The root's OFFSET and the
    single-child chain from the root down to the first branching joint are left out: they
    place the skeleton in the world (Bandai Namco's `joint_Root -> Hips` offset is 4.5 m),
    they are not bones. A skeleton that never branches keeps all but the root's offset.
    """
    J = len(skel.names)
    children: list[list[int]] = [[] for _ in range(J)]
    for j, p in enumerate(skel.parents):
        if p >= 0:
            children[p].append(j)
    start = skel.parents.index(-1)
    while len(children[start]) == 1 and start not in skel.end_sites:
        start = children[start][0]
    if not children[start]:
        start = skel.parents.index(-1)

    def bone(j: int) -> float:
        return float(np.linalg.norm(skel.offsets[j]))

    reach = np.zeros(J)  # longest path from a joint down to a tip in its subtree
    span = 0.0
    for j in reversed(range(J)):
        if not _descends(j, start, skel.parents):
            continue
        arms = sorted(
            [reach[c] + bone(c) for c in children[j]]
            + ([float(np.linalg.norm(skel.end_sites[j]))] if j in skel.end_sites else []),
            reverse=True,
        )
        reach[j] = arms[0] if arms else 0.0
        span = max(span, sum(arms[:2]))
    return span


def _descends(j: int, ancestor: int, parents: list[int]) -> bool:
    while j >= 0 and j != ancestor:
        j = parents[j]
    return j == ancestor


def _looks_like_hand(names: list[str]) -> bool:
    """A hand-only skeleton: the root is a wrist or hand (ManipNet's `WRIST`), or finger
    names without any body-part names."""
    lowered = [n.lower() for n in names]
    if "wrist" in lowered[0] or "hand" in lowered[0]:
        return True
    return not any(_BODY_WORDS.search(n) for n in lowered) and any(_FINGER_WORDS.search(n) for n in lowered)


def _detect_unit(skel: _Skeleton) -> str | None:
    """The unit that gives the skeleton a plausible size, or None when no unit clearly does.

    The span (`_span`) in each candidate unit is compared with a typical subject's: a
    body's (~2 m fingertip to toe) or, for a skeleton that looks like a hand, a hand's
    (~0.3 m). The unit nearest the typical span (in log) wins if it is plausible and no
    other plausible unit comes within a factor of 1.5 of being as near. CMU's own unit
    (1/0.45 inch) is none of them: such a file keeps its lengths in file units.
    """
    typical, low, high = _HAND_SPAN if _looks_like_hand(skel.names) else _BODY_SPAN
    span = _span(skel)
    scored = sorted((abs(np.log(span * s / typical)) if span > 0 else np.inf, u) for u, s in UNITS.items())
    plausible = [(d, u) for d, u in scored if low <= span * UNITS[u] <= high]
    if not plausible or plausible[0][1] != scored[0][1] or (
        len(plausible) > 1 and plausible[1][0] - plausible[0][0] < _UNIT_MARGIN
    ):
        return None
    return plausible[0][1]
