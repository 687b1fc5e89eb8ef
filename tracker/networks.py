"""The REWIND denoising network: a Graph Transformer frame encoder, a causal
relative-temporal Transformer, and identity conditioning through AdaIN.

Shapes: B batch, T frames, N keypoints of the model's part, D feature width.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn

from body import skeleton
from tracker.config import DenoiserConfig

UPPER_BODY = list(skeleton.UPPER_BODY)
HANDS = list(skeleton.LEFT_HAND + skeleton.RIGHT_HAND)  # two 21-keypoint MANO sets, wrists first
PART_KEYPOINTS = {"body": list(skeleton.BODY), "hand": HANDS, "joint": list(range(skeleton.NUM_KEYPOINTS))}
CAMERA_FEATURES = 2 * 9 + 4  # per view 6D rotation + position; device motion (dx, dy, dz, dyaw)
HEAD_HEIGHT_FEATURES = 1  # the device's height above the floor, after the camera features
OBSERVATION_FEATURES = 12  # per keypoint: both views' ray (3) and confidence, the triangulated point and validity
PRIOR_FEATURES = {"height": 1, "shape": 6, "bones": len(skeleton.BONES), "exemplar": skeleton.NUM_KEYPOINTS * 3}


def sinusoidal(k: torch.Tensor, dim: int) -> torch.Tensor:
    """(B,) diffusion steps -> (B, dim) sinusoidal features (DDPM)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=k.device) / half)
    angles = k.float()[:, None] * freqs[None]
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class Mlp2(nn.Module):
    """Two layers, Swish after the first, none after the second (the paper's encoders)."""

    def __init__(self, inputs: int, dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(inputs, dim), nn.SiLU(), nn.Linear(dim, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def normalized_adjacency(edges, count: int) -> torch.Tensor:
    """(count, count) D^-1/2 (A + I) D^-1/2 of an undirected skeleton graph."""
    a = torch.eye(count)
    for i, j in edges:
        a[i, j] = a[j, i] = 1.0
    d = a.sum(1).rsqrt()
    return d[:, None] * a * d[None]


class GraphTransformerBlock(nn.Module):
    """Graph convolution on the skeleton, then self-attention over the joints (DiffPose)."""

    def __init__(self, dim: int, heads: int, adjacency: torch.Tensor, dropout: float = 0.0) -> None:
        super().__init__()
        self.register_buffer("adjacency", adjacency)
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.graph = nn.Linear(dim, dim)
        self.attention = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.mlp = nn.Sequential(nn.Linear(dim, 2 * dim), nn.GELU(), nn.Linear(2 * dim, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, D) -> (B, N, D)."""
        x = x + torch.nn.functional.gelu(self.adjacency @ self.graph(self.norm1(x)))
        h = self.norm2(x)
        x = x + self.attention(h, h, h, need_weights=False)[0]
        return x + self.mlp(self.norm3(x))


class AdaIN(nn.Module):
    """Normalise features and re-style them from the identity feature (zero-initialised, so
    an untrained condition starts as a plain normalisation)."""

    def __init__(self, dim: int, conditioned: bool) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim, elementwise_affine=not conditioned)
        self.style = None
        if conditioned:
            self.style = nn.Linear(dim, 2 * dim)
            nn.init.zeros_(self.style.weight)
            nn.init.zeros_(self.style.bias)

    def forward(self, x: torch.Tensor, identity: torch.Tensor | None) -> torch.Tensor:
        """x (B, ..., D), identity (B, D)."""
        x = self.norm(x)
        if self.style is None:
            return x
        scale, shift = self.style(identity).chunk(2, dim=-1)
        shape = (x.shape[0],) + (1,) * (x.ndim - 2) + (x.shape[-1],)
        return x * (1 + scale.view(shape)) + shift.view(shape)


def rope(x: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """Rotary encoding of x (..., L, hd) by integer time offsets (L,)."""
    half = x.shape[-1] // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=x.device) / half)
    angles = offsets.float()[:, None] * freqs[None]  # (L, half)
    cos, sin = angles.cos(), angles.sin()
    a, b = x[..., :half], x[..., half:]
    return torch.cat([a * cos - b * sin, a * sin + b * cos], dim=-1)


class CausalWindowAttention(nn.Module):
    """Each frame attends to itself and its `window` past frames; scores depend only on
    the relative time (RoPE), never on absolute time.

    Scores are computed per relative offset d = 0..window (keys rotated by -d, queries
    unrotated), the same arithmetic offline and in streaming, so both agree exactly.
    """

    def __init__(self, dim: int, heads: int, window: int) -> None:
        super().__init__()
        self.heads, self.window = heads, window
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)

    def _split(self, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
        b, t, d = x.shape
        q, k, v = self.qkv(x).view(b, t, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        return q, k, v  # (B, H, T, hd)

    def _attend(self, q, keys, values, valid):
        """q (B, H, T, hd); keys/values (B, H, T, W+1, hd) at offsets 0..W; valid (T, W+1)."""
        offsets = -torch.arange(keys.shape[-2], device=q.device)
        keys = rope(keys, offsets)
        scores = (q[..., None, :] * keys).sum(-1) / math.sqrt(q.shape[-1])  # (B, H, T, W+1)
        scores = scores.masked_fill(~valid, float("-inf"))
        out = (scores.softmax(dim=-1)[..., None] * values).sum(-2)  # (B, H, T, hd)
        b, h, t, hd = out.shape
        return self.out(out.permute(0, 2, 1, 3).reshape(b, t, h * hd))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, D) -> (B, T, D), causal."""
        q, k, v = self._split(x)
        t = x.shape[1]
        d = torch.arange(self.window + 1, device=x.device)
        index = torch.arange(t, device=x.device)[:, None] - d[None]  # (T, W+1) frame of each offset
        valid = index >= 0
        index = index.clamp(min=0)
        return self._attend(q, k[:, :, index], v[:, :, index], valid)

    def step(self, x: torch.Tensor, cache: tuple[torch.Tensor, torch.Tensor] | None):
        """One new frame x (B, 1, D) given the cached keys/values (B, H, <=W, hd) of the
        past frames (newest last); returns the output (B, 1, D) and the updated cache."""
        q, k, v = self._split(x)
        if cache is not None:
            k, v = torch.cat([cache[0], k], dim=2), torch.cat([cache[1], v], dim=2)
        k, v = k[:, :, -(self.window + 1) :], v[:, :, -(self.window + 1) :]
        # newest first, so that position d holds offset d
        keys, values = k.flip(2)[:, :, None], v.flip(2)[:, :, None]
        valid = torch.ones(1, keys.shape[-2], dtype=torch.bool, device=x.device)
        keep = k.shape[2] - self.window if k.shape[2] > self.window else 0
        return self._attend(q, keys, values, valid), (k[:, :, keep:], v[:, :, keep:])


class Identity(NamedTuple):
    """An encoded prior: AdaIN's identity feature (B, D) and, for exemplar attention, the
    exemplars' own encodings (B, E, D) (None without it)."""

    feature: torch.Tensor
    exemplars: torch.Tensor | None = None


class ExemplarAttention(nn.Module):
    """Each frame (B, T, D) attends over the person's exemplar encodings (B, E, D); the
    output projection starts at zero, so an untrained path changes nothing."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.attention = nn.MultiheadAttention(dim, heads, batch_first=True)
        nn.init.zeros_(self.attention.out_proj.weight)
        nn.init.zeros_(self.attention.out_proj.bias)

    def forward(self, x: torch.Tensor, exemplars: torch.Tensor) -> torch.Tensor:
        return self.attention(self.norm(x), exemplars, exemplars, need_weights=False)[0]


class TemporalLayer(nn.Module):
    def __init__(self, dim: int, heads: int, window: int, conditioned: bool, dropout: float = 0.0,
                 exemplar_attention: bool = False) -> None:
        super().__init__()
        self.norm1, self.norm2 = AdaIN(dim, conditioned), AdaIN(dim, conditioned)
        self.attention = CausalWindowAttention(dim, heads, window)
        self.exemplars = ExemplarAttention(dim, heads) if exemplar_attention else None
        self.mlp = nn.Sequential(nn.Linear(dim, 2 * dim), nn.GELU(), nn.Dropout(dropout), nn.Linear(2 * dim, dim))

    def _after_attention(self, x, identity: Identity | None):
        if self.exemplars is not None:
            x = x + self.exemplars(x, identity.exemplars)
        return x + self.mlp(self.norm2(x, _feature(identity)))

    def forward(self, x, identity: Identity | None):
        x = x + self.attention(self.norm1(x, _feature(identity)))
        return self._after_attention(x, identity)

    def step(self, x, identity: Identity | None, cache):
        h, cache = self.attention.step(self.norm1(x, _feature(identity)), cache)
        return self._after_attention(x + h, identity), cache


def _feature(identity: Identity | None) -> torch.Tensor | None:
    return None if identity is None else identity.feature


class IdentityEncoder(nn.Module):
    """A prior -> `Identity`. Exemplars: a shared MLP over the N example poses, max-pooled
    (order-free); height, shape and bone lengths: an MLP. A learned null feature stands in
    when the prior is withheld. `exemplar_tokens`: also the exemplars' encodings before the
    pool, for exemplar attention, with a learned null encoding when the prior is withheld."""

    def __init__(self, kind: str, dim: int, exemplar_tokens: bool = False) -> None:
        super().__init__()
        self.kind = kind
        self.encode = Mlp2(PRIOR_FEATURES[kind], dim)
        self.head = Mlp2(dim, dim)
        self.null = nn.Parameter(torch.zeros(dim))
        self.null_exemplar = nn.Parameter(torch.zeros(dim)) if exemplar_tokens else None

    def forward(self, prior: torch.Tensor | None, batch: int, withheld: torch.Tensor | None = None) -> Identity:
        """prior: (B, 10, 56, 3) exemplars or (B, F) values; None: the null feature."""
        if prior is None:
            tokens = None if self.null_exemplar is None else self.null_exemplar.expand(batch, 1, -1)
            return Identity(self.null.expand(batch, -1), tokens)
        if self.kind == "exemplar":
            encoded = self.encode(prior.flatten(2))  # (B, E, D)
            feature = encoded.amax(dim=1)
        else:
            encoded = feature = self.encode(prior)
        feature = self.head(feature)
        tokens = encoded if self.null_exemplar is not None else None
        if withheld is not None:
            feature = torch.where(withheld[:, None], self.null.expand_as(feature), feature)
            if tokens is not None:
                tokens = torch.where(withheld[:, None, None], self.null_exemplar.expand_as(tokens), tokens)
        return Identity(feature, tokens)


class Denoiser(nn.Module):
    """x_k (B, T, N, 3), observations (B, T, 56, 12) (`tracker.features.observation_features`),
    camera features (B, T, 23) (`tracker.features.camera_features`), steps
    k (B,) [, upper body (B, T, 8, 3)] [, identity prior] -> x0 (B, T, N, 3), and the
    frame encoder's own estimate (B, T, N, 3) for the auxiliary loss."""

    def __init__(self, config: DenoiserConfig) -> None:
        super().__init__()
        self.config = config
        keypoints = PART_KEYPOINTS[config.part]
        self.register_buffer("keypoints", torch.tensor(keypoints), persistent=False)
        n, d = len(keypoints), config.dim
        self.count = n
        self.token = nn.Linear(3 + OBSERVATION_FEATURES, d)  # noisy keypoint + what the cameras saw of it
        self.joint_embedding = nn.Parameter(torch.randn(n, d) * 0.02)
        self.camera_inputs = CAMERA_FEATURES + (HEAD_HEIGHT_FEATURES if config.head_height else 0)
        self.camera = Mlp2(self.camera_inputs, d)
        self.time = Mlp2(d, d)
        self.upper = Mlp2(len(UPPER_BODY) * 3, d) if config.part == "hand" and config.upper_condition else None
        adjacency = normalized_adjacency(skeleton.subset_edges(skeleton.GRAPH_EDGES, keypoints), n)
        self.blocks = nn.ModuleList(
            GraphTransformerBlock(d, config.graph_heads, adjacency, config.dropout) for _ in range(config.graph_blocks)
        )
        self.frame_head = nn.Linear(d, 3)
        self.pool = nn.Linear(n * d, d)
        conditioned = config.prior != "none"
        self.identity = IdentityEncoder(config.prior, d, config.exemplar_attention) if conditioned else None
        self.frame_identity = None
        if conditioned and config.frame_identity:
            self.frame_identity = nn.Linear(d, d)
            nn.init.zeros_(self.frame_identity.weight)
            nn.init.zeros_(self.frame_identity.bias)
        self.temporal = nn.ModuleList(
            TemporalLayer(d, config.temporal_heads, config.window, conditioned, config.dropout,
                          config.exemplar_attention)
            for _ in range(config.temporal_layers)
        )
        self.norm = nn.LayerNorm(d)
        self.head = nn.Linear(d, n * 3)
        # Diffusion runs on targets standardised with the training data's statistics
        # (set by the trainer, saved with the weights): small pose variations then stand
        # out of the noise at every step.
        self.register_buffer("target_mean", torch.zeros(n, 3))
        self.register_buffer("target_std", torch.ones(()))
        # how its output is held to a person's bone lengths (a tracker.bone_lengths.BoneHold),
        # measured on held-out clips and stored in its checkpoint; None: not calibrated
        self.bone_hold = None

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.target_mean) / self.target_std

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.target_std + self.target_mean

    def frame_features(self, x_k, observations, camera, k, upper=None, identity: Identity | None = None):
        """Per-frame encoding: (B, T, N, 3) ... [, identity] -> tokens (B, T, D) and frame estimate."""
        b, t = x_k.shape[:2]
        tokens = self.token(torch.cat([x_k, observations[:, :, self.keypoints]], dim=-1)) + self.joint_embedding
        frame = self.camera(camera[..., : self.camera_inputs]) + self.time(sinusoidal(k, self.config.dim))[:, None]
        if self.upper is not None:
            frame = frame + self.upper(upper.flatten(2))
        if self.frame_identity is not None:
            frame = frame + self.frame_identity(identity.feature)[:, None]
        h = (tokens + frame[:, :, None]).flatten(0, 1)  # (B T, N, D)
        for block in self.blocks:
            h = block(h)
        frame_estimate = self.frame_head(h).view(b, t, self.count, 3)
        return self.pool(h.flatten(1)).view(b, t, -1), frame_estimate

    def identity_feature(self, prior, batch: int, withheld=None) -> Identity | None:
        return None if self.identity is None else self.identity(prior, batch, withheld)

    def forward(self, x_k, observations, camera, k, upper=None, prior=None, withheld=None, identity=None):
        """`identity`, when given, is an already encoded prior (`identity_feature`) and replaces `prior`."""
        if identity is None:
            identity = self.identity_feature(prior, x_k.shape[0], withheld)
        h, frame_estimate = self.frame_features(x_k, observations, camera, k, upper, identity)
        for layer in self.temporal:
            h = layer(h, identity)
        return self.head(self.norm(h)).view(*x_k.shape), frame_estimate

    def step(self, x_k, observations, camera, k, upper=None, identity=None, cache=None):
        """One frame (B, 1, ...) with the per-layer caches of the past frames."""
        h, _ = self.frame_features(x_k, observations, camera, k, upper, identity)
        cache = cache or [None] * len(self.temporal)
        new_cache = []
        for layer, c in zip(self.temporal, cache):
            h, c = layer.step(h, identity, c)
            new_cache.append(c)
        return self.head(self.norm(h)).view(*x_k.shape), new_cache
