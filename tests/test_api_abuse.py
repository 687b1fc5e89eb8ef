"""The service probed as an attacker would (issue 15): every payload is built here from
code and sent to a live server on 127.0.0.1; each answer must be the documented JSON
error with a 4xx (never a 500, never a path), and the store must be unchanged."""

import hashlib
import io
import json
import os
import re
import struct
import threading
import time
import zipfile
import zlib

import httpx
import numpy as np
import pytest

from api.background import serving
from api.keys import parse_keys
from api.settings import Settings

pytestmark = pytest.mark.slow
ALICE, BOB = {"X-API-Key": "alice-key-123"}, {"X-API-Key": "bob-key-4567"}
TIMEOUT_S = 1.0  # the server's stream timeouts in these tests


@pytest.fixture
def clip(keypoint_clip):
    return keypoint_clip


@pytest.fixture(scope="module")
def server(tmp_path_factory, anny_body):
    store = tmp_path_factory.mktemp("store")
    settings = Settings(store=store, api_keys=parse_keys("alice:alice-key-123,bob:bob-key-4567"),
                        enrol_iterations=5, max_upload_bytes=20 * 2**20, max_unpacked_bytes=4 * 2**20,
                        max_json_bytes=2**20, queue_size=2, stream_hello_timeout_s=TIMEOUT_S,
                        stream_idle_timeout_s=TIMEOUT_S, max_stream_frames=3)
    with serving(settings) as url:
        yield url, store


@pytest.fixture(scope="module")
def profile(server, enrolment_photos):
    url, _ = server
    r = httpx.post(f"{url}/identities", files=_photo_files(enrolment_photos), data={"height_m": "1.79"},
                   headers=ALICE, timeout=120)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _photo_files(folder):
    files = []
    for photo in sorted(folder.glob("photo-*.jpg")):
        files.append(("photos", (photo.name, photo.read_bytes(), "image/jpeg")))
        files.append(("keypoints", (f"{photo.stem}.keypoints.json",
                                    (folder / f"{photo.stem}.keypoints.json").read_bytes(), "application/json")))
    return files


def _snapshot(store):
    """Every stored file and its content, and what is left in the request folders."""
    files = {str(p.relative_to(store)): hashlib.sha256(p.read_bytes()).hexdigest()
             for p in store.rglob("*") if p.is_file() and p.name != ".lock"}
    assert not any(name.startswith(".requests/") for name in files), "a request folder outlived its request"
    return files


def _refused(response, status, message, store, before):
    assert response.status_code == status, response.text
    detail = response.json()["detail"]
    assert message in json.dumps(detail), detail
    assert str(store) not in json.dumps(detail) and "/tmp" not in json.dumps(detail), detail
    assert _snapshot(store) == before


