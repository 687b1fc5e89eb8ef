"""The HTTP service, driven over a real uvicorn server on 127.0.0.1 with httpx."""

import json
import threading
import time
from contextlib import contextmanager

import httpx
import numpy as np
import pytest

from api.background import free_port as _free_port
from api.background import serving
from api.keys import parse_keys
from api.settings import Settings

pytestmark = pytest.mark.slow


@pytest.fixture
def clip(keypoint_clip):
    return keypoint_clip


@pytest.fixture(scope="module")
def server(tmp_path_factory, anny_body):
    store = tmp_path_factory.mktemp("store")
    with serving(Settings(store=store, enrol_iterations=20, max_upload_bytes=20 * 2**20)) as url:
        yield url, store


def _photo_files(folder, with_depth=True):
    files = []
    for photo in sorted(folder.glob("photo-*.jpg")):
        files.append(("photos", (photo.name, photo.read_bytes(), "image/jpeg")))
        files.append(("keypoints", (f"{photo.stem}.keypoints.json", (folder / f"{photo.stem}.keypoints.json").read_bytes(),
                                    "application/json")))
        if with_depth:
            files.append(("depth", (f"{photo.stem}.depth.npy", (folder / f"{photo.stem}.depth.npy").read_bytes(),
                                    "application/octet-stream")))
    return files


def _clip_files(clip):
    return [(name, (f"{name}.json", (clip / f"{name}.json").read_bytes(), "application/json"))
            for name in ("rig", "poses", "keypoints2d")]


def _enrol(url, photos, headers=None, **data):
    return httpx.post(f"{url}/identities", files=_photo_files(photos), data={"height_m": "1.79", **data},
                      headers=headers, timeout=120)


def test_health_answers(server):
    url, _ = server
    r = httpx.get(f"{url}/health")
    assert r.status_code == 200 and r.json()["status"] == "ok"


def test_enrol_list_show_and_delete(server, enrolment_photos):
    url, store = server
    r = _enrol(url, enrolment_photos, name="sam")
    assert r.status_code == 201, r.text
    created = r.json()
    assert created["num_exemplars"] == 10 and created["height_m"] == 1.79 and created["name"] == "sam"
    assert created["id"] in [p["id"] for p in httpx.get(f"{url}/identities").json()]
    full = httpx.get(f"{url}/identities/{created['id']}").json()
    assert full["identity"]["format"] == "rewind.identity/1"
    assert [p.name for p in (store / created["id"]).iterdir()] == ["profile.json"]  # no photo kept
    assert httpx.delete(f"{url}/identities/{created['id']}").status_code == 204
    r = httpx.get(f"{url}/identities/{created['id']}")
    assert r.status_code == 404 and "no profile" in r.json()["detail"]


def test_track_with_and_without_a_profile(server, enrolment_photos, clip):
    url, _ = server
    profile = _enrol(url, enrolment_photos).json()["id"]
    results = {}
    for key, data in (("none", {}), ("exemplar", {"identity_id": profile, "prior": "exemplar"})):
        r = httpx.post(f"{url}/track", files=_clip_files(clip), data=data, timeout=60)
        assert r.status_code == 200, r.text
        results[key] = r.json()
        assert results[key]["names"][0] == "head" and np.array(results[key]["keypoints"]).shape == (30, 56, 3)
    assert results["exemplar"]["prior"] == "exemplar" and results["none"]["prior"] == "none"
    assert np.abs(np.subtract(results["exemplar"]["keypoints"], results["none"]["keypoints"])).max() > 1e-4


