"""The photo network: keypoint PCK on synthetic validation photos and on the real COCO
photos of the shared data, and the quality of its depth and person mask.

Two protocols for keypoints, both scored as PCK at a share of the person box's longer
side (0.05, 0.1, 0.2):
- "given box": one pass on the crop of the true person box (grown by 1.25), the usual
  top-down protocol, which isolates the keypoints from finding the person;
- "found": the whole front-end as enrolment runs it, finding the person itself (the
  largest annotated person of each COCO photo is the one it should find).

COCO correspondences are the exact ones of the COCO-WholeBody layout (shoulders,
elbows, wrists, hips, knees, ankles and the 40 finger keypoints); the approximate head,
neck and toes are left out. The network was trained on synthetic renders only.

    python -m benchmarks.photo_frontend
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from body import skeleton
from vision import crops
from vision.evaluation import PCK_BOX

ROOT = Path(__file__).resolve().parents[1]
BODY = list(skeleton.BODY)
HANDS = list(skeleton.LEFT_FINGERS + skeleton.RIGHT_FINGERS)


def pck(pred: np.ndarray, true: np.ndarray, valid: np.ndarray, box: np.ndarray) -> dict[str, float]:
    """pred, true (N, 56, 2), valid (N, 56), box (N,) longer sides -> PCK per part."""
    error = np.linalg.norm(pred - true, axis=-1) / box[:, None]
    out = {}
    for name, part in (("body", BODY), ("hands", HANDS), ("all", slice(None))):
        e, v = error[:, part], valid[:, part]
        out[f"{name}_keypoints"] = int(v.sum())
        for t in PCK_BOX:
            out[f"{name}_pck@{t:g}"] = round(float((e <= t)[v].mean()), 4) if v.any() else None
    return out


def given_box(frontend, image: np.ndarray, xy: np.ndarray, valid: np.ndarray) -> np.ndarray:
    size = frontend.detector.config.input_size
    centre, box = crops.person_box(xy, valid, size[0] / size[1], 1.25)
    return frontend.detector.detect_crop(image, crops.crop_transform(centre, box, size))["keypoints"]


def _given_box_dense(frontend, image, xy, valid, depth, mask) -> tuple[float, float, float]:
    """Mask IoU and depth RMS (m, after the best scale and shift, on the true mask) on
    the output grid of the true-box crop, and the true depth's spread there."""
    size = frontend.detector.config.input_size
    centre, box = crops.person_box(xy, valid, size[0] / size[1], 1.25)
    result = frontend.detector.detect_crop(image, crops.crop_transform(centre, box, size))
    out = frontend.detector.config.output_size
    true_mask = crops.warp(mask.astype(np.uint8), result["A_out"], out, nearest=True) > 0
    true_depth = crops.warp(depth.astype(np.float32), result["A_out"], out, nearest=True)[true_mask]
    pred = result["mask"] >= 0.5
    X = np.stack([result["depth"][true_mask], np.ones(true_mask.sum())], axis=1)
    fit, *_ = np.linalg.lstsq(X, true_depth, rcond=None)
    return ((pred & true_mask).sum() / max(1, (pred | true_mask).sum()),
            float(np.sqrt(np.mean((X @ fit - true_depth) ** 2))), float(np.std(true_depth)))


def synthetic(frontend, frames: Path) -> dict:
    from synth.frames import load_frames

    _, shards = load_frames(frames)
    fields = {key: np.concatenate([s[key] for s in shards]) for key in shards[0]}
    results = {"given box": [], "found": []}
    depth_rms, ious, given = [], [], []
    for n in range(len(fields["images"])):
        image, xy, valid = fields["images"][n], fields["uv"][n].astype(np.float64), fields["in_view"][n]
        results["given box"].append(given_box(frontend, image, xy, valid)[:, :2])
        kp, depth = _estimate(frontend, image)
        results["found"].append(kp[:, :2])
        mask = fields["mask"][n]
        found = np.zeros_like(mask) if depth is None else np.isfinite(depth)
        ious.append((mask & found).sum() / max(1, (mask | found).sum()))
        both = mask & found
        if both.sum() > 10:  # depth up to scale and shift, as enrolment uses it
            X = np.stack([depth[both], np.ones(both.sum())], axis=1)  # depth is not None here
            truth = fields["depth"][n][both].astype(np.float64)
            fit, *_ = np.linalg.lstsq(X, truth, rcond=None)
            depth_rms.append(np.sqrt(np.mean((X @ fit - truth) ** 2)))
        given.append(_given_box_dense(frontend, image, xy, valid, fields["depth"][n], mask))
    true, valid = fields["uv"].astype(np.float64), fields["in_view"]
    box = np.array([np.ptp(t[v], axis=0).max() for t, v in zip(true, valid)])
    return {"photos": len(true),
            **{name: pck(np.stack(p), true, valid, box) for name, p in results.items()},
            "mask_iou_mean": round(float(np.mean(ious)), 4),
            "photos_with_depth": len(depth_rms),
            "depth_rms_cm_after_scale_shift": round(100 * float(np.mean(depth_rms)), 2) if depth_rms else None,
            "given box dense": {"mask_iou_mean": round(float(np.mean([g[0] for g in given])), 4),
                                "depth_rms_cm_after_scale_shift": round(100 * float(np.mean([g[1] for g in given])), 2),
                                "true_depth_spread_cm": round(100 * float(np.mean([g[2] for g in given])), 2)}}


