"""Benchmark clips as the image front-end sees them: each stored clip rendered again and
its keypoints found by the ego heatmap network.

The denoisers learn from simulated detections. Those are kinder than the network's: on
rendered validation frames the network's body errors have a median of 4-12 px, a
systematic offset on the hips, and gross errors that last for many frames
(`benchmarks.frontend`). A tracker fine-tuned on the network's own detections learns
what they are worth; `build_detected_split` writes such a copy of a split.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from body.provenance import code_version, file_digest
from synth.dataset import FIELDS, BenchmarkConfig, ClipMaker, ExemplarPool, split_shards
from synth.shards import write_shard


class ClipMismatch(RuntimeError):
    """A clip rendered again does not match the stored one (the data or the code changed)."""


def render_and_detect(maker: ClipMaker, frontend, split: str, shard: Path, n: int) -> dict[str, np.ndarray]:
    """Clip `n` of `shard`, rendered again with its motion, identity and camera poses, and
    the front-end's detections in both views: detections (T, 2, 56, 3), with the
    rendered clip's uv (T, 2, 56, 2), in_view and occluded (T, 2, 56)."""
    identity_seed = int(np.load(shard / "identity_seed.npy")[n])
    clip_seed = int(np.load(shard / "clip_seed.npy")[n])
    stored = np.load(shard / "keypoints.npy", mmap_mode="r")[n]
    split_config = maker.config.splits[split]
    motion, _ = maker.motion(identity_seed, clip_seed, len(stored), tuple(split_config.sources),
                             split_config.motion_share)
    sim = maker.simulate(identity_seed, clip_seed, motion, render=True)
    if not np.allclose(sim.keypoints, stored, atol=1e-4):
        raise ClipMismatch(f"{shard.name}[{n}]: the rendered clip does not match the stored one")
    detections = frontend.detect_stream(zip(sim.images["left"], sim.images["right"]), maker.rig)
    return {"detections": detections, **{key: sim.observations[key] for key in ("uv", "in_view", "occluded")}}


def _write_detected_shard(maker: ClipMaker, frontend, split: str, shard: Path, chosen: list[int], final: Path,
                          tick=None) -> int:
    """Write `final`: clips `chosen` of `shard` with the front-end's detections, every other
    field as stored. Whole or not at all (`synth.shards.write_shard`), so a rerun
    resumes. `tick(1)` is called after each clip. Returns the number of clips written."""
    detections = []
    for n in chosen:
        detections.append(render_and_detect(maker, frontend, split, shard, n)["detections"])
        if tick is not None:
            tick(1)
    found = np.stack(detections).astype(np.float32)
    write_shard(final, ((key, found if key == "detections" else np.load(shard / f"{key}.npy")[chosen])
                        for key in FIELDS))
    return len(chosen)


_worker: dict = {}  # a worker process's clip maker and front-end, built once per process


def _start_worker(config: dict, frontend_path: str) -> None:
    import torch

    from body.processes import exit_with_parent
    from tracker.frontend import EgoFrontEnd

    exit_with_parent()
    torch.set_num_threads(1)  # one core per worker
    _worker.update(maker=ClipMaker(BenchmarkConfig.from_dict(config)), frontend=EgoFrontEnd.load(Path(frontend_path)))


def _write_in_worker(split: str, shard: Path, chosen: list[int], final: Path) -> int:
    return _write_detected_shard(_worker["maker"], _worker["frontend"], split, shard, chosen, final)


def build_detected_split(data: str | Path, out: str | Path, split: str, frontend_path: str | Path,
                         every: int = 1, workers: int = 1, progress: bool = True,
                         shards: int | None = None) -> dict:
    """Write `out/split`: every `every`-th clip of `data/split` (of its first `shards`
    shards only, when given: a smaller set in less time), with the front-end's
    detections in place of the simulated ones and every other field as stored. One
    output shard per input shard, written whole, so a rerun resumes; `workers` > 1 renders
    that many shards at once, one process and one thread each. The split's identities and
    exemplar pool are copied, and `out/dataset.json` records where the detections came
    from. Returns the split's summary."""
    from body.progress import progress_bar

    data, out = Path(data), Path(out)
    if every < 1:
        raise ValueError(f"every must be >= 1, not {every}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, not {workers}")
    if shards is not None and shards < 1:
        raise ValueError(f"shards must be >= 1, not {shards}")
    if data.resolve() == out.resolve():
        raise ValueError("the detected copy must not overwrite its source dataset")
    summary_in = json.loads((data / "dataset.json").read_text())
    config = BenchmarkConfig.from_dict(summary_in["config"])
    if split not in config.splits:
        raise ValueError(f"{data} has no split {split!r} (it has {', '.join(config.splits)})")
    folder = out / split
    folder.mkdir(parents=True, exist_ok=True)
    offset, plan = 0, []
    for shard in split_shards(data, split):
        count = len(np.load(shard / "clip_seed.npy"))
        # a global stride, so that the chosen clips spread over identities and clip seeds
        plan.append((shard, [n for n in range(count) if (offset + n) % every == 0]))
        offset += count
    plan = plan[:shards]
    clips = sum(len(chosen) for _, chosen in plan)
    todo = [(shard, chosen, folder / shard.name) for shard, chosen in plan
            if chosen and not (folder / shard.name).exists()]
    bar = progress_bar(total=clips, desc=f"render + detect {split}", unit="clip", disable=not progress)
    bar.update(clips - sum(len(chosen) for _, chosen, _ in todo))
    if todo and (workers == 1 or len(todo) == 1):
        from tracker.frontend import EgoFrontEnd

        maker, frontend = ClipMaker(config), EgoFrontEnd.load(Path(frontend_path))
        for shard, chosen, final in todo:
            _write_detected_shard(maker, frontend, split, shard, chosen, final, tick=bar.update)
    elif todo:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawned, not forked: a forked child would inherit this process's torch thread pool
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(workers, len(todo)), mp_context=context, initializer=_start_worker,
                                 initargs=(summary_in["config"], str(frontend_path))) as pool:
            for done in as_completed([pool.submit(_write_in_worker, split, *job) for job in todo]):
                bar.update(done.result())
    bar.close()
    for name in ("identities.json", ExemplarPool.FILE):
        if (data / split / name).exists():
            shutil.copyfile(data / split / name, folder / name)
    shutil.copyfile(data / "rig.json", out / "rig.json")
    summary_path = out / "dataset.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {
        key: summary_in[key] for key in summary_in if key != "splits"} | {"splits": {}}
    summary["splits"][split] = {
        "clips": clips, "frames_per_clip": config.splits[split].clip_frames, "shards": len(plan),
        "detections": {"front_end": str(frontend_path), "front_end_digest": file_digest(Path(frontend_path)),
                       "source": str(data), "every": every, "shards": shards,
                       "code_version": code_version()},
    }
    summary_path.write_text(json.dumps(summary, indent=1))
    return summary["splits"][split]
