"""Learning curves and training state of runs: each run's validation MPJPE by step and
training time, its model size, and whether it is trained (`tracker.convergence`).

    python -m benchmarks.training_curves RUN_DIR... [--budget-hours H] [--out FILE [--update]]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from benchmarks import write_report
from tracker.checkpoint import load_checkpoint
from tracker.convergence import read_records, training_state


def run_summary(run: Path, budget_hours: float | None) -> dict:
    records = read_records(run / "metrics.jsonl")
    model, info = load_checkpoint(run / "model.pt")
    state = training_state(records, budget_hours if budget_hours is not None else info["train_config"].get("budget_hours"))
    if state["state"] == "in progress" and state["steps"] >= info["train_config"]["steps"]:
        state["state"] = "planned steps done, neither converged nor out of budget"
    return {
        "run": str(run),
        "model_config": model.config.to_dict(),
        "parameters": sum(p.numel() for p in model.parameters()),
        "command": info.get("command"),
        "planned_steps": info["train_config"]["steps"],
        "curve": [{"step": r["step"], "seconds": round(r.get("train_seconds", 0.0), 1),
                   "val_mpjpe_mm": round(r["val_mpjpe_mm"], 2)} for r in records],
        **state,
    }


def merged_runs(kept: list[dict], new: list[dict]) -> list[dict]:
    """A report's rows `kept` with each row of `new` in place of the kept row of the same
    run, or after them: a report can grow run by run on machines that each hold only some
    of the runs folders."""
    fresh = {row["run"]: row for row in new}
    rows = [fresh.pop(row["run"], row) for row in kept]
    return rows + [row for row in new if row["run"] in fresh]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR")
    p.add_argument("--budget-hours", type=float, help="judge against this budget (default: each run's own)")
    p.add_argument("--out", help="write the report here (JSON)")
    p.add_argument("--update", action="store_true",
                   help="keep the runs --out already reports (their folders may be elsewhere) and add or replace these")
    args = p.parse_args(argv)
    rows = [run_summary(run, args.budget_hours) for run in args.runs]
    for row in rows:
        print(f"{row['run']}: {row['parameters']} parameters, {row['steps']} steps in {row['hours']:.2f} h, "
              f"best val {row['best_val_mpjpe_mm']} mm, {row['state']}")
    if args.out:
        if args.update and Path(args.out).is_file():
            rows = merged_runs(json.loads(Path(args.out).read_text())["runs"], rows)
        command = "python -m benchmarks.training_curves " + " ".join(row["run"] for row in rows)
        write_report(args.out, {"benchmark": "training_curves", "command": command, "runs": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
