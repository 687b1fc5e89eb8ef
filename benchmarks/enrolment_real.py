"""Enrolment on real photos with 3D truth, and the photo front-ends' keypoints on real
COCO photos.

**3D (MPI-INF-3DHP).** The 4 photos of `photos/mpi_inf_3dhp` in the shared data, each
enrolled alone (`--min-photos 1`) at 1.72 m with the camera's true focal length written
into a copy of the photo's EXIF, in two ways: (a) with a keypoint sidecar of the true 2D
joints (the 12 limb joints at score 1, the neck and head at 0.5, in the toolkit's
layout), and (b) from the photo alone (the default front-end). Scored by PA-MPJPE (mm)
of the fitted pose on the 12 limb joints (shoulders, elbows, wrists, hips, knees,
ankles), each taken as the toolkit's keypoint of the same name: no joint map is fitted.
A photo in which no person is found scores as the rest pose. Baselines in the same
table, none of which fits anything to the photo's keypoints:
- the rest pose of the 1.72 m body;
- the prior's mode pose: the fit with no data terms, the pose the regulariser alone
  pulls towards;
- the front-end's own 3D landmarks (MediaPipe's world landmarks) without a fit;
- the lifter's 3D cue (`enroll.lifter`) alone, from the true 2D joints and from the
  front-end's keypoints, without a fit.

**What the 3D cue is worth (`cue_study`).** The sidecar fit again, with the cue on the 12
limb joints and the neck moved from the fit's cue (MediaPipe's landmarks; the lifter's with
`--cue lifter`; their centre and size matched to the truth's, as L_3D does) a share
`1 - blend` of the way to the true 3D joints: blend 0 fits to the truth, blend 1 to the cue.
It shows how the fit's error follows the cue's, so what cue the targets need.

**Whether choosing each limb's depth would do (`flip_oracle`).** A photo leaves the depth
of each limb segment open, and the cue may have it backwards. Of the cue's 2^8 depth flips
(upper and lower arm and leg, each side), the one closest to the truth (an oracle), and
the sidecar fit with it: the most that choosing the limbs' depths (kinematic jumps) could
give; and whether the fit's terms other than L_3D are lower with it, that is, whether the
fit could have told.

**2D (COCO).** Body PCK@0.1 (12 limb joints, threshold a share of the person box's
longer side) of each front-end on the largest annotated person of each photo of
`photos/coco`, with the front-end run inside that person's box grown by 20% per side.

    python -m benchmarks.enrolment_real [--data ../shared/data] [--set NAME=VALUE ...]

`--set` changes one FitConfig value (as `--set w_3d=0.3`) to try it on these photos, and
`--cue` the fits' 3D cue; the report of a trial is only printed unless `--out` is given.
"""

from __future__ import annotations

import argparse
import itertools
import json
import pickle
import statistics
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import torch

from benchmarks import SET_HELP, fit_overrides, write_report
from body import skeleton
from body.geometry import procrustes_align
from body.models import load_body_model
from enroll import frontends
from enroll.enrol import enrol
from enroll.fit import FitConfig, fit_photos
from enroll.lifter import lift
from enroll.photos import CUES, DEFAULT_CUE, load_photo

ROOT = Path(__file__).resolve().parents[1]
HEIGHT_M = 1.72
MM = 1000.0
# the 12 limb joints: their index in MPI-INF-3DHP's 17, and the toolkit's keypoint
LIMBS = {2: "right_shoulder", 3: "right_elbow", 4: "right_wrist", 5: "left_shoulder", 6: "left_elbow",
         7: "left_wrist", 8: "right_hip", 9: "right_knee", 10: "right_ankle", 11: "left_hip", 12: "left_knee",
         13: "left_ankle"}
OURS = [skeleton.INDEX[name] for name in LIMBS.values()]
COCO_LIMBS = {name: k for k, name in enumerate(("nose", "left_eye", "right_eye", "left_ear", "right_ear"))} | {
    f"{s}_{p}": 5 + 2 * j + (s == "right") for j, p in enumerate(("shoulder", "elbow", "wrist", "hip", "knee",
                                                                  "ankle")) for s in ("left", "right")}
COCO_MARGIN = 0.2
CUE_BLENDS = (0.0, 0.25, 0.5, 0.75, 1.0)
TARGETS = {"sidecar_pa_mpjpe_mm": 65.0, "photo_pa_mpjpe_mm": 85.0, "coco_pck@0.1": 0.7}


def pa_mpjpe(pred: np.ndarray, true: np.ndarray) -> float:
    """(12, 3) each -> mm after the best similarity transform."""
    p, t = torch.as_tensor(pred, dtype=torch.float64), torch.as_tensor(true, dtype=torch.float64)
    return float((procrustes_align(p[None], t[None])[0] - t).norm(dim=-1).mean() * MM)


