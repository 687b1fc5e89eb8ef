"""Streaming latency of student cascades by width, beside the earlier shipped student (the
synthetic-motion cascade of `tracker/checkpoints/`, width 32), in one run; `--hand-blocks`
also measures hand models deeper than the paper's one Graph Transformer block (finger
articulation is where the student trails its teacher, which has two), and `--cascades` the
real-motion cascades that `rewind track --model student|onestep` runs, from their shipped
files, and `--exemplar-attention` each width's body model with exemplar attention besides
(`DenoiserConfig.exemplar_attention`). Every body model tracks a person with 10 exemplars.

The student's size is bounded by speed: its streaming median (body and hand models, one
network step each, one torch thread, as `rewind track` streams) must stay within
`MAX_MS` per frame and `MAX_RATIO` times the shipped student's, measured in the same run
(this machine's speed varies by 2x between runs). Untrained weights: latency does not
depend on their values. Each width is measured twice, interleaved with the shipped
student, and the medians of both rounds are reported.

    python -m benchmarks.student_speed [--dims 32,64,128,256] [--hand-blocks 1,2] [--exemplar-attention]
        [--cascades student,onestep] [--frames 300] [--out FILE]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
import torch

from benchmarks import write_report
from body.identity import IdentityPrior, canonicalize
from cli.benchmark_cmd import streaming_latencies_ms, synthetic_stream
from synth.rig import default_rig
from tracker.checkpoint import load_checkpoint
from tracker.config import DenoiserConfig
from tracker.inference import Tracker
from tracker.networks import Denoiser
from tracker.pipeline import ONE_STEP_MODELS, SHIPPED, STUDENT_MODELS, SYNTHETIC

MAX_MS = 8.0
MAX_RATIO = 2.5
CASCADES = {"student": STUDENT_MODELS, "onestep": ONE_STEP_MODELS}  # `rewind track --model`'s files


def person(exemplars: int = 10) -> IdentityPrior:
    """Someone with `exemplars` exemplar poses (random: latency does not depend on them)."""
    rng = np.random.default_rng(0)
    return IdentityPrior(1.75, "anny", tuple("abcdef"), tuple(rng.random(6)), np.full(52, 0.1),
                         canonicalize(rng.normal(scale=0.3, size=(exemplars, 56, 3))))


def streaming_median_ms(body: Denoiser, hand: Denoiser, detections: torch.Tensor, poses: torch.Tensor) -> float:
    tracker = Tracker(body, hand, default_rig(), 1, 1)
    prior = person() if body.config.prior == "exemplar" else None
    return statistics.median(streaming_latencies_ms(tracker, detections, poses, prior))


def student(dim: int, hand_blocks: int = 1, exemplar_attention: bool = False) -> tuple[Denoiser, Denoiser]:
    """An untrained student cascade of width `dim`, its hand model with `hand_blocks` Graph
    Transformer blocks (the paper's student layout otherwise)."""
    size = dict(dim=dim, graph_heads=2, temporal_layers=1, temporal_heads=2, window=8)
    return (Denoiser(DenoiserConfig(part="body", prior="exemplar", graph_blocks=1,
                                    exemplar_attention=exemplar_attention, **size)).eval(),
            Denoiser(DenoiserConfig(part="hand", graph_blocks=hand_blocks, **size)).eval())


def shipped_cascade(name: str) -> tuple[Denoiser, Denoiser] | None:
    """The real-motion cascade `rewind track --model name` runs; None where a file is missing."""
    paths = [SHIPPED / f"{model}.pt" for model in CASCADES[name]]
    return tuple(load_checkpoint(path)[0] for path in paths) if all(path.exists() for path in paths) else None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dims", default="32,64,128,256", help="student widths to measure")
    p.add_argument("--hand-blocks", default="1", help="Graph Transformer blocks of the hand models to measure")
    p.add_argument("--exemplar-attention", action="store_true",
                   help="also measure each width with exemplar attention in its body model")
    p.add_argument("--cascades", default="", help=f"shipped real-motion cascades to measure too, of {tuple(CASCADES)}")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--out", default="benchmarks/results/student_speed.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    detections, poses = synthetic_stream(args.frames)
    shipped = (load_checkpoint(SYNTHETIC / "body-student.pt")[0], load_checkpoint(SYNTHETIC / "hand-student.pt")[0])
    layouts = [(int(d), int(b), attention) for d in args.dims.split(",") if d for b in args.hand_blocks.split(",")
               for attention in ((False, True) if args.exemplar_attention else (False,))]
    unknown = [c for c in args.cascades.split(",") if c and c not in CASCADES]
    if unknown:
        p.error(f"--cascades {','.join(unknown)}: not one of {tuple(CASCADES)}")
    cascades = {c: shipped_cascade(c) for c in args.cascades.split(",") if c}
    cascades = {c: models for c, models in cascades.items() if models is not None}
    rounds = []
    for _ in range(2):
        base = streaming_median_ms(*shipped, detections, poses)
        rounds.append({"shipped": base, **{layout: streaming_median_ms(*student(*layout), detections, poses)
                                           for layout in layouts},
                       **{c: streaming_median_ms(*models, detections, poses) for c, models in cascades.items()}})
    base = statistics.median(r["shipped"] for r in rounds)
    rows = []
    for layout in layouts:
        d, b, attention = layout
        ms = statistics.median(r[layout] for r in rounds)
        ratio = statistics.median(r[layout] / r["shipped"] for r in rounds)
        rows.append({"dim": d, "hand_graph_blocks": b, "exemplar_attention": attention,
                     "parameters": sum(p.numel() for m in student(*layout) for p in m.parameters()),
                     "streaming_ms_median": round(ms, 2), "over_shipped": round(ratio, 2),
                     "within_limits": ms <= MAX_MS and ratio <= MAX_RATIO})
        print(f"dim {d}, hand blocks {b}{', exemplar attention' if attention else ''}: {ms:.2f} ms per frame, "
              f"{ratio:.2f}x the shipped student")
    for c, models in cascades.items():
        ms = statistics.median(r[c] for r in rounds)
        ratio = statistics.median(r[c] / r["shipped"] for r in rounds)
        rows.append({"cascade": c, "models": list(CASCADES[c]), "parameters": sum(p.numel() for m in models
                                                                                  for p in m.parameters()),
                     "streaming_ms_median": round(ms, 2), "over_shipped": round(ratio, 2),
                     "within_limits": ms <= MAX_MS and ratio <= MAX_RATIO})
        print(f"shipped real-motion {c} cascade: {ms:.2f} ms per frame, {ratio:.2f}x the shipped student")
    shipped_dim = shipped[0].config.dim
    print(f"shipped student (dim {shipped_dim}): {base:.2f} ms per frame")
    write_report(args.out, {"benchmark": "student_speed", "command": "python -m benchmarks.student_speed "
                            f"--dims {args.dims} --hand-blocks {args.hand_blocks} "
                            + ("--exemplar-attention " if args.exemplar_attention else "")
                            + (f"--cascades {args.cascades} " if args.cascades else "") + f"--frames {args.frames}",
                            "limits": {"ms": MAX_MS, "ratio": MAX_RATIO},
                            "shipped": {"dim": shipped_dim, "streaming_ms_median": round(base, 2)}, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
