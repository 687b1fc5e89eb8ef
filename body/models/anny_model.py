"""Anny, the embedded default body model (PyPI `anny`, Apache-2.0; MakeHuman assets CC0).

Shape: Anny's six phenotype parameters in [0, 1] (`SHAPE_NAMES`). Gender 0 is male and
1 female; age 2/3 is Anny's "young adult" anchor (1/3 child, 1 old).

Pose: one rotation per Anny bone (104), in Anny's "local-ref" parameterisation: the
rotation of a bone relative to its parent, about its head, in world-aligned axes. The
identity pose is Anny's reference pose (upright, arms lowered), which this module
places on the floor. Anny faces -Y with its left side towards +X.

Keypoints: joint centres are posed bone heads; finger tips are fixed mesh vertices (the
most distal vertex of each distal phalanx). The joints-only path skins only the handful
of vertices it needs (tips, soles and crown) instead of the whole mesh.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import roma
import torch

from body import skeleton
from body.cache import anny_cache_dir
from body.models.base import BodyModel, BodyOutput

log = logging.getLogger(__name__)

SHAPE_NAMES = ("gender", "age", "muscle", "weight", "height", "proportions")
ADULT_AGE = 2.0 / 3.0
DEFAULT_SHAPE = {"gender": 0.5, "age": ADULT_AGE, "muscle": 0.5, "weight": 0.5, "height": 0.5, "proportions": 0.5}

_SIDE = {"left": "L", "right": "R"}
# Bones whose heads are the body keypoints; the toe (ball of foot) is the mean of the
# five metatarsophalangeal joints.
_BODY_BONES = {
    "head": ["head"],
    "neck": ["neck01"],
    "shoulder": ["upperarm01"],
    "elbow": ["lowerarm01"],
    "wrist": ["wrist"],
    "hip": ["upperleg01"],
    "knee": ["lowerleg01"],
    "ankle": ["foot"],
    "toe": [f"toe{k}-1" for k in range(1, 6)],
}
_FINGER_NUMBER = {"thumb": 1, "index": 2, "middle": 3, "ring": 4, "pinky": 5}
_THUMB_JOINT = {"cmc": 1, "mcp": 2, "ip": 3}
_FINGER_JOINT = {"mcp": 1, "pip": 2, "dip": 3}
# Vertices within this distance of the lowest (highest) point of the template stand in
# for the whole mesh when placing it on the floor (measuring its height).
_SOLE_MARGIN_M = 0.01
_MAX_SUBSETS = 8
_CROWN_MARGIN_M = 0.01


def _keypoint_bones(name: str) -> list[str]:
    """Anny bones whose mean head is a non-tip keypoint."""
    side, _, part = name.partition("_")
    if name in ("head", "neck"):
        return _BODY_BONES[name]
    s = _SIDE[side]
    if part in _BODY_BONES:
        return [f"{b}.{s}" for b in _BODY_BONES[part]]
    finger, joint = part.split("_")
    k = _FINGER_NUMBER[finger]
    j = (_THUMB_JOINT if finger == "thumb" else _FINGER_JOINT)[joint]
    return [f"finger{k}-{j}.{s}"]


def build_anny(cache_dir: Path | None = None):
    """The underlying `anny.Anny` model, built once into the cache.

    The first build takes about a minute and writes ~800 MB of intermediate files; only
    the compact file of this configuration is needed afterwards, so the others are
    removed once it exists.
    """
    import anny
    import anny.paths

    cache = Path(cache_dir) if cache_dir else anny_cache_dir()
    anny.paths.set_anny_cache_path(cache)
    before = set(cache.rglob("*.safetensors")) if cache.exists() else set()
    if not any(p.name.startswith("build_compact_model_data") for p in before):
        log.warning("building the Anny body model into %s (about a minute, once)", cache)
    model = anny.Anny(skinning_method="lbs")
    created = set(cache.rglob("*.safetensors")) - before
    if any(p.name.startswith("build_compact_model_data") for p in created):
        for p in created:
            if not p.name.startswith("build_compact_model_data"):
                p.unlink()
    if tuple(model.phenotype_labels) != SHAPE_NAMES:
        raise RuntimeError(f"unexpected Anny phenotypes {model.phenotype_labels}")
    return model


@dataclass(frozen=True)
class _ShapeState:
    coeffs: torch.Tensor  # (S, K) blendshape coefficients
    rest_bones: torch.Tensor  # (S, J, 4, 4)
    rest_landmarks: torch.Tensor  # (S, L, 3) rest vertices of the landmarks
    reference_heads: torch.Tensor  # (S, J, 3) bone heads in the identity pose, root at the origin
    floor: torch.Tensor  # (S,) the lift that puts the identity pose's soles on z = 0
    height: torch.Tensor  # (S,) standing height


class AnnyBody(BodyModel):
    name = "anny"
    shape_names = SHAPE_NAMES
    height_parameter = "height"

    def __init__(self, cache_dir: Path | None = None) -> None:
        super().__init__()
        self.anny = build_anny(cache_dir).float().eval()
        for p in self.anny.parameters():
            p.requires_grad_(False)
        self.joint_names = tuple(self.anny.bone_labels)
        self._subsets: dict = {}
        self._shape_states: dict = {}
        self._no_local_changes = torch.zeros(1, 0)
        self.register_buffer("_faces", self.anny.get_triangular_faces().long(), persistent=False)

        bones = {b: i for i, b in enumerate(self.joint_names)}
        tips = [n for n in skeleton.KEYPOINT_NAMES if n.endswith("_tip")]
        coeffs = self._shape_coeffs(self.default_shape())
        transforms, bone_poses = self._kinematics(self._rest_bones(coeffs), self.identity_pose())
        reference = self._skin(self._rest_vertices(coeffs), transforms)[0]
        heads = bone_poses[0, :, :3, 3]
        tip_vertices = [self._tip_vertex(n, bones, heads, reference) for n in tips]
        z = reference[:, 2]
        soles = torch.nonzero(z < z.min() + _SOLE_MARGIN_M).squeeze(1)
        crown = torch.nonzero(z > z.max() - _CROWN_MARGIN_M).squeeze(1)
        self.register_buffer("_landmarks", torch.cat([torch.tensor(tip_vertices), soles, crown]), persistent=False)
        self._tips = slice(0, len(tips))
        self._soles = slice(len(tips), len(tips) + len(soles))
        self._crown = slice(len(tips) + len(soles), len(self._landmarks))
        self.register_buffer("_left_sole", reference[soles, 0] > 0, persistent=False)
        self._head = bones["head"]

        # keypoints = mixing @ [posed bone heads ; posed tip vertices]
        mixing = torch.zeros(skeleton.NUM_KEYPOINTS, len(self.joint_names) + len(tips))
        for i, n in enumerate(skeleton.KEYPOINT_NAMES):
            if n in tips:
                mixing[i, len(self.joint_names) + tips.index(n)] = 1.0
            else:
                sources = _keypoint_bones(n)
                for b in sources:
                    mixing[i, bones[b]] = 1.0 / len(sources)
        self.register_buffer("_mixing", mixing, persistent=False)

    # -- the interface -------------------------------------------------------------

    @property
    def faces(self) -> torch.Tensor:
        return self._faces

    def default_shape(self, batch_size: int = 1) -> torch.Tensor:
        values = torch.tensor([DEFAULT_SHAPE[n] for n in SHAPE_NAMES], device=self._faces.device)
        return values.expand(batch_size, -1).clone()

    def shape_from_phenotype(self, batch_size: int = 1, **phenotype: float) -> torch.Tensor:
        """(B, 6) from named phenotype values; unnamed ones take `DEFAULT_SHAPE`."""
        unknown = set(phenotype) - set(SHAPE_NAMES)
        if unknown:
            raise ValueError(f"unknown Anny phenotype {sorted(unknown)}; expected {SHAPE_NAMES}")
        values = [phenotype.get(n, DEFAULT_SHAPE[n]) for n in SHAPE_NAMES]
        return torch.tensor(values, device=self.device).expand(batch_size, -1).clone()

    def sample_shape(self, seed: int, gender: float | None = None) -> torch.Tensor:
        """(1, 6) a reproducible random adult: male or female (unless `gender` is given),
        age from young adult to middle age, muscle, weight and proportions spread around
        the average. Height stays average; `shape_for_height` sets it."""
        u = torch.rand(5, generator=torch.Generator().manual_seed(seed), dtype=torch.float64).tolist()
        return self.shape_from_phenotype(
            gender=float(u[0] < 0.5) if gender is None else gender,
            age=ADULT_AGE + 0.15 * u[1],
            muscle=0.2 + 0.6 * u[2],
            weight=0.2 + 0.6 * u[3],
            proportions=0.2 + 0.6 * u[4],
        )

    def forward(self, shape, pose=None, translation=None, *, with_vertices=True, vertex_ids=None,
                with_soles=False, with_height=False) -> BodyOutput:
        """See `BodyModel.forward`; `with_soles` adds each foot's lowest sole height,
        `with_height` the standing height of each shape (as `standing_height`, without a
        second kinematic pass)."""
        state = self._shape_state(shape)
        coeffs, rest_bones, rest_landmarks = state.coeffs, state.rest_bones, state.rest_landmarks
        pose = self.identity_pose(len(coeffs)) if pose is None else pose
        batch = max(len(coeffs), pose.shape[0])
        # The root stays at the origin and everything is shifted after, since a root
        # translation moves the whole body rigidly; the shape's floor offset is cached.
        transforms, bone_poses = self._kinematics(rest_bones, pose)
        offset = torch.zeros(batch, 3, dtype=coeffs.dtype, device=coeffs.device)
        offset[:, 2] = state.floor
        if translation is not None:
            offset = offset + translation
        if with_vertices and vertex_ids is not None:
            vertices = self._skin(self._rest_vertices(coeffs, vertex_ids), transforms, vertex_ids) + offset[:, None]
            tips = self._skin(rest_landmarks[:, self._tips], transforms, self._landmarks[self._tips])
        elif with_vertices:
            vertices = self._skin(self._rest_vertices(coeffs), transforms)
            tips = vertices[:, self._landmarks[self._tips]]
            vertices = vertices + offset[:, None]
        else:
            vertices = None
            tips = self._skin(rest_landmarks[:, self._tips], transforms, self._landmarks[self._tips])
        sources = torch.cat([bone_poses[..., :3, 3], tips], dim=1)
        keypoints = torch.einsum("kj,bjd->bkd", self._mixing, sources) + offset[:, None]
        head = bone_poses[:, self._head].clone()
        head[:, :3, :3] = head[:, :3, :3] @ self.anny.reference_bone_orientations[self._head].T
        head[:, :3, 3] += offset
        sole_heights = None
        if with_soles:
            ids = self._landmarks[self._soles]
            z = self._skin(rest_landmarks[:, self._soles], transforms, ids)[..., 2] + offset[:, 2:]
            inf = torch.full_like(z, torch.inf)
            sole_heights = torch.stack(
                [torch.where(self._left_sole, z, inf).amin(1), torch.where(self._left_sole, inf, z).amin(1)], dim=1
            )
        height = state.height.clone() if with_height else None
        return BodyOutput(keypoints=keypoints, vertices=vertices, head_pose=head, sole_heights=sole_heights,
                          standing_height=height)

    def rest_vertices(self, shape: torch.Tensor) -> torch.Tensor:
        return self.forward(shape).vertices

    def reference_bone_heads(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, 6) -> (B, J, 3) every bone's head in the identity pose, root at the origin."""
        return self._shape_state(shape).reference_heads.clone()

    def standing_height(self, shape: torch.Tensor) -> torch.Tensor:
        return self._shape_state(shape).height.clone()

    # -- internals -----------------------------------------------------------------

    def _shape_state(self, shape: torch.Tensor) -> _ShapeState:
        """What a shape fixes before any pose, cached for the last few shapes that carry
        no gradient: a motion of one identity is posed chunk by chunk, and the fits that
        optimise a shape pass one that needs its gradient (never cached)."""
        if shape.requires_grad:
            return self._compute_shape_state(shape)
        key = (shape.dtype, shape.device, tuple(shape.shape), shape.detach().cpu().numpy().tobytes())
        if key not in self._shape_states:
            if len(self._shape_states) >= _MAX_SUBSETS:
                self._shape_states.pop(next(iter(self._shape_states)))
            self._shape_states[key] = self._compute_shape_state(shape)
        return self._shape_states[key]

    def _compute_shape_state(self, shape: torch.Tensor) -> _ShapeState:
        coeffs = self._shape_coeffs(shape)
        rest_bones = self._rest_bones(coeffs)
        rest_landmarks = self._rest_vertices(coeffs, self._landmarks)
        reference, bone_poses = self._kinematics(rest_bones, self.identity_pose())
        # crown and soles bound the mesh, so their skinned vertices give its full extent
        z = self._skin(rest_landmarks, reference, self._landmarks)[..., 2]
        floor = z[:, self._soles].amin(dim=1)
        return _ShapeState(coeffs, rest_bones, rest_landmarks, bone_poses[..., :3, 3], -floor,
                           z[:, self._crown].amax(dim=1) - floor)

    def _shape_coeffs(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, 6) phenotypes -> (B, K) Anny blendshape coefficients."""
        if shape.ndim != 2 or shape.shape[1] != len(SHAPE_NAMES):
            raise ValueError(f"Anny shape must be (B, {len(SHAPE_NAMES)}), got {tuple(shape.shape)}")
        none = shape.new_zeros(shape.shape[0], 0)
        return self.anny._get_phenotype_blendshape_coefficients(shape, none, none)

    def _rest_bones(self, coeffs: torch.Tensor) -> torch.Tensor:
        """(B, K) -> (B, J, 4, 4) rest bone poses (Anny's cached-orientation rest model)."""
        a = self.anny
        heads = a.template_bone_heads[None] + torch.einsum("ba,akd->bkd", coeffs, a.bone_heads_blendshapes)
        m = a.bone_template_orientation_matrices[None] + torch.einsum(
            "ba,akij->bkij", coeffs, a.bone_orientation_blendshapes
        )
        rotations = roma.special_procrustes(m)
        if a.root_identity_orientation:
            eye = torch.eye(3, dtype=m.dtype, device=m.device).expand(m.shape[0], 1, 3, 3)
            rotations = torch.cat([eye, rotations[:, 1:]], dim=1)
        return roma.Rigid(rotations, heads).to_homogeneous()

    def _subset(self, ids: torch.Tensor | None):
        """Template, blendshapes, skinning weights and the bones they use, of the
        vertices `ids` (all when None). Gathering from the (K, V, 3) blendshapes is
        slower than the rest of a forward pass, so the few subsets in use (landmarks,
        fitting points) are kept; their weights keep only the bones that move them."""
        a = self.anny
        if ids is None:
            return a.template_vertices, a.blendshapes, a.dense_vertex_bone_weights, slice(None)
        key = (ids.device, ids.cpu().numpy().tobytes())
        if key not in self._subsets:
            if len(self._subsets) >= _MAX_SUBSETS:
                self._subsets.pop(next(iter(self._subsets)))
            weights = a.dense_vertex_bone_weights[ids]
            bones = torch.nonzero(weights.sum(0) > 0).squeeze(1)
            self._subsets[key] = (a.template_vertices[ids], a.blendshapes[:, ids].contiguous(),
                                  weights[:, bones].contiguous(), bones)
        return self._subsets[key]

    def _rest_vertices(self, coeffs: torch.Tensor, ids: torch.Tensor | None = None) -> torch.Tensor:
        """(B, K) -> (B, V, 3) rest-shape vertices, all of them or `ids`."""
        template, blend, _, _ = self._subset(ids)
        return template[None] + torch.einsum("ba,avd->bvd", coeffs, blend)

    def _kinematics(self, rest_bones: torch.Tensor, pose: torch.Tensor):
        """(B, J, 4, 4), (B, J, 3, 3) -> skinning transforms and posed bone poses, both
        (B, J, 4, 4), with the root head at the origin; a batch of 1 broadcasts.

        Anny's forward kinematics in its 'local-ref' parameterisation (see
        `anny.utils.kinematics.forward_kinematic`) with rotations and translations
        chained apart by `torch.matmul`: the same numbers, several times faster on a CPU
        than its broadcast sums (a test holds the two to each other)."""
        if pose.ndim != 4 or pose.shape[1:] != (len(self.joint_names), 3, 3):
            raise ValueError(f"Anny pose must be (B, {len(self.joint_names)}, 3, 3), got {tuple(pose.shape)}")
        levels, (local, order, inverse, parent) = self.anny.kinematic_chain_levels, self.anny.kinematic_chain_indices
        R, h = rest_bones[..., :3, :3], rest_bones[..., :3, 3]
        U = self.anny.reference_bone_orientations.to(R.dtype)
        # each head's offset from its parent's, carried into the parent's reference orientation
        A = torch.cat([torch.eye(3, dtype=R.dtype).expand_as(R[:, :1]), U[1:] @ R[:, 1:].transpose(-1, -2)], 1)
        q = (A[:, parent] @ (h - h[:, parent])[..., None])[..., 0]
        U_pt = U[parent].transpose(-1, -2)
        K_rot = (U_pt @ pose @ U)[:, order]  # W_c = W_p K_c, K_c = [U_p^T D_c U_c | U_p^T q_c]
        K_t = (U_pt @ q[..., None])[:, order]
        W_rot = [(U[0].T @ pose[:, 0] @ U[0])[:, None]]
        W_t = [R.new_zeros(max(R.shape[0], pose.shape[0]), 1, 3)]
        for first, last in levels[1:]:
            parent_rot = W_rot[-1][:, local[first:last]]
            W_t.append(W_t[-1][:, local[first:last]] + (parent_rot @ K_t[:, first:last])[..., 0])
            W_rot.append(parent_rot @ K_rot[:, first:last])
        W_rot, W_t = torch.cat(W_rot, 1)[:, inverse], torch.cat(W_t, 1)[:, inverse]
        T_rot = W_rot @ R.transpose(-1, -2)  # skinning: T_c = W_c P_c^-1
        T_t = W_t - (T_rot @ h[..., None])[..., 0]
        return roma.Rigid(T_rot, T_t).to_homogeneous(), roma.Rigid(W_rot, W_t).to_homogeneous()

    def _skin(self, rest_vertices: torch.Tensor, transforms: torch.Tensor, ids: torch.Tensor | None = None):
        """Linear blend skinning of (B, V, 3) rest vertices (all of them, or `ids`)."""
        _, _, weights, bones = self._subset(ids)
        used = transforms[:, bones, :3, :]
        blend = torch.matmul(weights, used.reshape(*used.shape[:2], 12)).view(used.shape[0], -1, 3, 4)
        return (blend[..., :3] @ rest_vertices[..., None])[..., 0] + blend[..., 3]

    def _tip_vertex(self, name: str, bones: dict[str, int], heads: torch.Tensor, vertices: torch.Tensor) -> int:
        """The vertex of a distal phalanx that lies furthest along the finger."""
        side, finger, _ = name.split("_")
        k, s = _FINGER_NUMBER[finger], _SIDE[side]
        distal, middle = bones[f"finger{k}-3.{s}"], bones[f"finger{k}-2.{s}"]
        direction = heads[distal] - heads[middle]
        owned = torch.nonzero(self.anny.dense_vertex_bone_weights.argmax(dim=1) == distal).squeeze(1)
        reach = (vertices[owned] - heads[distal]) @ direction
        return int(owned[reach.argmax()])
