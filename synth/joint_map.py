"""Joint-name mapping: a source skeleton's joint names -> the canonical joints retargeting needs.

Canonical joints (lower_snake_case):

- body (`kind="body"`): `hips`, `spine`, `chest`, `neck`, `head`, and per side
  `{left,right}_clavicle`, `_upper_arm`, `_forearm`, `_hand`, `_thigh`, `_shin`, `_foot`,
  `_toe`. Required: hips, head, upper_arm, forearm, hand, thigh, shin, foot.
  Fingers, when the skeleton has them: `{side}_{finger}_{joint}` with the joints of
  `body.skeleton.FINGER_JOINTS` (thumb cmc/mcp/ip, others mcp/pip/dip; `tip` only where the
  skeleton has tip joints, e.g. Mixamo's `LeftHandIndex4`; otherwise the tip is the End Site).
- hand only (`kind="hand"`): `wrist` and `{finger}_{joint}`. Required: wrist and the
  first joint of each finger.

Each canonical joint maps to a list of source joints: one, or the parts a source splits
it into, proximal first (ManipNet's `thumb_cmc -> [THUMB_CMC_FE, THUMB_CMC_AA]`, Daz's
`left_upper_arm -> [lShldrBend, lShldrTwist]`). Torso joints between the hips and the neck
form `spine_chain`, lowest first; `spine` is its lowest joint and `chest` its highest
(when it has two or more).

A naming scheme is detected as a whole, not name by name: CMU's `LeftShoulder` is the
clavicle, the Hip/Knee/Ankle style's `LeftShoulder` is the upper arm; the scheme that maps
every required joint (and the most joints) wins.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from body.skeleton import FINGER_JOINTS, FINGERS

SIDES = ("left", "right")
BODY_REQUIRED: tuple[str, ...] = ("hips", "head") + tuple(
    f"{s}_{p}" for s in SIDES for p in ("upper_arm", "forearm", "hand", "thigh", "shin", "foot")
)
HAND_JOINTS: tuple[str, ...] = tuple(f"{f}_{j}" for f in FINGERS for j in FINGER_JOINTS[f])
BODY_FINGERS: tuple[str, ...] = tuple(f"{s}_{n}" for s in SIDES for n in HAND_JOINTS)
HAND_REQUIRED: tuple[str, ...] = ("wrist",) + tuple(f"{f}_{FINGER_JOINTS[f][0]}" for f in FINGERS)
# Every canonical name of a kind, in anatomical order (the order of `JointMap.joints`).
_VALID = {
    "body": ("hips", "spine", "chest", "neck", "head")
    + tuple(
        f"{s}_{p}" for s in SIDES for p in ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe")
    )
    + BODY_FINGERS,
    "hand": ("wrist",) + HAND_JOINTS,
}
_REQUIRED = {"body": BODY_REQUIRED, "hand": HAND_REQUIRED}


class JointMapError(ValueError):
    """A skeleton that cannot be mapped, or an invalid user mapping."""


@dataclass(frozen=True)
class JointMap:
    scheme: str  # detected scheme, "<scheme>+user" when a user mapping edited it, "user" when it completed it
    kind: str  # "body" | "hand"
    joints: dict[str, list[str]]  # canonical -> source joints (parts proximal first)
    spine_chain: tuple[str, ...] = ()  # source torso joints above the hips, below the neck, lowest first


@dataclass(frozen=True)
class _Scheme:
    name: str
    kind: str
    # canonical -> alternatives, each the normalised names of the parts, proximal first
    joints: dict[str, tuple[tuple[str, ...], ...]]
    spine: tuple[str, ...] = ()  # normalised torso names, lowest first (used without parents)
    marker: re.Pattern | None = None  # a raw joint name must match it (Mixamo's prefix)


def _body(name: str, sides: tuple[str, str], table: dict[str, tuple], spine: tuple[str, ...], marker=None) -> _Scheme:
    """A body scheme from a table whose per-side names hold `{s}`, the side's token."""
    joints = {}
    for canonical, alternatives in table.items():
        alternatives = tuple((a,) if isinstance(a, str) else a for a in alternatives)
        if "{s}" in alternatives[0][0]:
            for side, token in zip(SIDES, sides):
                joints[f"{side}_{canonical}"] = tuple(tuple(p.format(s=token) for p in a) for a in alternatives)
        else:
            joints[canonical] = alternatives
    return _Scheme(name, "body", joints, spine, marker)


