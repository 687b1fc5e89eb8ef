import gzip

import numpy as np
import pytest
from bvh_fixtures import ROOT_CHANNELS, ZXY, Joint, bvh_text, humanoid, manipnet_hand, sided, write_bvh
from conftest import shared_data_dir
from scipy.spatial.transform import Rotation

from synth.bvh import BvhError, read_bvh

XYZ = ("Xrotation", "Yrotation", "Zrotation")
CMU = sided(
    {
        "hips": "Hips",
        "spine": "Spine",
        "chest": "Spine1",
        "neck": "Neck",
        "head": "Head",
        "{side}_clavicle": "{S}Shoulder",
        "{side}_upper_arm": "{S}Arm",
        "{side}_forearm": "{S}ForeArm",
        "{side}_hand": "{S}Hand",
        "{side}_thigh": "{S}UpLeg",
        "{side}_shin": "{S}Leg",
        "{side}_foot": "{S}Foot",
        "{side}_toe": "{S}ToeBase",
    },
    "Left",
    "Right",
)


def chain(order: tuple[str, ...]) -> list[Joint]:
    """Root at the origin -> A 1 m along x -> B 0.5 m along y, each with 3 rotations in `order`."""
    return [
        Joint("Root", None, (0.0, 0.0, 0.0), order),
        Joint("A", "Root", (1.0, 0.0, 0.0), order),
        Joint("B", "A", (0.0, 0.5, 0.0), order, end_site=(0.0, 0.0, 0.25)),
    ]


def test_a_90_degree_root_rotation_puts_the_child_on_the_rotated_offset(tmp_path):
    joints = [Joint("Root", None, (0.0, 0.0, 0.0), ZXY), Joint("Tip", "Root", (1.0, 0.0, 0.0), ZXY)]
    path = write_bvh(tmp_path / "fk.bvh", joints, motion={"Root": np.array([[90.0, 0.0, 0.0]])})

    g = read_bvh(path, unit="m").global_positions()

    np.testing.assert_allclose(g[0, 1], [0.0, 1.0, 0.0], atol=1e-12)


def test_channel_orders_zxy_and_xyz_describe_the_same_motion(tmp_path):
    rots = Rotation.random(4 * 3, random_state=0)  # 4 frames x 3 joints
    files = {}
    for order in (ZXY, XYZ):
        seq = "".join(c[0] for c in order)  # intrinsic, as BVH: "ZXY" -> Rz @ Rx @ Ry
        angles = rots.as_euler(seq, degrees=True).reshape(4, 3, 3)
        motion = {n: angles[:, k] for k, n in enumerate(("Root", "A", "B"))}
        files[seq] = read_bvh(write_bvh(tmp_path / f"{seq}.bvh", chain(order), motion=motion), unit="m")

    local = rots.as_matrix().reshape(4, 3, 3, 3)
    a_to_b = np.array([1.0, 0, 0]) + local[:, 1] @ np.array([0, 0.5, 0])  # (4, 3) in the root's frame
    expected_b = np.einsum("tij,tj->ti", local[:, 0], a_to_b)
    for motion in files.values():
        np.testing.assert_allclose(motion.global_positions()[:, 2], expected_b, atol=1e-9)
    np.testing.assert_allclose(files["ZXY"].end_site_positions()[2], files["XYZ"].end_site_positions()[2], atol=1e-9)


