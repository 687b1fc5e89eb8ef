"""Shaded renders of a body in a simple room, through any camera model.

- `Appearance`: one identity's look (skin, shirt, trousers, shoes, hair), seeded.
- `BodySurface`: the body mesh's static surface data (faces, UVs, and for every texel of
  its UV atlas the body part it belongs to), built once from an `AnnyBody`.
  Anny ships a body-part segmentation of its UV atlas (skin regions: body, head, hands,
  feet, eyes, mouth); clothes are not in it, so they are cut from the "body" region by
  where a texel lies on the rest-pose mesh: shirt above the waist and down the arm to
  the sleeve length, trousers below the waist and down the leg to the trouser length,
  shoes on the feet, hair on the scalp. The per-identity texture recolours these parts.
- `Scene`: a room (tessellated floor, four walls, ceiling) with a procedural floor
  (tiles or wood) and a directional light, seeded.
- `render_view` / `render_stereo` / `render_sequence` (a clip, with keypoint occlusion):
  the body and the room in one z-buffer pass (`synth.raster`), Lambert + ambient
  shading with smooth vertex normals of the posed mesh, nearest-texel lookup through the
  UVs. Pixels outside the lens' image (fisheye circle) and rays that hit nothing are black.

Colours are sRGB in [0, 1]; shading multiplies them directly (no gamma handling: the
renders only need plausible, consistent appearance). Nothing is downloaded: the
segmentation map ships inside the `anny` package.
"""

from __future__ import annotations

import colorsys
import functools
import math
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING

import cv2
import numpy as np
import torch
import yaml
from numba import njit
from scipy import ndimage

from body import skeleton
from body.cameras import CameraModel, PinholeCamera, StereoRig
from synth.raster import as_float64, rasterize
from synth.visibility import keypoint_occlusion

if TYPE_CHECKING:
    from body.models.anny_model import AnnyBody

RGB = tuple[float, float, float]

TEXTURE_SIZE = 512  # texels per side of the per-identity UV texture

# Texture parts: skin, the garments, and the fixed-colour parts of the face.
SKIN, HAIR, SHIRT, TROUSERS, SHOES, EYE_WHITE, IRIS, CAVITY, TONGUE = range(9)
# Anny segmentation label -> part; "body" and "head" are split further by `BodySurface.parts`
# (the "foot" regions are covered by shoes).
_SEGMENT_PART = {"body": SKIN, "head": SKIN, "hand.R": SKIN, "hand.L": SKIN,
                 "eye_back.L": EYE_WHITE, "eye_back.R": EYE_WHITE, "eye_front.L": IRIS, "eye_front.R": IRIS,
                 "eye_cavity.L": CAVITY, "eye_cavity.R": CAVITY, "mouth_cavity": CAVITY, "tongue": TONGUE,
                 "foot.L": SHOES, "foot.R": SHOES}
_FIXED_COLOURS = {EYE_WHITE: (0.85, 0.83, 0.8), IRIS: (0.12, 0.08, 0.06), CAVITY: (0.3, 0.08, 0.08),
                  TONGUE: (0.7, 0.35, 0.35)}
# Limb of a texel: from the bone that skins its nearest vertex most.
_TORSO, _ARM, _LEG = range(3)
_BONE_LIMBS = (("shoulder", _ARM), ("upperarm", _ARM), ("lowerarm", _ARM), ("wrist", _ARM), ("finger", _ARM),
               ("metacarpal", _ARM), ("upperleg", _LEG), ("lowerleg", _LEG), ("foot", _LEG), ("toe", _LEG))
# Garment edges on the rest pose: the waistband a quarter of the way from the hip joints
# up to the shoulder joints; the collar 60 % of the way from the shoulder joints up
# to the neck joint (a horizontal cut around the base of the neck, above the shoulders).
_WAIST_FRACTION = 0.25
_COLLAR_FRACTION = 0.6

# Skin tones from light to dark (interpolated), hair colours (picked).
_SKIN_RAMP = np.array([(0.96, 0.82, 0.72), (0.87, 0.68, 0.55), (0.72, 0.52, 0.38), (0.52, 0.35, 0.24),
                       (0.33, 0.21, 0.15)])