def _png(width, height, rows=None):
    """A PNG declaring width x height; with `rows`, only that many rows of (zero) data."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = bytes((1 + 3 * width) * (height if rows is None else rows))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def _zip(entries):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries:
            archive.writestr(name, data)
    return buffer.getvalue()


def _rig_size(clip):
    from body.cameras import load_rig

    rig = load_rig(clip / "rig.json")
    return rig.left.width, rig.left.height


def _clip_files(clip, **replace):
    files = {name: (f"{name}.json", (clip / f"{name}.json").read_bytes(), "application/json")
             for name in ("rig", "poses", "keypoints2d")}
    for name, data in replace.items():
        files[name] = (f"{name}.bin", data, "application/octet-stream")
    return [(name, value) for name, value in files.items() if value[1] is not None]


def _nested(depth):
    return b"[" * depth + b"]" * depth


def _poses(clip, change):
    poses = json.loads((clip / "poses.json").read_text())
    change(poses)
    return json.dumps(poses).encode()  # Python writes NaN and Infinity as the bare literals


def _rig_with_nan(clip):
    rig = json.loads((clip / "rig.json").read_text())
    camera = rig["left"]
    if "intrinsic" in camera:  # an OCam model: its focal length
        camera["intrinsic"][0][0] = float("nan")
    else:  # a pinhole-like model
        camera["fx"] = float("nan")
    return json.dumps(rig).encode()


def _frames_zip(clip, frame):
    return _zip([(f"{k:04d}.png", frame) for k in range(30)])


TRACK_ATTACKS = {
    # name: (replacements of clip files, status, message)
    "a zip holding one 20000 x 20000 PNG": (lambda c: {"keypoints2d": None, "left": _zip([("0.png", _png(20000, 20000, 1))]),
                                                        "right": _zip([("0.png", _png(20000, 20000, 1))])},
                                            422, "20000 x 20000, the rig's left camera is"),
    "a zip entry larger than a frame can be": (lambda c: {"left": _zip([("0.png", bytes(3 * 2**20))]),
                                                          "right": _zip([("0.png", b"")])},
                                               413, "more than a"),
    "zips over the request's unpacked budget": (lambda c: {"left": _zip([(f"{k}.png", bytes(2**18)) for k in range(20)]),
                                                           "right": _zip([("0.png", b"")])},
                                                413, "more than this request's"),
    "an undecodable frame of the right size": (lambda c: {"keypoints2d": None,
                                                          "left": _frames_zip(c, _png(*_rig_size(c), 1)[:-40] + bytes(40)),
                                                          "right": _frames_zip(c, _png(*_rig_size(c)))},
                                               422, "does not decode"),
    "a zip entry that is no image": (lambda c: {"left": _zip([("notes.txt", b"hello")]), "right": _zip([("0.png", b"")])},
                                     422, "not a PNG or JPEG frame"),
    "a broken zip": (lambda c: {"left": b"PK\x03\x04" + bytes(100), "right": b"PK\x03\x04" + bytes(100)},
                     422, "not a readable zip"),
    "keypoints2d nested 100000 deep": (lambda c: {"keypoints2d": _nested(100_000)}, 422, "nested deeper than"),
    "keypoints2d over the JSON size cap": (lambda c: {"keypoints2d": b"[" + b"0," * 2**20 + b"0]"}, 413, "at most"),
    "fps Infinity": (lambda c: {"poses": _poses(c, lambda p: p.update(fps=float("inf")))}, 422, "must be finite"),
    "a NaN timestamp": (lambda c: {"poses": _poses(c, lambda p: p["frames"][3].update(timestamp=float("nan")))},
                        422, "must be finite"),
    "fps 1e400": (lambda c: {"poses": re.sub(rb'"fps": *[0-9.]+', b'"fps": 1e400', (c / "poses.json").read_bytes())},
                  422, "1e400: too large for a number"),
    "NaN intrinsics": (lambda c: {"rig": _rig_with_nan(c)}, 422, "must be finite"),
    "a malformed poses file": (lambda c: {"poses": b'{"format": "rewind.poses/1", "fps": 30, "frames": [{}]}'},
                               422, "poses.json"),
    "text as a video": (lambda c: {"left": b"hello", "right": b"hello"}, 415, "expected an MP4 video"),
}


@pytest.mark.parametrize("attack", list(TRACK_ATTACKS))
def test_track_attacks_are_refused_with_json_and_leave_the_store_alone(server, clip, attack):
    url, store = server
    make, status, message = TRACK_ATTACKS[attack]
    before = _snapshot(store)
    r = httpx.post(f"{url}/track", files=_clip_files(clip, **make(clip)), headers=ALICE, timeout=60)
    _refused(r, status, message, store, before)


def test_a_request_without_a_key_is_refused_before_its_body_is_read(server):
    from http.client import HTTPConnection

    url, _ = server
    host, port = url.removeprefix("http://").split(":")
    connection = HTTPConnection(host, int(port), timeout=10)
    try:
        # announce 10 MB and send none of it: the answer can only come from the headers
        connection.putrequest("POST", "/identities")
        connection.putheader("Content-Length", "10000000")
        connection.putheader("Content-Type", "multipart/form-data; boundary=x")
        connection.endheaders()
        answer = connection.getresponse()
        assert answer.status == 401 and "missing or unknown API key" in json.loads(answer.read())["detail"]
    finally:
        connection.close()


def test_docs_need_a_key_unless_opened(server):
    url, _ = server
    for path in ("/docs", "/redoc", "/openapi.json"):
        r = httpx.get(f"{url}{path}")
        assert r.status_code == 401 and "API key" in r.json()["detail"]
    assert httpx.get(f"{url}/openapi.json", headers=ALICE).json()["info"]["title"] == "REWIND"


def test_a_missing_and_another_tenants_profile_answer_alike(server, profile):
    url, _ = server
    missing = "00000000-0000-4000-8000-000000000000"
    theirs = httpx.get(f"{url}/identities/{profile}", headers=BOB)
    absent = httpx.get(f"{url}/identities/{missing}", headers=BOB)
    assert theirs.status_code == absent.status_code == 404
    assert theirs.json()["detail"].replace(profile, "ID") == absent.json()["detail"].replace(missing, "ID")
    r = httpx.get(f"{url}/identities/{profile}%0A", headers=ALICE)  # "<uuid>\n"
    assert r.status_code == 404 and "not a profile id" in r.json()["detail"]


def test_no_key_is_written_into_a_profile(server, profile):
    _, store = server
    text = (store / profile / "profile.json").read_text()
    assert json.loads(text)["owner"] == "alice" and "alice-key-123" not in text


ENROL_ATTACKS = {
    "a 196-byte PNG declaring 30000 x 30000": (lambda p: [("photos", ("big.png", _png(30000, 30000, 1), "image/png"))],
                                              422, "over the limit of"),
    "an 8000 x 8000 PNG": (lambda p: [("photos", ("big.png", _png(8000, 8000, 8), "image/png"))], 422, "8000 x 8000"),
    "a sidecar holding Infinity": (lambda p: _with_sidecar(p, b'{"keypoints": [[Infinity, 1, 1]]}'),
                                   422, "must be finite"),
    "a sidecar holding 1e300": (lambda p: _with_sidecar(p, json.dumps({"keypoints": [[1e300, 1, 1]] * 56}).encode()),
                                422, "not a pixel position"),
    "a sidecar nested 100000 deep": (lambda p: _with_sidecar(p, _nested(100_000)), 422, "nested deeper than"),
    "a sidecar over its size cap": (lambda p: _with_sidecar(p, b"[" + b"0," * 2**20 + b"0]"), 413, "over"),
    "a depth map declaring 100000 x 100000": (lambda p: _with_depth(p, 100_000), 422, "declares 100000 x 100000"),
    "two photos of one name": (lambda p: _photo_files(p)[:2] + [_photo_files(p)[0]], 422, "two photos have this name"),
}


def _with_sidecar(photos, data):
    files = _photo_files(photos)[:2]
    return files[:1] + [("keypoints", ("photo-00.keypoints.json", data, "application/json"))]


def _with_depth(photos, side):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f4", "fortran_order": False, "shape": (side, side)})
    return _photo_files(photos)[:2] + [("depth", ("photo-00.depth.npy", header.getvalue() + bytes(64), "x"))]


@pytest.mark.parametrize("attack", list(ENROL_ATTACKS))
def test_enrolment_attacks_are_refused_with_json_and_leave_the_store_alone(server, enrolment_photos, attack):
    url, store = server
    make, status, message = ENROL_ATTACKS[attack]
    before = _snapshot(store)
    r = httpx.post(f"{url}/identities", files=make(enrolment_photos), data={"height_m": "1.79"}, headers=ALICE,
                   timeout=60)
    _refused(r, status, message, store, before)


def test_sidecars_pair_by_the_whole_name_whatever_its_characters(server, enrolment_photos):
    from enroll.store import ProfileStore

    url, store = server
    # dots inside a name, non-ASCII names, and names that would sanitise alike
    names = ["sam.front", "Zoë", "山田", "a b", "a_b", "a?b", "x", "x.", "photo-000", "photo-001"]
    files = []
    for name, photo in zip(names, sorted(enrolment_photos.glob("photo-*.jpg"))):
        files.append(("photos", (f"{name}.jpg", photo.read_bytes(), "image/jpeg")))
        files.append(("keypoints", (f"{name}.keypoints.json",
                                    photo.with_suffix(".keypoints.json").read_bytes(), "application/json")))
    r = httpx.post(f"{url}/identities", files=files, data={"height_m": "1.79"}, headers=ALICE, timeout=120)
    assert r.status_code == 201, r.text
    # every photo used, each with its own sidecar (an unpaired one would go to the photo network)
    assert r.json()["skipped_photos"] == []
    assert ProfileStore(store).get(r.json()["id"]).summary["keypoints_from"] == ["sidecar"]
    httpx.delete(f"{url}/identities/{r.json()['id']}", headers=ALICE)


def test_a_48_megapixel_jpeg_is_enrolled_at_a_reduced_scale_and_a_huge_png_is_skipped(server, enrolment_photos):
    from PIL import Image

    url, _ = server
    big = io.BytesIO()
    Image.new("RGB", (8000, 6000), (120, 80, 40)).save(big, "JPEG", quality=90)  # a phone photo's size
    files = _photo_files(enrolment_photos)
    files[0] = ("photos", ("photo-00.jpg", big.getvalue(), "image/jpeg"))
    files += [("photos", ("huge.png", _png(8000, 8000, 8), "image/png")),
              ("keypoints", ("huge.keypoints.json", files[1][1][1], "application/json"))]
    r = httpx.post(f"{url}/identities", files=files, data={"height_m": "1.79"}, headers=ALICE, timeout=120)
    assert r.status_code == 201, r.text
    skipped = r.json()["skipped_photos"]  # the 48 MP JPEG is used: only the PNG is left out
    assert len(skipped) == 1 and "huge.png): 8000 x 8000 pixels, over the limit" in skipped[0], skipped
    assert any("huge.png): 8000 x 8000 pixels, over the limit" in w and "skipped" in w for w in r.json()["warnings"])
    httpx.delete(f"{url}/identities/{r.json()['id']}", headers=ALICE)


def _ws(url, **headers):
    from websockets.sync.client import connect

    return connect(url.replace("http", "ws") + "/track/stream", additional_headers=headers, open_timeout=10)


def _closed_with(ws, code, message):
    from websockets.exceptions import ConnectionClosed

    answer = json.loads(ws.recv(timeout=10))
    assert message in answer["error"], answer
    with pytest.raises(ConnectionClosed):
        ws.recv(timeout=10)
    assert ws.close_code == code


def _hello(clip, **extra):
    return json.dumps({"rig": json.loads((clip / "rig.json").read_text()), **extra})


def _frame(clip, k=0):
    detections = json.loads((clip / "keypoints2d.json").read_text())["frames"][k]
    pose = json.loads((clip / "poses.json").read_text())["frames"][k]
    return json.dumps({"keypoints2d": detections, "camera_poses": [pose["T_world_left"], pose["T_world_right"]]})


def test_idle_unauthenticated_sockets_never_take_a_queue_place(server, clip):
    url, _ = server
    from contextlib import ExitStack

    with ExitStack() as stack:
        idle = [stack.enter_context(_ws(url)) for _ in range(3)]  # more than the queue's 2 places, all silent
        r = httpx.post(f"{url}/track", files=_clip_files(clip), headers=ALICE, timeout=60)
        assert r.status_code == 200, r.text
        for ws in idle:
            _closed_with(ws, 1008, "no first message (with the rig) within")


@pytest.mark.parametrize("case, send, message", [
    ("a wrong header key", None, "unknown API key"),
    ("a key that is a list", lambda c: _hello(c, api_key=["alice-key-123"]), "missing or unknown API key"),
    ("a binary message", lambda c: b"\x00\x01", "binary messages"),
    ("a message nested 100000 deep", lambda c: _nested(100_000).decode(), "bytes, at most"),
    ("a message nested 40 deep", lambda c: _nested(40).decode(), "nested deeper than"),
    ("a message with NaN", lambda c: '{"rig": NaN, "api_key": "alice-key-123"}', "must be finite"),
    ("a prior without a profile", lambda c: _hello(c, prior="exemplar", api_key="alice-key-123"),
     "conditions on an enrolled identity"),
    ("a baseline without a network", lambda c: _hello(c, model="mean-pose", api_key="alice-key-123"),
     "model mean-pose: streams need a network model"),
    ("an unknown input", lambda c: _hello(c, input="video", api_key="alice-key-123"),
     "input: expected one of images, keypoints"),
])
def test_bad_stream_openings_close_with_a_clear_error(server, clip, case, send, message):
    url, _ = server
    headers = {"X-API-Key": "not-a-key-at-all"} if send is None else {}
    with _ws(url, **headers) as ws:
        if send is not None:
            ws.send(send(clip))
        _closed_with(ws, 1009 if "100000" in case else 1008, message)


def test_a_stream_ends_when_idle_and_at_its_maximum_length(server, clip):
    url, _ = server
    with _ws(url, **ALICE) as ws:
        ws.send(_hello(clip))
        assert json.loads(ws.recv(timeout=30))["ready"]
        _closed_with(ws, 1008, "no frame within")
    with _ws(url, **ALICE) as ws:
        ws.send(_hello(clip))
        assert json.loads(ws.recv(timeout=30))["ready"]
        for k in range(3):
            ws.send(_frame(clip, k))
            assert json.loads(ws.recv(timeout=30))["frame"] == k
        _closed_with(ws, 1008, "maximum of 3 frames")


def test_deleting_a_profile_closes_its_stream(server, clip, enrolment_photos):
    url, _ = server
    r = httpx.post(f"{url}/identities", files=_photo_files(enrolment_photos), data={"height_m": "1.79"},
                   headers=ALICE, timeout=120)
    doomed = r.json()["id"]
    with _ws(url, **ALICE) as ws:
        ws.send(_hello(clip, identity_id=doomed, prior="exemplar"))
        assert json.loads(ws.recv(timeout=30))["prior"] == "exemplar"
        ws.send(_frame(clip))
        assert json.loads(ws.recv(timeout=30))["frame"] == 0
        assert httpx.delete(f"{url}/identities/{doomed}", headers=ALICE).status_code == 204
        _closed_with(ws, 4404, "deleted")


def test_without_keys_a_damaged_profile_is_skipped_in_listings_and_a_500_names_a_request_id(tmp_path, anny_body):
    from api.workspace import PREFIX

    dead = tmp_path / ".requests" / f"{PREFIX}999999999-0-abc"  # no such pid: a crashed server's
    mine = tmp_path / ".requests" / f"{PREFIX}{os.getpid()}-{_start_time()}-abc"  # a live worker's
    for folder in (dead, mine):
        folder.mkdir(parents=True)
        (folder / "photo-000.jpg").write_bytes(b"a person")
    damaged = tmp_path / "11111111-1111-4111-8111-111111111111"
    damaged.mkdir()
    (damaged / "profile.json").write_text("{not json")
    with serving(Settings(store=tmp_path, enrol_iterations=5)) as url:
        assert not dead.exists() and mine.is_dir()
        r = httpx.get(f"{url}/identities")
        assert r.status_code == 200 and r.json() == []
        r = httpx.get(f"{url}/identities/{damaged.name}")
        assert r.status_code == 500 and "request id" in r.json()["detail"] and str(tmp_path) not in r.text


def _start_time():
    from api.workspace import _start_time

    return _start_time(os.getpid())


def test_while_an_enrolment_holds_the_only_worker_streams_run_and_a_deletion_wins(tmp_path, server, profile, clip,
                                                                                   enrolment_photos):
    from body.identity import IdentityPrior
    from enroll.store import ProfileStore

    _, keyed_store = server
    stored = json.loads((keyed_store / profile / "profile.json").read_text())
    waiting = ProfileStore(tmp_path).add(IdentityPrior.from_dict(stored["identity"])).id
    answers = {}

    def call(name, method, path, **kwargs):
        answers[name] = httpx.request(method, f"{url}{path}", timeout=300, **kwargs)

    with serving(Settings(store=tmp_path, enrol_iterations=400, workers=1)) as url:
        enrolment = threading.Thread(target=call, args=("enrol", "POST", "/identities"),
                                     kwargs={"files": _photo_files(enrolment_photos), "data": {"height_m": "1.79"}})
        queued = threading.Thread(target=call, args=("track", "POST", "/track"),
                                  kwargs={"files": _clip_files(clip), "data": {"identity_id": waiting}})
        with _ws(url) as ws:
            ws.send(_hello(clip))
            assert json.loads(ws.recv(timeout=60))["ready"]
            enrolment.start()
            time.sleep(1.5)  # the enrolment holds the worker, fitting
            ws.send(_frame(clip))
            assert json.loads(ws.recv(timeout=60))["frame"] == 0
            queued.start()  # waits for the worker, with the profile it asked for
            time.sleep(0.5)
            assert httpx.delete(f"{url}/identities/{waiting}").status_code == 204
            assert enrolment.is_alive(), "the frame and the delete came only after the enrolment"
        enrolment.join()
        queued.join()
    assert answers["enrol"].status_code == 201
    assert answers["track"].status_code == 404 and answers["track"].json()["detail"] == f"no profile {waiting}"


@pytest.mark.parametrize("text, message", [
    ("alice:same-key-123,bob:same-key-123", "given twice"),
    ("al ice:some-key-123", "owner 'al ice'"),
    ("alice:short", "at least 8 characters"),
    ("alice:tab\tkey-123", "printable ASCII"),
])
def test_bad_key_settings_stop_the_server_at_start_up(text, message):
    with pytest.raises(ValueError, match=message):
        parse_keys(text)


def test_a_bare_key_keeps_its_old_profiles_and_never_stores_itself_and_keys_may_hold_colons(
        tmp_path, server, profile, enrolment_photos):
    from body.identity import IdentityPrior
    from enroll.store import ProfileStore

    _, keyed_store = server
    identity = IdentityPrior.from_dict(json.loads((keyed_store / profile / "profile.json").read_text())["identity"])
    old = ProfileStore(tmp_path).add(identity, owner="legacy-key-0001").id  # stored when a bare key was its owner
    settings = Settings(store=tmp_path, api_keys=parse_keys("legacy-key-0001,carol:ca:rol-key-1"), enrol_iterations=5)
    with serving(settings) as url:
        bare, carol = {"X-API-Key": "legacy-key-0001"}, {"X-API-Key": "ca:rol-key-1"}
        assert [p["id"] for p in httpx.get(f"{url}/identities", headers=bare).json()] == [old]
        assert httpx.get(f"{url}/identities", headers=carol).json() == []
        assert httpx.get(f"{url}/identities", headers={"X-API-Key": "rol-key-1"}).status_code == 401
        r = httpx.post(f"{url}/identities", files=_photo_files(enrolment_photos), data={"height_m": "1.79"},
                       headers=bare, timeout=120)
        assert r.status_code == 201, r.text
        assert "legacy-key-0001" not in (tmp_path / r.json()["id"] / "profile.json").read_text()
        assert sorted(p["id"] for p in httpx.get(f"{url}/identities", headers=bare).json()) == sorted([old, r.json()["id"]])


def test_a_profile_deleted_while_its_track_runs_gives_409(server, profile):
    from body.identity import IdentityPrior
    from enroll.store import ProfileStore
    from tests.conftest import REPO

    url, store = server
    identity = IdentityPrior.from_dict(json.loads((store / profile / "profile.json").read_text())["identity"])
    doomed = ProfileStore(store).add(identity, owner="alice").id
    sample = REPO / "samples" / "clip"  # tracked from its videos: seconds of work
    files = [(name, (f"{name}.json", (sample / f"{name}.json").read_bytes(), "application/json"))
             for name in ("rig", "poses")]
    files += [(view, (f"{view}.mp4", (sample / f"{view}.mp4").read_bytes(), "video/mp4")) for view in ("left", "right")]
    answer = {}
    track = threading.Thread(target=lambda: answer.update(r=httpx.post(
        f"{url}/track", files=files, data={"identity_id": doomed, "prior": "exemplar"}, headers=ALICE, timeout=300)))
    track.start()
    deadline = time.time() + 60
    while not any((store / ".requests").iterdir()):  # the track has its profile and is running
        assert time.time() < deadline and track.is_alive(), "the track never started"
        time.sleep(0.01)
    assert httpx.delete(f"{url}/identities/{doomed}", headers=ALICE).status_code == 204
    track.join()
    assert answer["r"].status_code == 409 and "was deleted while this clip was tracked" in answer["r"].json()["detail"]
