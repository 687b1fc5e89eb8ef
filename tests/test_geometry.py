import roma
import torch

from body import geometry


def test_6d_round_trip_recovers_rotations():
    r = roma.random_rotmat(100, dtype=torch.float64)
    assert torch.allclose(geometry.sixd_to_rotmat(geometry.rotmat_to_6d(r)), r, atol=1e-12)


def test_procrustes_recovers_a_similarity_transform():
    torch.manual_seed(0)
    x = torch.randn(8, 30, 3, dtype=torch.float64)
    r = roma.random_rotmat(8, dtype=torch.float64)
    s = torch.rand(8, dtype=torch.float64) + 0.5
    t = torch.randn(8, 3, dtype=torch.float64)
    y = s[:, None, None] * x @ r.transpose(-1, -2) + t[:, None]
    r_hat, t_hat, s_hat = geometry.procrustes(x, y)
    assert torch.allclose(r_hat, r, atol=1e-9) and torch.allclose(s_hat, s) and torch.allclose(t_hat, t)
    assert torch.allclose(geometry.procrustes_align(x, y), y, atol=1e-9)


def test_rigid_transform_inverse_and_application():
    r, t = roma.random_rotmat(4, dtype=torch.float64), torch.randn(4, 3, dtype=torch.float64)
    m = geometry.rigid_matrix(r, t)
    p = torch.randn(4, 10, 3, dtype=torch.float64)
    back = geometry.apply_transform(geometry.invert_transform(m), geometry.apply_transform(m, p))
    assert torch.allclose(back, p, atol=1e-12)


def test_heading_rotation_turns_forward_onto_minus_y_about_the_vertical():
    forward = torch.tensor([[1.0, 0, 0], [0, 1, 0], [1, 1, 0.5]], dtype=torch.float64)
    rot = geometry.heading_rotation(forward)
    turned = (rot @ forward[..., None])[..., 0]
    assert torch.allclose(turned[:, 0], torch.zeros(3, dtype=torch.float64), atol=1e-12)
    assert (turned[:, 1] < 0).all() and torch.allclose(turned[:, 2], forward[:, 2])


def test_the_ray_rotation_turns_the_optical_axis_onto_each_ray():
    rays = torch.tensor([[0.3, -0.2, 1.0], [0.0, 0.0, 2.0], [-0.9, 0.1, 0.4]], dtype=torch.float64)
    r = geometry.ray_rotation(rays)
    assert torch.allclose(r @ torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64),
                          torch.nn.functional.normalize(rays, dim=-1))
    assert torch.allclose(r @ r.transpose(-1, -2), torch.eye(3, dtype=torch.float64).expand(3, 3, 3))
    assert torch.allclose(torch.linalg.det(r), torch.ones(3, dtype=torch.float64))
    assert torch.allclose(r[1], torch.eye(3, dtype=torch.float64))  # already on the axis