_HAIR_COLOURS = ((0.05, 0.04, 0.035), (0.2, 0.12, 0.07), (0.38, 0.24, 0.13), (0.72, 0.58, 0.36),
                 (0.52, 0.22, 0.1), (0.6, 0.6, 0.58))

FLOOR, WALL, CEILING = range(3)
FLOOR_TEXEL_M = 0.01
_FLOOR_CELL_M = 0.25  # tessellation: small enough for straight-edge fisheye rasterisation
_WALL_CELL_M = 0.4
_GROUT_M = 0.012
_BASEBOARD_M = 0.1
_BASEBOARD_SHADE = 0.6


@dataclass(frozen=True)
class Appearance:
    """One identity's colours (sRGB in [0, 1]) and garment cut.

    sleeve_length / trouser_length: fraction of the arm (shoulder to wrist) / leg (hip
    to ankle) the garment covers. hair_coverage: 0 bald, 1 hair down to the neck.
    """

    skin: RGB
    shirt: RGB
    trousers: RGB
    shoes: RGB
    hair: RGB
    sleeve_length: float
    trouser_length: float
    hair_coverage: float

    @classmethod
    def random(cls, seed: int) -> Appearance:
        rng = np.random.default_rng(seed)
        t = rng.uniform(0, len(_SKIN_RAMP) - 1)
        k = min(int(t), len(_SKIN_RAMP) - 2)
        skin = (1 - (t - k)) * _SKIN_RAMP[k] + (t - k) * _SKIN_RAMP[k + 1]
        return cls(
            skin=_rgb(skin),
            shirt=_random_colour(rng, value=(0.15, 0.95)),
            trousers=_random_colour(rng, value=(0.1, 0.8)),
            shoes=_random_colour(rng, value=(0.05, 0.6)),
            hair=_HAIR_COLOURS[rng.integers(len(_HAIR_COLOURS))],
            sleeve_length=float(rng.choice([0.1, rng.uniform(0.3, 0.55), 1.0], p=[0.1, 0.5, 0.4])),
            trouser_length=float(rng.choice([rng.uniform(0.35, 0.55), 1.0], p=[0.3, 0.7])),
            hair_coverage=float(0.0 if rng.random() < 0.1 else rng.uniform(0.2, 1.0)),
        )

    def part_colours(self) -> np.ndarray:
        """(9, 3) float colour of every texture part (index: SKIN, HAIR, ...)."""
        colours = {SKIN: self.skin, HAIR: self.hair, SHIRT: self.shirt, TROUSERS: self.trousers,
                   SHOES: self.shoes, **_FIXED_COLOURS}
        return np.array([colours[p] for p in range(len(colours))])


@dataclass(frozen=True, eq=False)
class BodySurface:
    """Static surface data of a body mesh.

    faces: (F, 3) int32 vertex indices. corner_texel: (F, 3, 2) float32 texel
    coordinates (column, row) of each face corner in the TEXTURE_SIZE atlas.
    Per texel of the atlas, (TEXTURE_SIZE, TEXTURE_SIZE) maps of the rest-pose mesh under
    it: segment (uint8 index into segment_names, Anny's segmentation labels), limb (uint8
    _TORSO / _ARM / _LEG), along (float32 fraction of the way along its arm or leg),
    rest_z (float32 height, m), head_up / head_back (float32 up and backward components
    of the unit direction from the head's centre). waist_z, collar_z: the garment edges (m).
    """

    faces: np.ndarray
    corner_texel: np.ndarray
    segment_names: tuple[str, ...]
    segment: np.ndarray
    limb: np.ndarray
    along: np.ndarray
    rest_z: np.ndarray
    head_up: np.ndarray
    head_back: np.ndarray
    waist_z: float
    collar_z: float

    @classmethod
    def from_anny(cls, body: AnnyBody) -> BodySurface:
        """From an `AnnyBody`: its UV atlas, segmentation and default-shape rest mesh.
        Cached per model object (building takes about a second)."""
        return _surface_of(body)

    def parts(self, appearance: Appearance) -> np.ndarray:
        """(TEXTURE_SIZE, TEXTURE_SIZE) uint8 texture part of every texel for one identity."""
        parts = np.array([_SEGMENT_PART[name] for name in self.segment_names], dtype=np.uint8)[self.segment]
        body = self.segment == self.segment_names.index("body")
        torso = body & (self.limb == _TORSO)
        shirt = ((torso & (self.rest_z >= self.waist_z) & (self.rest_z <= self.collar_z))
                 | (body & (self.limb == _ARM) & (self.along <= appearance.sleeve_length)))
        trousers = ((torso & (self.rest_z < self.waist_z))
                    | (body & (self.limb == _LEG) & (self.along <= appearance.trouser_length)))
        # A smooth hairline: above the forehead at the front, lower towards the back of
        # the head, the more so the larger the coverage.
        c = appearance.hair_coverage
        backwards = (self.head_back + 1) / 2  # 0 at the face, 1 at the back
        hair = (self.segment == self.segment_names.index("head")) & (c > 0) & (
            self.head_up > 0.5 - backwards * (0.3 + 1.2 * c))
        parts[shirt], parts[trousers], parts[hair] = SHIRT, TROUSERS, HAIR
        return parts

    def texture(self, appearance: Appearance) -> np.ndarray:
        """(TEXTURE_SIZE, TEXTURE_SIZE, 3) uint8 texture of one identity (cached)."""
        return _texture(self, appearance)