def test_track_holds_the_bone_lengths_of_the_identity_only_when_asked(server, enrolment_photos, clip):
    from tracker.bone_lengths import BONES, person_bone_lengths
    from body.identity import IdentityPrior

    url, _ = server
    profile = _enrol(url, enrolment_photos).json()["id"]
    identity = IdentityPrior.from_dict(httpx.get(f"{url}/identities/{profile}").json()["identity"])
    parents, children = (list(side) for side in zip(*BONES))
    lengths = {}
    for hold in (False, True):
        r = httpx.post(f"{url}/track", files=_clip_files(clip), timeout=60,
                       data={"identity_id": profile, "prior": "exemplar", "hold_bone_lengths": str(hold).lower()})
        assert r.status_code == 200, r.text
        keypoints = np.array(r.json()["keypoints"])
        lengths[hold] = np.linalg.norm(keypoints[:, children] - keypoints[:, parents], axis=-1)
    expected = person_bone_lengths("exemplar", identity)
    assert np.abs(lengths[True] - expected).mean() < np.abs(lengths[False] - expected).mean() / 2
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"hold_bone_lengths": "true"}, timeout=60)
    assert r.status_code == 422
    assert r.json()["detail"] == "hold_bone_lengths takes the lengths from an enrolled identity: give identity_id"
    r = httpx.post(f"{url}/track", files=_clip_files(clip), timeout=60,
                   data={"identity_id": profile, "prior": "height", "hold_bone_lengths": "true"})
    assert r.status_code == 422 and "hold_bone_lengths needs the prior exemplar or bones" in r.json()["detail"]


def test_a_prior_without_a_profile_is_refused(server, clip):
    url, _ = server
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"prior": "exemplar"}, timeout=60)
    assert r.status_code == 422
    assert r.json()["detail"] == "prior exemplar conditions on an enrolled identity: give identity_id"


def test_the_mean_pose_baseline_tracks_and_refuses_an_identity(server, clip):
    url, _ = server
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"model": "mean-pose"}, timeout=60)
    assert r.status_code == 200, r.text
    assert r.json()["model"] == "mean-pose" and np.array(r.json()["keypoints"]).shape == (30, 56, 3)
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"model": "mean-pose", "identity_id": "x"})
    assert r.status_code == 422
    assert r.json()["detail"] == "model mean-pose takes no identity prior: leave out identity_id"


def test_the_one_step_cascade_tracks_and_refuses_the_scalar_priors(server, enrolment_photos, clip):
    url, _ = server
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"model": "onestep"}, timeout=60)
    assert r.status_code == 200, r.text
    assert r.json()["model"] == "onestep" and np.array(r.json()["keypoints"]).shape == (30, 56, 3)
    profile = _enrol(url, enrolment_photos).json()["id"]
    r = httpx.post(f"{url}/track", files=_clip_files(clip), timeout=60,
                   data={"model": "onestep", "identity_id": profile, "prior": "height"})
    assert r.status_code == 422 and "the onestep model takes the exemplar prior or none" in r.json()["detail"]


@contextmanager
def _stream(url, clip, count=10, **hello):
    """A stream opened with `hello` and sent the clip's first `count` frames: its ready
    answer and keypoints (count, 56, 3), the socket still open."""
    from websockets.sync.client import connect

    frames = json.loads((clip / "keypoints2d.json").read_text())["frames"]
    poses = json.loads((clip / "poses.json").read_text())["frames"]
    streamed = []
    with connect(url.replace("http", "ws") + "/track/stream") as ws:
        ws.send(json.dumps({"rig": json.loads((clip / "rig.json").read_text()), **hello}))
        ready = json.loads(ws.recv())
        assert ready["ready"], ready
        for detections, pose in zip(frames[:count], poses[:count]):
            ws.send(json.dumps({"keypoints2d": detections, "camera_poses": [pose["T_world_left"], pose["T_world_right"]]}))
            answer = json.loads(ws.recv())
            assert answer["frame"] == len(streamed) and answer["ms"] > 0
            streamed.append(answer["keypoints"])
        yield ws, ready, np.array(streamed)


