"""Real motion-file dialects in: CMU's BVH conversions and its ASF/AMC, retargeted
without a unit and performed as captured (`style=False`)."""

import numpy as np
import pytest
import torch
from bvh_fixtures import (
    CMU_DIALECTS,
    amc_text,
    asf_text,
    cmu_bones,
    cmu_bvh_text,
    cmu_joint_name,
    cmu_walk,
)
from conftest import shared_data_dir

from synth.asf_amc import AsfAmcError, read_asf_amc
from synth.bvh import read_bvh
from synth.grounding import pose_sequence
from synth.identity import SyntheticIdentity
from synth.joint_map import map_skeleton
from synth.mocap import MotionFileError, read_motion
from synth.retarget import file_motion, limb_direction_error

FPS = 120.0
FRAMES = 240  # 2 s at CMU's 120 fps


@pytest.fixture(scope="module")
def person(anny_body):
    return SyntheticIdentity.from_seed(3, anny_body)


def _asf_amc(folder, frames=FRAMES, fps=FPS):
    (folder / "07.asf").write_text(asf_text())
    (folder / "07_01.amc").write_text(amc_text(cmu_walk(frames, fps)))
    return folder / "07_01.amc", folder / "07.asf"


def _dialect(folder, dialect, arms_down_deg=0.0):
    thorax = 0.0 if dialect.startswith("motionbuilder") else 0.11  # MotionBuilder-style: Neck at Spine1
    path = folder / f"{dialect}.bvh"
    path.write_text(cmu_bvh_text(dialect, cmu_walk(FRAMES, FPS), FPS, cmu_bones(thorax, arms_down_deg)))
    return path


def test_the_fixtures_write_each_dialects_hierarchy(tmp_path):
    m = read_bvh(_dialect(tmp_path, "motionbuilder"), fps=None)
    assert m.names[:3] == ("Hips", "LHipJoint", "LeftUpLeg") and "LeftFingerBase" in m.names
    assert m.source_fps == FPS
    np.testing.assert_array_equal(m.offsets[m.names.index("LHipJoint")], 0.0)  # LHipJoint at the root
    np.testing.assert_array_equal(m.offsets[m.names.index("Neck")], 0.0)  # Neck at Spine1
    np.testing.assert_array_equal(m.end_sites[m.names.index("LThumb")], 0.0)  # a zero-offset end site
    assert {"LeftCollar", "lowerneck", "LFingers"} <= set(read_bvh(_dialect(tmp_path, "original")).names)


@pytest.mark.parametrize("dialect", sorted(CMU_DIALECTS))
def test_a_cmu_bvh_dialect_maps_every_limb(tmp_path, dialect):
    m = read_bvh(_dialect(tmp_path, dialect))
    joint_map = map_skeleton(m.names, m.parents)
    assert joint_map.joints["left_upper_arm"] == [cmu_joint_name(dialect, "lhumerus")]
    assert joint_map.joints["chest"] == [cmu_joint_name(dialect, "thorax")]  # where the arms hang from
    assert joint_map.joints["right_shin"] == [cmu_joint_name(dialect, "rtibia")]


@pytest.mark.slow
@pytest.mark.parametrize("dialect", sorted(CMU_DIALECTS) + ["asf_amc", "original_a_pose_rest"])
def test_a_retarget_as_captured_is_plausible(anny_body, person, tmp_path, dialect):
    """Standing height within 2 % of the identity's, feet on the floor, and the limbs
    pointing where the source's point (mean over the 8 limb segments within 10 degrees)."""
    if dialect == "asf_amc":
        path, asf = _asf_amc(tmp_path)
    elif dialect == "original_a_pose_rest":  # a rest pose that is not a T-pose
        path, asf = _dialect(tmp_path, "original", arms_down_deg=40.0), None
    else:
        path, asf = _dialect(tmp_path, dialect), None
    motion = file_motion(anny_body, person, None, 0, path, asf, style=False)
    keypoints, soles = pose_sequence(anny_body, person.shape_tensor(), motion, with_soles=True)
    source = read_motion(path, asf)
    assert len(motion) == len(source.rotations) == (FRAMES - 1) // 4 + 1  # 120 fps -> 30 fps

    with torch.no_grad():  # frame 0 is the rest pose: the body stands straight
        z = anny_body(person.shape_tensor(), torch.as_tensor(motion.rotations[:1], dtype=torch.float32),
                      torch.as_tensor(motion.translation[:1], dtype=torch.float32)).vertices[0, :, 2]
    assert float(z.max() - z.min()) == pytest.approx(person.height_m, rel=0.02)
    lower = soles.min(axis=1)
    assert lower.min() > -0.01 and np.median(lower) < 0.02
    assert limb_direction_error(source, map_skeleton(source.names, source.parents), keypoints) < 10.0


@pytest.mark.slow
def test_the_identitys_style_moves_the_limbs_off_the_source(anny_body, person, tmp_path):
    """The check above can fail: the identity's own posture turns the limbs away."""
    path = _dialect(tmp_path, "original")
    motion = file_motion(anny_body, person, None, 0, path, style=True)
    keypoints = pose_sequence(anny_body, person.shape_tensor(), motion)
    source = read_bvh(path)
    n = min(len(keypoints), len(source.rotations))
    assert limb_direction_error(source, map_skeleton(source.names, source.parents), keypoints[:n]) > 5.0