@dataclass(frozen=True, eq=False)
class Scene:
    """A room with its light.

    vertices (S, 3) float64 world; faces (G, 3) int32, counter-clockwise seen from inside;
    surface (G,) uint8 FLOOR / WALL / CEILING; normals (G, 3) unit, into the room.
    floor_texture (N, N, 3) uint8: the floor's procedural pattern ("tiles" or "wood",
    `floor_pattern`), texel (i, j) at x = floor_origin[0] + (j + 0.5) FLOOR_TEXEL_M,
    y = floor_origin[1] + (i + 0.5) FLOOR_TEXEL_M. light_direction: unit vector towards the
    light (world); ambient + diffuse: light intensities (their sum <= 1 keeps colours
    unclipped).
    """

    vertices: np.ndarray
    faces: np.ndarray
    surface: np.ndarray
    normals: np.ndarray
    floor_pattern: str
    floor_texture: np.ndarray
    floor_origin: tuple[float, float]
    wall_colour: RGB
    ceiling_colour: RGB
    light_direction: tuple[float, float, float]
    ambient: float
    diffuse: float

    @classmethod
    def random(cls, seed: int, centre: tuple[float, float] = (0.0, 0.0)) -> Scene:
        """A room of 5-8 m side and 2.6-3.2 m height centred on `centre` (x, y)."""
        rng = np.random.default_rng(seed)
        half, height = rng.uniform(2.5, 4.0), rng.uniform(2.6, 3.2)
        x0, y0 = centre[0] - half, centre[1] - half
        side = 2 * half
        ex, ey, ez = np.eye(3)
        patches = [  # origin, the two spans (their cross product points into the room), cell, surface
            ((x0, y0, 0.0), side * ex, side * ey, _FLOOR_CELL_M, FLOOR),
            ((x0, y0, height), side * ey, side * ex, _WALL_CELL_M, CEILING),
            ((x0, y0, 0.0), height * ez, side * ex, _WALL_CELL_M, WALL),
            ((x0, y0 + side, 0.0), side * ex, height * ez, _WALL_CELL_M, WALL),
            ((x0, y0, 0.0), side * ey, height * ez, _WALL_CELL_M, WALL),
            ((x0 + side, y0, 0.0), height * ez, side * ey, _WALL_CELL_M, WALL),
        ]
        vertices, faces, surface = [], [], []
        for origin, span_u, span_v, cell, kind in patches:
            v, f = _grid(np.array(origin), span_u, span_v, cell)
            faces.append(f + sum(len(x) for x in vertices))
            vertices.append(v)
            surface.append(np.full(len(f), kind, dtype=np.uint8))
        vertices, faces = np.concatenate(vertices), np.concatenate(faces).astype(np.int32)
        normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)

        pattern = "tiles" if rng.random() < 0.5 else "wood"
        if pattern == "tiles":
            base = _random_colour(rng, saturation=(0.0, 0.3), value=(0.35, 0.95))
            scale = rng.uniform(0.3, 0.6)  # tile side
        else:
            base = _rgb(np.array(colorsys.hsv_to_rgb(rng.uniform(0.05, 0.11), rng.uniform(0.35, 0.7),
                                                     rng.uniform(0.3, 0.8))))
            scale = rng.uniform(0.1, 0.2)  # plank width
        second = np.clip(np.array(base) * rng.uniform(0.75, 1.1), 0, 1)
        texels = (np.arange(math.ceil(side / FLOOR_TEXEL_M)) + 0.5) * FLOOR_TEXEL_M
        y, x = np.meshgrid(y0 + texels, x0 + texels, indexing="ij")
        floor = _FLOOR_PATTERNS[pattern](x, y, scale, np.array(base), second, int(rng.integers(2**31)))
        elevation, azimuth = rng.uniform(math.radians(35), math.radians(75)), rng.uniform(0, 2 * math.pi)
        light = (math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation))
        ambient = rng.uniform(0.3, 0.5)
        return cls(vertices, faces, np.concatenate(surface), normals, pattern,
                   np.rint(np.clip(floor, 0, 1) * 255).astype(np.uint8), (float(x0), float(y0)),
                   wall_colour=_random_colour(rng, saturation=(0.0, 0.35), value=(0.5, 0.95)),
                   ceiling_colour=_random_colour(rng, saturation=(0.0, 0.1), value=(0.75, 0.95)),
                   light_direction=light, ambient=float(ambient), diffuse=float(rng.uniform(0.4, 1.0 - ambient)))