def test_the_stream_answers_every_frame_as_the_offline_track_does(server, clip):
    url, _ = server
    offline = np.array(httpx.post(f"{url}/track", files=_clip_files(clip), timeout=60).json()["keypoints"])
    with _stream(url, clip) as (ws, ready, streamed):
        assert ready["input"] == "keypoints"
        ws.send(json.dumps({"keypoints2d": [[0, 0]], "camera_poses": []}))
        assert "keypoints2d: expected finite numbers of shape (2, 56, 3)" in json.loads(ws.recv())["error"]
    assert np.abs(streamed - offline[:10]).max() < 1e-4


def test_a_stream_holds_the_bone_lengths_as_the_offline_track_does(server, enrolment_photos, clip):
    from websockets.sync.client import connect

    url, _ = server
    profile = _enrol(url, enrolment_photos).json()["id"]
    offline = httpx.post(f"{url}/track", files=_clip_files(clip), timeout=60,
                         data={"identity_id": profile, "hold_bone_lengths": "true"}).json()["keypoints"]
    with _stream(url, clip, identity_id=profile, hold_bone_lengths=True) as (_, ready, streamed):
        assert ready["hold_bone_lengths"] is True and ready["prior"] == "exemplar"
    assert np.abs(streamed - np.array(offline)[:10]).max() < 1e-4
    with connect(url.replace("http", "ws") + "/track/stream") as ws:
        ws.send(json.dumps({"rig": json.loads((clip / "rig.json").read_text()), "hold_bone_lengths": True}))
        assert json.loads(ws.recv())["error"] == ("hold_bone_lengths takes the lengths from an enrolled identity: "
                                                  "give identity_id")


def test_a_stream_of_the_front_ends_keypoints_runs_the_student_fine_tuned_on_them(server, clip):
    from body.clip import load_clip
    from tracker.pipeline import clip_detections, shipped_cascade, track_clip

    url, _ = server
    with _stream(url, clip, input="images") as (_, ready, streamed):
        assert ready["input"] == "images"
    loaded = load_clip(clip)
    detections = clip_detections(loaded, "keypoints")[0][:10]
    expected = {inputs: track_clip(shipped_cascade("student", None, inputs), loaded.rig, detections,
                                   loaded.camera_poses[:10]) for inputs in ("images", "keypoints")}
    assert np.abs(streamed - expected["images"]).max() < 1e-4
    assert np.abs(streamed - expected["keypoints"]).max() > 1e-3  # not the plain student


@pytest.mark.parametrize("case, status, message", [
    ("no photos", 422, "photos"),
    ("text as photo", 415, "not a JPEG or PNG image"),
    ("height 7", 422, "between 0.5 and 2.5"),
    ("keypoints of no photo", 422, "matches no photo"),
    ("too few usable photos", 422, "1 usable photos of 2, at least 3 needed; photo-00.jpg: not a readable"),
])
def test_bad_enrolments_are_refused_with_a_clear_message_and_store_nothing(server, enrolment_photos, case, status,
                                                                          message):
    url, store = server
    before = sorted(p.name for p in store.iterdir())
    files, data = _photo_files(enrolment_photos)[:6], {"height_m": "1.79"}
    if case == "no photos":
        files = [f for f in files if f[0] != "photos"]
    elif case == "text as photo":
        files = [("photos", ("notes.jpg", b"just some text", "image/jpeg"))] + files[1:]
    elif case == "height 7":
        data["height_m"] = "7"
    elif case == "too few usable photos":  # of two photos, one unreadable past its header
        files = [("photos", ("photo-00.jpg", files[0][1][1][:40], "image/jpeg"))] + files[1:]
    else:
        files.append(("keypoints", ("elsewhere.keypoints.json", b"{}", "application/json")))
    r = httpx.post(f"{url}/identities", files=files, data=data, timeout=60)
    assert r.status_code == status, r.text
    assert message in json.dumps(r.json()["detail"])
    assert sorted(p.name for p in store.iterdir()) == before


