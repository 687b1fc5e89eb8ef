"""Benchmark scripts (`python -m benchmarks.NAME`); results go to benchmarks/results/."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any


def machine_info() -> dict[str, Any]:
    import numpy
    import torch

    return {
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
    }


def time_calls(fn, repeats: int, warmup: int = 0) -> list[float]:
    """Milliseconds of `repeats` calls `fn(i)` after `warmup` untimed ones."""
    import time

    for i in range(warmup):
        fn(i)
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        fn(i)
        times.append((time.perf_counter() - start) * 1000)
    return times


def fit_overrides(pairs: list[str]) -> dict[str, Any]:
    """`--set NAME=VALUE` pairs (as "w_3d=0.3") -> FitConfig fields, each of its default's
    type; SystemExit naming the pair when the name or the value does not fit."""
    from enroll.fit import FitConfig

    defaults, out = FitConfig().to_dict(), {}
    for pair in pairs:
        name, _, value = pair.partition("=")
        if name not in defaults or not value:
            raise SystemExit(f"--set {pair}: expected NAME=VALUE with NAME one of {', '.join(defaults)}")
        try:
            out[name] = type(defaults[name])(value)
        except ValueError:
            kind = "an integer" if isinstance(defaults[name], int) else "a number"
            raise SystemExit(f"--set {pair}: {name} takes {kind}") from None
    return out


SET_HELP = "another FitConfig value, e.g. --set w_3d=0.3 (repeatable): to try a change"


def write_report(path: str, report: dict[str, Any]) -> None:
    """The report with the machine it ran on, as JSON."""
    from body.provenance import code_version

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps({**report, "code_version": code_version(), "machine": machine_info()}, indent=1) + "\n")
    print(f"wrote {path}")