def test_position_channels_replace_the_offset_on_any_joint(tmp_path):
    joints = chain(ZXY)
    joints[1] = Joint("A", "Root", (1.0, 0.0, 0.0), ZXY + ("Xposition", "Yposition", "Zposition"))
    motion = {"A": np.array([[0.0, 0.0, 0.0, 0.2, 0.3, 0.4]])}

    m = read_bvh(write_bvh(tmp_path / "pos.bvh", joints, motion=motion), unit="m")

    np.testing.assert_allclose(m.positions[0, 1], [0.2, 0.3, 0.4])
    np.testing.assert_allclose(m.offsets[1], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(m.global_positions()[0, 2], [0.2, 0.8, 0.4])


def test_a_joint_without_channels_keeps_its_offset_and_no_rotation(tmp_path):
    joints = chain(ZXY)
    joints[1] = Joint("A", "Root", (1.0, 0.0, 0.0), ())
    motion = {"Root": np.array([[0.0, 0.0, 90.0]]), "B": np.array([[0.0, 0.0, 0.0]])}

    m = read_bvh(write_bvh(tmp_path / "zero.bvh", joints, motion=motion), unit="m")

    np.testing.assert_array_equal(m.rotations[0, 1], np.eye(3))
    np.testing.assert_allclose(m.global_positions()[0, 2], [0.0, 0.5, -1.0], atol=1e-12)  # Ry(90) x -> -z


def test_crlf_line_endings_and_tabs_read_like_lf_and_spaces(tmp_path):
    motion = {"Root": np.array([[10.0, 20.0, 30.0]]), "A": np.array([[5.0, 0.0, 0.0]])}
    lf = tmp_path / "lf.bvh"
    crlf = tmp_path / "crlf.bvh"
    lf.write_text(bvh_text(chain(ZXY), motion))
    crlf.write_bytes(bvh_text(chain(ZXY), motion, newline="\r\n", indent="\t").encode())

    expected = read_bvh(lf, unit="m").global_positions()
    np.testing.assert_array_equal(read_bvh(crlf, unit="m").global_positions(), expected)


def test_gzip_is_detected_from_its_magic_bytes_not_the_suffix(tmp_path):
    path = tmp_path / "packed.bvh"  # gzipped, no .gz suffix
    path.write_bytes(gzip.compress(bvh_text(chain(ZXY)).encode()))

    assert read_bvh(path, unit="m").names == ("Root", "A", "B")


def test_end_sites_keep_their_offsets(tmp_path):
    m = read_bvh(write_bvh(tmp_path / "end.bvh", chain(ZXY)), unit="m")

    assert list(m.end_sites) == [2]
    np.testing.assert_allclose(m.end_sites[2], [0.0, 0.0, 0.25])
    np.testing.assert_allclose(m.end_site_positions()[2][0], [1.0, 0.5, 0.25])


def _spinning_root(n_frames: int) -> dict[str, np.ndarray]:
    """Root translating 0.1 m and turning 10 degrees about z per frame."""
    k = np.arange(n_frames, dtype=float)
    return {"Root": np.stack([0.1 * k, 0 * k, 0 * k, 10 * k, 0 * k, 0 * k], axis=1)}


def test_60_fps_resamples_to_every_other_source_frame_exactly(tmp_path):
    joints = [Joint("Root", None, (0.0, 0.0, 0.0), ROOT_CHANNELS), Joint("A", "Root", (1.0, 0.0, 0.0), ZXY)]
    rng = np.random.default_rng(1)
    motion = {"Root": rng.uniform(-90, 90, (9, 6)), "A": rng.uniform(-90, 90, (9, 3))}
    path = write_bvh(tmp_path / "60.bvh", joints, motion=motion, frame_time=1 / 60)

    source = read_bvh(path, fps=None, unit="m")
    out = read_bvh(path, unit="m")

    assert (source.fps, out.fps, out.source_fps) == (60.0, 30.0, 60.0)
    np.testing.assert_array_equal(out.rotations, source.rotations[::2])
    np.testing.assert_array_equal(out.positions, source.positions[::2])


def test_24_fps_resamples_to_30_fps_by_slerp_and_linear_interpolation(tmp_path):
    joints = [Joint("Root", None, (0.0, 0.0, 0.0), ROOT_CHANNELS), Joint("A", "Root", (1.0, 0.0, 0.0), ZXY)]
    path = write_bvh(tmp_path / "24.bvh", joints, motion=_spinning_root(5), frame_time=1 / 24)

    m = read_bvh(path, unit="m")

    assert m.rotations.shape[0] == 6  # 4/24 s long: frames at 0, 1/30, ..., 5/30 s
    # output frame 1 (t = 1/30 s) is source frame 0.8: 0.08 m and 8 degrees
    np.testing.assert_allclose(m.positions[1, 0], [0.08, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.rotations[1, 0], Rotation.from_euler("z", 8, degrees=True).as_matrix(), atol=1e-12)


def test_a_file_at_the_target_rate_keeps_its_frames_bit_exact(tmp_path):
    motion = {"Root": np.random.default_rng(2).uniform(-90, 90, (5, 3))}
    path = write_bvh(tmp_path / "30.bvh", chain(ZXY), motion=motion)
    assert "Frame Time: 0.0333333" in path.read_text()  # rounded as real files write it

    m = read_bvh(path, unit="m")

    assert m.source_fps == 30.0
    np.testing.assert_array_equal(m.rotations, read_bvh(path, fps=None, unit="m").rotations)


def test_a_cm_body_is_detected_as_cm(tmp_path):
    m = read_bvh(write_bvh(tmp_path / "cm.bvh", humanoid(CMU, scale=100.0)))

    assert (m.unit, m.scale_to_m) == ("cm", 0.01)
    np.testing.assert_allclose(m.offsets[m.names.index("LeftForeArm")], [0.28, 0.0, 0.0])


def test_a_metre_body_is_detected_as_metres(tmp_path):
    m = read_bvh(write_bvh(tmp_path / "m.bvh", humanoid(CMU)))

    assert (m.unit, m.scale_to_m) == ("m", 1.0)


def test_a_hand_in_metres_is_judged_against_hand_size(tmp_path):
    m = read_bvh(write_bvh(tmp_path / "hand.bvh", manipnet_hand()))

    assert m.unit == "m"  # as a body it would read as decimetres


def test_an_explicit_unit_overrides_detection(tmp_path):
    m = read_bvh(write_bvh(tmp_path / "cm.bvh", humanoid(CMU, scale=100.0)), unit="mm")

    assert (m.unit, m.scale_to_m) == ("mm", 0.001)
    np.testing.assert_allclose(m.offsets[m.names.index("LeftForeArm")], [0.028, 0.0, 0.0])


def test_a_size_between_units_keeps_the_files_own_unit(tmp_path):
    path = write_bvh(tmp_path / "child.bvh", humanoid(CMU, scale=50.0))  # 1.2 m if cm, 3.0 m if inch
    m = read_bvh(path)

    assert (m.unit, m.scale_to_m) == (None, None)
    np.testing.assert_allclose(m.offsets[m.names.index("LeftForeArm")], [14.0, 0.0, 0.0])


def test_a_row_with_the_wrong_number_of_values_names_file_and_line(tmp_path):
    lines = bvh_text(chain(ZXY), n_frames=3).splitlines()
    lines[-2] = lines[-2].rsplit(" ", 1)[0]  # drop one value of the second frame
    path = tmp_path / "walk.bvh"
    path.write_text("\n".join(lines))

    expected = rf"^walk\.bvh:{len(lines) - 1}: row has 8 values, the hierarchy declares 9 channels$"
    with pytest.raises(BvhError, match=expected):
        read_bvh(path, unit="m")


def test_fewer_rows_than_declared_frames_is_an_error(tmp_path):
    text = bvh_text(chain(ZXY), n_frames=3)
    path = tmp_path / "walk.bvh"
    path.write_text(text.replace("Frames: 3", "Frames: 4"))

    with pytest.raises(BvhError, match=r"^walk\.bvh: MOTION has 4 frames declared but 3 rows$"):
        read_bvh(path, unit="m")


def test_a_malformed_offset_names_file_and_line(tmp_path):
    lines = bvh_text(chain(ZXY)).splitlines()
    assert lines[7].strip().startswith("OFFSET")  # joint A's
    lines[7] = "    OFFSET 1.0 0.0"
    path = tmp_path / "walk.bvh"
    path.write_text("\n".join(lines))

    with pytest.raises(BvhError, match=r"^walk\.bvh:8: expected OFFSET x y z$"):
        read_bvh(path, unit="m")


def _data(*parts: str):
    folder = shared_data_dir().joinpath(*parts)
    if not folder.is_dir():
        pytest.skip(f"real data absent: {folder} (set REWIND_DATA)")
    return sorted(folder.glob("*.bvh.gz"))


@pytest.mark.realdata
def test_a_bandai_namco_clip_reads_at_30_fps_in_cm_with_a_human_height():
    m = read_bvh(_data("mocap", "bandai_namco_1")[0])

    assert (m.source_fps, m.fps, m.unit) == (30.0, 30.0, "cm")
    y = m.global_positions()[..., 1]  # Y up
    head_above_toes = y[:, m.names.index("Head")] - y[:, m.names.index("Toes_L")]
    assert 1.2 < np.median(head_above_toes) < 1.9


@pytest.mark.realdata
def test_a_manipnet_hand_clip_resamples_from_120_to_30_fps():
    path = _data("mocap", "manipnet_hands")[0]
    source = read_bvh(path, fps=None)
    m = read_bvh(path)

    assert (m.source_fps, m.fps, m.unit) == (120.0, 30.0, "dm")
    assert m.rotations.shape[0] == (source.rotations.shape[0] - 1) // 4 + 1
    np.testing.assert_array_equal(m.rotations[1], source.rotations[4])
