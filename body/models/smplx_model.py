"""SMPL-X behind the `BodyModel` interface, from the user's own licensed model files.

SMPL-X is Y up with the body facing +Z; the project is Z up. The fixed rotation
(x, y, z) -> (x, -z, y) takes one to the other (the body then faces -Y), and a vertical
shift per shape puts the lowest vertex of the rest mesh on the floor z = 0.

Pose convention: joints 1..54 are SMPL-X's own local rotations (as in SMPL-X pose data);
joint 0, the global orientation, is a rotation in the Z-up world about the root (pelvis),
so a rotation about world Z turns the body on the spot. To use a native SMPL-X
`global_orient` G, pass `TO_WORLD @ G @ TO_WORLD.T`.
"""

from __future__ import annotations

from pathlib import Path

import smplx
import torch
from smplx.joint_names import JOINT_NAMES
from smplx.lbs import blend_shapes

from body import skeleton
from body.models.base import BodyModel, BodyOutput

# SMPL-X frame (Y up) -> project world (Z up): keeps +X, maps +Y to +Z.
TO_WORLD = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

GENDERS = ("neutral", "male", "female")
NUM_JOINTS = 55  # articulated SMPL-X joints: pelvis, 21 body, jaw, 2 eyes, 2 x 15 finger
LICENCE_HINT = (
    "SMPL-X is licensed and not shipped with this toolkit: register at "
    "https://smpl-x.is.tue.mpg.de, download the model files (SMPLX_NEUTRAL.npz, ...) "
    "yourself and point --model-dir at their folder."
)


def smplx_joint_name(keypoint: str) -> str:
    """The SMPL-X joint (smplx.joint_names) that gives one of the 56 keypoints."""
    side, _, part = keypoint.partition("_")
    finger, _, joint = part.partition("_")
    if finger in skeleton.FINGERS:
        # Proximal..distal are `{finger}1..3`; the tip is the fingertip vertex `{finger}`.
        return f"{side}_{finger}" + ("1", "2", "3", "")[skeleton.FINGER_JOINTS[finger].index(joint)]
    if part == "toe":
        return f"{side}_foot"  # SMPL-X's foot joint sits at the ball of the foot
    return keypoint


def find_model_file(model_dir: str | Path, gender: str) -> Path:
    """`model_dir` itself if a file, else `SMPLX_{GENDER}.npz|.pkl` in it or its `smplx/`."""
    root = Path(model_dir).expanduser()
    if root.is_file():
        return root
    names = [f"SMPLX_{gender.upper()}.{ext}" for ext in ("npz", "pkl")]
    tried = [folder / name for folder in (root, root / "smplx") for name in names]
    for path in tried:
        if path.is_file():
            return path
    raise FileNotFoundError(
        f"no SMPL-X model file found; tried {', '.join(map(str, tried))}. {LICENCE_HINT}"
    )


