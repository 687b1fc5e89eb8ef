"""The enrolment fit: one body shape shared by all photos of a person, and per photo a
pose, orientation and camera placement, from 2D keypoints, a 3D cue, relative depth, the
regulariser and the given height (paper Sec. 3.4, with a 3D-cue and a posture term):

    L_opt = L_2D + 1 L_3D + 100 L_depth + 300 L_reg + 10 L_posture + 1 L_height

Units (ours; they make the paper's weights balance):
- L_2D: per photo, the score-weighted sum over keypoints of the Geman-McClure robust
  squared reprojection error in pixels; mean over photos.
- L_3D: per photo, the same over the body keypoints for the front-end's 3D landmarks
  (`Photo.landmarks3d`), against the fitted body in the camera's frame after matching
  their centres and sizes (so only the shape of the pose and its orientation to the
  camera count). The residual is converted to pixels at the body's distance, so that its
  weight against L_2D does not depend on the photo's resolution.
- L_depth: per photo, the Geman-McClure robust squared difference in cm between the
  fitted depth of visible surface points and the estimated relative depth there, after
  solving that photo's scale and shift (`_depth_alignment`); mean over points and photos.
- L_reg: squared deviations from the prior's joint rotations in units of their spread
  (`enroll.body_prior`): mean over the pose parameters of each photo (mean over photos),
  plus the camera's pitch and roll, plus the mean over the shape parameters other than
  height (height is L_height's).
- L_posture: the negative log-likelihood of each photo's posture under the prior's
  Gaussian mixture learnt from real motion capture; mean over photos.
- L_height: (fitted standing height - given height)^2 in mm^2.

Geometry: the body stands in a Z-up world; each photo's camera looks along +Y with its
own pitch and roll, and a free translation. The root rotation is a free heading times a
regularised tilt, so the camera pitch and the body's lean share the image's tilt.

Start: each photo is fitted from `starts` headings (facing the camera, its left, away,
its right; the first from the 2D left-right order of the detected joints) for
`start_iterations`, and the best of them per photo is kept. Optimised with AdamW (weight
decay 0: decay would pull the camera onto the body), learning rate 5e-3 decayed
exponentially.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np
import roma
import torch

from body import skeleton
from enroll.body_prior import BodyPrior, posture_features, yaw_matrix
from enroll.photos import Photo

# world -> camera for a level camera looking along +Y: x right, y down, z forward
_LEVEL = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class FitConfig:
    iterations: int = 1000  # after the starts; 10 photos enrol in about 15 s on 2 cores
    learning_rate: float = 5e-3
    lr_decay: float = 0.00023  # per iteration
    w_2d: float = 1.0
    w_3d: float = 1.0
    w_depth: float = 100.0
    w_reg: float = 300.0
    w_posture: float = 10.0
    w_height: float = 1.0
    robust_sigma_px: float = 40.0  # Geman-McClure scale of L_2D and L_3D
    depth_sigma_cm: float = 100.0  # ... and of L_depth: wide, because a limb placed wrongly
    # in depth (reaching forward where it is raised sideways) is tens of cm off, and a
    # narrower robust loss gives such points no gradient, so the fit never moves the limb back
    # (python -m benchmarks.enrolled_exemplars --split val --max-clips 8, with and without
    # --set depth_sigma_cm=10)
    alignment_sigma_cm: float = 3.0  # outlier scale when aligning a photo's depth estimate
    alignment_until: float = 0.5  # share of the iterations after which each photo's depth
    # scale and shift stay fixed: re-aligning to an ever better fit would let the body's
    # extent in depth and the scale drift together
    depth_from: float = 0.2  # share of the iterations fitted without L_depth: the scale and
    # shift of a photo's depth are only meaningful once the body is on the person
    surface_points: int = 800  # mesh vertices that carry L_depth
    visibility_every: int = 100  # iterations between updates of their visibility and of
    # each photo's depth scale and shift (held fixed in between)
    visibility_cell_px: float = 6.0
    visibility_tolerance_m: float = 0.03
    pitch_std_rad: float = 0.35  # camera pitch spread in L_reg
    roll_std_rad: float = 0.1  # ... and roll: photos are mostly held level
    shape_every: int = 4  # iterations per update of the shape: a shape's blend shapes and
    # rest skeleton cost as much as posing all photos, and it changes slowly
    starts: int = 4  # starting headings per photo
    start_iterations: int = 200
    seed: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FitResult:
    shape: torch.Tensor  # (1, S)
    rotations: torch.Tensor  # (N, J, 3, 3) world pose per photo, root = heading x tilt
    keypoints: torch.Tensor  # (N, 56, 3) world, the rest pose's floor at z = 0
    projected: torch.Tensor  # (N, 56, 2) fitted keypoints in each photo, pixels
    residual_px: np.ndarray  # (N,) score-weighted mean 2D error per photo
    height_m: float  # fitted standing height
    losses: dict[str, float]  # final loss terms


def _geman_mcclure(squared: torch.Tensor, sigma: float) -> torch.Tensor:
    return squared * sigma**2 / (squared + sigma**2)


def _axis_matrix(angle: torch.Tensor, axis: int) -> torch.Tensor:
    """(N,) -> (N, 3, 3) rotation about the camera's x (0) or z (2) axis."""
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    if axis == 0:
        rows = [one, zero, zero, zero, c, -s, zero, s, c]
    else:
        rows = [c, -s, zero, s, c, zero, zero, zero, one]
    return torch.stack(rows, dim=-1).unflatten(-1, (3, 3))


