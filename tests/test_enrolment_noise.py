"""The noise model of enrolled exemplars, fitted to enrolment."""

import math

import numpy as np
import torch

from benchmarks.enrolment_noise import fit
from body.identity import canonicalize
from tracker.augment import enrolment_like


def test_a_noise_model_fitted_to_its_own_draws_finds_their_swaps_and_reproduces_their_errors():
    truth = canonicalize(torch.randn(600, 56, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 0.3)
    enrolled = enrolment_like(truth[None], 0.02, math.radians(4), 0.1, torch.Generator().manual_seed(1))[0]
    fitted = fit(enrolled.numpy(), truth.numpy())
    assert fitted["exemplars"] == 600
    assert abs(fitted["swap"] - 0.1) < 0.03
    for key in ("keypoint_error_mm", "pa_mpjpe_body_mm"):
        assert np.isclose(fitted["noise_model"][key], fitted["enrolled"][key], rtol=0.15), key
