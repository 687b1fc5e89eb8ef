"""The tracked body held to the person's bone lengths.

A model conditioned on a person still predicts each frame's bones a little too long or too
short (the Bone Err. column). A profile knows those lengths, so the tracker may move its
prediction to the most likely pose with the person's bones: each joint kept near where the
model put it, as firmly as the model is sure of that joint, and each body bone drawn to the
person's length. `BoneHold` says how sure: the model's error at each joint, measured on
held-out clips (`tracker.hold_calibration`, stored in its checkpoint), and how loosely the
lengths hold. Every finger follows its wrist. The lengths come from what the body model's
prior reads: the mean over its exemplar poses (so an enrolled profile's exemplars, not any
other source, give them), or the bone-length prior itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from body import skeleton
from body.identity import IdentityPrior
from body.models.base import segment_lengths

BONES = skeleton.BODY_BONES  # (12,) (parent, child) index pairs
PRIORS_WITH_LENGTHS = ("exemplar", "bones")
_FINGERS = ((skeleton.INDEX["left_wrist"], list(skeleton.LEFT_FINGERS)),
            (skeleton.INDEX["right_wrist"], list(skeleton.RIGHT_FINGERS)))


def person_bone_lengths(kind: str, prior: IdentityPrior) -> np.ndarray:
    """(12,) the body bone lengths (m) of BONES that a `kind` prior gives of this person."""
    if kind == "exemplar":
        return segment_lengths(torch.as_tensor(prior.exemplars), BONES).mean(dim=0).numpy()  # over (N, 56, 3)
    if kind == "bones":  # the profile's lengths follow skeleton.BONES, the body's first
        return np.asarray(prior.bone_lengths[: len(BONES)], dtype=np.float64)
    raise ValueError(f"a {kind!r} prior gives no bone lengths; only {PRIORS_WITH_LENGTHS} do")


@dataclass(frozen=True)
class BoneHold:
    """How the output is held: the model's error at each body joint (m, (16,); the RMS of its
    Procrustes-aligned error on held-out clips) and how loosely the bones keep the person's
    lengths (m). The default, for a model not calibrated: the same error everywhere and
    lengths held to a tenth of a millimetre."""

    joint_error_m: tuple[float, ...] = (0.03,) * skeleton.NUM_BODY
    softness_m: float = 0.0001

    def __post_init__(self) -> None:
        if len(self.joint_error_m) != skeleton.NUM_BODY or min(self.joint_error_m) <= 0 or self.softness_m <= 0:
            raise ValueError(f"a bone hold needs {skeleton.NUM_BODY} positive joint errors and a positive softness")

    def to_dict(self) -> dict:
        return {"joint_error_m": list(self.joint_error_m), "softness_m": self.softness_m}

    @classmethod
    def from_dict(cls, d: dict) -> "BoneHold":
        return cls(tuple(float(e) for e in d["joint_error_m"]), float(d["softness_m"]))


_J = skeleton.NUM_BODY
# (12, 16): +1 at each bone's parent joint, -1 at its child (the bone vectors are D x)
_INCIDENCE = np.zeros((len(BONES), _J))
_INCIDENCE[np.arange(len(BONES)), [a for a, _ in BONES]] = 1.0
_INCIDENCE[np.arange(len(BONES)), [b for _, b in BONES]] = -1.0
# (256, 12): D_pa D_pb for each pair of joints (a, b), so that the bones' (3, 3) blocks of the
# Hessian sum into its (16, 16, 3, 3) blocks in one product
_PAIRS = np.einsum("pa,pb->abp", _INCIDENCE, _INCIDENCE).reshape(_J * _J, len(BONES))
MAX_STEPS, TOLERANCE_M = 50, 1e-5  # steps: 2-4 from a tracked pose; more from far off


def hold_bone_lengths(keypoints: torch.Tensor, lengths: torch.Tensor, hold: BoneHold = BoneHold()) -> torch.Tensor:
    """(..., 56, 3) keypoints, (12,) lengths of BONES -> (..., 56, 3): the body joints x that
    minimise sum_j |x_j - p_j|^2 / e_j^2 + sum_bones (|x_a - x_b| - L)^2 / s^2 (p the
    prediction, e `hold.joint_error_m`, s `hold.softness_m`), by Levenberg-Marquardt steps
    (a (48, 48) solve per frame; each frame's step shrinks until its energy falls, so a
    prediction far from the lengths converges too); the fingers move with their wrists.
    In NumPy float64: a streamed frame's many small operations cost a third of torch's."""
    p = keypoints[..., :_J, :].detach().cpu().double().numpy()
    shape = p.shape[:-2]
    lengths = torch.as_tensor(lengths).detach().cpu().double().numpy()[:, None]  # (12, 1)
    error = np.asarray(hold.joint_error_m, dtype=np.float64)
    scale = error.mean()
    fidelity = ((scale / error) ** 2)[:, None]  # (16, 1) O(1) weights, for the solve's conditioning
    stiffness = float((scale / hold.softness_m) ** 2)

    def energy(x):  # (..., 16, 3) -> (...,)
        stretch = np.linalg.norm(_INCIDENCE @ x, axis=-1, keepdims=True) - lengths
        return (fidelity * (x - p) ** 2).sum((-1, -2)) + stiffness * (stretch ** 2).sum((-1, -2))

    x = p
    current = energy(x)
    damping = np.full(shape + (1, 1), 1e-3)
    eye = np.eye(3 * _J)
    diagonal = np.diag(np.repeat(fidelity[:, 0], 3))
    for _ in range(MAX_STEPS):
        bone = _INCIDENCE @ x  # (..., 12, 3)
        norm = np.maximum(np.linalg.norm(bone, axis=-1, keepdims=True), 1e-9)
        u = bone / norm
        block = (stiffness * u[..., :, None] * u[..., None, :]).reshape(*shape, len(BONES), 9)
        hessian = (_PAIRS @ block).reshape(*shape, _J, _J, 3, 3).swapaxes(-3, -2).reshape(*shape, 3 * _J, 3 * _J)
        pull = stiffness * (norm - lengths) * u  # (..., 12, 3)
        gradient = fidelity * (x - p) + _INCIDENCE.T @ pull
        step = np.linalg.solve(hessian + diagonal + damping * eye, gradient.reshape(*shape, 3 * _J, 1))
        step = step.reshape(*shape, _J, 3)
        trial = x - step
        after = energy(trial)
        better = after <= current
        x = np.where(better[..., None, None], trial, x)
        current = np.where(better, after, current)
        damping = np.clip(np.where(better[..., None, None], damping / 4, damping * 8), 1e-9, 1e9)
        if np.abs(step).max() < TOLERANCE_M:  # taken or not, the steps left are below the tolerance
            break
    out = keypoints.clone()
    out[..., :_J, :] = torch.from_numpy(x).to(keypoints)
    for wrist, fingers in _FINGERS:
        out[..., fingers, :] = keypoints[..., fingers, :] + (out[..., wrist, :] - keypoints[..., wrist, :])[..., None, :]
    return out
