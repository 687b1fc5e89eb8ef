"""The profile store: atomic, lock-protected, never loses or half-writes a profile."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from body import skeleton
from body.identity import IdentityPrior, canonicalize
from enroll.store import ProfileNotFound, ProfileStore

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _prior(height=1.7):
    return IdentityPrior(height_m=height, body_model="anny", shape_names=("a",), shape=(0.5,),
                         bone_lengths=np.full(len(skeleton.BONES), 0.1),
                         exemplars=canonicalize(np.random.default_rng(0).normal(size=(10, skeleton.NUM_KEYPOINTS, 3))))


def test_a_profile_round_trips_and_lists(tmp_path):
    store = ProfileStore(tmp_path)
    profile = store.add(_prior(1.81), name="alex", summary={"photos_used": 12})
    again = store.get(profile.id)
    assert again.name == "alex" and again.identity.height_m == 1.81 and again.summary["photos_used"] == 12
    assert [p.id for p in store.list()] == [profile.id]
    assert json.loads((tmp_path / profile.id / "profile.json").read_text())["format"] == "rewind.profile/1"


def test_delete_removes_everything_of_that_person(tmp_path):
    store = ProfileStore(tmp_path)
    photo = tmp_path.parent / "me.jpg"
    photo.write_bytes(b"jpeg")
    keep, gone = store.add(_prior()), store.add(_prior(), photos=[photo])
    assert (tmp_path / gone.id / "photos" / "me.jpg").is_file()
    store.delete(gone.id)
    assert not (tmp_path / gone.id).exists() and [p.id for p in store.list()] == [keep.id]
    with pytest.raises(ProfileNotFound):
        store.delete(gone.id)


@pytest.mark.parametrize("bad", ["../etc", "..", "x" * 36, "00000000-0000-0000-0000-000000000000/.."])
def test_ids_that_are_not_uuids_are_refused(tmp_path, bad):
    with pytest.raises(ProfileNotFound, match="not a profile id"):
        ProfileStore(tmp_path).get(bad)


_WRITER = """
import sys, time, numpy as np
sys.path.insert(0, {repo!r})
from body import skeleton
from body.identity import IdentityPrior, canonicalize
import enroll.store as store
prior = IdentityPrior(height_m=1.7, body_model="anny", shape_names=("a",), shape=(0.5,),
                      bone_lengths=np.full(len(skeleton.BONES), 0.1),
                      exemplars=canonicalize(np.random.default_rng(0).normal(size=(10, 56, 3))))
if {stall}:
    real = store._fsync_write
    def stalled(path, text):
        real(path, text[: len(text) // 2])
        print("half written", flush=True)
        time.sleep(60)
    store._fsync_write = stalled
print(store.ProfileStore({root!r}).add(prior).id, flush=True)
"""


def _writer(root, stall):
    return subprocess.Popen([sys.executable, "-c", _WRITER.format(repo=REPO, root=str(root), stall=stall)],
                            stdout=subprocess.PIPE, text=True)


def test_a_writer_killed_mid_write_leaves_no_half_profile_and_loses_nothing(tmp_path):
    store = ProfileStore(tmp_path)
    before = store.add(_prior())
    writer = _writer(tmp_path, stall=True)
    assert writer.stdout.readline().strip() == "half written"
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    assert [p.id for p in store.list()] == [before.id]  # the half profile is invisible
    after = store.add(_prior())  # the next writer clears the debris
    assert {p.id for p in store.list()} == {before.id, after.id}
    assert sorted(e.name for e in tmp_path.iterdir()) == sorted([".lock", before.id, after.id])


def test_concurrent_writers_both_land(tmp_path):
    writers = [_writer(tmp_path, stall=False) for _ in range(4)]
    ids = [w.communicate(timeout=60)[0].strip() for w in writers]
    assert all(w.returncode == 0 for w in writers)
    assert sorted(p.id for p in ProfileStore(tmp_path).list()) == sorted(ids) and len(set(ids)) == 4
