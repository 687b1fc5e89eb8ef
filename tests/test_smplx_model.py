"""SmplxBody on a synthetic model file in SMPL-X layout; the licensed files are never used.

The synthetic body is a T-pose stick figure (~1.78 m, Y up like SMPL-X) whose vertices
sit on per-joint limb segments, skinned rigidly to their joint. Six vertices placed
symmetrically around each joint make the regressor return that joint exactly, and the
fingertip vertex ids smplx selects sit at the fingertips.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("smplx")

import roma  # noqa: E402
from smplx.joint_names import JOINT_NAMES  # noqa: E402
from smplx.vertex_ids import vertex_ids as VERTEX_IDS  # noqa: E402

from body import skeleton  # noqa: E402
from body.models.smplx_model import NUM_JOINTS, TO_WORLD, SmplxBody  # noqa: E402

NUM_VERTS = 10475  # the real SMPL-X count; smplx selects vertex ids up to 9929
SMPLX_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
                 15, 15, 15, 20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38,
                 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53]  # fmt: skip

# Left side and midline, SMPL-X frame: x = the body's left, y up, z forward; metres.
BODY = {
    "pelvis": (0.0, 0.0, 0.0),
    "left_hip": (0.09, -0.08, 0.0),
    "spine1": (0.0, 0.11, 0.0),
    "left_knee": (0.1, -0.48, 0.0),
    "spine2": (0.0, 0.24, 0.0),
    "left_ankle": (0.1, -0.88, -0.02),
    "spine3": (0.0, 0.3, 0.0),
    "left_foot": (0.1, -0.95, 0.1),
    "neck": (0.0, 0.5, 0.0),
    "left_collar": (0.07, 0.42, 0.0),
    "head": (0.0, 0.6, 0.02),
    "left_shoulder": (0.18, 0.44, 0.0),
    "left_elbow": (0.44, 0.44, 0.0),
    "left_wrist": (0.68, 0.44, 0.0),
    "jaw": (0.0, 0.56, 0.05),
    "left_eye_smplhf": (0.03, 0.64, 0.08),
}
# finger: (offset of joint 1 from the wrist, direction, lengths 1->2, 2->3, 3->tip)
FINGERS = {
    "thumb": ((0.025, -0.01, 0.025), (0.6, 0.0, 0.8), (0.04, 0.032, 0.028)),
    "index": ((0.09, 0.0, 0.025), (1.0, 0.0, 0.0), (0.04, 0.025, 0.02)),
    "middle": ((0.095, 0.0, 0.0), (1.0, 0.0, 0.0), (0.045, 0.028, 0.022)),
    "ring": ((0.09, 0.0, -0.022), (1.0, 0.0, 0.0), (0.04, 0.026, 0.02)),
    "pinky": ((0.08, 0.0, -0.042), (1.0, 0.0, 0.0), (0.03, 0.02, 0.018)),
}
# Where the segment of a childless joint ends.
LEAF_ENDS = {
    "head": (0.0, 0.8, 0.02),
    "jaw": (0.0, 0.52, 0.09),
    "left_eye_smplhf": (0.03, 0.64, 0.092),
    "left_foot": (0.1, -0.955, 0.17),
}
RADII = {"pelvis": 0.13, "spine": 0.13, "hip": 0.08, "knee": 0.055, "ankle": 0.04,
         "foot": 0.03, "neck": 0.05, "collar": 0.06, "head": 0.09, "shoulder": 0.05,
         "elbow": 0.04, "wrist": 0.025, "jaw": 0.04, "eye": 0.01}  # fmt: skip


def _mirror(name: str, point) -> tuple[str, np.ndarray]:
    if not name.startswith("left_"):
        return name, np.asarray(point, dtype=float)
    return "right_" + name[5:], np.asarray(point, dtype=float) * (-1.0, 1.0, 1.0)


def _skeleton() -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(55, 3) joints in JOINT_NAMES order, leaf segment ends and fingertips by joint name."""
    points, ends, tips = dict(BODY), dict(LEAF_ENDS), {}
    wrist = np.asarray(BODY["left_wrist"])
    for finger, (offset, direction, lengths) in FINGERS.items():
        chain = wrist + offset + np.outer(np.cumsum((0.0,) + lengths), direction)
        points.update({f"left_{finger}{k + 1}": chain[k] for k in range(3)})
        tips[f"left_{finger}3"] = ends[f"left_{finger}3"] = chain[3]
    both = lambda table: dict(  # noqa: E731
        pair for name, p in table.items() for pair in ((name, np.asarray(p)), _mirror(name, p))
    )
    points, ends, tips = both(points), both(ends), both(tips)
    return np.stack([points[n] for n in JOINT_NAMES[:NUM_JOINTS]]), ends, tips


