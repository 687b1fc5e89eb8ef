"""The one interface every parametric body model offers the toolkit.

A body model maps shape parameters and a pose to a mesh and the 56 whole-body
keypoints of `body.skeleton`, batched, differentiable and float32, in the world
convention of the project: metres, Z up, and the rest pose standing on the floor z = 0.

Pose: per-joint rotation matrices `(B, J, 3, 3)` in the model's own joint order
(`joint_names`), joint 0 being the root, whose rotation is the global orientation in
the world frame about the root joint. `translation (B, 3)` moves the root away from its rest position, so
an identity pose with no translation is the rest pose, feet on the floor.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import torch

from body import skeleton


@dataclass(frozen=True)
class BodyOutput:
    keypoints: torch.Tensor  # (B, 56, 3)
    vertices: torch.Tensor | None  # (B, V, 3); None on the joints-only path
    # (B, 4, 4) world pose of the head joint, its rotation relative to the rest pose
    # (identity when the head is upright and faces -Y); None where a model lacks it
    head_pose: torch.Tensor | None = None
    # (B, 2) height of the lowest point of the left and right sole, when asked for
    sole_heights: torch.Tensor | None = None
    # (S,) standing height of each shape, when asked for
    standing_height: torch.Tensor | None = None


class BodyModel(torch.nn.Module, ABC):
    #: registry name, as written in identity priors ("anny", "smplx")
    name: str
    #: names of the shape parameters, in the order of the last axis of `shape`
    shape_names: tuple[str, ...]
    #: the model's articulated joints, in the order of the `pose` axis
    joint_names: tuple[str, ...]
    #: the shape parameter that `shape_for_height` adjusts
    height_parameter: str

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    @abstractmethod
    def faces(self) -> torch.Tensor:
        """(F, 3) triangle vertex indices."""

    @abstractmethod
    def default_shape(self, batch_size: int = 1) -> torch.Tensor:
        """(B, S) the model's average body."""

    @abstractmethod
    def rest_vertices(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, S) -> (B, V, 3) rest-pose mesh, standing on z = 0."""

    @abstractmethod
    def forward(
        self,
        shape: torch.Tensor,
        pose: torch.Tensor | None = None,
        translation: torch.Tensor | None = None,
        *,
        with_vertices: bool = True,
        vertex_ids: torch.Tensor | None = None,
    ) -> BodyOutput:
        """(B, S), (B, J, 3, 3), (B, 3) -> keypoints (B, 56, 3) and vertices (B, V, 3).

        `with_vertices=False` takes the fast joints-only path where the model has one;
        `vertex_ids (V',)` returns only those vertices (cheaper where the model allows).
        A batch of one broadcasts against the other inputs.
        """

    def keypoints(
        self,
        shape: torch.Tensor,
        pose: torch.Tensor | None = None,
        translation: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """(B, 56, 3) keypoints without the mesh."""
        return self.forward(shape, pose, translation, with_vertices=False).keypoints

    def identity_pose(self, batch_size: int = 1) -> torch.Tensor:
        """(B, J, 3, 3) the rest pose."""
        eye = torch.eye(3, dtype=torch.float32, device=self.device)
        return eye.expand(batch_size, self.num_joints, 3, 3).clone()

    @property
    def device(self) -> torch.device:
        return next(iter(self.buffers())).device

    def standing_height(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, S) -> (B,) floor-to-crown height of the rest mesh, metres."""
        z = self.rest_vertices(shape)[..., 2]
        return z.amax(dim=-1) - z.amin(dim=-1)

    def rest_keypoints(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, S) -> (B, 56, 3)."""
        return self.keypoints(shape)

    def bone_lengths(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, S) -> (B, len(skeleton.BONES)) rest segment lengths, metres."""
        return segment_lengths(self.rest_keypoints(shape))

    def shape_for_height(
        self, height_m: float, shape: torch.Tensor | None = None, tol_m: float = 1e-5
    ) -> torch.Tensor:
        """A copy of `shape (1, S)` whose standing height is `height_m`.

        Only `height_parameter` changes. Standing height is piecewise linear in it for
        Anny, so the secant steps below land on the exact value; for other models they
        converge within a few more steps. Raises ValueError outside the reachable range.
        """
        shape = (self.default_shape() if shape is None else shape).detach().clone()
        k = self.shape_names.index(self.height_parameter)
        lo, hi = self.height_parameter_range

        def height_at(value: float) -> float:
            s = shape.clone()
            s[:, k] = value
            return float(self.standing_height(s)[0])

        with torch.no_grad():
            h_lo, h_hi = height_at(lo), height_at(hi)
            if h_lo == h_hi:
                raise ValueError(f"the {self.height_parameter} parameter does not change this body's height")
            if not min(h_lo, h_hi) - tol_m <= height_m <= max(h_lo, h_hi) + tol_m:
                raise ValueError(
                    f"height {height_m:.3f} m is outside what the {self.name} body reaches "
                    f"with these shape parameters ({min(h_lo, h_hi):.3f}-{max(h_lo, h_hi):.3f} m)"
                )
            # Regula falsi keeps the root bracketed; on a linear piece it is exact.
            for _ in range(50):
                value = lo + (height_m - h_lo) * (hi - lo) / (h_hi - h_lo)
                h = height_at(value)
                if abs(h - height_m) <= tol_m:
                    break
                if (h - height_m) * (h_lo - height_m) > 0:
                    lo, h_lo = value, h
                else:
                    hi, h_hi = value, h
        shape[:, k] = value
        return shape

    #: the interval `shape_for_height` searches
    height_parameter_range: tuple[float, float] = (0.0, 1.0)


def segment_lengths(keypoints: torch.Tensor, bones=skeleton.BONES) -> torch.Tensor:
    """(..., 56, 3) -> (..., len(bones)) Euclidean segment lengths."""
    parents = torch.tensor([a for a, _ in bones], device=keypoints.device)
    children = torch.tensor([b for _, b in bones], device=keypoints.device)
    return (keypoints[..., children, :] - keypoints[..., parents, :]).norm(dim=-1)