def mpi_photos(folder: Path) -> list[dict]:
    """The photos with their true 2D and 3D joints and focal length."""
    cameras = {}
    for name in ("cameras_train.pkl", "cameras_test.pkl"):
        with open(folder / name, "rb") as f:
            cameras.update(pickle.load(f, encoding="latin1"))
    photos = []
    for name in ("test_3dhp_train.npz", "test_3dhp_test.npz"):
        data = np.load(folder / name)
        for image, part, joints in zip(data["imgname"], data["part"], data["S"]):
            camera = cameras[str(image).rsplit("_", 1)[0]]
            photos.append({"image": str(image), "part": part, "joints": joints[:, :3],
                           "focal_px": float(np.mean(camera["f"]))})
    return photos


def _with_focal(source: Path, target: Path, focal_px: float) -> None:
    """A copy of the photo whose EXIF gives its focal length (in pixels: FocalLength in mm
    with FocalPlaneXResolution in pixels per mm), its pixels untouched."""
    from PIL import Image

    with Image.open(source) as image:
        exif = image.getexif()
        exif[0x920A] = 1.0  # FocalLength, mm
        exif[0xA20E] = float(focal_px)  # FocalPlaneXResolution, pixels per unit
        exif[0xA210] = 4  # ... unit: mm
        image.save(target, exif=exif, quality="keep")


def _true_sidecar(part: np.ndarray) -> dict:
    keypoints = np.zeros((skeleton.NUM_KEYPOINTS, 3))
    for k, name in LIMBS.items():
        keypoints[skeleton.INDEX[name]] = [*part[k, :2], 1.0]
    keypoints[skeleton.INDEX["neck"]] = [*part[1, :2], 0.5]
    keypoints[skeleton.INDEX["head"]] = [*part[16, :2], 0.5]
    return {"layout": "rewind", "keypoints": keypoints.round(2).tolist()}


def blended_cue(landmarks: np.ndarray, truth: np.ndarray, blend: float) -> np.ndarray:
    """(56, 3) cue with the 12 limb joints and the neck `blend` of the way from the truth
    (17, 3) to the cue's landmarks (56, 3), the latter's centre and size matched to the
    truth's; NaN elsewhere."""
    ours, theirs = OURS + [skeleton.INDEX["neck"]], list(LIMBS) + [1]
    m, t = landmarks[ours], truth[theirs]
    cue = np.full_like(landmarks, np.nan)
    if not np.isfinite(m).all():
        return cue
    m, centre = m - m.mean(0), t.mean(0)
    scale = (m * (t - centre)).sum() / (m * m).sum()
    cue[ours] = t + blend * (scale * m + centre - t)
    return cue


def cue_study(body, photo, truth: np.ndarray, config: FitConfig) -> dict:
    """blend -> (PA-MPJPE of the cue, of the fit) for one sidecar photo."""
    out = {}
    for blend in CUE_BLENDS:
        cue = blended_cue(photo.landmarks3d, truth, blend)
        fit = fit_photos(body, [replace(photo, landmarks3d=cue)], HEIGHT_M, config=config, progress=False)
        out[str(blend)] = {"cue": pa_mpjpe(cue[OURS], truth[list(LIMBS)]),
                           "fit": pa_mpjpe(fit.keypoints[0].numpy()[OURS], truth[list(LIMBS)])}
    return out


# the limb segments whose depth a single photo leaves open: (proximal keypoint, the
# keypoints it carries), each reflected in depth about the proximal one by `flip_oracle`
SEGMENTS = [(f"{s}_{a}", [f"{s}_{k}" for k in rest]) for s in ("left", "right")
            for a, *rest in (("shoulder", "elbow", "wrist"), ("elbow", "wrist"),
                             ("hip", "knee", "ankle", "toe"), ("knee", "ankle", "toe"))]


def flipped_cue(landmarks: np.ndarray, flips: tuple[int, ...]) -> np.ndarray:
    """(56, 3) cue, camera axes, with the segments `flips` (1 each to flip, in SEGMENTS'
    order) reflected in depth about their proximal keypoint: the same image, each limb
    reaching towards the camera where it reached away."""
    cue = landmarks.copy()
    for (proximal, carried), flip in zip(SEGMENTS, flips):
        if flip:
            i = [skeleton.INDEX[k] for k in carried]
            cue[i, 2] -= 2 * (cue[i[0], 2] - cue[skeleton.INDEX[proximal], 2])
    return cue


def _energy_without_cue(losses: dict[str, float]) -> float:
    return sum(v for k, v in losses.items() if k != "3d")