@dataclass(frozen=True)
class SyntheticSmplx:
    root: Path  # holds smplx/SMPLX_NEUTRAL.npz
    joints: np.ndarray  # (55, 3) rest joints, SMPL-X frame
    tips: dict[str, np.ndarray]  # fingertip positions by distal joint name
    v_template: np.ndarray  # (V, 3)


def write_synthetic_smplx(root: Path, seed: int = 0) -> SyntheticSmplx:
    rng = np.random.default_rng(seed)
    joints, ends, tips = _skeleton()
    names = JOINT_NAMES[:NUM_JOINTS]
    parents = np.array(SMPLX_PARENTS)
    start = joints
    end = np.stack(
        [ends[n] if n in ends else joints[parents == j].mean(0) for j, n in enumerate(names)]
    )
    radius = np.array([next((r for key, r in RADII.items() if key in n), 0.008) for n in names])

    owner = np.empty(NUM_VERTS, dtype=int)
    v = np.empty((NUM_VERTS, 3))
    # The fingertip vertices smplx reads, at the tips, on the distal finger joints.
    tip_ids = {
        f"{side}_{f}3": VERTEX_IDS["smplx"][side[0] + f]
        for side in ("left", "right")
        for f in FINGERS
    }
    fixed = np.array(list(tip_ids.values()))
    owner[fixed] = [names.index(n) for n in tip_ids]
    v[fixed] = [tips[n] for n in tip_ids]
    free = rng.permutation(np.setdiff1d(np.arange(NUM_VERTS), fixed))
    # Six vertices at joint +- r along each axis: their mean is the joint exactly.
    ring, free = free[: 6 * NUM_JOINTS].reshape(NUM_JOINTS, 6), free[6 * NUM_JOINTS :]
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    owner[ring] = np.arange(NUM_JOINTS)[:, None]
    v[ring] = joints[:, None] + 0.5 * radius[:, None, None] * axes
    # The rest on the limb surfaces, more on longer and thicker segments.
    length = np.linalg.norm(end - start, axis=1)
    p = length * radius + 1e-5
    owner[free] = rng.choice(NUM_JOINTS, size=len(free), p=p / p.sum())
    j = owner[free]
    axis = (end - start)[j] / length[j, None]
    normal = rng.normal(size=(len(free), 3))
    normal -= (normal * axis).sum(1, keepdims=True) * axis
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    along = rng.uniform(size=(len(free), 1))
    v[free] = start[j] + along * (end - start)[j] + radius[j, None] * normal

    j_regressor = np.zeros((NUM_JOINTS, NUM_VERTS))
    j_regressor[np.arange(NUM_JOINTS)[:, None], ring] = 1.0 / 6.0
    weights = np.eye(NUM_JOINTS)[owner]  # rigid skinning: one-hot rows
    # Triangles of consecutive vertices within each limb.
    groups = [np.flatnonzero(owner == k) for k in range(NUM_JOINTS)]
    faces = np.concatenate([np.stack([g[:-2], g[1:-1], g[2:]], 1) for g in groups])
    head_faces = np.flatnonzero(np.isin(faces[:, 0], groups[names.index("head")]))

    # beta0 scales the body about the pelvis (3 % per unit: the height direction);
    # 299 more shape and 100 expression directions are small noise.
    shapedirs = 1e-3 * rng.standard_normal((NUM_VERTS, 3, 400), dtype=np.float32)
    shapedirs[:, :, 0] = 0.03 * v
    q = np.linalg.qr(rng.normal(size=(2, 45, 45)))[0]
    path = root / "smplx" / "SMPLX_NEUTRAL.npz"
    path.parent.mkdir(parents=True)
    np.savez(
        path,
        v_template=v.astype(np.float32),
        f=faces.astype(np.int32),
        J_regressor=j_regressor.astype(np.float32),
        kintree_table=np.stack([SMPLX_PARENTS, np.arange(NUM_JOINTS)]).astype(np.int64),
        weights=weights.astype(np.float32),
        shapedirs=shapedirs,
        posedirs=1e-3 * rng.standard_normal((NUM_VERTS, 3, 9 * (NUM_JOINTS - 1)), dtype=np.float32),
        hands_componentsl=q[0],
        hands_componentsr=q[1],
        hands_meanl=rng.normal(0.0, 0.1, 45),
        hands_meanr=rng.normal(0.0, 0.1, 45),
        # 51 static face landmarks; no dynamic contour arrays, as in files without them.
        lmk_faces_idx=rng.choice(head_faces, 51).astype(np.int64),
        lmk_bary_coords=rng.dirichlet(np.ones(3), 51).astype(np.float32),
    )
    return SyntheticSmplx(root=root, joints=joints, tips=tips, v_template=v)


