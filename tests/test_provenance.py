"""The code version recorded beside checkpoints and reports."""

import subprocess

from body.provenance import code_version


def _git(root, *args):
    subprocess.run(["git", *args], cwd=root, check=True, capture_output=True)


def test_the_code_version_is_the_commit_and_says_so_when_tracked_files_changed(tmp_path):
    _git(tmp_path, "init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    _git(tmp_path, "add", "code.py")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "first")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, check=True, capture_output=True,
                          text=True).stdout.strip()
    (tmp_path / "notes.txt").write_text("untracked files are not code\n")
    assert code_version(tmp_path) == head
    (tmp_path / "code.py").write_text("x = 2\n")
    assert code_version(tmp_path) == head + "+dirty"


def test_changed_benchmark_results_do_not_make_the_code_version_dirty(tmp_path):
    from body.provenance import RESULTS

    results = tmp_path / RESULTS
    results.mkdir(parents=True)
    (results / "table.json").write_text("{}\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "first")
    (results / "table.json").write_text('{"rows": []}\n')
    assert not code_version(results).endswith("+dirty")  # asked from a subfolder, as the package asks
    (tmp_path / "code.py").write_text("x = 2\n")
    assert code_version(results).endswith("+dirty")


def test_outside_a_checkout_the_code_version_is_unknown(tmp_path):
    assert code_version(tmp_path) == "unknown"
