"""How L_depth pulls the fitted surface towards the photo's relative depth."""

import torch

from enroll.fit import FitConfig, _depth_loss


def _pull(error_m: float) -> float:
    """The gradient of L_depth on one surface point `error_m` off in depth, among 20 that fit."""
    truth = torch.linspace(2.0, 2.4, 20)[None]
    z = truth.clone()
    z[0, 0] += error_m
    z.requires_grad_(True)
    mask = torch.ones_like(truth, dtype=torch.bool)
    loss = _depth_loss(z, truth, mask, torch.ones(1), torch.zeros(1), FitConfig().depth_sigma_cm)
    loss.backward()
    return float(z.grad[0, 0])


def test_a_limb_half_a_metre_off_in_depth_is_pulled_back_harder_than_one_a_few_cm_off():
    # a limb reaching forward where the photo shows it raised sideways is tens of cm off;
    # a robust loss too narrow for that leaves it where it is
    assert _pull(0.5) > _pull(0.05) > 0.0