def test_an_amc_motion_matches_the_same_motion_written_as_bvh(tmp_path):
    amc, asf = _asf_amc(tmp_path)
    from_asf = read_asf_amc(asf, amc)
    from_bvh = read_bvh(_dialect(tmp_path, "original"), unit="inch")  # the fixture's ASF, unthinned
    names = [cmu_joint_name("original", n) for n in from_asf.names]
    bvh_positions = from_bvh.global_positions()[:, [from_bvh.names.index(n) for n in names]] / 0.45
    np.testing.assert_allclose(from_asf.global_positions(), bvh_positions, atol=1e-6)
    assert from_asf.unit == "inch/0.45" and from_asf.scale_to_m == pytest.approx(0.0254 / 0.45)


def test_an_amc_bone_line_with_too_few_values_names_file_and_line(tmp_path):
    amc, asf = _asf_amc(tmp_path, frames=3)
    lines = amc.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("lfemur"))
    lines[k] = "lfemur 1.0 2.0"
    amc.write_text("\n".join(lines))
    with pytest.raises(AsfAmcError, match=rf"^07_01\.amc:{k + 1}: expected 3 numbers for lfemur"):
        read_asf_amc(asf, amc)


def test_an_amc_without_its_skeleton_is_refused(tmp_path):
    amc, _ = _asf_amc(tmp_path, frames=3)
    with pytest.raises(MotionFileError, match="needs its skeleton"):
        read_motion(amc)


def _nan_frames(path, rows):
    lines = path.read_text().splitlines()
    start = lines.index("MOTION") + 3
    for r in rows:
        values = lines[start + r].split()
        lines[start + r] = " ".join(["nan"] + values[1:])
    path.write_text("\n".join(lines) + "\n")


def test_a_few_nan_frames_are_bridged_by_their_neighbours(tmp_path):
    path = _dialect(tmp_path, "original")
    clean = read_bvh(path, fps=None)
    _nan_frames(path, [10, 11, 12])
    m = read_bvh(path, fps=None)
    assert np.isfinite(m.rotations).all() and np.isfinite(m.positions).all()
    np.testing.assert_allclose(m.positions[11, 0], clean.positions[11, 0], atol=1e-2)  # a smooth path
    np.testing.assert_array_equal(m.positions[20], clean.positions[20])


def test_a_long_run_of_nan_frames_names_file_and_frames(tmp_path):
    path = _dialect(tmp_path, "original")
    _nan_frames(path, range(100, 180))  # 0.67 s at 120 fps
    with pytest.raises(MotionFileError, match=r"^original\.bvh: frames 101-180 hold NaN or inf values"):
        read_bvh(path)


@pytest.mark.parametrize("fps", [24.0, 60.0, 120.0])
def test_any_capture_rate_is_resampled_to_30_fps(tmp_path, fps):
    path = tmp_path / "walk.bvh"
    path.write_text(cmu_bvh_text("original", cmu_walk(int(2 * fps), fps), fps))
    m = read_bvh(path)
    assert (m.source_fps, m.fps) == (fps, 30.0)
    assert len(m.rotations) == int(np.floor((2 * fps - 1) * 30.0 / fps + 1e-9)) + 1


def test_gimbal_locked_frames_read_as_finite_rotations(tmp_path):
    values = cmu_walk(6, FPS)
    values["lfemur"][:, 1] = 90.0  # the middle of ZYX: gimbal lock
    path = tmp_path / "locked.bvh"
    path.write_text(cmu_bvh_text("original", values, FPS))
    m = read_bvh(path, fps=None)
    assert np.isfinite(m.rotations).all()
    np.testing.assert_allclose(np.linalg.det(m.rotations), 1.0, atol=1e-9)


def _real(*parts):
    folder = shared_data_dir().joinpath("mocap", *parts)
    if not folder.is_dir():
        pytest.skip(f"real data absent: {folder} (set REWIND_DATA)")
    return folder


@pytest.mark.realdata
@pytest.mark.slow
@pytest.mark.parametrize("name", ["cmu_motionbuilder_naming.bvh", "cmu_original_naming.bvh"])
def test_the_real_cmu_bvh_dialects_import(anny_body, person, name):
    path = _real("cmu_bvh_headers") / name
    motion = file_motion(anny_body, person, None, 0, path, style=False)
    keypoints, soles = pose_sequence(anny_body, person.shape_tensor(), motion, with_soles=True)
    source = read_motion(path)
    assert np.isfinite(keypoints).all() and soles.min() > -0.01
    assert limb_direction_error(source, map_skeleton(source.names, source.parents), keypoints) < 10.0


@pytest.mark.realdata
@pytest.mark.slow
def test_the_real_cmu_asf_amc_imports(anny_body, person):
    folder = _real("cmu_asf_amc")
    amc, asf = folder / "11_01.amc.gz", folder / "11.asf"
    motion = file_motion(anny_body, person, None, 0, amc, asf, style=False)
    keypoints = pose_sequence(anny_body, person.shape_tensor(), motion)
    source = read_motion(amc, asf)
    assert len(motion) == 150  # 600 frames at 120 fps
    assert limb_direction_error(source, map_skeleton(source.names, source.parents), keypoints) < 10.0
    head_height = np.median(keypoints[:, 0, 2])
    assert 0.8 * person.height_m < head_height < person.height_m