class _Problem(torch.nn.Module):
    """The parameters of one person's fit and the world -> image mapping. Rows are fit
    candidates: a photo (or one of its starting headings) each."""

    def __init__(self, body, intrinsics: torch.Tensor, prior: BodyPrior, height_m: float) -> None:
        super().__init__()
        t = prior.tensors()
        n, j = len(intrinsics), body.num_joints
        self.body = body
        self.prior = prior
        self.register_buffer("pose_mean", t["pose_mean"])
        self.register_buffer("pose_std", t["pose_std"])
        self.register_buffer("shape_mean", t["shape_mean"])
        shape_std = t["shape_std"].clone()
        shape_std[body.shape_names.index(body.height_parameter)] = float("inf")  # L_height's
        self.register_buffer("shape_std", shape_std)
        start = body.shape_for_height(height_m, t["shape_mean"][None])
        self.shape = torch.nn.Parameter(start.clone())
        self.pose = torch.nn.Parameter(t["pose_mean"].expand(n, j, 3).clone())  # row 0: root tilt
        self.heading = torch.nn.Parameter(torch.zeros(n))
        self.pitch = torch.nn.Parameter(torch.zeros(n))
        self.roll = torch.nn.Parameter(torch.zeros(n))
        self.translation = torch.nn.Parameter(torch.zeros(n, 3))
        self.register_buffer("focal", intrinsics[:, :2].clone())
        self.register_buffer("centre", intrinsics[:, 2:].clone())

    PER_ROW = ("pose", "heading", "pitch", "roll", "translation")

    def take(self, rows: torch.Tensor, height_m: float) -> _Problem:
        """A problem of the candidates `rows` (their parameters copied), same shape."""
        intrinsics = torch.cat([self.focal, self.centre], dim=1)[rows]
        out = _Problem(self.body, intrinsics, self.prior, height_m)
        with torch.no_grad():
            out.shape.copy_(self.shape)
            for name in self.PER_ROW:
                getattr(out, name).copy_(getattr(self, name)[rows])
        return out

    def rotations(self) -> torch.Tensor:
        """(N, J, 3, 3) world pose."""
        r = roma.rotvec_to_rotmat(self.pose)
        root = yaw_matrix(self.heading) @ r[:, 0]
        return torch.cat([root[:, None], r[:, 1:]], dim=1)

    def world_to_camera(self) -> torch.Tensor:
        return _axis_matrix(self.roll, 2) @ _axis_matrix(self.pitch, 0) @ _LEVEL

    def to_camera(self, points: torch.Tensor) -> torch.Tensor:
        """(N, P, 3) world -> camera."""
        return points @ self.world_to_camera().transpose(1, 2) + self.translation[:, None]

    def project(self, camera_points: torch.Tensor) -> torch.Tensor:
        z = camera_points[..., 2:].clamp(min=0.05)
        return camera_points[..., :2] / z * self.focal[:, None] + self.centre[:, None]

    def pose_regulariser(self, config: FitConfig) -> torch.Tensor:
        """(N,) the pose and camera part of L_reg per row."""
        pose = ((self.pose - self.pose_mean) / self.pose_std).square().mean(dim=(1, 2))
        camera = (self.pitch / config.pitch_std_rad).square() + (self.roll / config.roll_std_rad).square()
        return pose + camera / self.pose.shape[1]

    def shape_regulariser(self, shape: torch.Tensor) -> torch.Tensor:
        """The shape part of L_reg for `shape` (the parameter, or it detached)."""
        shape = ((shape - self.shape_mean) / self.shape_std).square()
        return shape[:, torch.isfinite(self.shape_std)].mean()


