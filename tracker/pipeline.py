"""Which models track, and tracking a whole clip: what `rewind track`, the HTTP service
and the benchmarks share.

`student` and `teacher` are the shipped cascades (`tracker/checkpoints/`): the body
model of the chosen prior (the exemplar model also runs without one) and the hand model.
`perframe` is the per-frame regression baseline, `triangulate` the stereo triangulation
baseline (no network).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from body.cameras import StereoRig
from body.identity import IdentityPrior
from tracker.checkpoint import load_checkpoint
from tracker.config import PRIORS
from tracker.inference import Tracker
from tracker.networks import Denoiser

SHIPPED = Path(__file__).resolve().parent / "checkpoints"
MODELS = ("student", "teacher", "perframe", "triangulate")
INPUTS = ("images", "keypoints")


class ModelError(ValueError):
    """A model or prior that cannot be used; the message says why."""


class InputError(ValueError):
    """A clip that cannot give the input asked for; the message says why."""


@dataclass(frozen=True)
class Cascade:
    body: Denoiser
    hand: Denoiser | None
    body_steps: int
    hand_steps: int

    @property
    def prior(self) -> str:
        return self.body.config.prior

    def tracker(self, rig: StereoRig, seed: int = 0) -> Tracker:
        return Tracker(self.body, self.hand, rig, self.body_steps, self.hand_steps, seed)


@lru_cache(maxsize=16)
def load_cascade(body_path: Path, hand_path: Path | None) -> Cascade:
    """The models of two checkpoint files (loaded once per process)."""
    body, info = load_checkpoint(body_path)
    hand, hand_info = load_checkpoint(hand_path) if hand_path else (None, {})
    return Cascade(body.eval(), hand.eval() if hand else None, info.get("sample_steps", 10),
                   hand_info.get("sample_steps", 10))


def shipped_cascade(model: str = "student", prior: str | None = None, directory: Path = SHIPPED) -> Cascade | None:
    """The shipped models of `model` for `prior` (None for `triangulate`)."""
    if model not in MODELS:
        raise ModelError(f"model {model!r}: expected one of {', '.join(MODELS)}")
    if prior is not None and prior not in PRIORS:
        raise ModelError(f"prior {prior!r}: expected one of {', '.join(PRIORS)}")
    if model == "triangulate":
        return None
    if model == "perframe":
        if prior not in (None, "none"):
            raise ModelError("the per-frame baseline takes no identity prior")
        names = ("perframe-joint", None)
    else:
        suffix = f"-{prior}" if prior in ("height", "shape", "bones") else ""
        names = (f"body-{model}{suffix}", f"hand-{model}")
    paths = [None if n is None else directory / f"{n}.pt" for n in names]
    missing = [p.name for p in paths if p is not None and not p.is_file()]
    if missing:
        raise ModelError(f"no shipped checkpoint {', '.join(missing)} in {directory} "
                         "(scripts/train_checkpoints.sh trains them)")
    return load_cascade(*paths)


def track_clip(cascade: Cascade | None, rig: StereoRig, keypoints2d: np.ndarray, camera_poses: np.ndarray,
               prior: IdentityPrior | None = None, use_prior: bool = True, seed: int = 0) -> np.ndarray:
    """(T, 2, 56, 3) detections, (T, 2, 4, 4) camera poses -> (T, 56, 3) world keypoints;
    `cascade` None triangulates. The whole clip goes through each sampling step at once:
    still causal, and the same numbers as streaming it frame by frame (`Tracker.step`),
    many times faster."""
    from tracker.baselines import triangulate

    if cascade is None:
        return triangulate(keypoints2d, camera_poses, rig)
    if use_prior and prior is not None and cascade.prior == "none":
        raise ModelError("this model takes no identity prior")
    tracker = cascade.tracker(rig, seed)
    with torch.no_grad():
        tracker.reset(prior if use_prior else None)
        return tracker.run_offline(torch.as_tensor(keypoints2d), torch.as_tensor(camera_poses)).double().numpy()


def clip_detections(clip, inputs: str | None = None) -> tuple[np.ndarray, str]:
    """(T, 2, 56, 3) detections of a clip (`body.clip.Clip`) and where they came from:
    "images" runs the image front-end on its stereo frames, "keypoints" reads its
    keypoints2d.json; None takes the images when the clip has them."""
    from tracker.frontend import EgoFrontEnd, FrontEndError

    if inputs is None:
        inputs = "images" if clip.images is not None else "keypoints"
    if inputs not in INPUTS:
        raise InputError(f"input {inputs!r}: expected one of {', '.join(INPUTS)}")
    if inputs == "keypoints":
        if clip.keypoints2d is None:
            raise InputError(f"{clip.root}: no keypoints2d.json to track from (its images can be tracked with "
                             "the image front-end)" if clip.images is not None else
                             f"{clip.root}: neither images nor keypoints2d.json to track from")
        return clip.keypoints2d, inputs
    if clip.images is None:
        raise InputError(f"{clip.root}: no images to track from (left.mp4 and right.mp4, or left/ and right/)")
    try:
        detections = EgoFrontEnd.load().detect_stream(zip(clip.frames("left"), clip.frames("right")), clip.rig)
    except FrontEndError as e:
        raise InputError(f"{clip.root}: {e}") from None
    if len(detections) != len(clip):
        raise InputError(f"{clip.root}: {len(detections)} stereo frames could be read, but poses.json has {len(clip)}")
    return detections, inputs