def flip_oracle(body, photo, truth: np.ndarray, config: FitConfig, fit_losses: dict[str, float]) -> dict:
    """The bound on choosing each limb's depth in the cue: of the 2^8 depth flips of the
    cue's segments, the one closest to the true 3D joints (an oracle: it reads the truth),
    its error, and the sidecar fit with it. `lower_energy` says whether the fit's own terms
    other than L_3D (the image, the regulariser, the posture prior, the height) are lower
    for it than for the fit with the cue as it is (`fit_losses`): whether the fit could
    tell the better depths itself."""
    truth = truth[list(LIMBS)]
    error, flips = min((pa_mpjpe(flipped_cue(photo.landmarks3d, f)[OURS], truth), f)
                       for f in itertools.product((0, 1), repeat=len(SEGMENTS)))
    fit = fit_photos(body, [replace(photo, landmarks3d=flipped_cue(photo.landmarks3d, flips))], HEIGHT_M,
                     config=config, progress=False)
    return {"flipped": [SEGMENTS[k][0] for k, f in enumerate(flips) if f], "cue": error,
            "fit": pa_mpjpe(fit.keypoints[0].numpy()[OURS], truth),
            "lower_energy": _energy_without_cue(fit.losses) < _energy_without_cue(fit_losses)}


def _cue_error(landmarks: np.ndarray | None, truth: np.ndarray) -> float | None:
    """PA-MPJPE of a 3D cue alone on the 12 limb joints; None where there is none."""
    return None if landmarks is None else pa_mpjpe(landmarks[OURS], truth)


def mpi(body, folder: Path, config: FitConfig, cue: str) -> dict:
    rest = body.rest_keypoints(body.shape_for_height(HEIGHT_M, body.default_shape()))[0].numpy()
    rows = []
    for item in mpi_photos(folder):
        truth = item["joints"][list(LIMBS)]
        row = {"image": item["image"], "rest_pose": pa_mpjpe(rest[OURS], truth)}
        with tempfile.TemporaryDirectory() as tmp:
            for mode in ("sidecar", "photo"):
                photos = Path(tmp) / mode
                photos.mkdir()
                path = photos / item["image"]
                _with_focal(folder / item["image"], path, item["focal_px"])
                if mode == "sidecar":
                    (photos / (path.stem + ".keypoints.json")).write_text(json.dumps(_true_sidecar(item["part"])))
                try:
                    result = enrol(photos, HEIGHT_M, body, config, progress=False, min_photos=1, cue=cue)
                except ValueError as e:  # no person found: scored as the rest pose
                    row[mode] = row["rest_pose"]
                    row[f"{mode}_failure"] = str(e)
                    continue
                row[mode] = pa_mpjpe(result.fit.keypoints[0].numpy()[OURS], truth)
                row[f"{mode}_residual_px"] = round(float(result.fit.residual_px[0]), 2)
                photo = result.photos[0]
                if mode == "sidecar" and photo.landmarks3d is not None:
                    row["cue_study"] = cue_study(body, photo, item["joints"], config)
                    row["flip_oracle"] = flip_oracle(body, photo, item["joints"], config, result.fit.losses)
                # the lifter on the keypoints the fit had (those of the sidecar or the front-end)
                lifted = _cue_error(lift(photo.keypoints, photo.focal_px, photo.width, photo.height), truth)
                if lifted is not None:
                    row[f"lifter_3d_{mode}"] = lifted
                if mode == "photo":
                    row["front_end"] = photo.keypoint_source
                    own = _cue_error(photo.landmarks3d if cue == "mediapipe" else
                                     load_photo(path, "auto", "mediapipe").landmarks3d, truth)
                    row["front_end_3d"] = row["rest_pose"] if own is None else own
                    prior_only = replace(config, w_2d=0.0, w_3d=0.0, w_depth=0.0)
                    mode_fit = enrol(photos, HEIGHT_M, body, prior_only, progress=False, min_photos=1)
                    row["prior_mode_pose"] = pa_mpjpe(mode_fit.fit.keypoints[0].numpy()[OURS], truth)
        rows.append(_rounded(row))
        print(rows[-1], flush=True)
    columns = [c for c in ("sidecar", "photo", "front_end_3d", "lifter_3d_sidecar", "lifter_3d_photo", "rest_pose",
                           "prior_mode_pose") if all(c in r for r in rows)]
    studied = [r["cue_study"] for r in rows if "cue_study" in r]
    study = {blend: {k: round(statistics.mean(s[blend][k] for s in studied), 1) for k in ("cue", "fit")}
             for blend in studied[0]} if studied else {}
    oracles = [r["flip_oracle"] for r in rows if "flip_oracle" in r]
    oracle = {"cue": round(statistics.mean(o["cue"] for o in oracles), 1),
              "fit": round(statistics.mean(o["fit"] for o in oracles), 1),
              "lower_energy": sum(o["lower_energy"] for o in oracles), "photos": len(oracles)} if oracles else {}
    return {"photos": rows, "mean": {c: round(statistics.mean(r[c] for r in rows), 1) for c in columns},
            "cue_study_mean": study, "cue_study_photos": len(studied), "flip_oracle_mean": oracle}


