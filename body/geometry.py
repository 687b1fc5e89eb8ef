"""Rotations, rigid and similarity transforms, batched over any leading axes (torch)."""

from __future__ import annotations

import roma
import torch


def rotmat_to_6d(rotation: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns (Zhou et al. 2019), column-major."""
    return rotation[..., :, :2].transpose(-1, -2).reshape(*rotation.shape[:-2], 6)


def sixd_to_rotmat(sixd: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two columns."""
    columns = sixd.reshape(*sixd.shape[:-1], 2, 3).transpose(-1, -2)
    return roma.special_gramschmidt(columns)


def rigid_matrix(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3), (..., 3) -> (..., 4, 4) homogeneous transform."""
    return roma.Rigid(rotation, translation).to_homogeneous()


def apply_transform(transform: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) applied to points (..., N, 3) -> (..., N, 3)."""
    return points @ transform[..., :3, :3].transpose(-1, -2) + transform[..., None, :3, 3]


def invert_transform(transform: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid (..., 4, 4) transforms, by transposition: [R^T, -R^T t] (written
    out, as a streamed frame inverts several and a wrapper object per call costs more
    than the arithmetic)."""
    rotation_t = transform[..., :3, :3].transpose(-1, -2)
    inverse = torch.zeros_like(transform)
    inverse[..., :3, :3] = rotation_t
    inverse[..., :3, 3] = -(rotation_t @ transform[..., :3, 3:])[..., 0]
    inverse[..., 3, 3] = 1.0
    return inverse


def procrustes(
    source: torch.Tensor, target: torch.Tensor, with_scale: bool = True
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Least-squares similarity `target ~ s R source + t` (Umeyama).

    source, target: (..., N, 3). Returns R (..., 3, 3), t (..., 3), s (...,); s = 1
    when `with_scale` is False.
    """
    rotation, translation, scale = roma.rigid_points_registration(source, target, compute_scaling=with_scale)
    if not with_scale:
        scale = torch.ones(source.shape[:-2], dtype=source.dtype, device=source.device)
    return rotation, translation, scale


def procrustes_align(source: torch.Tensor, target: torch.Tensor, with_scale: bool = True) -> torch.Tensor:
    """`source (..., N, 3)` moved onto `target` by the best similarity (or rigid) transform."""
    rotation, translation, scale = procrustes(source, target, with_scale)
    return scale[..., None, None] * source @ rotation.transpose(-1, -2) + translation[..., None, :]


def heading_rotation(forward: torch.Tensor) -> torch.Tensor:
    """(..., 3) body forward directions -> (..., 3, 3) rotations about +Z (world up)
    that turn each direction's horizontal part onto -Y, the canonical facing."""
    # the rotation by -yaw about Z, where yaw is the heading's angle from -Y
    horizontal = forward[..., :2] / forward[..., :2].norm(dim=-1, keepdim=True).clamp(min=1e-12)
    s, c = horizontal[..., 0], -horizontal[..., 1]  # sin(yaw), cos(yaw)
    zero, one = torch.zeros_like(s), torch.ones_like(s)
    rows = [torch.stack([c, s, zero], -1), torch.stack([-s, c, zero], -1), torch.stack([zero, zero, one], -1)]
    return torch.stack(rows, dim=-2)


def ray_rotation(direction: torch.Tensor) -> torch.Tensor:
    """(..., 3) directions (any length) -> (..., 3, 3) the smallest rotations taking the
    optical axis +z onto them (Rodrigues with the axis z x d left unnormalised: R = I + K +
    K^2 / (1 + cos); defined everywhere but at d = -z)."""
    x, y, z = torch.nn.functional.normalize(direction, dim=-1).unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack([torch.stack([zero, zero, x], -1),
                     torch.stack([zero, zero, y], -1),
                     torch.stack([-x, -y, zero], -1)], -2)  # skew(z x d), z x d = (-y, x, 0)
    eye = torch.eye(3, dtype=direction.dtype).expand_as(k)
    return eye + k + k @ k / (1 + z)[..., None, None]