class SmplxBody(BodyModel):
    name = "smplx"
    joint_names = tuple(JOINT_NAMES[:NUM_JOINTS])
    height_parameter = "beta0"
    # betas are in standard deviations; +-5 spans every plausible adult.
    height_parameter_range = (-5.0, 5.0)

    def __init__(self, model_dir: str | Path, gender: str = "neutral", num_betas: int = 10):
        super().__init__()
        if gender not in GENDERS:
            raise ValueError(f"gender must be one of {GENDERS}, got {gender!r}")
        path = find_model_file(model_dir, gender)
        # The Layer variant takes rotation matrices and defaults every input to identity /
        # zero; without face contour it needs no dynamic landmark arrays in the file.
        self.layer = smplx.SMPLXLayer(
            str(path),
            ext=path.suffix.lstrip("."),
            gender=gender,
            num_betas=num_betas,
            use_pca=False,
            flat_hand_mean=True,
            use_face_contour=False,
            dtype=torch.float32,
        )
        if self.layer.num_betas != num_betas:
            raise ValueError(
                f"{path} has only {self.layer.num_betas} shape components, {num_betas} asked for"
            )
        self.shape_names = tuple(f"beta{i}" for i in range(num_betas))

        # Fingertips come from fixed vertex ids: a mesh of another topology cannot serve.
        extra = self.layer.vertex_joint_selector.extra_joints_idxs
        num_verts = self.layer.v_template.shape[0]
        if int(extra.max()) >= num_verts:
            raise ValueError(f"{path} has {num_verts} vertices: not an SMPL-X mesh")
        index = [JOINT_NAMES.index(smplx_joint_name(k)) for k in skeleton.KEYPOINT_NAMES]
        num_regressed = self.layer.J_regressor.shape[0]
        assert num_regressed == NUM_JOINTS, f"{path}: {num_regressed} joints, not {NUM_JOINTS}"
        # joints output = regressed joints, then the vertex-selected ones, then landmarks.
        assert max(index) < num_regressed + len(extra), "smplx output lacks the fingertips"

        self.register_buffer("keypoint_index", torch.tensor(index), persistent=False)
        self.register_buffer("to_world", TO_WORLD.clone(), persistent=False)

    @property
    def faces(self) -> torch.Tensor:
        return self.layer.faces_tensor

    def default_shape(self, batch_size: int = 1) -> torch.Tensor:
        return torch.zeros(batch_size, len(self.shape_names), device=self.device)

    def _floor_offset(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, S) -> (B, 1, 3) shift putting the rest mesh's lowest vertex on z = 0."""
        # Native y becomes world z; only that column of the rest mesh is needed.
        rest_y = self.layer.v_template[:, 1] + shape @ self.layer.shapedirs[:, 1, :].T
        offset = torch.zeros(len(shape), 1, 3, device=shape.device, dtype=shape.dtype)
        offset[:, 0, 2] = -rest_y.amin(dim=-1)
        return offset

    def _place(self, points: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) native points -> Z-up world, feet of the rest mesh on the floor."""
        return points @ self.to_world.T + offset

    def rest_vertices(self, shape: torch.Tensor) -> torch.Tensor:
        # The identity pose leaves the shaped template as is: no skinning needed.
        native = self.layer.v_template + blend_shapes(shape, self.layer.shapedirs)
        return self._place(native, self._floor_offset(shape))

    def forward(
        self,
        shape: torch.Tensor,
        pose: torch.Tensor | None = None,
        translation: torch.Tensor | None = None,
        *,
        with_vertices: bool = True,
        vertex_ids: torch.Tensor | None = None,
    ) -> BodyOutput:
        """(B, S), (B, 55, 3, 3), (B, 3) -> keypoints (B, 56, 3), vertices (B, V, 3).

        SMPL-X has no joints-only path: `with_vertices=False` skins the mesh all the
        same and only drops it from the output.
        """
        batch = max(len(x) for x in (shape, pose, translation) if x is not None)
        shape = shape.expand(batch, -1)
        pose = self.identity_pose(batch) if pose is None else pose.expand(batch, -1, -1, -1)
        # Joint 0 is a world-frame rotation; smplx applies it in its own frame.
        root = self.to_world.T @ pose[:, :1] @ self.to_world
        nb, nh = self.layer.NUM_BODY_JOINTS, self.layer.NUM_HAND_JOINTS
        body, jaw, leye, reye, lhand, rhand = pose[:, 1:].split((nb, 1, 1, 1, nh, nh), dim=1)
        out = self.layer(
            betas=shape,
            global_orient=root,
            body_pose=body,
            jaw_pose=jaw,
            leye_pose=leye,
            reye_pose=reye,
            left_hand_pose=lhand,
            right_hand_pose=rhand,
            return_verts=with_vertices,
        )
        offset = self._floor_offset(shape)
        if translation is not None:
            offset = offset + translation.expand(batch, -1)[:, None]
        keypoints = self._place(out.joints[:, self.keypoint_index], offset)
        vertices = self._place(out.vertices, offset) if with_vertices else None
        if vertices is not None and vertex_ids is not None:
            vertices = vertices[:, vertex_ids]
        return BodyOutput(keypoints=keypoints, vertices=vertices)