def _rounded(value):
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return round(value, 1) if isinstance(value, float) else value


def coco(folder: Path) -> dict:
    data = json.loads((folder / "test_coco.json").read_text())
    ours = [skeleton.INDEX[f"{s}_{p}"] for p in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
            for s in ("left", "right")]
    theirs = [COCO_LIMBS[skeleton.KEYPOINT_NAMES[k]] for k in ours]
    out = {}
    for name in frontends.PREFERENCE:
        if not frontends.available(name):
            continue
        hits, total, people = 0, 0, []
        for info in data["images"]:
            annotated = [a for a in data["annotations"] if a["image_id"] == info["id"] and a["num_keypoints"] > 0]
            person = max(annotated, key=lambda a: a["area"])
            true = np.asarray(person["keypoints"], dtype=np.float64).reshape(-1, 3)[theirs]
            x, y, w, h = person["bbox"]
            image = cv2.imread(str(folder / info["file_name"]), cv2.IMREAD_COLOR)
            x0, y0 = int(max(0, x - COCO_MARGIN * w)), int(max(0, y - COCO_MARGIN * h))
            x1 = int(min(image.shape[1], x + w * (1 + COCO_MARGIN)))
            y1 = int(min(image.shape[0], y + h * (1 + COCO_MARGIN)))
            valid = true[:, 2] > 0
            try:
                found = frontends.estimate(name, np.ascontiguousarray(image[y0:y1, x0:x1])).keypoints[ours]
                pred = found[:, :2] + [x0, y0]
                seen = found[:, 2] > 0
            except frontends.NoPersonError:
                pred, seen = np.zeros((len(ours), 2)), np.zeros(len(ours), dtype=bool)
            error = np.linalg.norm(pred - true[:, :2], axis=1) / max(w, h)
            correct = (error <= 0.1) & seen & valid
            hits, total = hits + int(correct.sum()), total + int(valid.sum())
            people.append({"photo": info["file_name"], "pck@0.1": round(float(correct.sum() / valid.sum()), 3)})
        out[name] = {"pck@0.1": round(hits / total, 4), "keypoints": total, "photos": people}
        print(name, out[name], flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default=str(ROOT.parent / "shared" / "data"), help="the real-data folder")
    p.add_argument("--out", help="default: benchmarks/results/enrolment_real.json; for a trial (--set, --cue), none")
    p.add_argument("--iterations", type=int, default=FitConfig().iterations, help="of each fit")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--cue", choices=CUES, default=DEFAULT_CUE, help="the fits' 3D cue (as enroll's --3d-cue)")
    args = p.parse_args(argv)
    overrides = fit_overrides(args.set)
    data = Path(args.data)
    torch.manual_seed(0)
    body = load_body_model("anny")
    config = replace(FitConfig(), **({"iterations": args.iterations} | overrides))  # --set has the last word
    trial = args.set or args.cue != DEFAULT_CUE
    out = args.out or (None if trial else str(ROOT / "benchmarks" / "results" / "enrolment_real.json"))
    command = " ".join(["python -m benchmarks.enrolment_real", f"--iterations {args.iterations}",
                        f"--cue {args.cue}", *(f"--set {s}" for s in args.set)])
    report = {"command": command, "height_m": HEIGHT_M, "fit_config": config.to_dict(),
              "default_front_end": frontends.best_available(),
              "cue": args.cue, "mpi_inf_3dhp": mpi(body, data / "photos" / "mpi_inf_3dhp", config, args.cue),
              "coco": coco(data / "photos" / "coco")}
    mean = report["mpi_inf_3dhp"]["mean"]
    figures = {"sidecar_pa_mpjpe_mm": mean["sidecar"], "photo_pa_mpjpe_mm": mean["photo"],
               "coco_pck@0.1": report["coco"][report["default_front_end"]]["pck@0.1"]}
    report["targets"] = {k: {"target": TARGETS[k], "figure": v,
                             "met": v >= TARGETS[k] if k.startswith("coco") else v <= TARGETS[k]}
                         for k, v in figures.items()}
    report["targets"]["40% below the rest pose"] = {
        "figure": {m: round(1 - mean[m] / mean["rest_pose"], 3) for m in ("sidecar", "photo")},
        "met": all(mean[m] <= 0.6 * mean["rest_pose"] for m in ("sidecar", "photo"))}
    report["targets"]["photo beats the front-end's 3D"] = {"met": mean["photo"] < mean["front_end_3d"]}
    print(json.dumps(report["targets"], indent=1))
    if out:
        write_report(out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
