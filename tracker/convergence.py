"""When a training run counts as trained: converged, or its CPU budget spent.

A run is *converged* when its best validation MPJPE improved by less than
`CONVERGED_GAIN` over the last `TAIL` of its steps; a run that stopped earlier is
*budget spent* when it used its CPU hours, else *in progress*. Read from the run's
`metrics.jsonl` (one record per validation, with the run's accumulated training seconds).
A run whose validation MPJPE rose more than `UNSTABLE_RISE` above its best after it, and
has not come back within `CONVERGED_GAIN` of it, is *unstable* instead: its best lies
before a divergence, not at the end of a learning curve that has flattened.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

CONVERGED_GAIN = 0.02
TAIL = 0.2
UNSTABLE_RISE = 0.1


def read_records(path: str | Path) -> list[dict[str, Any]]:
    """The validation records of a `metrics.jsonl`, in step order (a resumed run may repeat a step)."""
    by_step = {}
    for line in Path(path).read_text().splitlines():
        if line.strip():
            record = json.loads(line)
            if "val_mpjpe_mm" in record:
                by_step[record["step"]] = record
    return [by_step[s] for s in sorted(by_step)]


def training_state(records: list[dict[str, Any]], budget_hours: float | None = None) -> dict[str, Any]:
    """Steps, CPU hours, best validation MPJPE, its gain over the last TAIL of the steps and
    the verdict: "unstable", "converged", "budget spent" or "in progress"."""
    if not records:
        return {"state": "in progress", "steps": 0, "hours": 0.0}
    steps = records[-1]["step"]
    hours = records[-1].get("train_seconds", 0.0) / 3600
    best = min(r["val_mpjpe_mm"] for r in records)
    before = [r["val_mpjpe_mm"] for r in records if r["step"] <= steps * (1 - TAIL)]
    gain = (min(before) - best) / min(before) if before else None
    after = [r["val_mpjpe_mm"] for r in records if r["step"] > next(r["step"] for r in records
                                                                    if r["val_mpjpe_mm"] == best)]
    if any(v > best * (1 + UNSTABLE_RISE) for v in after) and after[-1] > best * (1 + CONVERGED_GAIN):
        state = "unstable"
    elif gain is not None and gain < CONVERGED_GAIN:
        state = "converged"
    elif budget_hours is not None and hours >= budget_hours:
        state = "budget spent"
    else:
        state = "in progress"
    return {"state": state, "steps": steps, "hours": round(hours, 3), "best_val_mpjpe_mm": round(best, 2),
            "latest_val_mpjpe_mm": round(records[-1]["val_mpjpe_mm"], 2),
            "tail_gain": None if gain is None else round(gain, 4), "budget_hours": budget_hours}