_HIK = {  # MotionBuilder HumanIK naming: CMU BVH conversions and Mixamo
    "hips": ("hips",),
    "neck": ("neck",),
    "head": ("head",),
    "clavicle": ("{s}shoulder",),
    "upper_arm": ("{s}arm",),
    "forearm": ("{s}forearm",),
    "hand": ("{s}hand",),
    "thigh": ("{s}upleg",),
    "shin": ("{s}leg",),
    "foot": ("{s}foot",),
    "toe": ("{s}toebase", "{s}toe"),
}
_HIK_SPINE = ("lowerback",) + tuple(f"spine{i}" for i in ("", *range(1, 10)))

_SCHEMES: tuple[_Scheme, ...] = (
    _body("mixamo", ("left", "right"), _HIK, _HIK_SPINE, re.compile(r"^(.*:)?mixamorig", re.I)),
    _body("cmu", ("left", "right"), _HIK, _HIK_SPINE),
    _body(
        "daz",
        ("l", "r"),
        {
            "hips": ("hip", "hips"),
            "neck": (("necklower", "neckupper"), "neck"),
            "head": ("head",),
            "clavicle": ("{s}collar",),
            "upper_arm": (("{s}shldrbend", "{s}shldrtwist"), "{s}shldr"),
            "forearm": (("{s}forearmbend", "{s}forearmtwist"), "{s}forearm"),
            "hand": ("{s}hand",),
            "thigh": (("{s}thighbend", "{s}thightwist"), "{s}thigh"),
            "shin": ("{s}shin",),
            "foot": ("{s}foot",),
            "toe": ("{s}toe",),
        },
        ("abdomenlower", "abdomen", "abdomenupper", "abdomen2", "chestlower", "chest", "chestupper"),
    ),
    _body(
        "bandai_namco",
        ("l", "r"),
        {
            "hips": ("hips",),
            "neck": ("neck",),
            "head": ("head",),
            "clavicle": ("shoulder{s}",),
            "upper_arm": ("upperarm{s}",),
            "forearm": ("lowerarm{s}",),
            "hand": ("hand{s}",),
            "thigh": ("upperleg{s}",),
            "shin": ("lowerleg{s}",),
            "foot": ("foot{s}",),
            "toe": ("toes{s}",),
        },
        ("spine", "chest"),
    ),
    _body(
        "hip_knee_ankle",
        ("left", "right"),
        {
            "hips": ("hips",),
            "neck": ("neck",),
            "head": ("head",),
            "clavicle": ("{s}collar",),
            "upper_arm": ("{s}shoulder",),
            "forearm": ("{s}elbow",),
            "hand": ("{s}wrist",),
            "thigh": ("{s}hip",),
            "shin": ("{s}knee",),
            "foot": ("{s}ankle",),
            "toe": ("{s}toe", "{s}toes"),
        },
        ("spine", "spine1", "chest", "chest1", "chest2", "chest3", "chest4"),
    ),
    _body(
        "cmu_asf",  # CMU's ASF/AMC bone names (synth.asf_amc: each bone is the joint at its start)
        ("l", "r"),
        {
            "hips": ("root",),
            "neck": ("lowerneck",),
            "head": ("head",),
            "clavicle": ("{s}clavicle",),
            "upper_arm": ("{s}humerus",),
            "forearm": ("{s}radius",),
            "hand": ("{s}wrist",),
            "thigh": ("{s}femur",),
            "shin": ("{s}tibia",),
            "foot": ("{s}foot",),
            "toe": ("{s}toes",),
        },
        ("lowerback", "upperback", "thorax"),
    ),
    _body(
        "biped",  # 3ds Max Biped ("Bip01 L Thigh")
        ("l", "r"),
        {
            "hips": ("pelvis",),
            "neck": ("neck",),
            "head": ("head",),
            "clavicle": ("{s}clavicle",),
            "upper_arm": ("{s}upperarm",),
            "forearm": ("{s}forearm",),
            "hand": ("{s}hand",),
            "thigh": ("{s}thigh",),
            "shin": ("{s}calf",),
            "foot": ("{s}foot",),
            "toe": ("{s}toe0",),
        },
        ("spine", "spine1", "spine2", "spine3"),
    ),
    _Scheme(  # ManipNet: joints split into flexion/extension and abduction/adduction parts
        "manipnet",
        "hand",
        {
            "wrist": (("wrist",),),
            **{
                f"{f}_{j}": ((f"{f}{j}fe", f"{f}{j}aa"), (f"{f}{j}",))
                for f in FINGERS
                for j in FINGER_JOINTS[f]
            },
        },
    ),
)


