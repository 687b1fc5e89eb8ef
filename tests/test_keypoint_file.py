import json

import numpy as np
import pytest

from body.keypoint_file import KeypointFileError, KeypointSequence, load_keypoints, save_keypoints


@pytest.fixture
def sequence_file(skeleton_sequence, tmp_path):
    path = tmp_path / "seq.json"
    save_keypoints(path, KeypointSequence.from_keypoints(skeleton_sequence, fps=30.0))
    return path


def test_round_trip(sequence_file, skeleton_sequence):
    seq = load_keypoints(sequence_file)
    assert seq.keypoints.shape == (12, 56, 3) and seq.fps == 30.0 and seq.frame == "world"
    assert np.allclose(seq.keypoints, skeleton_sequence, atol=1e-6)
    assert np.allclose(np.diff(seq.timestamps), 1 / 30)


def test_names_in_another_order_are_reordered_into_the_layout(sequence_file, skeleton_sequence):
    data = json.loads(sequence_file.read_text())
    order = np.random.default_rng(1).permutation(56)
    data["names"] = [data["names"][k] for k in order]
    data["keypoints"] = np.asarray(data["keypoints"])[:, order].tolist()
    sequence_file.write_text(json.dumps(data))
    assert np.allclose(load_keypoints(sequence_file).keypoints, skeleton_sequence, atol=1e-6)


def _broken(path, edit):
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.update(format="other"), "format: expected 'rewind.keypoints/1'"),
        (lambda d: d.update(fps=0), "fps: expected a positive number"),
        (lambda d: d["names"].pop(), "names: expected 56 names"),
        (lambda d: d["names"].__setitem__(0, "nose"), "names: unknown keypoint name 'nose'"),
        (lambda d: d["names"].__setitem__(0, "neck"), "names: missing 'head'"),
        (lambda d: d["keypoints"][3].pop(), "keypoints: expected (a )?T x 56 x 3"),
        (lambda d: d["keypoints"][4][7].__setitem__(1, None), r"keypoints\[4\]\[7\]: not finite \(right_wrist\)"),
        (lambda d: d["timestamps"].pop(), "timestamps: expected 12 values"),
        (lambda d: d["timestamps"].reverse(), "timestamps: must be finite and strictly increasing"),
        (lambda d: d.pop("keypoints"), "keypoints: missing"),
    ],
)
def test_a_malformed_file_gets_a_message_naming_file_and_field(sequence_file, edit, message):
    with pytest.raises(KeypointFileError, match=f"seq.json: {message}"):
        load_keypoints(_broken(sequence_file, edit))


def test_not_json_is_reported_as_such(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(KeypointFileError, match="x.json: not valid JSON"):
        load_keypoints(tmp_path / "x.json")