def _tiles(x, y, side, c0, c1, seed):
    """Checkered tiles of two close colours, each tile's brightness jittered, dark grout."""
    i, j = np.floor(x / side), np.floor(y / side)
    colour = np.where(((i + j) % 2 == 0)[..., None], c0, c1) * (0.94 + 0.12 * _hash(seed, i, j))[..., None]
    grout = (x - i * side < _GROUT_M) | (y - j * side < _GROUT_M)
    return np.where(grout[..., None], 0.5 * c0, colour)


def _wood(x, y, width, c0, c1, seed):
    """Planks along x, six widths long, rows offset at random, grain and dark seams."""
    row = np.floor(y / width)
    length = 6 * width
    shifted = x + length * _hash(seed, row, 0)
    column = np.floor(shifted / length)
    mix = _hash(seed, row, column)[..., None]
    grain = 1.0 + 0.06 * np.sin(2 * math.pi * (shifted * 9.0 + 5.0 * mix[..., 0]))
    colour = ((1 - mix) * c0 + mix * c1) * grain[..., None]
    seam = (y - row * width < _GROUT_M / 2) | (shifted - column * length < _GROUT_M)
    return np.where(seam[..., None], 0.6 * c0, colour)


_FLOOR_PATTERNS = {"tiles": _tiles, "wood": _wood}


@dataclass(frozen=True)
class View:
    """One rendered view: image (H, W, 3) uint8 RGB; depth (H, W) float32 distance from
    the camera centre along the ray to the body or the room (m, inf where nothing was
    hit); body_mask (H, W) bool, the pixels that see the body."""

    image: np.ndarray
    depth: np.ndarray
    body_mask: np.ndarray


def render_view(camera: CameraModel, T_world_cam, vertices, body: BodySurface, appearance: Appearance,
                scene: Scene) -> View:
    """Render the body (vertices (V, 3) world, posed; numpy or torch) in the scene from one
    camera (T_world_cam (4, 4) camera-to-world)."""
    v = as_float64(vertices)
    return _render(camera, as_float64(T_world_cam), v, vertex_normals(v, body.faces), body, appearance, scene)


def render_stereo(rig: StereoRig, T_world_cams, vertices, body: BodySurface, appearance: Appearance,
                  scene: Scene) -> tuple[View, View]:
    """Both views of a rig; T_world_cams (2, 4, 4) [left, right] (see `rig.camera_poses`)."""
    T, v = as_float64(T_world_cams), as_float64(vertices)
    normals = vertex_normals(v, body.faces)  # shared by the two views
    left, right = (_render(cam, T[i], v, normals, body, appearance, scene) for i, cam in enumerate(rig.cameras))
    return left, right


