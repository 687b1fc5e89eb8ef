"""The regulariser of the enrolment fit, learnt from real motion capture.

Two parts, shipped together as `priors/anny.npz` (rebuild with `python -m
enroll.body_prior`, which needs the motion capture of `../shared/data`):
- **Posture**: a Gaussian mixture over the directions of the body's segments (the 12
  bones, the shoulder girdle and the torso sides, in the heading-free frame, so a lean or
  a crouch is part of it), learnt from the Bandai Namco motion datasets 1 and 2
  retargeted onto Anny. In keypoint space because retargeting reproduces a limb's
  direction exactly, while the twist of a bone about its own axis is arbitrary in it.
- **Rotations**: per joint a mean rotation vector and spread: the fingers' from the
  ManipNet hand capture; every other joint's mean is the rest pose, with a loose spread
  (`BODY_STD_RAD`) about each axis the joint turns about and its small spread in the
  synthetic world's joint model about the others (a knee bends about one axis): it holds
  the twists and the axes no keypoint shows, while the posture mixture holds the pose.
Shapes: the mean and spread of the synthetic training identities' Anny shapes.

Other body models get a generic prior: the rest pose with a fixed spread per joint and
no posture mixture.

Licence: learnt from CC BY-NC data (Bandai Namco Research Motiondataset, ManipNet), so
the shipped prior is for non-commercial use.

Pose parameters are per-joint rotation vectors relative to the rest pose. The root is
split into a heading (left free: people face any way) and a tilt (regularised).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import roma
import torch

from body import skeleton
from body.identity import canonicalize

PRIOR_DIR = Path(__file__).resolve().parent / "priors"
MIN_STD_RAD = 0.02  # joints that never move in the data stay (almost) fixed
GENERIC_STD_RAD = 0.4
BODY_STD_RAD = 0.6  # the rotation spread about a body joint's axes of motion (the mixture holds the posture)
MOVING_AXIS_RAD = math.radians(5.0)  # an axis a joint turns about: a wider spread in the joint model
POSTURE_COMPONENTS = 8
# segments whose directions describe a posture: the bones, the shoulder girdle, the torso sides
POSTURE_SEGMENTS = skeleton.BODY_BONES + tuple(
    (skeleton.INDEX[a], skeleton.INDEX[b])
    for s in ("left", "right") for a, b in (("neck", f"{s}_shoulder"), (f"{s}_shoulder", f"{s}_hip")))


def posture_features(keypoints: torch.Tensor) -> torch.Tensor:
    """(N, 56, 3) world keypoints -> (N, 3 x segments) unit directions of the posture
    segments, heading removed (differentiable)."""
    canonical = canonicalize(keypoints)
    a, b = (torch.tensor([s[k] for s in POSTURE_SEGMENTS]) for k in (0, 1))
    d = canonical[:, b] - canonical[:, a]
    return (d / d.norm(dim=-1, keepdim=True).clamp(min=1e-9)).flatten(1)


@dataclass(frozen=True)
class PostureMixture:
    """A Gaussian mixture over `posture_features`."""

    log_weights: np.ndarray  # (K,)
    means: np.ndarray  # (K, D)
    precision_cholesky: np.ndarray  # (K, D, D): precision = L @ L.T

    def negative_log_likelihood(self, features: torch.Tensor) -> torch.Tensor:
        """(N, D) -> (N,) up to a constant."""
        t = {k: torch.as_tensor(getattr(self, k), dtype=features.dtype)
             for k in ("log_weights", "means", "precision_cholesky")}
        y = torch.einsum("nkd,kde->nke", features[:, None] - t["means"], t["precision_cholesky"])
        log_det = torch.log(torch.diagonal(t["precision_cholesky"], dim1=-2, dim2=-1)).sum(-1)
        return -torch.logsumexp(t["log_weights"] + log_det - 0.5 * y.square().sum(-1), dim=1)


@dataclass(frozen=True)
class BodyPrior:
    shape_mean: np.ndarray  # (S,)
    shape_std: np.ndarray  # (S,)
    pose_mean: np.ndarray  # (J, 3) rotation vectors; row 0 is the root tilt (heading removed)
    pose_std: np.ndarray  # (J, 3)
    posture: PostureMixture | None = None

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(getattr(self, k), dtype=torch.float32)
                for k in ("shape_mean", "shape_std", "pose_mean", "pose_std")}

    def save(self, path: str | Path, meta: dict) -> None:
        posture = {} if self.posture is None else {
            "posture_log_weights": self.posture.log_weights, "posture_means": self.posture.means,
            "posture_precision_cholesky": self.posture.precision_cholesky}
        np.savez(path, shape_mean=self.shape_mean, shape_std=self.shape_std, pose_mean=self.pose_mean,
                 pose_std=self.pose_std, meta=json.dumps(meta), **posture)

    @classmethod
    def load(cls, path: str | Path) -> BodyPrior:
        data = np.load(path)
        posture = None
        if "posture_means" in data:
            posture = PostureMixture(data["posture_log_weights"], data["posture_means"],
                                     data["posture_precision_cholesky"])
        return cls(data["shape_mean"], data["shape_std"], data["pose_mean"], data["pose_std"], posture)

    def pose_distance(self, rotations: torch.Tensor) -> np.ndarray:
        """(N, J, 3, 3) world poses -> (N,) the RMS deviation of each from the mean pose, in
        units of the spread (the root's heading left out, as in the fit)."""
        z = (pose_vectors(rotations).numpy() - self.pose_mean) / self.pose_std
        return np.sqrt((z**2).mean(axis=(1, 2)))

    @classmethod
    def for_body(cls, body) -> BodyPrior:
        """The shipped prior of this body model, or the generic one."""
        path = PRIOR_DIR / f"{body.name}.npz"
        if path.is_file():
            prior = cls.load(path)
            if prior.pose_mean.shape[0] == body.num_joints:
                return prior
        shape = body.default_shape()[0].double().numpy()
        return cls(shape, np.ones_like(shape), np.zeros((body.num_joints, 3)),
                   np.full((body.num_joints, 3), GENERIC_STD_RAD))


def heading(rotation: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (...,) the yaw about +Z of the body's forward (-Y in the rest pose)."""
    forward = -rotation[..., :, 1]
    return torch.atan2(forward[..., 0], -forward[..., 1])


def yaw_matrix(angle: torch.Tensor) -> torch.Tensor:
    """(...,) -> (..., 3, 3) rotation about +Z."""
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], dim=-1).unflatten(-1, (3, 3))