def test_track_can_return_the_visualisation_video(server, clip, tmp_path):
    import base64

    import cv2

    url, _ = server
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"viz": "true"}, timeout=120)
    assert r.status_code == 200, r.text
    video = tmp_path / "viz.mp4"
    video.write_bytes(base64.b64decode(r.json()["viz_mp4_base64"]))
    capture = cv2.VideoCapture(str(video))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 30 and capture.get(cv2.CAP_PROP_FRAME_WIDTH) == 960


def test_track_reads_the_images_when_no_keypoints_are_given(server):
    from tests.conftest import REPO

    url, _ = server
    sample = REPO / "samples" / "clip"
    files = [(name, (f"{name}.json", (sample / f"{name}.json").read_bytes(), "application/json"))
             for name in ("rig", "poses")]
    files += [(view, (f"{view}.mp4", (sample / f"{view}.mp4").read_bytes(), "video/mp4")) for view in ("left", "right")]
    r = httpx.post(f"{url}/track", files=files, timeout=120)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["input"] == "images" and body["frames"] == 150 and np.isfinite(body["keypoints"]).all()
    r = httpx.post(f"{url}/track", files=files[:2], data={"input": "images"}, timeout=60)
    assert r.status_code == 422 and "no images (left.mp4/right.mp4" in r.json()["detail"]


def test_enrolment_without_keypoint_files_uses_the_default_front_end(server, enrolment_photos):
    from enroll.frontends import best_available

    url, store = server
    files = [("photos", (p.name, p.read_bytes(), "image/jpeg")) for p in sorted(enrolment_photos.glob("photo-*.jpg"))]
    r = httpx.post(f"{url}/identities", files=files, data={"height_m": "1.79"}, timeout=120)
    assert r.status_code == 201, r.text
    assert (store / r.json()["id"] / "profile.json").is_file()
    assert r.json()["keypoints_from"] == [best_available()]


def test_an_unreadable_photo_is_skipped_and_listed_in_the_answer(server, enrolment_photos):
    url, store = server
    broken = ("photos", ("broken.jpg", (enrolment_photos / "photo-00.jpg").read_bytes()[:40], "image/jpeg"))
    r = httpx.post(f"{url}/identities", files=_photo_files(enrolment_photos) + [broken], data={"height_m": "1.79"},
                   timeout=120)
    assert r.status_code == 201, r.text
    skipped = r.json()["skipped_photos"]
    assert len(skipped) == 1 and skipped[0].startswith("broken.jpg: not a readable image"), skipped
    assert str(store) not in skipped[0] and "photo-010" not in skipped[0]
    assert any(w.startswith("broken.jpg") for w in r.json()["warnings"])
    httpx.delete(f"{url}/identities/{r.json()['id']}")


def test_bad_tracks_are_refused(server, clip):
    url, _ = server
    r = httpx.post(f"{url}/track", files=_clip_files(clip), data={"identity_id": "0000-not-an-id"})
    assert r.status_code == 404 and "not a profile id" in r.json()["detail"]
    files = _clip_files(clip)
    files[1] = ("poses", ("poses.json", b'{"format": "rewind.poses/1", "fps": 30, "frames": [{"timestamp": 0}]}',
                          "application/json"))
    r = httpx.post(f"{url}/track", files=files)
    assert r.status_code == 422 and "poses.json" in r.json()["detail"]


def test_an_oversize_upload_gets_413(server):
    url, _ = server
    r = httpx.post(f"{url}/identities", files=[("photos", ("big.jpg", b"\xff\xd8\xff" + bytes(21 * 2**20), "image/jpeg"))],
                   data={"height_m": "1.7"}, timeout=60)
    assert r.status_code == 413 and "request body over" in r.json()["detail"]


