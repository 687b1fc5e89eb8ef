"""Load on the HTTP service: N concurrent clients each tracking a 10-second synthetic
clip (rig, poses, 2D keypoints) with POST /track, against a server started here on
127.0.0.1 (its own uvicorn). Reports p50/p95 latency of the answered requests, the
share turned away with 503 (a full queue) and every other error.

    python -m benchmarks.load [--clients 8] [--requests 4] [--queue-size 8] [--out benchmarks/results/load.json]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import httpx

from api.settings import Settings
from benchmarks import write_report

OUT = "benchmarks/results/load.json"


def main(argv: list[str] | None = None) -> int:
    from api.background import serving
    from cli.main import main as rewind_main

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clients", type=int, default=8)
    p.add_argument("--requests", type=int, default=4, help="requests per client")
    p.add_argument("--queue-size", type=int, default=8)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--model", default="student")
    p.add_argument("--out", default=OUT)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / "clip"
        assert rewind_main(["synth", "clip", "--out", str(clip), "--seconds", "10", "--identity-seed", "200003",
                            "--no-render"]) == 0
        files = [(n, (f"{n}.json", (clip / f"{n}.json").read_bytes(), "application/json"))
                 for n in ("rig", "poses", "keypoints2d")]
        settings = Settings(store=Path(tmp) / "store", queue_size=args.queue_size, workers=args.workers)
        latencies, statuses, lock = [], Counter(), threading.Lock()

        def client(url: str) -> None:
            with httpx.Client(timeout=300) as http:
                for _ in range(args.requests):
                    start = time.perf_counter()
                    try:
                        status = http.post(f"{url}/track", files=files, data={"model": args.model}).status_code
                    except httpx.HTTPError as e:
                        status = type(e).__name__
                    with lock:
                        statuses[status] += 1
                        if status == 200:
                            latencies.append(1000 * (time.perf_counter() - start))

        with serving(settings) as url:
            threads = [threading.Thread(target=client, args=(url,)) for _ in range(args.clients)]
            start = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - start
    latencies.sort()
    total = sum(statuses.values())
    report = {
        "command": f"python -m benchmarks.load --clients {args.clients} --requests {args.requests} "
                   f"--queue-size {args.queue_size} --workers {args.workers} --model {args.model}"
                   + (f" --out {args.out}" if args.out != OUT else ""),
        "clip_frames": 300, "requests": total, "statuses": {str(k): v for k, v in statuses.items()},
        "answered": statuses[200], "busy_503": statuses[503],
        "errors": total - statuses[200] - statuses[503],
        "latency_ms_p50": round(statistics.median(latencies), 1) if latencies else None,
        "latency_ms_p95": round(latencies[int(0.95 * (len(latencies) - 1))], 1) if latencies else None,
        "wall_s": round(wall, 2), "throughput_clips_per_s": round(statuses[200] / wall, 2),
    }
    print(report)
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