def _initial_placement(problem: _Problem, observed: torch.Tensor, keypoints_world: torch.Tensor,
                       offsets: torch.Tensor) -> None:
    """Heading (facing the camera or away, from the 2D left-right order of the detected
    shoulders and hips; turned by each row's offset), then the translation that puts the
    body's detected keypoints onto their 2D centroid at the depth their spread implies.
    observed: (N, 56, 3) u, v, score; a keypoint of score 0 was not detected."""
    i = skeleton.INDEX
    w = (observed[..., 2] > 0).float()
    uv = observed[..., :2]

    def side(s: str) -> tuple[torch.Tensor, torch.Tensor]:
        k = [i[f"{s}_shoulder"], i[f"{s}_hip"]]
        return (uv[:, k, 0] * w[:, k]).sum(1), w[:, k].sum(1)

    (left, n_left), (right, n_right) = side("left"), side("right")
    facing = (n_left == 0) | (n_right == 0) | (left / n_left.clamp(min=1) >= right / n_right.clamp(min=1))
    with torch.no_grad():
        problem.heading.copy_(torch.where(facing, 0.0, math.pi) + offsets)
        world = keypoints_world @ yaw_matrix(problem.heading).transpose(1, 2)
        cam = world @ problem.world_to_camera().transpose(1, 2)
        w = w[..., None]
        centre_2d = (uv * w).sum(1) / w.sum(1)
        centre_3d = (cam * w).sum(1) / w.sum(1)
        spread_2d = (((uv - centre_2d[:, None]) ** 2).sum(-1, keepdim=True) * w).sum(1) / w.sum(1)
        spread_3d = (((cam[..., :2] - centre_3d[:, None, :2]) ** 2).sum(-1, keepdim=True) * w).sum(1) / w.sum(1)
        depth = problem.focal[:, :1] * (spread_3d / spread_2d).sqrt()
        xy = (centre_2d - problem.centre) * depth / problem.focal - centre_3d[:, :2]
        problem.translation.copy_(torch.cat([xy, depth - centre_3d[:, 2:]], dim=1))


def _cue_loss(camera_points: torch.Tensor, cue: torch.Tensor, weight: torch.Tensor, focal: torch.Tensor,
              sigma_px: float) -> torch.Tensor:
    """(N,) L_3D per row. camera_points, cue (N, K, 3), weight (N, K) (0 where the cue
    has no landmark), focal (N,): the cue's centre and size matched to the fit's, the
    residual in pixels at the body's distance."""
    total = weight.sum(1, keepdim=True).clamp(min=1e-9)
    w = weight[..., None]
    fit_centre = (camera_points * w).sum(1, keepdim=True) / total[..., None]
    cue_centre = (cue * w).sum(1, keepdim=True) / total[..., None]
    p, c = camera_points - fit_centre, cue - cue_centre
    with torch.no_grad():
        scale = (w * p * c).sum((1, 2)) / (w * c * c).sum((1, 2)).clamp(min=1e-9)
        pixels_per_m = focal / fit_centre[:, 0, 2].clamp(min=0.1)
    residual = (p - scale[:, None, None] * c) * pixels_per_m[:, None, None]
    return (_geman_mcclure(residual.square().sum(-1), sigma_px) * weight).sum(1)


