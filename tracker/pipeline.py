"""Which models track, and tracking a whole clip: what `rewind track`, the HTTP service
and the benchmarks share.

`student` and `teacher` are the shipped cascades: a body model of the chosen prior (the
exemplar model also runs without one) and a hand model. The student's pair
(STUDENT_MODELS) was distilled towards the teacher's one-step estimate, and its hand model
is the Sep. Body-Hand one, estimated without the upper body, of the teacher's own size
(faster here than the paper's width, and more accurate): on real motion the pair is ahead
of the paper's SDS-distilled cascade (`body-student`, `hand-student`, which stays shipped;
benchmarks/results/real-motion/ablation.md).
`onestep` is the teacher's body network and the hand network trained without the upper
body (the Sep. Body-Hand row), each sampled in a single step from pure noise (k = K):
their estimate of the clean motion, with no distillation. On real motion it is more
accurate than both the distilled student and the 10-step teacher, and faster than the student
(benchmarks/results/real-motion/table1-test.md). Without a prior or with the
exemplars they are the models trained on real motion capture
(`tracker/checkpoints/real-motion/`, scripts/train_real_motion.sh), and the student
and one-step models tracking from images are the pairs fine-tuned on the image
front-end's detections (IMAGES_MODELS); the
height, shape and bone-length priors have models trained on the synthetic world's motion
only (`tracker/checkpoints/`, scripts/train_checkpoints.sh), there for comparison.
`perframe` is the per-frame regression baseline; `triangulate` (stereo triangulation) and
`mean-pose` (the real-motion training split's mean pose at every frame's device pose: it
ignores what the cameras see) are the baselines without a network.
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

SYNTHETIC = Path(__file__).resolve().parent / "checkpoints"
SHIPPED = SYNTHETIC / "real-motion"
MEAN_POSE = SHIPPED / "mean-pose.json"
BASELINES = ("triangulate", "mean-pose")  # no network
MODELS = ("student", "onestep", "teacher", "perframe", *BASELINES)
ONE_STEP_MODELS = ("body-teacher", "hand-separate")  # what `onestep` samples in one step
STUDENT_MODELS = ("body-student-onestep-distilled", "hand-student-separate-teacher-size")  # `student`'s
# the pairs fine-tuned on the image front-end's detections, which track from images
IMAGES_MODELS = {"student": ("body-student-images-ego-real-motion", "hand-student-images"),
                 "onestep": ("body-teacher-images", "hand-separate-images")}
MODEL_STEPS = {"onestep": 1}  # sampling steps of a shipped model in place of its files' own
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

    def tracker(self, rig: StereoRig, seed: int = 0, hold_bone_lengths: bool = False) -> Tracker:
        return Tracker(self.body, self.hand, rig, self.body_steps, self.hand_steps, seed,
                       hold_bone_lengths=hold_bone_lengths)


@dataclass(frozen=True)
class Baseline:
    """A tracker without a network: `triangulate`, or `mean-pose` with its `local_pose`
    (56, 3) placed at every frame's device pose."""

    name: str
    local_pose: np.ndarray | None = None
    prior = "none"  # no identity prior conditions it

    def track(self, rig: StereoRig, keypoints2d: np.ndarray, camera_poses: np.ndarray) -> np.ndarray:
        """(T, 2, 56, 3) detections, (T, 2, 4, 4) camera poses -> (T, 56, 3) world keypoints."""
        from tracker.baselines import mean_pose, triangulate

        if self.local_pose is None:
            return triangulate(keypoints2d, camera_poses, rig)
        return mean_pose(camera_poses, rig, self.local_pose)


@lru_cache(maxsize=16)
def load_cascade(body_path: Path, hand_path: Path | None, steps: int | None = None) -> Cascade:
    """The models of two checkpoint files (loaded once per process), each sampled in the
    steps its file records, or in `steps`."""
    body, info = load_checkpoint(body_path)
    hand, hand_info = load_checkpoint(hand_path) if hand_path else (None, {})
    return Cascade(body.eval(), hand.eval() if hand else None, steps or info.get("sample_steps", 10),
                   steps or hand_info.get("sample_steps", 10))


