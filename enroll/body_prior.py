"""The regulariser of the enrolment fit: the mean body parameters of the training
identities and their spread (L_reg pulls a fit towards the mean, in units of the spread).

For Anny it is measured on the synthetic world's training identities (their shapes and
exemplar-style poses) and shipped as `priors/anny.npz`; rebuild it with
`python -m enroll.body_prior`. Other body models get a generic prior: the rest pose with
a fixed spread per joint.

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

PRIOR_DIR = Path(__file__).resolve().parent / "priors"
MIN_STD_RAD = 0.02  # joints that never move in the data stay (almost) fixed
GENERIC_STD_RAD = 0.4


@dataclass(frozen=True)
class BodyPrior:
    shape_mean: np.ndarray  # (S,)
    shape_std: np.ndarray  # (S,)
    pose_mean: np.ndarray  # (J, 3) rotation vectors; row 0 is the root tilt (heading removed)
    pose_std: np.ndarray  # (J, 3)

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(getattr(self, k), dtype=torch.float32)
                for k in ("shape_mean", "shape_std", "pose_mean", "pose_std")}

    def save(self, path: str | Path, meta: dict) -> None:
        np.savez(path, shape_mean=self.shape_mean, shape_std=self.shape_std, pose_mean=self.pose_mean,
                 pose_std=self.pose_std, meta=json.dumps(meta))

    @classmethod
    def load(cls, path: str | Path) -> BodyPrior:
        data = np.load(path)
        return cls(data["shape_mean"], data["shape_std"], data["pose_mean"], data["pose_std"])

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


def measure(seeds: list[int]) -> tuple[BodyPrior, dict]:
    """The prior of the Anny identities `seeds` of the synthetic world."""
    from body.progress import progress_bar

    from body.models import load_body_model
    from synth.identity import SyntheticIdentity

    body = load_body_model("anny")
    shapes, poses = [], []
    for seed in progress_bar(seeds, desc="identities"):
        identity = SyntheticIdentity.from_seed(seed, body)
        shapes.append(np.asarray(identity.shape))
        poses.append(torch.as_tensor(identity.exemplar_poses(body).rotations, dtype=torch.float64))
    rotations = torch.cat(poses)  # (N, J, 3, 3)
    vectors = pose_vectors(rotations)
    shapes = np.stack(shapes)
    prior = BodyPrior(shapes.mean(0), np.maximum(shapes.std(0), 1e-3), vectors.mean(0).numpy(),
                      np.maximum(vectors.std(0).numpy(), MIN_STD_RAD))
    return prior, {"identity_seeds": [min(seeds), max(seeds)], "poses": len(rotations)}


def main(argv: list[str] | None = None) -> int:
    from body.provenance import code_version

    p = argparse.ArgumentParser(description="Measure the enrolment regulariser on the synthetic training identities.")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--identities", type=int, default=120, help="the training identities of the benchmark")
    p.add_argument("--out", default=str(PRIOR_DIR / "anny.npz"))
    args = p.parse_args(argv)
    prior, info = measure(list(range(args.first_seed, args.first_seed + args.identities)))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    command = f"python -m enroll.body_prior --first-seed {args.first_seed} --identities {args.identities}"
    prior.save(args.out, {"command": command, "code_version": code_version(), **info})
    print(f"wrote {args.out} ({info['poses']} poses); root tilt std {np.degrees(prior.pose_std[0]).round(1)} deg, "
          f"max joint std {math.degrees(prior.pose_std.max()):.0f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
