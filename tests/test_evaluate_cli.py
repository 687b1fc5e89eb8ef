"""`rewind evaluate`: never NaN, and a file of another kind is named as such."""

import math
from pathlib import Path

import torch

from body import skeleton
from cli.main import main as rewind_main
from tracker.metrics import checked_metrics

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "clip"


def test_a_file_of_another_format_is_named_as_such(capsys):
    assert rewind_main(["evaluate", "--pred", str(SAMPLE / "keypoints2d.json"), "--gt", str(SAMPLE / "gt.json")]) == 2
    err = capsys.readouterr().err
    assert "keypoints2d.json: format: expected 'rewind.keypoints/1'" in err and "'rewind.keypoints2d/1' file" in err


def test_a_metric_that_cannot_be_computed_is_none_with_its_reason(skeleton_sequence):
    gt = torch.as_tensor(skeleton_sequence)
    degenerate = gt.clone()
    degenerate[:, list(skeleton.BODY)] = 0.0  # every body keypoint at one point: no similarity alignment
    metrics, reasons = checked_metrics(degenerate, gt)
    assert metrics["pa_mpjpe_body"] is None and "not finite" in reasons["pa_mpjpe_body"]
    assert all(math.isfinite(v) for k, v in metrics.items() if k not in reasons)
