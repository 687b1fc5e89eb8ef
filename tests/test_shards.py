"""Shard folders written whole or not at all (`synth.shards`)."""

import os
import subprocess
import sys

import numpy as np

from synth.shards import finished_shards, write_shard


def test_a_shard_holds_every_array_once_written(tmp_path):
    assert write_shard(tmp_path / "shard-00000", [("a", np.arange(3)), ("b", np.ones(2))])
    assert finished_shards(tmp_path) == [tmp_path / "shard-00000"]
    np.testing.assert_array_equal(np.load(tmp_path / "shard-00000" / "a.npy"), np.arange(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shard-00000"]  # no partial folder left


def test_a_failed_write_leaves_neither_shard_nor_partial(tmp_path):
    def arrays():
        yield "a", np.arange(3)
        raise RuntimeError("the renderer failed")

    try:
        write_shard(tmp_path / "shard-00000", arrays())
    except RuntimeError:
        pass
    assert list(tmp_path.iterdir()) == []


def test_the_first_of_two_writers_wins_and_the_second_keeps_its_files(tmp_path):
    final = tmp_path / "shard-00000"
    assert write_shard(final, [("a", np.zeros(3))])

    def late():  # the other writer finishes while this one still writes
        yield "a", np.ones(3)

    assert not write_shard(final, late())
    np.testing.assert_array_equal(np.load(final / "a.npy"), np.zeros(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shard-00000"]


def test_a_dead_writers_partial_is_cleared_and_a_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / f"shard-00000.{int(dead.stdout)}.partial").mkdir()
    (tmp_path / "shard-00000.partial").mkdir()  # as builds before per-writer folders left them
    live = tmp_path / f"shard-00000.{os.getppid()}.partial"
    live.mkdir()
    assert finished_shards(tmp_path) == []
    write_shard(tmp_path / "shard-00000", [("a", np.zeros(1))])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shard-00000", live.name]