def render_sequence(rig: StereoRig, T_world_cams, vertices, body: BodySurface, keypoints_world,
                    appearance: Appearance, scene: Scene,
                    tolerance_m: float | np.ndarray | None = None) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Render a clip and test its keypoints against the rendered depth.

    T_world_cams (T, 2, 4, 4) [left, right]; vertices (T, V, 3); keypoints_world (T, N, 3).
    Returns images {"left", "right"}: (T, H, W, 3) uint8 in BGR order (OpenCV's, as the
    clip files store them) and occluded (T, 2, N) bool: in view but hidden
    (`synth.visibility.keypoint_occlusion` with `tolerance_m`).
    """
    T, v, k = as_float64(T_world_cams), as_float64(vertices), as_float64(keypoints_world)
    images = {"left": [], "right": []}
    occluded = np.zeros(k.shape[:1] + (2,) + k.shape[1:2], dtype=bool)
    for t in range(len(T)):
        for i, (name, view) in enumerate(zip(images, render_stereo(rig, T[t], v[t], body, appearance, scene))):
            images[name].append(view.image[..., ::-1])
            _, occluded[t, i] = keypoint_occlusion(rig.cameras[i], T[t, i], k[t], view.depth, tolerance_m)
    return {name: np.stack(frames) for name, frames in images.items()}, occluded


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit normals: the area-weighted mean of the adjacent face normals."""
    return _vertex_normals_kernel(np.ascontiguousarray(vertices, dtype=np.float64),
                                  np.ascontiguousarray(faces, dtype=np.int32))


def _render(camera, T_world_cam, vertices, normals, body, appearance, scene) -> View:
    raster = rasterize(camera, T_world_cam, np.concatenate([vertices, scene.vertices]),
                       np.concatenate([body.faces, scene.faces + len(vertices)]))
    image = np.zeros(raster.face.shape + (3,), dtype=np.uint8)
    _shade_kernel(raster.face, raster.bary, body.faces, normals, body.corner_texel, body.texture(appearance),
                  scene.faces, scene.vertices, scene.surface, scene.normals, scene.floor_texture,
                  np.array(scene.floor_origin), np.array(scene.wall_colour), np.array(scene.ceiling_colour),
                  np.array(scene.light_direction), scene.ambient, scene.diffuse, image)
    return View(image, raster.depth, (raster.face >= 0) & (raster.face < len(body.faces)))


@njit(cache=True, nogil=True)
def _shade_kernel(face, bary, body_faces, normals, corner_texel, texture, scene_faces, scene_vertices,
                  scene_surface, scene_normals, floor_texture, floor_origin, wall_colour, ceiling_colour,
                  light, ambient, diffuse, image):
    """Fill `image` (h, w, 3) uint8: albedo x (ambient + diffuse max(0, n . light)).

    Body pixels (face < len(body_faces)): smooth normal and texel interpolated with the
    barycentrics; scene pixels: the face's normal, the floor texture at the surface
    point, or the wall (darker baseboard) / ceiling colour.
    """
    h, w = face.shape
    n_body, n_tex, n_floor = body_faces.shape[0], texture.shape[0], floor_texture.shape[0]
    colour, point = np.empty(3), np.empty(3)
    for y in range(h):
        for x in range(w):
            f = face[y, x]
            if f < 0:
                continue
            b = bary[y, x]
            if f < n_body:
                i0, i1, i2 = body_faces[f, 0], body_faces[f, 1], body_faces[f, 2]
                nx = b[0] * normals[i0, 0] + b[1] * normals[i1, 0] + b[2] * normals[i2, 0]
                ny = b[0] * normals[i0, 1] + b[1] * normals[i1, 1] + b[2] * normals[i2, 1]
                nz = b[0] * normals[i0, 2] + b[1] * normals[i1, 2] + b[2] * normals[i2, 2]
                norm = max(math.sqrt(nx * nx + ny * ny + nz * nz), 1e-12)
                cos_light = (nx * light[0] + ny * light[1] + nz * light[2]) / norm
                tu = b[0] * corner_texel[f, 0, 0] + b[1] * corner_texel[f, 1, 0] + b[2] * corner_texel[f, 2, 0]
                tv = b[0] * corner_texel[f, 0, 1] + b[1] * corner_texel[f, 1, 1] + b[2] * corner_texel[f, 2, 1]
                col = min(max(int(math.floor(tu + 0.5)), 0), n_tex - 1)
                row = min(max(int(math.floor(tv + 0.5)), 0), n_tex - 1)
                for c in range(3):
                    colour[c] = texture[row, col, c] / 255.0
            else:
                g = f - n_body
                cos_light = (scene_normals[g, 0] * light[0] + scene_normals[g, 1] * light[1]
                             + scene_normals[g, 2] * light[2])
                i0, i1, i2 = scene_faces[g, 0], scene_faces[g, 1], scene_faces[g, 2]
                for c in range(3):
                    point[c] = b[0] * scene_vertices[i0, c] + b[1] * scene_vertices[i1, c] + b[2] * scene_vertices[i2, c]
                if scene_surface[g] == FLOOR:
                    col = min(max(int(math.floor((point[0] - floor_origin[0]) / FLOOR_TEXEL_M)), 0), n_floor - 1)
                    row = min(max(int(math.floor((point[1] - floor_origin[1]) / FLOOR_TEXEL_M)), 0), n_floor - 1)
                    for c in range(3):
                        colour[c] = floor_texture[row, col, c] / 255.0
                elif scene_surface[g] == WALL:
                    dim = _BASEBOARD_SHADE if point[2] < _BASEBOARD_M else 1.0
                    for c in range(3):
                        colour[c] = dim * wall_colour[c]
                else:
                    for c in range(3):
                        colour[c] = ceiling_colour[c]
            k = ambient + diffuse * max(cos_light, 0.0)
            for c in range(3):
                image[y, x, c] = min(int(colour[c] * k * 255.0 + 0.5), 255)


