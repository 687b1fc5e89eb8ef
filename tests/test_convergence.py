"""When a training run counts as trained (tracker.convergence)."""

from tracker.convergence import read_records, training_state


def _records(vals, seconds_per_step=1.0):
    return [{"step": 100 * (i + 1), "val_mpjpe_mm": v, "train_seconds": 100 * (i + 1) * seconds_per_step}
            for i, v in enumerate(vals)]


def test_a_run_whose_last_fifth_gained_under_2_percent_is_converged():
    state = training_state(_records([100, 80, 70, 65, 64.5]))  # the last 20% of steps: 65 -> 64.5
    assert state["state"] == "converged" and state["tail_gain"] < 0.02


def test_a_run_still_improving_is_in_progress_until_its_budget_is_spent():
    improving = _records([100, 90, 80, 70, 60], seconds_per_step=36.0)  # 5 h in all
    assert training_state(improving, budget_hours=6.0)["state"] == "in progress"
    assert training_state(improving, budget_hours=5.0)["state"] == "budget spent"


def test_a_resumed_run_counts_each_step_once(tmp_path):
    log = tmp_path / "metrics.jsonl"
    log.write_text('{"step": 100, "val_mpjpe_mm": 9.0}\n{"step": 200, "val_mpjpe_mm": 8.0}\n'
                   '{"step": 200, "val_mpjpe_mm": 7.0}\n{"step": 150, "simple": 1.0}\n')
    assert [(r["step"], r["val_mpjpe_mm"]) for r in read_records(log)] == [(100, 9.0), (200, 7.0)]


def test_a_run_that_diverged_after_its_best_is_unstable_not_converged():
    state = training_state(_records([100, 70, 59, 158, 120, 90, 64]))  # best 59, latest 64
    assert state["state"] == "unstable" and state["latest_val_mpjpe_mm"] == 64
    # back at its best after the spike: the tail rule decides again
    assert training_state(_records([100, 70, 59, 158, 120, 90, 59.5]))["state"] == "converged"
