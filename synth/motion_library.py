"""Folders of motion-capture files, with the style and content label of each file.

A benchmark config lists motion folders (`MotionFolder`); each is searched for BVH
(`.bvh`, `.bvh.gz`) and AMC (`.amc`, `.amc.gz`) files. An AMC file takes its skeleton from
the ASF file of its subject in the same folder (CMU: `11_01.amc` -> `11.asf`), or from the
folder's only ASF file. Labels come from the file name (a regular expression with the
named groups `style` and/or `content`) or from a JSON file beside each motion
(`NAME.json` with "style" / "content" keys, as Bandai Namco ships them).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

from synth.mocap import MotionFileError

_MOTION = re.compile(r"\.(bvh|amc)(\.gz)?$", re.I)


@dataclass(frozen=True)
class MotionFolder:
    path: str  # relative to the data root (REWIND_DATA), or absolute
    labels: str | None = None  # "json", or a regex with groups (?P<style>...) / (?P<content>...)


@dataclass(frozen=True)
class MotionFile:
    path: Path
    asf: Path | None  # the skeleton of an AMC file
    style: str  # "" when the folder gives no labels
    content: str


def motion_files(folder: MotionFolder, root: Path) -> list[MotionFile]:
    """The motion files of `folder` (sorted by name), each with its skeleton and labels;
    none when the folder does not exist (the data is optional)."""
    where = Path(folder.path) if Path(folder.path).is_absolute() else root / folder.path
    if not where.is_dir():
        return []
    pattern = re.compile(folder.labels) if folder.labels not in (None, "json") else None
    out = []
    for path in sorted(p for p in where.iterdir() if _MOTION.search(p.name)):
        stem = _MOTION.sub("", path.name)
        asf = _skeleton_of(path, stem) if path.name.lower().endswith((".amc", ".amc.gz")) else None
        labels = _labels(path, stem, folder.labels, pattern)
        out.append(MotionFile(path, asf, labels.get("style", ""), labels.get("content", "")))
    return out


def _skeleton_of(amc: Path, stem: str) -> Path:
    subject = amc.with_name(stem.split("_")[0] + ".asf")
    if subject.is_file():
        return subject
    found = sorted(amc.parent.glob("*.asf"))
    if len(found) != 1:
        raise MotionFileError(f"{amc.name}: no skeleton for it: expected {subject.name} or a single .asf file "
                              f"in {amc.parent.name}/")
    return found[0]


def _labels(path: Path, stem: str, source: str | None, pattern: re.Pattern | None) -> dict[str, str]:
    if source is None:
        return {}
    if pattern is not None:
        match = pattern.search(path.name)
        return {k: v for k, v in match.groupdict().items() if v is not None} if match else {}
    beside = path.with_name(stem + ".json")
    try:
        data = json.loads(beside.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}
    except json.JSONDecodeError as e:
        raise MotionFileError(f"{beside.name}:{e.lineno}: not valid JSON: {e.msg}") from None
    return {k: str(data[k]) for k in ("style", "content") if isinstance(data, dict) and k in data}


def share_of(file: MotionFile, shares: dict[str, float]) -> str | None:
    """The share (of `shares`, name -> fraction) that `file` belongs to, by a stable hash
    of its name: adding or removing files never moves another file to another share."""
    if not shares:
        return None
    u = int(hashlib.sha256(file.path.name.encode()).hexdigest()[:12], 16) / 16**12
    total, edge = sum(shares.values()), 0.0
    for name, fraction in shares.items():
        edge += fraction / total
        if u < edge:
            return name
    return list(shares)[-1]  # u within rounding of 1