@njit(cache=True, nogil=True)
def _vertex_normals_kernel(vertices, faces):
    normals = np.zeros_like(vertices)
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = vertices[i1, 0] - vertices[i0, 0], vertices[i1, 1] - vertices[i0, 1], vertices[i1, 2] - vertices[i0, 2]
        bx, by, bz = vertices[i2, 0] - vertices[i0, 0], vertices[i2, 1] - vertices[i0, 1], vertices[i2, 2] - vertices[i0, 2]
        n = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)  # length = 2 x area
        for c in range(3):
            normals[i0, c] += n[c]
            normals[i1, c] += n[c]
            normals[i2, c] += n[c]
    for v in range(vertices.shape[0]):
        norm = max(math.sqrt(normals[v, 0] ** 2 + normals[v, 1] ** 2 + normals[v, 2] ** 2), 1e-12)
        for c in range(3):
            normals[v, c] /= norm
    return normals


@functools.lru_cache(maxsize=4)
def _surface_of(body: AnnyBody) -> BodySurface:
    a = body.anny  # Anny's own model: UVs and skinning weights
    faces = body.faces.cpu().numpy().astype(np.int32)
    n = TEXTURE_SIZE
    uv = a.texture_coordinates.cpu().numpy().astype(np.float64)
    texel = np.stack([uv[:, 0] * n - 0.5, (1.0 - uv[:, 1]) * n - 0.5], axis=-1)  # v points up
    face_uv = a.face_texture_coordinate_indices.cpu().numpy()
    with torch.no_grad():
        rest = body(body.default_shape())
    vertices = rest.vertices[0].cpu().numpy().astype(np.float64)
    joint = {name: rest.keypoints[0, i].cpu().numpy() for i, name in enumerate(skeleton.KEYPOINT_NAMES)}
    dominant = a.dense_vertex_bone_weights.argmax(dim=1).cpu().numpy()  # per vertex
    bone_limb = np.array([next((g for prefix, g in _BONE_LIMBS if name.startswith(prefix)), _TORSO)
                          for name in body.joint_names])

    # Rasterise the atlas: a unit-focal pinhole maps (x, y, 1) to pixel (x, y).
    atlas = rasterize(PinholeCamera(n, n, 1.0, 1.0, 0.0, 0.0), np.eye(4),
                      np.concatenate([texel, np.ones((len(texel), 1))], axis=1), face_uv, cull_backfaces=False)
    # Uncovered texels copy the nearest covered one, so lookups at island edges are safe.
    nearest = ndimage.distance_transform_edt(atlas.face < 0, return_distances=False, return_indices=True)
    face = atlas.face[nearest[0], nearest[1]]
    bary = atlas.bary[nearest[0], nearest[1]]
    corners = faces[face]  # (n, n, 3)
    position = np.einsum("...k,...kd->...d", bary, vertices[corners])
    limb = bone_limb[dominant][np.take_along_axis(corners, bary.argmax(-1)[..., None], -1)[..., 0]]

    along = np.zeros((n, n))
    for side in ("left", "right"):
        on_side = (position[..., 0] > 0) == (side == "left")  # Anny's left is +X
        for kind, (start, end) in ((_ARM, ("shoulder", "wrist")), (_LEG, ("hip", "ankle"))):
            p0, p1 = joint[f"{side}_{start}"], joint[f"{side}_{end}"]
            where = on_side & (limb == kind)
            along[where] = (position[where] - p0) @ (p1 - p0) / ((p1 - p0) @ (p1 - p0))
    names, segment = _segmentation(n)
    head = vertices[dominant == body.joint_names.index("head")]
    direction = position - (head.min(axis=0) + head.max(axis=0)) / 2
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    hip_z = (joint["left_hip"][2] + joint["right_hip"][2]) / 2
    shoulder_z = (joint["left_shoulder"][2] + joint["right_shoulder"][2]) / 2
    return BodySurface(faces, texel[face_uv].astype(np.float32), names, segment, limb.astype(np.uint8),
                       along.astype(np.float32), position[..., 2].astype(np.float32),
                       direction[..., 2].astype(np.float32), direction[..., 1].astype(np.float32),
                       waist_z=float(hip_z + _WAIST_FRACTION * (shoulder_z - hip_z)),
                       collar_z=float(shoulder_z + _COLLAR_FRACTION * (joint["neck"][2] - shoulder_z)))