def shipped_checkpoints(model: str = "student", prior: str | None = None,
                        inputs: str = "keypoints") -> tuple[Path, Path | None] | None:
    """The body and hand checkpoint files of the shipped cascade `model` for `prior`, tracking
    from `inputs` (None for the baselines without a network)."""
    if model not in MODELS:
        raise ModelError(f"model {model!r}: expected one of {', '.join(MODELS)}")
    if prior is not None and prior not in PRIORS:
        raise ModelError(f"prior {prior!r}: expected one of {', '.join(PRIORS)}")
    if inputs not in INPUTS:
        raise ModelError(f"input {inputs!r}: expected one of {', '.join(INPUTS)}")
    if model in BASELINES:
        return None
    if model == "perframe":
        if prior not in (None, "none"):
            raise ModelError("the per-frame baseline takes no identity prior")
        directory, names = SHIPPED, ("perframe-joint", None)
    elif model == "onestep":
        if prior in ("height", "shape", "bones"):
            raise ModelError(f"the onestep model takes the exemplar prior or none, not {prior} (the height, shape "
                             "and bone-length priors have student and teacher models)")
        directory, names = SHIPPED, IMAGES_MODELS["onestep"] if inputs == "images" else ONE_STEP_MODELS
    elif prior in ("height", "shape", "bones"):
        directory, names = SYNTHETIC, (f"body-{model}-{prior}", f"hand-{model}")
    elif model == "student":
        directory, names = SHIPPED, IMAGES_MODELS["student"] if inputs == "images" else STUDENT_MODELS
    else:
        directory, names = SHIPPED, (f"body-{model}", f"hand-{model}")
    paths = [None if n is None else directory / f"{n}.pt" for n in names]
    missing = [p.name for p in paths if p is not None and not p.is_file()]
    if missing:
        script = "train_checkpoints.sh" if directory == SYNTHETIC else "train_real_motion.sh"
        raise ModelError(f"no shipped checkpoint {', '.join(missing)} in {directory} (scripts/{script} trains them)")
    return paths[0], paths[1]


def shipped_cascade(model: str = "student", prior: str | None = None,
                    inputs: str = "keypoints") -> Cascade | Baseline:
    """The shipped models of `model` for `prior`, tracking from `inputs`, or the baseline
    `model` names."""
    paths = shipped_checkpoints(model, prior, inputs)
    if paths is not None:
        return load_cascade(*paths, MODEL_STEPS.get(model))
    if prior not in (None, "none"):
        raise ModelError(f"the {model} baseline takes no identity prior")
    if model == "triangulate":
        return Baseline(model)
    return Baseline(model, _shipped_mean_pose())


@lru_cache(maxsize=1)
def _shipped_mean_pose() -> np.ndarray:
    from tracker.mean_pose_file import load_mean_pose

    if not MEAN_POSE.is_file():
        raise ModelError(f"no shipped mean pose {MEAN_POSE} (scripts/train_real_motion.sh writes it)")
    return load_mean_pose(MEAN_POSE)


def track_clip(cascade: Cascade | Baseline, rig: StereoRig, keypoints2d: np.ndarray, camera_poses: np.ndarray,
               prior: IdentityPrior | None = None, use_prior: bool = True, seed: int = 0,
               hold_bone_lengths: bool = False) -> np.ndarray:
    """(T, 2, 56, 3) detections, (T, 2, 4, 4) camera poses -> (T, 56, 3) world keypoints.
    The whole clip goes through each sampling step at once: still causal, and the same
    numbers as streaming it frame by frame (`Tracker.step`), many times faster.
    `hold_bone_lengths`: every body bone takes the length the prior gives (tracker.bone_lengths)."""
    if isinstance(cascade, Baseline):
        if use_prior and prior is not None:
            raise ModelError(f"the {cascade.name} baseline takes no identity prior")
        if hold_bone_lengths:
            raise ModelError(f"the {cascade.name} baseline has no bone lengths to hold")
        return cascade.track(rig, keypoints2d, camera_poses)
    if use_prior and prior is not None and cascade.prior == "none":
        raise ModelError("this model takes no identity prior")
    if hold_bone_lengths and (prior is None or not use_prior):
        raise ModelError("holding bone lengths needs a person's profile to take them from")
    try:
        tracker = cascade.tracker(rig, seed, hold_bone_lengths)
    except ValueError as e:
        raise ModelError(str(e)) from None
    with torch.no_grad():
        tracker.reset(prior if use_prior else None)
        return tracker.run_offline(torch.as_tensor(keypoints2d), torch.as_tensor(camera_poses)).double().numpy()


def clip_inputs(clip, inputs: str | None = None) -> str:
    """What a clip (`body.clip.Clip`) is tracked from: `inputs`, or when None its images if it
    has them, else its keypoints2d.json."""
    if inputs is None:
        inputs = "images" if clip.images is not None else "keypoints"
    if inputs not in INPUTS:
        raise InputError(f"input {inputs!r}: expected one of {', '.join(INPUTS)}")
    return inputs


def clip_detections(clip, inputs: str | None = None) -> tuple[np.ndarray, str]:
    """(T, 2, 56, 3) detections of a clip (`body.clip.Clip`) and where they came from:
    "images" runs the image front-end on its stereo frames, "keypoints" reads its
    keypoints2d.json; None takes the images when the clip has them."""
    from tracker.frontend import EgoFrontEnd, FrontEndError

    inputs = clip_inputs(clip, inputs)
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