def _visible(problem: _Problem, shape, rotations, surface_ids, config: FitConfig, sizes) -> torch.Tensor:
    """(N, P) which surface points face the camera: within a tolerance of the nearest
    mesh point that projects into the same image cell."""
    with torch.no_grad():
        out = problem.body(shape, rotations, with_vertices=True)
        cam = problem.to_camera(out.vertices)
        uv = problem.project(cam)
        n = cam.shape[0]
        width, height = (int(math.ceil(s / config.visibility_cell_px)) + 1 for s in sizes)
        cells = (uv / config.visibility_cell_px).round().long()
        cells[..., 0].clamp_(0, width - 1)
        cells[..., 1].clamp_(0, height - 1)
        flat = cells[..., 1] * width + cells[..., 0]
        nearest = torch.full((n, width * height), float("inf"))
        nearest.scatter_reduce_(1, flat, cam[..., 2], reduce="amin")
        near = nearest.gather(1, flat[:, surface_ids])
        return cam[:, surface_ids, 2] <= near + config.visibility_tolerance_m


def _depth_stack(photos: list[Photo]) -> torch.Tensor:
    """(N, H, W) every photo's estimated depth, NaN where unknown (or no depth map)."""
    height, width = max(p.height for p in photos), max(p.width for p in photos)
    stack = torch.full((len(photos), height, width), float("nan"))
    for k, photo in enumerate(photos):
        if photo.depth is not None:
            stack[k, :photo.height, :photo.width] = torch.as_tensor(photo.depth)
    return stack


