"""The abuse probe of issue 15, measured: `rewind serve` (its own process, with keys, on
127.0.0.1) gets one warm-up track and enrolment, then each payload of
`tests/test_api_abuse.py` and the issue's large ones, one at a time. During each attack `/health` is polled every
50 ms; the peak memory of the server's process tree (the server and its clip-loading
worker) is read from the kernel's high-water mark, reset before each attack. Reports
per attack: the status, `/health` p50/p99/max and the peak memory above the level
before the attack.

With `--streams`, it measures instead how many live streams the server holds at 30 fps:
N clients each send a frame every 1/30 s for `--seconds` and the run holds when every
stream is answered at 30 fps with a p95 latency within a frame (33 ms).

    python -m benchmarks.abuse [--out benchmarks/results/abuse.json]
    python -m benchmarks.abuse --streams 1,2,4,8,16 [--stream-workers 1] [--out benchmarks/results/abuse_streams.json]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path

import httpx

from benchmarks import write_report

OUT, STREAMS_OUT = "benchmarks/results/abuse.json", "benchmarks/results/abuse_streams.json"
REPO = Path(__file__).resolve().parents[1]
POLL_S = 0.05
KEYS = "alice:alice-key-123,bob:bob-key-4567"


def _tree(pid: int) -> list[int]:
    """`pid` and its children (the clip-loading worker)."""
    try:
        return [pid] + [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return [pid]


def _status_mb(pid: int, field: str) -> float:
    try:
        line = next(x for x in Path(f"/proc/{pid}/status").read_text().splitlines() if x.startswith(field + ":"))
    except (OSError, StopIteration):
        return 0.0
    return int(line.split()[1]) / 1024


def _memory_mb(pid: int, field: str) -> tuple[float, float]:
    """A /proc status field (VmRSS: now, VmHWM: the peak since the last reset) in MB, of
    the server and summed over its tree."""
    values = [_status_mb(p, field) for p in _tree(pid)]
    return values[0], sum(values)


def _reset_peaks(pid: int) -> None:
    for p in _tree(pid):
        try:
            Path(f"/proc/{p}/clear_refs").write_text("5")  # VmHWM := VmRSS
        except OSError:
            pass


class Probe:
    """Polls /health until stopped."""

    def __init__(self, url: str, pid: int) -> None:
        self.url, self.pid = url, pid
        self.latencies, self.failures = [], 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with httpx.Client(timeout=10) as http:
            while not self._stop.is_set():
                start = time.perf_counter()
                try:
                    ok = http.get(f"{self.url}/health").status_code == 200
                except httpx.HTTPError:
                    ok = False
                self.latencies.append(1000 * (time.perf_counter() - start))
                self.failures += not ok
                self._stop.wait(max(0.0, POLL_S - (time.perf_counter() - start)))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def _measure(name: str, url: str, pid: int, attack) -> dict:
    baseline = _memory_mb(pid, "VmRSS")
    _reset_peaks(pid)
    with Probe(url, pid) as probe:
        time.sleep(0.2)  # a few polls before the attack
        start = time.perf_counter()
        status, detail = attack()
        seconds = time.perf_counter() - start
        time.sleep(0.2)
    peak = _memory_mb(pid, "VmHWM")
    lat = probe.latencies
    result = {
        "attack": name, "status": status, "detail": detail[:160], "attack_s": round(seconds, 2),
        "health_polls": len(lat), "health_failures": probe.failures,
        "health_ms_p50": round(statistics.median(lat), 1), "health_ms_p99": round(_percentile(lat, 0.99), 1),
        "health_ms_max": round(max(lat), 1),
        "server_peak_rise_mb": round(peak[0] - baseline[0], 1),
        "tree_peak_rise_mb": round(peak[1] - baseline[1], 1),  # summed per-process peaks: an upper bound
    }
    print(json.dumps(result))
    return result


def _post(url: str, path: str, files, data=None):
    def attack():
        r = httpx.post(f"{url}{path}", files=files, data=data, headers={"X-API-Key": "alice-key-123"}, timeout=300)
        try:
            detail = json.dumps(r.json().get("detail"))
        except (ValueError, AttributeError):
            detail = r.text
        return r.status_code, detail
    return attack


def _long_keypoints(clip: Path, frames: int) -> list:
    """A clip's rig, and its poses and keypoints2d stretched to `frames` frames (the issue's 61 MB case)."""
    poses = json.loads((clip / "poses.json").read_text())
    keypoints = json.loads((clip / "keypoints2d.json").read_text())
    n = len(poses["frames"])
    poses["frames"] = [{**poses["frames"][k % n], "timestamp": k / poses["fps"]} for k in range(frames)]
    keypoints["frames"] = [keypoints["frames"][k % n] for k in range(frames)]
    return [("rig", ("rig.json", (clip / "rig.json").read_bytes(), "application/json")),
            ("poses", ("poses.json", json.dumps(poses).encode(), "application/json")),
            ("keypoints2d", ("keypoints2d.json", json.dumps(keypoints).encode(), "application/json"))]


def _huge_entry_zip(size: int) -> bytes:
    """A small zip with one entry of `size` zero bytes (the issue's 790 MB in 768 KB)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive, archive.open("0.png", "w") as entry:
        block = bytes(2**20)
        for _ in range(size // len(block)):
            entry.write(block)
    return buffer.getvalue()


def _idle_sockets(url: str, count: int, files):
    """`count` unauthenticated WebSockets that send nothing, then an authenticated track."""
    def attack():
        from contextlib import ExitStack

        from websockets.sync.client import connect

        with ExitStack() as sockets:
            for _ in range(count):
                sockets.enter_context(connect(url.replace("http", "ws") + "/track/stream", open_timeout=10))
            return _post(url, "/track", files)()
    return attack


def _stream_client(url: str, clip: Path, seconds: float, out: list) -> None:
    """One live stream at 30 fps: frame k is sent at k/30 s (or as soon as the answer to
    k-1 is in, when late); appends (frames answered, wall seconds, latencies ms)."""
    from websockets.sync.client import connect

    rig = json.loads((clip / "rig.json").read_text())
    detections = json.loads((clip / "keypoints2d.json").read_text())["frames"]
    poses = json.loads((clip / "poses.json").read_text())["frames"]
    frames = [json.dumps({"keypoints2d": d, "camera_poses": [p["T_world_left"], p["T_world_right"]]})
              for d, p in zip(detections, poses)]
    latencies = []
    with connect(url.replace("http", "ws") + "/track/stream", additional_headers={"X-API-Key": "alice-key-123"},
                 open_timeout=30) as ws:
        ws.send(json.dumps({"rig": rig}))
        assert json.loads(ws.recv(timeout=60))["ready"]
        start = time.perf_counter()
        for k in range(int(seconds * 30)):
            time.sleep(max(0.0, start + k / 30 - time.perf_counter()))
            sent = time.perf_counter()
            ws.send(frames[k % len(frames)])
            assert json.loads(ws.recv(timeout=60))["frame"] == k
            latencies.append(1000 * (time.perf_counter() - sent))
        out.append((len(latencies), time.perf_counter() - start, latencies))


def _streams(url: str, clip: Path, counts: list[int], seconds: float) -> list[dict]:
    results = []
    for count in counts:
        out: list = []
        clients = [threading.Thread(target=_stream_client, args=(url, clip, seconds, out)) for _ in range(count)]
        for c in clients:
            c.start()
        for c in clients:
            c.join()
        latencies = [x for _, _, lat in out for x in lat]
        fps = min(n / wall for n, wall, _ in out) if len(out) == count else 0.0
        p95 = _percentile(latencies, 0.95) if latencies else float("inf")
        result = {"streams": count, "completed": len(out), "min_stream_fps": round(fps, 2),
                  "latency_ms_p50": round(statistics.median(latencies), 1) if latencies else None,
                  "latency_ms_p95": round(p95, 1), "holds_30fps": len(out) == count and fps >= 29.5 and p95 <= 1000 / 30}
        print(json.dumps(result))
        results.append(result)
    return results


@contextmanager
def _server(store: str, env: dict):
    """`rewind serve` as its own process, with keys; yields (url, pid)."""
    from api.background import free_port

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    server = subprocess.Popen([sys.executable, "-m", "cli.main", "serve", "--port", str(port), "--store", store],
                              env={**os.environ, "REWIND_API_KEYS": KEYS, **env}, cwd=REPO,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while True:
            try:
                httpx.get(f"{url}/health", timeout=1)
                break
            except httpx.TransportError:
                if time.time() > deadline or server.poll() is not None:
                    raise SystemExit("rewind serve did not start")
                time.sleep(0.2)
        yield url, server.pid
    finally:
        server.terminate()
        server.wait(timeout=30)


def _attack_report(clip: Path, photos: Path) -> dict:
    from tests.test_api_abuse import ENROL_ATTACKS, TRACK_ATTACKS, _clip_files, _photo_files

    with tempfile.TemporaryDirectory() as tmp, _server(tmp, {"REWIND_ENROL_ITERATIONS": "5"}) as (url, pid):
        for warm in (_post(url, "/track", _clip_files(clip)),  # the warm-up: models loaded once
                     _post(url, "/identities", _photo_files(photos), {"height_m": "1.7"})):
            assert warm()[0] in (200, 201)
        attacks = {f"track: {name}": _post(url, "/track", _clip_files(clip, **make(clip)))
                   for name, (make, _, _) in TRACK_ATTACKS.items()}
        attacks |= {f"enrol: {name}": _post(url, "/identities", make(photos), {"height_m": "1.7"})
                    for name, (make, _, _) in ENROL_ATTACKS.items()}
        attacks["track: an 18001-frame keypoints2d.json"] = _post(url, "/track", _long_keypoints(clip, 18_001))
        attacks["track: one 790 MB entry in a small zip"] = _post(
            url, "/track", _clip_files(clip, left=_huge_entry_zip(790 * 2**20), right=_huge_entry_zip(2**20)))
        attacks["stream: 9 idle unauthenticated sockets, then a track"] = _idle_sockets(url, 9, _clip_files(clip))
        attacks["enrol: a legitimate enrolment (5 iterations)"] = _post(url, "/identities", _photo_files(photos),
                                                                        {"height_m": "1.7"})
        results = [_measure(name, url, pid, attack) for name, attack in attacks.items()]
    small = [r for r in results if "18001" not in r["attack"]]  # the one payload over 1 MB
    return {"poll_s": POLL_S, "attacks": results,
            "server_errors": [r["attack"] for r in results if r["status"] >= 500],
            "worst_health_ms_p99": max(r["health_ms_p99"] for r in results),
            "worst_tree_peak_rise_mb_small_payloads": max(r["tree_peak_rise_mb"] for r in small)}


def _stream_report(clip: Path, counts: list[int], stream_workers: int, seconds: float) -> dict:
    env = {"REWIND_STREAM_WORKERS": str(stream_workers), "REWIND_QUEUE_SIZE": str(max(counts) + 1)}
    with tempfile.TemporaryDirectory() as tmp, _server(tmp, env) as (url, _):
        results = _streams(url, clip, counts, seconds)
    held = [r["streams"] for r in results if r["holds_30fps"]]
    return {"stream_workers": stream_workers, "runs": results, "most_streams_held_at_30fps": max(held, default=0)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=None, help=f"default {OUT}, or {STREAMS_OUT} with --streams")
    p.add_argument("--streams", help="comma-separated stream counts: measure live-stream capacity instead")
    p.add_argument("--stream-workers", type=int, default=1)
    p.add_argument("--seconds", type=float, default=5.0, help="with --streams: how long each stream runs")
    args = p.parse_args(argv)
    clip, photos = REPO / "samples" / "clip", REPO / "samples" / "photos"
    out = args.out or (STREAMS_OUT if args.streams else OUT)
    command = "python -m benchmarks.abuse"
    if args.streams:
        command += f" --streams {args.streams} --stream-workers {args.stream_workers} --seconds {args.seconds:g}"
        report = _stream_report(clip, [int(n) for n in args.streams.split(",")], args.stream_workers, args.seconds)
    else:
        report = _attack_report(clip, photos)
    write_report(out, {"command": command + (f" --out {out}" if args.out else ""), **report})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
