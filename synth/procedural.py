"""A procedural body-motion source, so the toolkit works without any mocap data.

Activities — idle with sway, conversational gestures, walking, turning on the spot and
reaching — follow each other with smooth cross-fades. Each writes joint-angle curves
(world-aligned axes of Anny's reference pose: +X left, +Y back, +Z up) weighted by its
envelope; the root's horizontal travel is not made up here but comes from planting
the feet (`synth.grounding.plant_feet`), so walking does not skate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.motion import JointChannels, Motion, smooth_noise, smoothstep

ACTIVITIES = ("idle", "gesture", "walk", "turn", "reach")
X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
SIDES = (("L", 1.0), ("R", -1.0))  # bone suffix, mirror sign for rotations about Y and Z


@dataclass(frozen=True)
class ProceduralConfig:
    seconds: float = 10.0
    fps: float = 30.0
    min_activity_s: float = 2.0
    max_activity_s: float = 5.0
    crossfade_s: float = 0.5
    # relative frequency of each activity in ACTIVITIES order
    weights: tuple[float, ...] = (1.0, 1.5, 2.0, 0.7, 1.0)
    gesture_height: float = 0.0  # rad added to the forearm raise of gestures


def procedural_motion(joint_names: tuple[str, ...], seed: int, config: ProceduralConfig = ProceduralConfig()) -> Motion:
    """A reproducible motion of `config.seconds` from `seed` (root translation zero:
    see the module doc)."""
    rng = np.random.default_rng(seed)
    frames = int(round(config.seconds * config.fps))
    ch = JointChannels(joint_names, frames)
    t = np.arange(frames) / config.fps
    yaw_rate = np.zeros(frames)

    start = 0.0
    p = np.asarray(config.weights) / np.sum(config.weights)
    while start < config.seconds:
        kind = ACTIVITIES[rng.choice(len(ACTIVITIES), p=p)]
        length = rng.uniform(config.min_activity_s, config.max_activity_s)
        envelope = _envelope(t, start, start + length, config.crossfade_s)
        yaw_rate += envelope * _ACTIVITY[kind](ch, t, envelope, rng, config)
        start += length

    _breathe_and_sway(ch, t, rng, config.fps)
    rotations = ch.rotations()
    # The heading integrates the turning rate; it rotates the root about the vertical.
    heading = np.cumsum(yaw_rate) / config.fps
    from scipy.spatial.transform import Rotation

    rotations[:, 0] = Rotation.from_rotvec(np.outer(heading, Z)).as_matrix() @ rotations[:, 0]
    return Motion(rotations, np.zeros((frames, 3)), config.fps)


def _envelope(t: np.ndarray, start: float, stop: float, fade: float) -> np.ndarray:
    return smoothstep((t - start + fade / 2) / fade) * smoothstep((stop + fade / 2 - t) / fade)


# Anny's reference pose holds the arms out at about 40 degrees; people let them hang.
ARM_HANG = 0.62


def _breathe_and_sway(ch: JointChannels, t: np.ndarray, rng: np.random.Generator, fps: float) -> None:
    """Always on: arms hanging, breathing in the chest, a slow weight shift and head drift."""
    n = len(t)
    for side, s in SIDES:
        ch.add(f"upperarm01.{side}", Y, s * ARM_HANG)
    ch.add("spine02", X, 0.015 * np.sin(2 * np.pi * t / rng.uniform(3.5, 5.0)))
    ch.add("root", Y, smooth_noise(rng, n, fps, 2.5, 0.02))
    ch.add("spine04", Y, smooth_noise(rng, n, fps, 2.5, 0.02))
    ch.add("neck01", Z, smooth_noise(rng, n, fps, 1.5, 0.12))
    ch.add("neck01", X, smooth_noise(rng, n, fps, 2.0, 0.06))


def _idle(ch, t, w, rng, config) -> float:
    """Standing: arms hang with small drift, weight on one leg."""
    n = len(t)
    for side, s in SIDES:
        ch.add(f"upperarm01.{side}", X, w * smooth_noise(rng, n, config.fps, 2.0, 0.05))
        ch.add(f"lowerarm01.{side}", X, w * (-0.15 + smooth_noise(rng, n, config.fps, 2.0, 0.08)))
    lean = rng.choice([-1.0, 1.0]) * rng.uniform(0.02, 0.05)
    ch.add("root", Y, w * lean)
    return 0.0


def _gesture(ch, t, w, rng, config) -> float:
    """Talking with the hands: forearms raised, beats of the hands and wrists."""
    n = len(t)
    for side, s in SIDES:
        active = rng.uniform(0.3, 1.0)
        ch.add(f"upperarm01.{side}", X, w * active * (-0.25 + smooth_noise(rng, n, config.fps, 0.8, 0.2)))
        ch.add(f"upperarm01.{side}", Y, w * active * s * (-0.15 + smooth_noise(rng, n, config.fps, 0.9, 0.1)))
        raise_ = -1.1 - config.gesture_height
        ch.add(f"lowerarm01.{side}", X, w * active * (raise_ + smooth_noise(rng, n, config.fps, 0.6, 0.35)))
        ch.add(f"wrist.{side}", Z, w * active * s * smooth_noise(rng, n, config.fps, 0.5, 0.4))
        ch.add(f"wrist.{side}", X, w * active * smooth_noise(rng, n, config.fps, 0.5, 0.25))
    ch.add("spine03", Z, w * smooth_noise(rng, n, config.fps, 1.2, 0.08))
    return 0.0


def _walk(ch, t, w, rng, config) -> float:
    """Walking: hip, knee and ankle cycles, counter-swinging arms, pelvis and torso twist."""
    cadence = rng.uniform(0.85, 1.05)  # strides per second
    phase = 2 * np.pi * cadence * t + rng.uniform(0, 2 * np.pi)
    amplitude = rng.uniform(0.8, 1.1)
    for side, s in SIDES:
        ph = phase if side == "L" else phase + np.pi
        ch.add(f"upperleg01.{side}", X, w * amplitude * (-0.38 * np.sin(ph) - 0.05))
        # the knee bends most in swing (leg moving forward) and a little after heel strike
        knee = 0.55 * np.clip(np.sin(ph - 0.9), 0, None) ** 1.5 + 0.12 * np.clip(np.sin(ph + 1.6), 0, None)
        ch.add(f"lowerleg01.{side}", X, w * amplitude * knee)
        ch.add(f"foot.{side}", X, w * amplitude * (-0.15 * np.sin(ph + 0.6)))
        ch.add(f"upperarm01.{side}", X, w * amplitude * 0.3 * np.sin(ph))
        ch.add(f"lowerarm01.{side}", X, w * (-0.25 - 0.1 * np.sin(ph)))
    ch.add("root", Z, w * 0.06 * np.sin(phase))
    ch.add("spine03", Z, w * -0.08 * np.sin(phase))
    turning = rng.choice([0.0, rng.uniform(-0.4, 0.4)])
    return turning


def _turn(ch, t, w, rng, config) -> float:
    """Turning on the spot with small steps."""
    phase = 2 * np.pi * 1.4 * t
    for side, s in SIDES:
        ph = phase if side == "L" else phase + np.pi
        step = np.clip(np.sin(ph), 0, None)
        ch.add(f"upperleg01.{side}", X, w * -0.25 * step)
        ch.add(f"lowerleg01.{side}", X, w * 0.45 * step)
    ch.add("neck01", Z, w * rng.uniform(-0.3, 0.3))
    return rng.choice([-1.0, 1.0]) * rng.uniform(0.6, 1.3)


def _reach(ch, t, w, rng, config) -> float:
    """Reaching forward, up or down with one or both arms; the torso helps."""
    n = len(t)
    sides = [SIDES[rng.integers(2)]] if rng.random() < 0.7 else list(SIDES)
    height = rng.uniform(-0.4, 1.0)  # below (bend) to above the shoulder
    for side, s in sides:
        ch.add(f"upperarm01.{side}", X, w * -(0.9 + 0.7 * height))
        ch.add(f"upperarm01.{side}", Y, w * s * rng.uniform(-0.3, 0.2))
        ch.add(f"lowerarm01.{side}", X, w * -rng.uniform(0.05, 0.5))
        ch.add(f"wrist.{side}", X, w * smooth_noise(rng, n, config.fps, 0.7, 0.2))
    bend = max(0.0, -height) * 0.6 + 0.1
    ch.add("spine03", X, w * bend)
    ch.add("spine01", X, w * bend * 0.5)
    return 0.0


_ACTIVITY = {"idle": _idle, "gesture": _gesture, "walk": _walk, "turn": _turn, "reach": _reach}