def _sample_depth(stack: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """(N, H, W) depth maps, (N, P, 2) pixels -> (N, P) depth there (NaN outside)."""
    n, h, w = stack.shape
    u, v = uv[..., 0].round().long(), uv[..., 1].round().long()
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    values = stack[torch.arange(n)[:, None], v.clamp(0, h - 1), u.clamp(0, w - 1)]
    return torch.where(inside, values, float("nan"))


def _depth_alignment(z: torch.Tensor, estimate: torch.Tensor, mask: torch.Tensor,
                     sigma_cm: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Per photo, the scale and shift that take the estimated relative depth (N, P) onto
    the fitted depth z (N, P), as a reduced-major-axis line (matching spreads, so that a
    poor first fit does not shrink the scale and flatten the body towards a plane),
    reweighted once so that points across a depth edge (an arm sampled on the torso
    behind it) do not bend it."""
    d = torch.where(mask, estimate, 0.0)
    w = mask.float()
    for _ in range(2):
        total = w.sum(1).clamp(min=1e-9)
        mean_d, mean_z = (w * d).sum(1) / total, (w * z).sum(1) / total
        std_d = ((w * (d - mean_d[:, None]) ** 2).sum(1) / total).sqrt().clamp(min=1e-9)
        std_z = ((w * (z - mean_z[:, None]) ** 2).sum(1) / total).sqrt()
        scale = std_z / std_d
        shift = mean_z - scale * mean_d
        r = (scale[:, None] * d + shift[:, None] - z) * 100.0
        w = mask.float() / (1 + (r / sigma_cm) ** 2) ** 2
    return scale, shift


def _depth_loss(z: torch.Tensor, estimate: torch.Tensor, mask: torch.Tensor, scale: torch.Tensor,
                shift: torch.Tensor, sigma_cm: float) -> torch.Tensor:
    """Robust squared cm between the fitted depth z (N, P) and the aligned estimate;
    mean over points, then over the photos with enough of them."""
    m = mask.float()
    count = m.sum(1)
    usable = count >= 10
    if not usable.any():
        return z.new_zeros(())
    residual = (scale[:, None] * torch.where(mask, estimate, 0.0) + shift[:, None] - z) * 100.0
    per_photo = (_geman_mcclure(residual.square(), sigma_cm) * m).sum(1) / count.clamp(min=1)
    return per_photo[usable].mean()


def _posed(body, shape, rotations, with_vertices: bool, vertex_ids):
    """The posed body with its standing height (in the same pass where the model can)."""
    if body.name == "anny":
        return body(shape, rotations, with_vertices=with_vertices, vertex_ids=vertex_ids, with_height=True)
    out = body(shape, rotations, with_vertices=with_vertices, vertex_ids=vertex_ids)
    return replace(out, standing_height=body.standing_height(shape))


@dataclass(frozen=True)
class _Observations:
    """What each row of a problem is fitted to."""

    keypoints: torch.Tensor  # (N, 56, 3) u, v, score
    cue: torch.Tensor  # (N, 16, 3) 3D landmarks of the body keypoints, 0 where unknown
    cue_weight: torch.Tensor  # (N, 16) their score, 0 where unknown

    @classmethod
    def of(cls, photos: list[Photo]) -> _Observations:
        keypoints = torch.tensor(np.stack([p.keypoints for p in photos]), dtype=torch.float32)
        body = list(skeleton.BODY)
        cue = torch.zeros(len(photos), len(body), 3)
        weight = torch.zeros(len(photos), len(body))
        for k, photo in enumerate(photos):
            if photo.landmarks3d is not None:
                known = torch.as_tensor(np.isfinite(photo.landmarks3d[body]).all(-1))
                cue[k] = torch.as_tensor(np.nan_to_num(photo.landmarks3d[body]), dtype=torch.float32)
                weight[k] = known * keypoints[k, body, 2]
        return cls(keypoints, cue, weight)

    def repeat(self, times: int) -> _Observations:
        return _Observations(*(t.repeat(times, *([1] * (t.dim() - 1))) for t in (self.keypoints, self.cue,
                                                                                self.cue_weight)))


def _row_terms(problem: _Problem, data: _Observations, out, config: FitConfig) -> dict[str, torch.Tensor]:
    """The per-row terms (N,) of L_opt, weighted, from the posed body `out`."""
    camera = problem.to_camera(out.keypoints)
    uv = problem.project(camera)
    error = _geman_mcclure((uv - data.keypoints[..., :2]).square().sum(-1), config.robust_sigma_px)
    terms = {"2d": config.w_2d * (error * data.keypoints[..., 2]).sum(1)}
    if config.w_3d > 0 and bool((data.cue_weight > 0).any()):
        body = list(skeleton.BODY)
        terms["3d"] = config.w_3d * _cue_loss(camera[:, body], data.cue, data.cue_weight, problem.focal[:, 0],
                                              config.robust_sigma_px)
    terms["reg"] = config.w_reg * problem.pose_regulariser(config)
    if problem.prior.posture is not None and config.w_posture > 0:
        features = posture_features(out.keypoints)
        terms["posture"] = config.w_posture * problem.prior.posture.negative_log_likelihood(features)
    return terms


def _shared_terms(problem: _Problem, shape: torch.Tensor, out, height_m: float, config: FitConfig
                  ) -> dict[str, torch.Tensor]:
    return {"shape": config.w_reg * problem.shape_regulariser(shape),
            "height": config.w_height * ((out.standing_height[0] - height_m) * 1000.0).square()}


def _optimiser(problem: _Problem, config: FitConfig):
    parameters = [problem.shape, problem.pose, problem.heading, problem.pitch, problem.roll, problem.translation]
    optimiser = torch.optim.AdamW(parameters, lr=config.learning_rate, weight_decay=0.0)
    return optimiser, torch.optim.lr_scheduler.ExponentialLR(optimiser, gamma=1.0 - config.lr_decay)


def _best_start(body, photos: list[Photo], data: _Observations, prior: BodyPrior, height_m: float,
                config: FitConfig) -> _Problem:
    """Each photo fitted briefly from `config.starts` headings; the problem of the best
    start per photo (by its own terms of L_opt)."""
    n, starts = len(photos), max(1, config.starts)
    intrinsics = torch.tensor([p.intrinsics for p in photos], dtype=torch.float32).repeat(starts, 1)
    problem = _Problem(body, intrinsics, prior, height_m)
    rows = data.repeat(starts)
    offsets = (torch.arange(starts * n) // n) * (2 * math.pi / starts)
    with torch.no_grad():
        rest = body(problem.shape, problem.rotations(), with_vertices=False).keypoints
        _initial_placement(problem, rows.keypoints, rest, offsets.float())
    if starts == 1:
        return problem
    optimiser, schedule = _optimiser(problem, config)
    shape = problem.shape.detach()  # held at its start: only the headings compete
    for _ in range(config.start_iterations):
        out = _posed(body, shape, problem.rotations(), False, None)
        total = sum(t.mean() for t in _row_terms(problem, rows, out, config).values())
        optimiser.zero_grad(set_to_none=True)
        total.backward()
        optimiser.step()
        schedule.step()
    with torch.no_grad():
        out = _posed(body, shape, problem.rotations(), False, None)
        per_row = sum(_row_terms(problem, rows, out, config).values()).reshape(starts, n)
    best = per_row.argmin(0) * n + torch.arange(n)
    return problem.take(best, height_m)


def fit_photos(body, photos: list[Photo], height_m: float, prior: BodyPrior | None = None,
               config: FitConfig = FitConfig(), progress: bool = True) -> FitResult:
    """Fit one person to their photos."""
    from body.progress import progress_bar

    torch.manual_seed(config.seed)
    prior = prior or BodyPrior.for_body(body)
    data = _Observations.of(photos)
    problem = _best_start(body, photos, data, prior, height_m, config)
    observed, scores = data.keypoints, data.keypoints[..., 2]
    with_depth = any(p.depth is not None for p in photos)
    depth_maps = _depth_stack(photos) if with_depth else None
    generator = torch.Generator().manual_seed(config.seed)
    num_vertices = body.rest_vertices(problem.shape.detach()).shape[1] if with_depth else 0
    surface = torch.randperm(num_vertices, generator=generator)[:config.surface_points] if with_depth else None
    sizes = (max(p.width for p in photos), max(p.height for p in photos))

    optimiser, schedule = _optimiser(problem, config)
    visible = alignment = None
    bar = progress_bar(range(config.iterations), desc="fitting", disable=not progress, leave=False, mininterval=0.5)
    for step in bar:
        rotations = problem.rotations()
        use_depth = with_depth and step >= config.depth_from * config.iterations
        update = use_depth and (visible is None or step % config.visibility_every == 0)
        realign = update and (alignment is None or step < config.alignment_until * config.iterations)
        if update:
            visible = _visible(problem, problem.shape.detach(), rotations.detach(), surface, config, sizes)
        # a detached shape has no gradient, so the optimiser leaves it be (its state cached in the model)
        shape = problem.shape if step % config.shape_every == 0 else problem.shape.detach()
        out = _posed(body, shape, rotations, use_depth, surface)
        terms = {name: term.mean() for name, term in _row_terms(problem, data, out, config).items()}
        if use_depth:
            points = problem.to_camera(out.vertices)
            estimate = _sample_depth(depth_maps, problem.project(points).detach())
            known = torch.isfinite(estimate) & visible
            if realign:
                alignment = _depth_alignment(points[..., 2].detach(), estimate, known, config.alignment_sigma_cm)
            terms["depth"] = config.w_depth * _depth_loss(points[..., 2], estimate, known, *alignment,
                                                          config.depth_sigma_cm)
        terms.update(_shared_terms(problem, shape, out, height_m, config))
        total = sum(terms.values())
        optimiser.zero_grad(set_to_none=True)
        total.backward()
        optimiser.step()
        schedule.step()
        if step % 50 == 0:
            bar.set_postfix(loss=f"{float(total.detach()):.1f}")

    with torch.no_grad():
        rotations = problem.rotations()
        keypoints = body(problem.shape, rotations, with_vertices=False).keypoints
        projected = problem.project(problem.to_camera(keypoints))
        distance = (projected - observed[..., :2]).norm(dim=-1)
        residual = ((distance * scores).sum(1) / scores.sum(1).clamp(min=1e-6)).numpy()
        height = float(body.standing_height(problem.shape)[0])
    return FitResult(problem.shape.detach().clone(), rotations, keypoints, projected, residual, height,
                     {k: float(v.detach()) for k, v in terms.items()})
