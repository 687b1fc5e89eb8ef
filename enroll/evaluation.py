"""How close an enrolment comes to a synthetic identity's truth (tests and benchmarks)."""

from __future__ import annotations

import numpy as np
import torch

from body.geometry import procrustes_align
from body.identity import IdentityPrior, canonicalize
from enroll.enrol import Enrolment

MM = 1000.0


def score(enrolment: Enrolment, truth: IdentityPrior) -> dict[str, float]:
    """Photo k of a `rewind synth photos` set shows true exemplar k: PA-MPJPE (mm) of
    every fitted pose against it, over all 56 keypoints and over the 16 body ones, the
    fitted height's error and the mean bone-length error (mm)."""
    fitted = canonicalize(enrolment.fit.keypoints.double())
    true = torch.as_tensor(truth.exemplars)
    errors = (procrustes_align(fitted, true) - true).norm(dim=-1)
    body = (procrustes_align(fitted[:, :16], true[:, :16]) - true[:, :16]).norm(dim=-1)
    return {
        "exemplar_pa_mpjpe_mm": float(errors.mean() * MM),
        "exemplar_pa_mpjpe_body_mm": float(body.mean() * MM),
        "height_error_mm": abs(enrolment.fit.height_m - truth.height_m) * MM,
        "bone_length_error_mm": float(np.abs(enrolment.identity.bone_lengths - truth.bone_lengths).mean() * MM),
        "mean_residual_px": float(enrolment.fit.residual_px.mean()),
    }