def coco(frontend, folder: Path) -> dict | None:
    from body.layouts import LAYOUTS

    annotations = folder / "test_coco_wholebody.json"
    if not annotations.is_file():
        return None
    layout = LAYOUTS["coco_wholebody133"]
    exact = np.zeros(skeleton.NUM_KEYPOINTS, dtype=bool)
    for target, (_, weight) in layout.sources.items():
        exact[skeleton.INDEX[target]] = weight == 1.0
    data = json.loads(annotations.read_text())
    rows = {"given box": ([], [], [], []), "found": ([], [], [], [])}
    for image_info in data["images"]:
        image = cv2.imread(str(folder / image_info["file_name"]), cv2.IMREAD_COLOR)
        people = [a for a in data["annotations"] if a["image_id"] == image_info["id"] and a["num_keypoints"] > 0]
        found, _ = _estimate(frontend, image)
        largest = max(people, key=lambda a: a["area"])
        for person in people:
            points = np.concatenate([np.asarray(person[k], dtype=np.float64).reshape(-1, 3) for k in
                                     ("keypoints", "foot_kpts", "face_kpts", "lefthand_kpts", "righthand_kpts")])
            truth = layout.to_rewind(points)
            valid = (truth[:, 2] > 0) & exact
            box = max(person["bbox"][2], person["bbox"][3])
            predictions = [("given box", given_box(frontend, image, truth[:, :2], truth[:, 2] > 0))]
            if person is largest:
                predictions.append(("found", found))
            for name, pred in predictions:
                for store, value in zip(rows[name], (pred[:, :2], truth[:, :2], valid, box)):
                    store.append(value)
    return {name: {"people": len(r[0]), **pck(*(np.array(x) for x in r))} for name, r in rows.items()}


def _estimate(frontend, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The front-end's keypoints and depth; a photo where it finds nobody scores as all
    keypoints missed (placed at infinity) with no depth."""
    from enroll.photo_frontend import NoPersonError

    try:
        return frontend.estimate(image)
    except NoPersonError:
        return np.full((skeleton.NUM_KEYPOINTS, 3), np.inf), np.full(image.shape[:2], np.nan, np.float32)


def main(argv: list[str] | None = None) -> int:
    import torch

    from enroll.photo_frontend import SHIPPED, PhotoFrontEnd
    from body.provenance import code_version
    from synth.dataset import data_root

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default=str(SHIPPED.relative_to(ROOT)))
    p.add_argument("--frames", default="data/frames/photo-val", help="synthetic photo frame set (validation)")
    p.add_argument("--out", default="benchmarks/results/photo_frontend")
    args = p.parse_args(argv)
    torch.set_num_threads(2)
    frontend = PhotoFrontEnd.load(args.model)
    report = {"command": f"python -m benchmarks.photo_frontend --model {args.model} --frames {args.frames}",
              "code_version": code_version(), "synthetic": synthetic(frontend, Path(args.frames)),
              "coco": coco(frontend, data_root() / "photos" / "coco")}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(f"{args.out}.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = ["# Photo network: keypoint PCK (share of the person box), depth and mask", "",
             f"`{report['command']}`", "",
             "| Photos | Protocol | People | PCK@0.05 body | PCK@0.1 body | PCK@0.2 body | PCK@0.1 hands | PCK@0.2 hands |",
             "|---|---|---|---|---|---|---|---|"]
    for source in ("synthetic", "coco"):
        if report[source] is None:
            continue
        for protocol in ("given box", "found"):
            r = report[source][protocol]
            people = report[source].get("photos") if source == "synthetic" else r["people"]
            lines.append(f"| {source} | {protocol} | {people} | {r['body_pck@0.05']} | {r['body_pck@0.1']} | "
                         f"{r['body_pck@0.2']} | {r['hands_pck@0.1']} | {r['hands_pck@0.2']} |")
    s = report["synthetic"]
    g = s["given box dense"]
    lines += ["", f"Synthetic photos, whole front-end: person-mask IoU {s['mask_iou_mean']}; "
              f"{s['photos_with_depth']} of {s['photos']} photos got a depth map.",
              f"On the true-box crops: mask IoU {g['mask_iou_mean']}, relative depth RMS "
              f"{g['depth_rms_cm_after_scale_shift']} cm after the best scale and shift, against a true depth "
              f"spread of {g['true_depth_spread_cm']} cm (predicting a constant)."]
    Path(f"{args.out}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
