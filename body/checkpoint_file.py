"""The file under every checkpoint of the toolkit: a torch payload written atomically,
read back with a check of its format, and the command line that made it."""

from __future__ import annotations

import io
import lzma
import os
import sys
from pathlib import Path
from typing import Any

import torch

XZ_MAGIC = b"\xfd7zXZ\x00"


def save_payload(path: str | Path, payload: dict[str, Any], xz: bool = False) -> None:
    """Write `payload` to `path` atomically (written aside, then renamed); `xz`: compressed,
    as a shipped file over 8 MB is."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    if xz:
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        tmp.write_bytes(lzma.compress(buffer.getvalue(), preset=9 | lzma.PRESET_EXTREME))
    else:
        torch.save(payload, tmp)
    os.replace(tmp, path)


def is_compressed(path: str | Path) -> bool:
    with open(path, "rb") as f:
        return f.read(len(XZ_MAGIC)) == XZ_MAGIC


def load_payload(path: str | Path, fmt: str, what: str) -> dict[str, Any]:
    """The payload of a checkpoint of format `fmt` (`what` names it in errors)."""
    try:
        raw = Path(path).read_bytes()
        if raw.startswith(XZ_MAGIC):  # a shipped file kept small with `xz` (scripts/train_real_motion.sh)
            raw = lzma.decompress(raw)
        payload = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=False)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such checkpoint") from None
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        raise ValueError(f"{path}: not a {what} checkpoint")
    return payload


def command_line() -> str:
    return " ".join(["rewind", *sys.argv[1:]]) if sys.argv and sys.argv[0].endswith("rewind") else " ".join(sys.argv)