@pytest.fixture(scope="session")
def synthetic(tmp_path_factory) -> SyntheticSmplx:
    return write_synthetic_smplx(tmp_path_factory.mktemp("models"))


@pytest.fixture(scope="session")
def model(synthetic) -> SmplxBody:
    return SmplxBody(synthetic.root)


def _random_pose(model: SmplxBody, batch: int, scale: float = 0.3, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return roma.rotvec_to_rotmat(scale * torch.randn(batch, model.num_joints, 3, generator=g))


def _to_world(points: np.ndarray, synthetic: SyntheticSmplx) -> torch.Tensor:
    """SMPL-X-frame points of the zero shape -> Z-up world, rest mesh on the floor."""
    world = torch.as_tensor(points, dtype=torch.float32) @ TO_WORLD.T
    world[..., 2] -= float(synthetic.v_template[:, 1].min())
    return world


def test_loads_and_returns_batched_float32_keypoints_and_vertices(model):
    out = model(model.default_shape(2), _random_pose(model, 2))
    assert out.keypoints.shape == (2, skeleton.NUM_KEYPOINTS, 3)
    assert out.vertices.shape == (2, NUM_VERTS, 3)
    for x in (out.keypoints, out.vertices):
        assert x.dtype == torch.float32 and torch.isfinite(x).all()
    assert model.faces.dtype == torch.long and model.faces.shape[1] == 3
    assert model.shape_names == tuple(f"beta{i}" for i in range(10))
    assert model.joint_names == tuple(JOINT_NAMES[:55])


def test_loads_from_the_model_folder_and_from_the_file(synthetic):
    for path in (synthetic.root / "smplx", synthetic.root / "smplx" / "SMPLX_NEUTRAL.npz"):
        assert SmplxBody(path).keypoints(torch.zeros(1, 10)).shape == (1, 56, 3)


def test_rest_pose_stands_on_the_floor_z_up(model):
    shape = torch.tensor([[0.0] * 10, [2.0, 1.0, -1.0] + [0.5] * 7])
    out = model(shape)
    assert torch.allclose(out.vertices[..., 2].amin(-1), torch.zeros(2), atol=1e-5)
    assert torch.allclose(model.rest_vertices(shape), out.vertices, atol=1e-5)
    k = out.keypoints
    head, ankle = skeleton.INDEX["head"], skeleton.INDEX["left_ankle"]
    assert (k[:, head, 2] > k[:, ankle, 2] + 1.0).all()


def _smplx_name(keypoint: str) -> str:
    """Independent spelling of the 56 -> SMPL-X name table the model builds."""
    table = {"left_toe": "left_foot", "right_toe": "right_foot"}
    for side in ("left", "right"):
        for f, joints in skeleton.FINGER_JOINTS.items():
            table |= {f"{side}_{f}_{j}": f"{side}_{f}{k + 1}" for k, j in enumerate(joints[:3])}
    return table.get(keypoint, keypoint)


def test_keypoints_are_the_named_smplx_joints_and_fingertips(model, synthetic):
    names = list(JOINT_NAMES)
    expected = torch.stack([
        _to_world(synthetic.tips[n[:-4] + "3"], synthetic) if n.endswith("_tip")
        else _to_world(synthetic.joints[names.index(_smplx_name(n))], synthetic)
        for n in skeleton.KEYPOINT_NAMES
    ])  # fmt: skip
    assert torch.allclose(model.keypoints(model.default_shape())[0], expected, atol=1e-5)


def test_translation_moves_every_keypoint_by_that_vector(model):
    shape, pose = torch.randn(2, 10), _random_pose(model, 2)
    t = torch.tensor([[0.3, -1.2, 0.05], [2.0, 0.5, -0.1]])
    moved, still = model(shape, pose, t), model(shape, pose)
    for a, b in ((moved.keypoints, still.keypoints), (moved.vertices, still.vertices)):
        assert torch.allclose(a - b, t[:, None].expand_as(a), atol=1e-5)


def test_vertical_root_rotation_keeps_heights_and_distances_to_the_root(model, synthetic):
    pose = _random_pose(model, 1)
    pose[:, 0] = torch.eye(3)
    turned = pose.clone()
    turned[:, 0] = roma.rotvec_to_rotmat(torch.tensor([0.0, 0.0, 1.1]))
    k0, k1 = model.keypoints(model.default_shape(2), torch.cat([pose, turned]))
    root = _to_world(synthetic.joints[0], synthetic)
    assert torch.allclose(k1[:, 2], k0[:, 2], atol=1e-5)
    assert torch.allclose((k1 - root).norm(dim=-1), (k0 - root).norm(dim=-1), atol=1e-5)
    assert not torch.allclose(k1, k0, atol=1e-2)  # it did turn


def test_batch_of_one_broadcasts(model):
    shape, pose = torch.randn(1, 10), _random_pose(model, 3)
    out = model(shape, pose, torch.zeros(1, 3))
    assert out.keypoints.shape == (3, 56, 3)
    assert torch.allclose(out.keypoints[2], model(shape, pose[2:]).keypoints[0], atol=1e-6)


def test_gradients_flow_to_shape_and_pose(model):
    shape = torch.randn(2, 10, requires_grad=True)
    pose = _random_pose(model, 2).requires_grad_()
    out = model(shape, pose)
    g = torch.Generator().manual_seed(1)
    weights = torch.randn(out.keypoints.shape, generator=g)
    loss = (out.keypoints * weights).sum() + out.vertices.square().mean()
    loss.backward()
    for grad in (shape.grad, pose.grad):
        assert torch.isfinite(grad).all() and grad.abs().sum() > 0


def test_standing_height_and_bone_lengths_shapes(model):
    shape = torch.randn(3, 10)
    height = model.standing_height(shape)
    assert height.shape == (3,)
    assert ((1.4 < height) & (height < 2.1)).all()
    bones = model.bone_lengths(shape)
    assert bones.shape == (3, len(skeleton.BONES)) == (3, 52)
    assert (bones > 0).all()


def test_shape_for_height_reaches_targets_in_range_and_refuses_others(model):
    for target in (1.6, 1.85):
        shape = model.shape_for_height(target)
        assert abs(float(model.standing_height(shape)[0]) - target) < 1e-3
    with pytest.raises(ValueError):
        model.shape_for_height(3.0)


def test_missing_model_dir_says_where_it_looked_and_where_to_get_the_files(tmp_path):
    missing = tmp_path / "nowhere"
    with pytest.raises(FileNotFoundError) as err:
        SmplxBody(missing)
    message = str(err.value)
    assert str(missing / "SMPLX_NEUTRAL.npz") in message
    assert str(missing / "smplx" / "SMPLX_NEUTRAL.pkl") in message
    assert "smpl-x.is.tue.mpg.de" in message


def test_enrolment_fits_the_smplx_body_too(model, tmp_path):
    """The fit only needs the BodyModel interface: photos of an SMPL-X body in a known
    pose, its projected keypoints as sidecars, are fitted to within a few pixels."""
    import json

    from PIL import Image

    from enroll.fit import FitConfig, fit_photos
    from enroll.photos import load_photo

    with torch.no_grad():
        truth = model.keypoints(model.default_shape(), _random_pose(model, 2, scale=0.15, seed=3))
    truth = truth.double().numpy()
    f, width, height = 600.0, 480, 640
    for k, points in enumerate(truth):
        # a level camera 3.5 m in front (-Y) of the body, looking at its middle
        camera = np.stack([points[:, 0], -(points[:, 2] - 0.9), points[:, 1] + 3.5], axis=-1)
        uv = camera[:, :2] / camera[:, 2:] * f + [(width - 1) / 2, (height - 1) / 2]
        image = Image.new("RGB", (width, height), (90, 90, 90))
        exif = image.getexif()
        exif.get_ifd(0x8769).update({0x920A: 4.0, 0xA20E: f / 4.0 * 10, 0xA210: 3})
        image.save(tmp_path / f"p{k}.jpg", exif=exif)
        (tmp_path / f"p{k}.keypoints.json").write_text(json.dumps({"keypoints": np.c_[uv, np.ones(56)].tolist()}))
    photos = [load_photo(tmp_path / f"p{k}.jpg") for k in range(2)]
    start = fit_photos(model, photos, 1.78, config=FitConfig(iterations=1), progress=False)
    fit = fit_photos(model, photos, 1.78, config=FitConfig(iterations=300), progress=False)
    assert fit.residual_px.mean() < 0.5 * start.residual_px.mean() and fit.residual_px.mean() < 8.0
    assert fit.keypoints.shape == (2, 56, 3) and abs(fit.height_m - 1.78) < 0.02