def _finger_families() -> dict[str, dict[str, str]]:
    """Finger naming families of body skeletons: family -> normalised name -> canonical."""
    families: dict[str, dict[str, str]] = {"hik": {}, "daz": {}, "biped": {}}
    daz_names = dict(zip(FINGERS, ("thumb", "index", "mid", "ring", "pinky")))
    for side, s in zip(SIDES, ("l", "r")):
        for i, f in enumerate(FINGERS):
            for n, j in enumerate(FINGER_JOINTS[f], start=1):
                canonical = f"{side}_{f}_{j}"
                families["hik"][f"{side}hand{f}{n}"] = canonical  # LeftHandIndex1..4
                if n <= 3:
                    families["daz"][f"{s}{daz_names[f]}{n}"] = canonical  # lIndex1..3
                    families["biped"][f"{s}finger{i}{'' if n == 1 else n - 1}"] = canonical  # L Finger1, 11, 12
    return families


_FINGER_FAMILIES = _finger_families()
_PREFIX = re.compile(r"^(mixamorig\d*_?|bip0*1[ _]+)", re.I)
_SEPARATORS = re.compile(r"[\s_.\-]")


def _normalised(names: Sequence[str]) -> dict[str, int]:
    """Normalised name -> index of the first joint that has it: the part after a namespace
    (`xxx:`), without a known rig prefix (`mixamorig_`, `Bip01 `) or a prefix every joint
    shares (`Character1_`), lower case, separators removed."""
    stripped = [_PREFIX.sub("", n.rsplit(":", 1)[-1]) for n in names]
    if len(stripped) > 1:
        common = os.path.commonprefix(stripped)
        cut = max(common.rfind(c) for c in " _.-") + 1
        stripped = [n[cut:] for n in stripped]
    keys: dict[str, int] = {}
    for i, n in enumerate(stripped):
        keys.setdefault(_SEPARATORS.sub("", n).lower(), i)
    return keys


def _resolve(table: Mapping[str, tuple[tuple[str, ...], ...]], keys: dict[str, int]) -> dict[str, list[int]]:
    """Canonical -> source joint indices: the first alternative with any part present."""
    out = {}
    for canonical, alternatives in table.items():
        for parts in alternatives:
            found = [keys[p] for p in parts if p in keys]
            if found:
                out[canonical] = found
                break
    return out


def _depth(j: int, parents: Sequence[int]) -> int:
    d = 0
    while parents[j] >= 0:
        j, d = parents[j], d + 1
    return d


def _spine_chain(joints: dict[str, list[int]], scheme: _Scheme, keys: dict[str, int], parents) -> list[int]:
    """Torso joints above the hips, lowest first, up to the one the arms hang from (below
    the neck, or the head): the path between them when the parents are known, else the
    scheme's torso names present. Joints between the arms' branch and the neck (CMU's
    `lowerneck`) are neck segments, not the chest."""
    top = (joints.get("neck") or joints.get("head") or [None])[0]
    if "hips" in joints and top is not None and parents is not None:
        hips, path, j = joints["hips"][-1], [], parents[top]
        while j >= 0 and j != hips:
            path.append(j)
            j = parents[j]
        if j == hips:
            path = path[::-1]
            branch = [_first_ancestor_in(joints[c][0], path, parents) for s in SIDES
                      for c in (f"{s}_clavicle", f"{s}_upper_arm") if c in joints][:1]
            return path[: path.index(branch[0]) + 1] if branch and branch[0] is not None else path
    return [keys[n] for n in scheme.spine if n in keys]


def _first_ancestor_in(j: int, chain: list[int], parents: Sequence[int]) -> int | None:
    while j >= 0 and j not in chain:
        j = parents[j]
    return j if j >= 0 else None


def _fingers(keys: dict[str, int]) -> dict[str, list[int]]:
    """The finger joints of the naming family that matches the most names."""
    return max(
        ({c: [keys[n]] for n, c in family.items() if n in keys} for family in _FINGER_FAMILIES.values()),
        key=len,
    )


def _automatic(
    names: Sequence[str], keys: dict[str, int], kind: str | None
) -> tuple[_Scheme, dict[str, list[int]], list[str]]:
    """(scheme, canonical -> indices, missing required) of the best scheme of `kind` (any if
    None): the largest share of its required joints found, then the most joints mapped."""
    candidates = []
    for scheme in _SCHEMES:
        if kind not in (None, scheme.kind):
            continue
        if scheme.marker is not None and not any(scheme.marker.match(n) for n in names):
            continue
        joints = _resolve(scheme.joints, keys)
        missing = [c for c in _REQUIRED[scheme.kind] if c not in joints]
        found = 1 - len(missing) / len(_REQUIRED[scheme.kind])
        candidates.append((found, len(joints), scheme, joints, missing))
    _, _, scheme, joints, missing = max(candidates, key=lambda c: c[:2])  # first of equals wins
    return scheme, joints, missing


