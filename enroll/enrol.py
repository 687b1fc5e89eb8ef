"""Enrolment end to end: a folder of photos and a height -> an identity prior with its
summary (what `enroll` and `POST /identities` run)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from body.identity import IdentityPrior, canonicalize
from enroll.exemplars import NUM_EXEMPLARS, most_diverse
from enroll.fit import FitConfig, FitResult, fit_photos
from enroll.photos import Photo, load_photo, photo_files

log = logging.getLogger(__name__)
HEIGHT_RANGE_M = (0.5, 2.5)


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


def enrol(photos: str | Path | list[Path], height_m: float, body=None, config: FitConfig = FitConfig(),
          progress: bool = True, keypoints: str = "auto") -> Enrolment:
    """Fit the person of `photos` (a folder or a list of image files) of the given height;
    nothing is written anywhere. `keypoints`: where each photo's keypoints come from
    (see `enroll.photos.load_photo`)."""
    from body.models import load_body_model

    check_height(height_m)
    paths = photo_files(photos) if isinstance(photos, (str, Path)) else list(photos)
    if not paths:
        raise EnrolmentError("no photos given")
    loaded = [load_photo(p, keypoints) for p in paths]
    body = body or load_body_model("anny")
    start = time.perf_counter()
    try:
        fit = fit_photos(body, loaded, height_m, config=config, progress=progress)
    except ValueError as e:  # e.g. a height the body model cannot reach
        raise EnrolmentError(str(e)) from None
    seconds = time.perf_counter() - start
    canonical = canonicalize(fit.keypoints.double()).numpy()
    chosen = most_diverse(canonical, NUM_EXEMPLARS)
    warnings = []
    if len(loaded) < NUM_EXEMPLARS:
        warnings.append(f"only {len(loaded)} photos: the profile keeps {len(loaded)} exemplar poses "
                        f"instead of {NUM_EXEMPLARS}")
    for message in warnings:
        log.warning(message)
    with torch.no_grad():
        bones = body.bone_lengths(fit.shape)[0].double().numpy()
    summary = {
        "photos_used": len(loaded),
        "num_exemplars": len(chosen),
        "exemplar_photos": [loaded[i].path.name for i in chosen],
        "mean_residual_px": round(float(fit.residual_px.mean()), 3),
        "residual_px": [round(float(r), 3) for r in fit.residual_px],
        "fitted_height_m": round(fit.height_m, 4),
        "height_m": height_m,
        "focal_length_from": sorted({p.focal_source for p in loaded}),
        "photos_with_depth": sum(p.depth is not None for p in loaded),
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