def split_root(rotation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 3, 3) root rotation -> heading (...,) and tilt rotation vector (..., 3), so
    that rotation = yaw(heading) @ exp(tilt)."""
    yaw = heading(rotation)
    tilt = yaw_matrix(yaw).transpose(-1, -2) @ rotation
    return yaw, roma.rotmat_to_rotvec(tilt)


def pose_vectors(rotations: torch.Tensor) -> torch.Tensor:
    """(N, J, 3, 3) world poses -> (N, J, 3) the prior's pose parameters: rotation vectors,
    row 0 the root's tilt."""
    rotations = torch.as_tensor(rotations, dtype=torch.float64)
    vectors = roma.rotmat_to_rotvec(rotations)
    vectors[:, 0] = split_root(rotations[:, 0])[1]
    return vectors


def fit_mixture(features: np.ndarray, components: int = POSTURE_COMPONENTS, seed: int = 0) -> PostureMixture:
    """A full-covariance Gaussian mixture over posture features (N, D), by EM."""
    from sklearn.mixture import GaussianMixture

    # the features lie on unit spheres: a small floor keeps each covariance invertible
    gmm = GaussianMixture(components, covariance_type="full", reg_covar=1e-3, random_state=seed, max_iter=200)
    gmm.fit(features)
    return PostureMixture(np.log(gmm.weights_), gmm.means_, gmm.precisions_cholesky_)