def map_skeleton(
    names: Sequence[str],
    parents: Sequence[int] | None = None,
    mapping: Mapping[str, str | Sequence[str]] | None = None,
) -> JointMap:
    """Map a skeleton's joint names to canonical joints.

    `parents` (-1 for a root) orders split parts and finds the spine chain by the tree;
    `mapping` (canonical -> source name or names, e.g. from `load_mapping`) overrides and
    fills the automatic mapping. Raises JointMapError naming the missing required joints.
    """
    names = list(names)
    if parents is not None and len(parents) != len(names):
        raise JointMapError(f"{len(parents)} parents for {len(names)} joints")
    keys = _normalised(names)
    user = _user_indices(mapping or {}, names)

    scheme, joints, missing = _automatic(names, keys, None)
    automatic_complete = not missing
    if user and missing:  # the user completes it: start from the best partial scheme of the user's kind
        kind = "hand" if any(c in _VALID["hand"] for c in user) else "body"
        scheme, joints, _ = _automatic(names, keys, kind)
    kind = scheme.kind
    unknown = [c for c in user if c not in _VALID[kind]]
    if unknown:
        raise JointMapError(
            f"unknown canonical joint name(s) for a {kind} skeleton in the mapping: {', '.join(unknown)}; "
            f"valid names: {', '.join(c for c in _VALID[kind] if c not in BODY_FINGERS)}"
            + (", and finger joints like left_index_mcp, right_thumb_cmc" if kind == "body" else "")
        )

    if kind == "body":
        joints.update(_fingers(keys))
    joints.update(user)
    chain = _spine_chain(joints, scheme, keys, parents) if kind == "body" else []
    for canonical, derived in (("spine", chain[:1]), ("chest", chain[-1:] if len(chain) > 1 else [])):
        if derived and canonical not in user:
            joints[canonical] = derived

    missing = [c for c in _REQUIRED[kind] if c not in joints]
    if missing:
        example = json.dumps({c: "<source joint name>" for c in missing[:2]})
        raise JointMapError(
            f"cannot map the skeleton to the canonical {kind} joints (closest naming scheme: {scheme.name}): "
            f"missing required joint(s) {', '.join(missing)}. Its joints are: {', '.join(names)}. "
            f"Pass --mapping FILE.json naming the source joint of each, e.g. {example}"
        )

    if parents is not None:
        joints = {c: sorted(js, key=lambda j: _depth(j, parents)) for c, js in joints.items()}
    return JointMap(
        scheme=scheme.name if not user else f"{scheme.name}+user" if automatic_complete else "user",
        kind=kind,
        joints={c: [names[j] for j in joints[c]] for c in _VALID[kind] if c in joints},
        spine_chain=tuple(names[j] for j in chain),
    )


def _user_indices(mapping: Mapping[str, str | Sequence[str]], names: list[str]) -> dict[str, list[int]]:
    """The user's mapping as canonical -> source indices; source names must be in the skeleton."""
    index = {n: i for i, n in enumerate(names)}
    out, absent = {}, []
    for canonical, sources in mapping.items():
        sources = [sources] if isinstance(sources, str) else list(sources)
        absent += [s for s in sources if s not in index]
        out[canonical] = [index[s] for s in sources if s in index]
    if absent:
        raise JointMapError(f"the mapping names joints the skeleton does not have: {', '.join(absent)}")
    return out


def load_mapping(path: str | Path) -> dict[str, list[str]]:
    """A user mapping from JSON: `{"hips": "pelvis_jnt", "left_thigh": ["L_leg", "L_leg_twist"]}`."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise JointMapError(f"{path.name}:{e.lineno}: not valid JSON: {e.msg}") from None
    if not isinstance(data, dict):
        raise JointMapError(f"{path.name}: expected a JSON object of canonical joint -> source joint name(s)")
    out = {}
    for canonical, sources in data.items():
        sources = [sources] if isinstance(sources, str) else sources
        if not isinstance(sources, list) or not sources or not all(isinstance(s, str) for s in sources):
            raise JointMapError(f"{path.name}: {canonical!r} must map to a joint name or a list of joint names")
        out[canonical] = sources
    return out
