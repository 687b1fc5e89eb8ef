"""Speed of the synthetic world.

Rendering: shaded stereo frames per second, and the depth-only keypoint-visibility path,
for the Anny body in a few random poses seen by the default head-mounted rig
(`synth.rig`: two 256x256 OCam fisheyes of 190 degrees, following the head) in a seeded
room. Posing the body (see benchmarks/body_forward.py) is not timed there.

Keypoint level: observation frames per second (projection into both views, capsule
self-occlusion, detector noise) for a procedural clip, and the whole on-the-fly chain
(motion, posing, observation); plus how often the capsule occlusion model agrees with
the rendered depth test.

    python -m benchmarks.synth_speed [--frames 60] [--poses 6] [--out benchmarks/results/synth_speed.json]
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import asdict

import numba
import numpy as np
import roma
import torch

from benchmarks import time_calls, write_report
from body.models.anny_model import AnnyBody
from synth.identity import SyntheticIdentity
from synth.observations import DetectorNoise, capsule_occlusion, observe
from synth.render import Appearance, BodySurface, Scene, render_stereo
from synth.rig import RigConfig, default_rig, device_poses
from synth.visibility import stereo_keypoint_visibility

GOAL_STEREO_FPS = 10.0
GOAL_OBSERVATION_FPS = 2000.0
VISIBILITY_SCALE = 0.5
# Bones that get a random rotation (rotation vector, normal with this std, radians).
POSED_BONES = ("upperarm01", "lowerarm01", "upperleg01", "lowerleg01", "spine02", "neck01")
POSE_STD_RAD = 0.35


def random_poses(model: AnnyBody, n: int, seed: int = 0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    rotvec = torch.zeros(n, model.num_joints, 3)
    for i, name in enumerate(model.joint_names):
        if name.split(".")[0] in POSED_BONES:
            rotvec[:, i] = POSE_STD_RAD * torch.randn(n, 3, generator=generator)
    return roma.rotvec_to_rotmat(rotvec)


def summary(times: list[float]) -> dict[str, float]:
    median = statistics.median(times)
    return {"median_ms": round(median, 3), "p90_ms": round(sorted(times)[int(0.9 * len(times))], 3),
            "min_ms": round(min(times), 3), "stereo_frames_per_s": round(1000.0 / median, 2)}


def keypoint_level(model: AnnyBody, rig, config: RigConfig, seconds: float = 20.0) -> dict[str, float]:
    """Observation frames per second, alone and with motion and posing."""
    identity = SyntheticIdentity.from_seed(0, model)
    start = time.perf_counter()
    motion = identity.natural_motion(model, seconds, 0)
    with torch.no_grad():
        out = model(identity.shape_tensor(), torch.as_tensor(motion.rotations, dtype=torch.float32),
                    torch.as_tensor(motion.translation, dtype=torch.float32), with_vertices=False)
    keypoints, heads = out.keypoints.double().numpy(), out.head_pose.double().numpy()
    poses = rig.camera_poses(device_poses(heads, config))
    chain = time.perf_counter() - start
    times = []
    for k in range(5):
        t = time.perf_counter()
        observe(rig, poses, keypoints, identity.height_m, DetectorNoise(), np.random.default_rng(k))
        times.append(time.perf_counter() - t)
    frames = len(keypoints)
    return {"frames": frames, "observation_frames_per_s": round(frames / statistics.median(times), 1),
            "on_the_fly_frames_per_s": round(frames / (chain + statistics.median(times)), 1)}


def capsule_agreement(rig, poses, keypoints, vertices, faces, height_m: float) -> float:
    """Share of in-view keypoints where the capsule model and the depth test agree."""
    in_view = rig.project_world(keypoints, poses)[1]
    mesh_visible = stereo_keypoint_visibility(rig, poses, keypoints, vertices, faces, VISIBILITY_SCALE)
    capsule_hidden = capsule_occlusion(poses[..., :3, 3], keypoints, height_m)
    return float(((~capsule_hidden) == mesh_visible)[in_view].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--poses", type=int, default=6)
    parser.add_argument("--out", default="benchmarks/results/synth_speed.json")
    args = parser.parse_args()

    model = AnnyBody()
    surface = BodySurface.from_anny(model)
    with torch.no_grad():
        out = model(model.default_shape(), random_poses(model, args.poses))
    vertices = out.vertices.double().numpy()
    keypoints = out.keypoints.double().numpy()
    config = RigConfig()
    rig = default_rig(config)
    poses = rig.camera_poses(device_poses(out.head_pose.double().numpy(), config))  # (P, 2, 4, 4)
    looks = [(Appearance.random(i), Scene.random(i)) for i in range(args.poses)]

    def render(i: int) -> None:
        p = i % args.poses
        render_stereo(rig, poses[p], vertices[p], surface, *looks[p])

    def visibility(i: int) -> None:
        p = i % args.poses
        stereo_keypoint_visibility(rig, poses[p], keypoints[p], vertices[p], surface.faces, VISIBILITY_SCALE)

    for p in range(args.poses):  # compile / load the kernels, build the textures
        render(p)
        visibility(p)
    results = {"render_stereo": summary(time_calls(render, args.frames)),
               "visibility_stereo": summary(time_calls(visibility, args.frames))}
    visible = stereo_keypoint_visibility(rig, poses, keypoints, vertices, surface.faces, VISIBILITY_SCALE)
    for key, r in results.items():
        print(f"{key:18s} median {r['median_ms']:7.2f} ms   p90 {r['p90_ms']:7.2f} ms   "
              f"{r['stereo_frames_per_s']:6.1f} stereo frames/s")
    print(f"visible keypoints per view: {visible.mean():.2f}")
    observation = keypoint_level(model, rig, config)
    observation["capsule_vs_depth_test_agreement"] = round(
        capsule_agreement(rig, poses, keypoints, vertices, surface.faces, float(model.standing_height(model.default_shape()))), 3)
    print(f"observation {observation['observation_frames_per_s']:.0f} frames/s, on the fly (motion + posing + "
          f"observation) {observation['on_the_fly_frames_per_s']:.0f} frames/s, capsule occlusion agrees with the "
          f"depth test on {100 * observation['capsule_vs_depth_test_agreement']:.0f}% of in-view keypoints")

    report = {
        "benchmark": "synth_speed",
        "command": f"python -m benchmarks.synth_speed --frames {args.frames} --poses {args.poses}",
        "frames": args.frames,
        "poses": args.poses,
        "rig": {"camera": "ocam", **asdict(config)},
        "mesh": {"body_triangles": len(surface.faces), "room_triangles": [len(s.faces) for _, s in looks]},
        "visibility_depth_scale": VISIBILITY_SCALE,
        "goal_stereo_frames_per_s": GOAL_STEREO_FPS,
        "goal_observation_frames_per_s": GOAL_OBSERVATION_FPS,
        "results": results,
        "keypoint_level": observation,
        "visible_keypoint_fraction": round(float(visible.mean()), 3),
        "numba": numba.__version__,
    }
    write_report(args.out, report)


if __name__ == "__main__":
    main()
