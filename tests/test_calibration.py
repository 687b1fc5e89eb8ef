"""Calibrating the synthetic detector noise: fitted to detections the noise model itself
made, the fit must give its parameters back."""

import dataclasses

import numpy as np
import pytest

from synth.observations import DetectorNoise
from synth.rig import default_rig
from tracker.calibration import fit_noise, measure

TRUE = DetectorNoise(pixel_sigma=2.0, edge_sigma=4.0, occluded_sigma=8.0, dropout=0.05, occluded_dropout=0.4,
                     confidence=0.8, edge_confidence_drop=0.2, occluded_confidence_drop=0.3, confidence_jitter=0.06,
                     hand_sigma_scale=1.8,
                     keypoint_dropout=(0.05,) * 16 + (0.15,) * 40, outlier_rate=0.03, outlier_sigma=40.0)


@pytest.fixture(scope="module")
def observed():
    rng = np.random.default_rng(0)
    rig = default_rig()
    n = 3000
    uv = rng.uniform(20, 236, size=(n, 2, 56, 2))
    in_view = rng.random((n, 2, 56)) < 0.9
    occluded = in_view & (rng.random((n, 2, 56)) < 0.25)
    detections = TRUE.apply(uv, in_view, occluded, rig, rng)
    return detections, uv, in_view, occluded, rig


def test_the_fit_recovers_the_noise_that_made_the_detections(observed):
    fitted = fit_noise(*observed)
    expected = dataclasses.asdict(TRUE)
    got = dataclasses.asdict(fitted)
    assert np.allclose(fitted.keypoint_dropout, TRUE.keypoint_dropout, atol=0.03)
    for key, tolerance in (("pixel_sigma", 0.3), ("edge_sigma", 0.8), ("occluded_sigma", 1.0),
                           ("occluded_dropout", 0.02), ("confidence", 0.02),
                           ("edge_confidence_drop", 0.04), ("occluded_confidence_drop", 0.03),
                           ("confidence_jitter", 0.01), ("hand_sigma_scale", 0.15), ("outlier_rate", 0.01),
                           ("outlier_sigma", 6.0)):
        assert got[key] == pytest.approx(expected[key], abs=tolerance), key


def test_detections_from_the_fitted_noise_measure_like_the_originals(observed):
    detections, uv, in_view, occluded, rig = observed
    again = fit_noise(*observed).apply(uv, in_view, occluded, rig, np.random.default_rng(1))
    original, simulated = measure(detections, uv, in_view, occluded, rig), measure(again, uv, in_view, occluded, rig)
    for key in ("dropout_visible_body", "dropout_visible_fingers", "dropout_occluded",
                "error_body_visible_median_px", "error_fingers_visible_median_px", "confidence_body_visible_mean"):
        assert simulated[key] == pytest.approx(original[key], rel=0.1, abs=0.01), key


def test_the_default_noise_draws_exactly_what_it_drew_before_the_fitted_terms_existed():
    """Datasets built before calibration stay reproducible: with the defaults, the stream
    is the Gaussian pixel noise, the confidence jitter and the dropout draws, in order."""
    rig = default_rig()
    uv = np.full((4, 2, 56, 2), 127.5)  # the image centre: sigma is pixel_sigma alone
    in_view, occluded = np.ones((4, 2, 56), dtype=bool), np.zeros((4, 2, 56), dtype=bool)
    noise = DetectorNoise()
    got = noise.apply(uv, in_view, occluded, rig, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    expected_uv = uv + rng.normal(size=uv.shape) * noise.pixel_sigma
    rng.normal(size=in_view.shape)
    detected = ~(rng.random(in_view.shape) < noise.dropout)
    assert np.array_equal(got[..., 2] > 0, detected)
    assert np.allclose(got[..., :2][detected], expected_uv[detected])