@functools.lru_cache(maxsize=16)
def _texture(body: BodySurface, appearance: Appearance) -> np.ndarray:
    texture = np.rint(appearance.part_colours()[body.parts(appearance)] * 255).astype(np.uint8)
    texture.flags.writeable = False
    return texture


def _segmentation(n: int) -> tuple[tuple[str, ...], np.ndarray]:
    """Anny's body-part segmentation: its label names and an (n, n) uint8 map of label
    indices (rows top-down)."""
    folder = resources.files("anny") / "data" / "segmentation"
    colours = yaml.safe_load((folder / "body_parts_segmentation.yaml").read_text())["colors"]
    image = cv2.imread(str(folder / "body_parts_segmentation.png"), cv2.IMREAD_COLOR)[..., ::-1]
    image = cv2.resize(image, (n, n), interpolation=cv2.INTER_NEAREST).astype(np.float64)
    names = tuple(colours)
    palette = np.array([colours[k] for k in names], dtype=np.float64)
    # The map is antialiased: each texel takes the nearest label colour.
    return names, np.argmin(((image[:, :, None, :] - palette) ** 2).sum(-1), axis=-1).astype(np.uint8)


def _grid(origin: np.ndarray, span_u: np.ndarray, span_v: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """A rectangle split into squares of about `cell` metres, two triangles each, wound so
    that their normals point along span_u x span_v."""
    nu = max(1, math.ceil(np.linalg.norm(span_u) / cell))
    nv = max(1, math.ceil(np.linalg.norm(span_v) / cell))
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    vertices = origin + s.reshape(-1, 1) * span_u + t.reshape(-1, 1) * span_v
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    v00 = (i * (nv + 1) + j).reshape(-1)
    v10, v01, v11 = v00 + nv + 1, v00 + 1, v00 + nv + 2
    faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    return vertices, faces


def _hash(seed: int, i: np.ndarray, j) -> np.ndarray:
    """Deterministic pseudo-random value in [0, 1) per integer cell (i, j)."""
    h = np.asarray(i, dtype=np.int64) * 73856093 ^ np.asarray(j, dtype=np.int64) * 19349663 ^ (seed * 83492791)
    h = (h & 0xFFFFFFFF).astype(np.uint64)
    h = (h ^ (h >> 16)) * 0x45D9F3B & 0xFFFFFFFF
    h = (h ^ (h >> 16)) * 0x45D9F3B & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return h.astype(np.float64) / 2.0**32


def _random_colour(rng: np.random.Generator, saturation=(0.1, 0.8), value=(0.2, 0.9)) -> RGB:
    return _rgb(np.array(colorsys.hsv_to_rgb(rng.random(), rng.uniform(*saturation), rng.uniform(*value))))


def _rgb(colour: np.ndarray) -> RGB:
    return tuple(round(float(c), 4) for c in colour)
