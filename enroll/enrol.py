"""Enrolment end to end: a folder of photos and a height -> an identity prior with its
summary (what `enroll` and `POST /identities` run). A photo that cannot be used (no
person found, unreadable) is skipped with a warning; enrolment fails only when fewer than
its minimum of usable photos remain."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from body.identity import HEIGHT_RANGE_M, NUM_EXEMPLARS, IdentityPrior, canonicalize
from enroll import MIN_PHOTOS
from enroll.body_prior import BodyPrior
from enroll.exemplars import choose_exemplars
from enroll.fit import FitConfig, FitResult, fit_photos
from enroll.photos import DEFAULT_CUE, Photo, PhotoError, load_photo, photo_files

log = logging.getLogger(__name__)


class EnrolmentError(ValueError):
    """Input enrolment cannot use; the message says what is wrong."""


@dataclass(frozen=True)
class Enrolment:
    identity: IdentityPrior
    summary: dict
    fit: FitResult
    photos: list[Photo]


def check_height(height_m: float) -> None:
    lo, hi = HEIGHT_RANGE_M
    if not (np.isfinite(height_m) and lo <= height_m <= hi):
        raise EnrolmentError(f"height {height_m} m: expected a standing height in metres between {lo} and {hi}")


def load_usable(paths: list[Path], keypoints: str, min_photos: int, cue: str = DEFAULT_CUE
                ) -> tuple[list[Photo], list[str]]:
    """The photos enrolment can use, and why each other one is skipped (a message naming
    its file); EnrolmentError when fewer than `min_photos` remain."""
    loaded, skipped = [], []
    for path in paths:
        try:
            loaded.append(load_photo(path, keypoints, cue))
        except PhotoError as e:
            # named by the photo, also where a sidecar of it is what is wrong
            message = str(e) if str(e).startswith(f"{path.name}:") else f"{path.name}: {e}"
            log.warning("%s: skipped", message)
            skipped.append(message)
    if len(loaded) < min_photos:
        why = "".join(f"; {message}" for message in skipped)
        raise EnrolmentError(f"{len(loaded)} usable photos of {len(paths)}, at least {min_photos} needed{why}")
    return loaded, skipped


def enrol(photos: str | Path | list[Path], height_m: float, body=None, config: FitConfig = FitConfig(),
          progress: bool = True, keypoints: str = "auto", min_photos: int = MIN_PHOTOS,
          cue: str = DEFAULT_CUE) -> Enrolment:
    """Fit the person of `photos` (a folder or a list of image files) of the given height;
    nothing is written anywhere. `keypoints`, `cue`: where each photo's keypoints and 3D
    cue come from (see `enroll.photos.load_photo`)."""
    from body.models import load_body_model

    check_height(height_m)
    if min_photos < 1:
        raise EnrolmentError(f"min_photos {min_photos}: expected at least 1")
    paths = photo_files(photos) if isinstance(photos, (str, Path)) else list(photos)
    if not paths:
        raise EnrolmentError("no photos given")
    loaded, skipped = load_usable(paths, keypoints, min_photos, cue)
    body = body or load_body_model("anny")
    start = time.perf_counter()
    try:
        fit = fit_photos(body, loaded, height_m, config=config, progress=progress)
    except ValueError as e:  # e.g. a height the body model cannot reach
        raise EnrolmentError(str(e)) from None
    seconds = time.perf_counter() - start
    canonical = canonicalize(fit.keypoints.double()).numpy()
    prior_distance = BodyPrior.for_body(body).pose_distance(fit.rotations)
    chosen, outliers = choose_exemplars(canonical, fit.residual_px, prior_distance, NUM_EXEMPLARS)
    warnings = [f"{message}: skipped" for message in skipped]
    warnings += [f"{loaded[i].path.name}: its fit is an outlier (2D residual {fit.residual_px[i]:.1f} px, "
                 f"{prior_distance[i]:.2f} spreads from the pose prior), not an exemplar" for i in outliers]
    if len(chosen) < NUM_EXEMPLARS:
        warnings.append(f"only {len(chosen)} usable poses: the profile keeps {len(chosen)} exemplar poses "
                        f"instead of {NUM_EXEMPLARS}")
    for message in warnings[len(skipped):]:  # the skipped ones were logged as they were
        log.warning(message)
    with torch.no_grad():
        bones = body.bone_lengths(fit.shape)[0].double().numpy()
    summary = {
        "photos_used": len(loaded),
        "skipped_photos": skipped,
        "num_exemplars": len(chosen),
        "exemplar_photos": [loaded[i].path.name for i in chosen],
        "mean_residual_px": round(float(fit.residual_px.mean()), 3),
        "residual_px": [round(float(r), 3) for r in fit.residual_px],
        "fitted_height_m": round(fit.height_m, 4),
        "height_m": height_m,
        "focal_length_from": sorted({p.focal_source for p in loaded}),
        "photos_with_depth": sum(p.depth is not None for p in loaded),
        "photos_with_3d_cue": sum(p.landmarks3d is not None for p in loaded),
        "keypoints_from": sorted({p.keypoint_source for p in loaded}),
        "seconds": round(seconds, 2),
        "warnings": warnings,
    }
    identity = IdentityPrior(
        height_m=height_m,
        body_model=body.name,
        shape_names=body.shape_names,
        shape=tuple(float(v) for v in fit.shape[0]),
        bone_lengths=bones,
        exemplars=canonical[chosen],
        meta={"source": "enrolment", "fit_config": config.to_dict(),
              **{k: summary[k] for k in ("photos_used", "mean_residual_px", "fitted_height_m")}},
    )
    return Enrolment(identity, summary, fit, loaded)