def measure(data: Path, seeds: list[int], body_every: int, frame_step: int) -> tuple[BodyPrior, dict]:
    """The prior from real motion capture under `data` (`../shared/data`): body joint
    rotations from the Bandai Namco datasets 1 and 2 (every `body_every`-th file, every
    `frame_step`-th frame) and finger rotations from the ManipNet hands, all retargeted
    onto Anny bodies of the synthetic training identities `seeds`, whose shapes give the
    shape spread. Joints no capture moves keep the rest pose with `MIN_STD_RAD`."""
    from body.models import load_body_model
    from body.progress import progress_bar
    from synth.hands import hand_side, splice_hand
    from synth.identity import SyntheticIdentity
    from synth.joint_map import map_skeleton
    from synth.mocap import read_motion
    from synth.motion import Motion
    from synth.retarget import retarget

    body = load_body_model("anny")
    identities = [SyntheticIdentity.from_seed(seed, body) for seed in seeds]
    shapes = np.stack([np.asarray(identity.shape) for identity in identities])
    joint_model = pose_vectors(torch.cat([torch.as_tensor(identity.exemplar_poses(body).rotations,
                                                          dtype=torch.float64)
                                          for identity in progress_bar(identities, desc="joint model")]))
    files = sorted((data / "mocap" / "bandai_namco_1").glob("*.bvh.gz"))
    files += sorted((data / "mocap" / "bandai_namco_2").glob("*.bvh.gz"))[::body_every]
    hands = sorted((data / "mocap" / "manipnet_hands").glob("*.bvh.gz"))
    if not files or not hands:
        raise FileNotFoundError(f"{data}: expected mocap/bandai_namco_1, bandai_namco_2 and manipnet_hands")
    features, finger_poses = [], []
    for k, path in enumerate(progress_bar(files, desc="body capture")):
        source = read_motion(path)
        shape = identities[k % len(identities)].shape_tensor()
        motion = retarget(body, shape, source, map_skeleton(source.names, source.parents))
        rotations = torch.as_tensor(motion.rotations[::frame_step], dtype=torch.float32)
        with torch.no_grad():
            keypoints = body(shape.expand(len(rotations), -1), rotations, with_vertices=False).keypoints
        features.append(posture_features(keypoints.double()).numpy())
    rest = Motion(np.tile(np.eye(3), (1000, body.num_joints, 1, 1)), np.zeros((1000, 3)))
    for k, path in enumerate(progress_bar(hands, desc="hand capture")):
        source = read_motion(path)
        shape = identities[k % len(identities)].shape_tensor()
        spliced = splice_hand(body, shape, rest.window(0, min(1000, len(source.rotations))), source, hand_side(path))
        finger_poses.append(torch.as_tensor(spliced.rotations[::frame_step // 4 or 1], dtype=torch.float64))
    features = np.concatenate(features)
    finger_vectors = pose_vectors(torch.cat(finger_poses))
    mean, std = finger_vectors.mean(0).numpy(), np.maximum(finger_vectors.std(0).numpy(), MIN_STD_RAD)
    # the body's rotations: the rest pose, loosely about the axes each joint turns about
    spread = np.maximum(joint_model.std(0).numpy(), MIN_STD_RAD)
    fingers = np.array([name.startswith("finger") for name in body.joint_names])
    mean[~fingers] = 0.0
    std[~fingers] = np.where(spread[~fingers] > MOVING_AXIS_RAD, BODY_STD_RAD, spread[~fingers])
    std[0] = BODY_STD_RAD  # the root's tilt: people lean, bend and sit
    prior = BodyPrior(shapes.mean(0), np.maximum(shapes.std(0), 1e-3), mean, std, fit_mixture(features))
    return prior, {"identity_seeds": [min(seeds), max(seeds)], "body_files": len(files), "hand_files": len(hands),
                   "body_poses": len(features), "hand_poses": len(finger_vectors),
                   "sources": "Bandai Namco Research Motiondataset 1 and 2, ManipNet hands",
                   "licence": "CC BY-NC 4.0 (Bandai Namco) and CC BY-NC (ManipNet): non-commercial use only"}


def main(argv: list[str] | None = None) -> int:
    from body.provenance import code_version

    p = argparse.ArgumentParser(description="Build the enrolment regulariser from real motion capture "
                                "(Bandai Namco 1 and 2, ManipNet hands) retargeted onto Anny.")
    p.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"),
                   help="the real-data folder holding mocap/ (default ../shared/data beside the checkout)")
    p.add_argument("--identities", type=int, default=120, help="training identities whose shapes are used")
    p.add_argument("--body-every", type=int, default=4, help="use every N-th Bandai Namco 2 file (all of dataset 1)")
    p.add_argument("--frame-step", type=int, default=10, help="use every N-th frame of each body file")
    p.add_argument("--out", default=str(PRIOR_DIR / "anny.npz"))
    args = p.parse_args(argv)
    prior, info = measure(Path(args.data), list(range(args.identities)), args.body_every, args.frame_step)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    command = (f"python -m enroll.body_prior --identities {args.identities} --body-every {args.body_every} "
               f"--frame-step {args.frame_step}")
    prior.save(args.out, {"command": command, "code_version": code_version(), **info})
    print(f"wrote {args.out} ({info['body_poses']} body and {info['hand_poses']} hand poses); root tilt std "
          f"{np.degrees(prior.pose_std[0]).round(1)} deg, max joint std {math.degrees(prior.pose_std.max()):.0f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