def test_an_oversize_chunked_upload_without_a_length_gets_413_too(server):
    url, _ = server

    def body():
        yield b'--xyz\r\nContent-Disposition: form-data; name="photos"; filename="a.jpg"\r\n\r\n\xff\xd8\xff'
        for _ in range(21 * 16):
            yield bytes(2**16)
        yield b"\r\n--xyz--\r\n"

    r = httpx.post(f"{url}/identities", content=body(), headers={"Content-Type": "multipart/form-data; boundary=xyz"},
                   timeout=60)
    assert r.request.headers["transfer-encoding"] == "chunked"
    assert r.status_code == 413 and "request body over" in r.json()["detail"]


def test_with_keys_every_route_but_health_needs_one_and_keys_see_only_their_own(tmp_path, enrolment_photos):
    settings = Settings(store=tmp_path, api_keys=parse_keys("alice:alice-key-123,bob:bob-key-4567"), enrol_iterations=5)
    with serving(settings) as url:
        assert httpx.get(f"{url}/health").status_code == 200
        r = httpx.get(f"{url}/identities")
        assert r.status_code == 401 and "API key" in r.json()["detail"]
        assert httpx.get(f"{url}/identities", headers={"X-API-Key": "wrong-key-000"}).status_code == 401
        alice, bob = {"X-API-Key": "alice-key-123"}, {"X-API-Key": "bob-key-4567"}
        created = _enrol(url, enrolment_photos, headers=alice)
        assert created.status_code == 201
        profile = created.json()["id"]
        assert httpx.get(f"{url}/identities/{profile}", headers=alice).status_code == 200
        assert httpx.get(f"{url}/identities/{profile}", headers=bob).status_code == 404
        assert httpx.get(f"{url}/identities", headers=bob).json() == []
        assert httpx.delete(f"{url}/identities/{profile}", headers=bob).status_code == 404
        assert httpx.get(f"{url}/identities/{profile}", headers=alice).status_code == 200


def test_a_full_queue_answers_503_with_retry_after(tmp_path, enrolment_photos):
    settings = Settings(store=tmp_path, enrol_iterations=400, queue_size=1, workers=1)
    with serving(settings) as url:
        first = threading.Thread(target=_enrol, args=(url, enrolment_photos))
        first.start()
        time.sleep(1.5)  # the first enrolment is fitting
        r = _enrol(url, enrolment_photos)
        first.join()
    assert r.status_code == 503 and int(r.headers["Retry-After"]) > 0 and "busy" in r.json()["detail"]


@contextmanager
def server_process(store, port, iterations):
    """`rewind serve` as its own process."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "REWIND_ENROL_ITERATIONS": str(iterations)}
    process = subprocess.Popen([sys.executable, "-m", "cli.main", "serve", "--port", str(port), "--store", str(store)],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while True:
            try:
                httpx.get(f"http://127.0.0.1:{port}/health", timeout=1)
                break
            except httpx.TransportError:
                assert time.time() < deadline and process.poll() is None, "rewind serve did not start"
                time.sleep(0.2)
        yield process
    finally:
        process.kill()
        process.wait()


def test_profiles_survive_a_restart_and_a_server_killed_mid_enrolment_leaves_no_half_profile(tmp_path,
                                                                                              enrolment_photos):
    from enroll.store import ProfileStore

    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    with server_process(tmp_path, port, iterations=5):
        kept = _enrol(url, enrolment_photos).json()["id"]
    with server_process(tmp_path, port, iterations=3000) as process:
        assert [p["id"] for p in httpx.get(f"{url}/identities").json()] == [kept]
        threading.Thread(target=lambda: pytest.raises(httpx.TransportError, _enrol, url, enrolment_photos),
                         daemon=True).start()
        time.sleep(3)  # fitting
        process.kill()
    assert [p.id for p in ProfileStore(tmp_path).list()] == [kept]
    assert list((tmp_path / ".requests").iterdir()), "the killed enrolment's photos should still be there"
    with server_process(tmp_path, port, iterations=5):
        assert [p["id"] for p in httpx.get(f"{url}/identities").json()] == [kept]
        assert list((tmp_path / ".requests").iterdir()) == []  # swept at start-up: no photo outlives a crash
