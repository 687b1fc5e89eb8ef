import json

import numpy as np
import pytest

from body import skeleton
from body.identity import IdentityError, IdentityPrior, canonicalize


@pytest.fixture
def prior(skeleton_sequence):
    return IdentityPrior(
        height_m=1.75,
        body_model="anny",
        shape_names=("gender", "height"),
        shape=(0.0, 0.4),
        bone_lengths=np.full(len(skeleton.BONES), 0.1),
        exemplars=canonicalize(skeleton_sequence[:10]),
        meta={"source": "test"},
    )


def test_canonical_form_is_root_centred_and_faces_minus_y(skeleton_sequence):
    c = canonicalize(skeleton_sequence)
    i = skeleton.INDEX
    assert np.allclose(c[:, i["left_hip"]] + c[:, i["right_hip"]], 0, atol=1e-12)
    left = c[:, i["left_hip"]] - c[:, i["right_hip"]] + c[:, i["left_shoulder"]] - c[:, i["right_shoulder"]]
    assert np.allclose(left[:, 1], 0, atol=1e-12) and (left[:, 0] > 0).all()
    # a rigid turn about the vertical leaves the canonical form unchanged
    a = 0.7
    turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    assert np.allclose(canonicalize(skeleton_sequence @ turn.T + [3.0, -1.0, 0.0]), c, atol=1e-9)


def test_json_round_trip_keeps_every_field(prior, tmp_path):
    prior.save(tmp_path / "p.json")
    back = IdentityPrior.load(tmp_path / "p.json")
    assert back.height_m == prior.height_m and back.shape == prior.shape and back.meta == prior.meta
    assert np.allclose(back.exemplars, prior.exemplars, atol=1e-6)
    assert np.allclose(back.bone_lengths, prior.bone_lengths)


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.update(format="rewind.identity/9"), "format"),
        (lambda d: d.update(height_m=7), "height_m"),
        (lambda d: d.update(height_m="tall"), "height_m"),
        (lambda d: d["bone_lengths"]["values_m"].pop(), "bone_lengths.values_m"),
        (lambda d: d["bone_lengths"]["values_m"].__setitem__(3, -0.1), "bone_lengths.values_m[3]"),
        (lambda d: d["exemplars"]["poses"][2].pop(), "exemplars.poses"),
        (lambda d: d["exemplars"]["names"].reverse(), "exemplars.names"),
        (lambda d: d["body_model"]["shape"].append(1.0), "body_model.shape"),
        (lambda d: d.pop("body_model"), "body_model: missing"),
    ],
)
def test_a_broken_file_names_the_broken_field(prior, tmp_path, edit, field):
    data = prior.to_dict()
    edit(data)
    (tmp_path / "p.json").write_text(json.dumps(data))
    with pytest.raises(IdentityError, match=f"p.json: .*{field.replace('[', '.').replace(']', '.')}"):
        IdentityPrior.load(tmp_path / "p.json")


def test_exemplars_outside_canonical_form_are_rejected(prior, skeleton_sequence):
    with pytest.raises(IdentityError, match=r"exemplars.poses\[0\]: not in canonical form"):
        IdentityPrior(**{**prior.__dict__, "exemplars": skeleton_sequence[:10] + 1.0})
