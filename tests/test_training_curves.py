"""The training report grows run by run: `--update` keeps the runs it already reports."""

from benchmarks.training_curves import merged_runs


def test_an_updated_run_replaces_its_row_in_place():
    kept = [{"run": "runs/a", "steps": 1}, {"run": "runs/b", "steps": 1}]
    rows = merged_runs(kept, [{"run": "runs/a", "steps": 2}])
    assert rows == [{"run": "runs/a", "steps": 2}, {"run": "runs/b", "steps": 1}]


def test_a_new_run_is_added_after_the_kept_ones():
    kept = [{"run": "runs/a", "steps": 1}]
    rows = merged_runs(kept, [{"run": "runs/c", "steps": 3}, {"run": "runs/a", "steps": 2}])
    assert [row["run"] for row in rows] == ["runs/a", "runs/c"]
    assert rows[0]["steps"] == 2
