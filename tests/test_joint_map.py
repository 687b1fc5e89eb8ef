import json

import pytest
from bvh_fixtures import humanoid, manipnet_hand, sided, write_bvh
from conftest import shared_data_dir

from synth.bvh import read_bvh
from synth.joint_map import BODY_REQUIRED, HAND_REQUIRED, JointMapError, load_mapping, map_skeleton

_LIMBS = {  # side tokens, then clavicle, upper arm, forearm, hand, thigh, shin, foot, toe
    "cmu": (
        "Left", "Right", "{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand", "{S}UpLeg", "{S}Leg", "{S}Foot", "{S}ToeBase"
    ),
    "bandai_namco": (
        "L", "R", "Shoulder_{S}", "UpperArm_{S}", "LowerArm_{S}", "Hand_{S}", "UpperLeg_{S}", "LowerLeg_{S}", "Foot_{S}", "Toes_{S}"
    ),
    "hip_knee_ankle": (
        "Left", "Right", "{S}Collar", "{S}Shoulder", "{S}Elbow", "{S}Wrist", "{S}Hip", "{S}Knee", "{S}Ankle", "{S}Toe"
    ),
}


def limbs(scheme: str, prefix: str = "") -> dict:
    left, right, *names = _LIMBS[scheme]
    keys = ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe")
    return sided({f"{{side}}_{k}": prefix + n for k, n in zip(keys, names)}, left, right)


def _fingers(prefix: str) -> dict:
    table = {}
    for finger in ("thumb", "index", "middle", "ring", "pinky"):
        joints = ("cmc", "mcp", "ip") if finger == "thumb" else ("mcp", "pip", "dip")
        for n, j in enumerate(joints, start=1):
            table[f"{{side}}_{finger}_{j}"] = f"{prefix}{{S}}Hand{finger.title()}{n}"
    return sided(table, "Left", "Right")


SCHEMES = {
    "cmu": {"hips": "Hips", "spine": "Spine", "chest": "Spine1", "neck": "Neck", "head": "Head", **limbs("cmu")},
    "mixamo": {
        **{k: f"mixamorig:{n}" for k, n in (("hips", "Hips"), ("neck", "Neck"), ("head", "Head"))},
        "spine": ["mixamorig:Spine", "mixamorig:Spine1"],
        "chest": "mixamorig:Spine2",
        **limbs("cmu", prefix="mixamorig:"),
        **_fingers("mixamorig:"),
    },
    "daz": {
        "hips": "hip",
        "pelvis": "pelvis",
        "spine": ["abdomenLower", "abdomenUpper"],
        "chest": ["chestLower", "chestUpper"],
        "neck": ["neckLower", "neckUpper"],
        "head": "head",
        **sided(
            {
                "{side}_clavicle": "{S}Collar",
                "{side}_upper_arm": ["{S}ShldrBend", "{S}ShldrTwist"],
                "{side}_forearm": ["{S}ForearmBend", "{S}ForearmTwist"],
                "{side}_hand": "{S}Hand",
                "{side}_thigh": ["{S}ThighBend", "{S}ThighTwist"],
                "{side}_shin": "{S}Shin",
                "{side}_foot": "{S}Foot",
                "{side}_toe": "{S}Toe",
            },
            "l",
            "r",
        ),
    },
    "poser": {  # the Daz/Poser scheme's older names
        "hips": "hip",
        "spine": "abdomen",
        "chest": "chest",
        "neck": "neck",
        "head": "head",
        **sided(
            {
                "{side}_clavicle": "{S}Collar",
                "{side}_upper_arm": "{S}Shldr",
                "{side}_forearm": "{S}ForeArm",
                "{side}_hand": "{S}Hand",
                "{side}_buttock": "{S}Buttock",
                "{side}_thigh": "{S}Thigh",
                "{side}_shin": "{S}Shin",
                "{side}_foot": "{S}Foot",
            },
            "l",
            "r",
        ),
    },
    "bandai_namco": {
        "root": "joint_Root",
        "hips": "Hips",
        "spine": "Spine",
        "chest": "Chest",
        "neck": "Neck",
        "head": "Head",
        **limbs("bandai_namco"),
    },
    "hip_knee_ankle": {"hips": "Hips", "chest": "Chest", "neck": "Neck", "head": "Head", **limbs("hip_knee_ankle")},
    "biped": {
        "root": "Bip01",
        "hips": "Bip01 Pelvis",
        "spine": ["Bip01 Spine", "Bip01 Spine1"],
        "neck": "Bip01 Neck",
        "head": "Bip01 Head",
        **sided(
            {
                "{side}_clavicle": "Bip01 {S} Clavicle",
                "{side}_upper_arm": "Bip01 {S} UpperArm",
                "{side}_forearm": "Bip01 {S} Forearm",
                "{side}_hand": "Bip01 {S} Hand",
                "{side}_thigh": "Bip01 {S} Thigh",
                "{side}_shin": "Bip01 {S} Calf",
                "{side}_foot": "Bip01 {S} Foot",
                "{side}_toe": "Bip01 {S} Toe0",
            },
            "L",
            "R",
        ),
    },
}
# scheme fixture -> (detected scheme, a few expected canonical -> source joints)
EXPECTED = {
    "cmu": ("cmu", {"left_clavicle": ["LeftShoulder"], "left_upper_arm": ["LeftArm"], "chest": ["Spine1"]}),
    "mixamo": ("mixamo", {"hips": ["mixamorig:Hips"], "right_shin": ["mixamorig:RightLeg"]}),
    "daz": ("daz", {"left_upper_arm": ["lShldrBend", "lShldrTwist"], "neck": ["neckLower", "neckUpper"]}),
    "poser": ("daz", {"left_thigh": ["lThigh"], "spine": ["abdomen"], "chest": ["chest"]}),
    "bandai_namco": ("bandai_namco", {"hips": ["Hips"], "left_forearm": ["LowerArm_L"], "right_toe": ["Toes_R"]}),
    "hip_knee_ankle": ("hip_knee_ankle", {"left_clavicle": ["LeftCollar"], "left_upper_arm": ["LeftShoulder"]}),
    "biped": ("biped", {"hips": ["Bip01 Pelvis"], "left_shin": ["Bip01 L Calf"]}),
}


def _read(tmp_path, fixture: str, gz: bool = False):
    path = write_bvh(tmp_path / f"{fixture}.bvh{'.gz' if gz else ''}", humanoid(SCHEMES[fixture], scale=100.0), gz=gz)
    return read_bvh(path)


@pytest.mark.parametrize("fixture", sorted(SCHEMES))
def test_each_naming_scheme_imports_and_maps_all_required_joints(tmp_path, fixture):
    motion = _read(tmp_path, fixture, gz=fixture == "bandai_namco")
    scheme, expected = EXPECTED[fixture]

    jm = map_skeleton(motion.names, motion.parents)

    assert (jm.scheme, jm.kind, motion.unit) == (scheme, "body", "cm")
    assert set(BODY_REQUIRED) <= set(jm.joints)
    assert {k: jm.joints[k] for k in expected} == expected


def test_several_spine_joints_map_spine_lowest_and_chest_highest(tmp_path):
    m = _read(tmp_path, "daz")

    jm = map_skeleton(m.names, m.parents)

    assert jm.spine_chain == ("abdomenLower", "abdomenUpper", "chestLower", "chestUpper")
    assert (jm.joints["spine"], jm.joints["chest"]) == (["abdomenLower"], ["chestUpper"])


def test_without_parents_the_spine_chain_follows_the_schemes_names():
    names = [j.name for j in humanoid(SCHEMES["daz"])][::-1]  # order must not matter

    jm = map_skeleton(names)

    assert jm.spine_chain == ("abdomenLower", "abdomenUpper", "chestLower", "chestUpper")


def test_mixamo_fingers_map_to_mcp_pip_dip_and_thumb_cmc_mcp_ip(tmp_path):
    m = _read(tmp_path, "mixamo")

    jm = map_skeleton(m.names, m.parents)

    assert jm.joints["left_index_mcp"] == ["mixamorig:LeftHandIndex1"]
    assert jm.joints["right_pinky_dip"] == ["mixamorig:RightHandPinky3"]
    assert jm.joints["left_thumb_cmc"] == ["mixamorig:LeftHandThumb1"]
    assert jm.joints["left_thumb_ip"] == ["mixamorig:LeftHandThumb3"]


def test_a_manipnet_hand_maps_as_a_hand_with_split_joints_as_chains(tmp_path):
    m = read_bvh(write_bvh(tmp_path / "hand.bvh", manipnet_hand(scale=10.0)))

    jm = map_skeleton(m.names, m.parents)

    assert (jm.scheme, jm.kind, m.unit) == ("manipnet", "hand", "dm")
    assert set(HAND_REQUIRED) <= set(jm.joints)
    assert jm.joints["thumb_cmc"] == ["THUMB_CMC_FE", "THUMB_CMC_AA"]
    assert jm.joints["ring_pip"] == ["RING_PIP_FE"]


def test_a_skeleton_without_legs_names_every_missing_required_joint():
    names = [k for k in SCHEMES["cmu"].values() if "Leg" not in k and "Foot" not in k and "Toe" not in k]

    with pytest.raises(JointMapError) as err:
        map_skeleton(names)

    message = str(err.value)
    for missing in ("left_thigh", "left_shin", "left_foot", "right_thigh", "right_shin", "right_foot"):
        assert missing in message
    assert "left_hand" not in message.split("Its joints")[0]
    assert "--mapping FILE.json" in message and '"left_thigh": "<source joint name>"' in message


UNKNOWN = {
    "hips": "pelvis_jnt",
    "head": "head_jnt",
    **sided(
        {
            "{side}_upper_arm": "{S}_arm_upper",
            "{side}_forearm": "{S}_arm_lower",
            "{side}_hand": "{S}_palm",
            "{side}_thigh": "{S}_leg_upper",
            "{side}_shin": "{S}_leg_lower",
            "{side}_foot": "{S}_sole",
        },
        "L",
        "R",
    ),
}


def test_a_user_mapping_maps_an_unknown_scheme(tmp_path):
    with pytest.raises(JointMapError):
        map_skeleton(list(UNKNOWN.values()))
    path = tmp_path / "rig.json"
    path.write_text(json.dumps(UNKNOWN))

    jm = map_skeleton(list(UNKNOWN.values()), mapping=load_mapping(path))

    assert (jm.scheme, jm.kind) == ("user", "body")
    assert jm.joints["left_thigh"] == ["L_leg_upper"] and jm.joints["hips"] == ["pelvis_jnt"]


def test_a_user_mapping_overrides_the_detected_joint():
    names = list(SCHEMES["cmu"].values())

    jm = map_skeleton(names, mapping={"left_hand": ["LeftForeArm", "LeftHand"]})

    assert jm.scheme == "cmu+user"
    assert jm.joints["left_hand"] == ["LeftForeArm", "LeftHand"]
    assert jm.joints["right_hand"] == ["RightHand"]


def test_a_user_mapping_with_an_unknown_canonical_name_is_an_error():
    with pytest.raises(JointMapError, match=r"unknown canonical joint name\(s\).*: left_tigh;"):
        map_skeleton(list(SCHEMES["cmu"].values()), mapping={"left_tigh": "LeftUpLeg"})


def test_a_user_mapping_naming_a_joint_the_skeleton_lacks_is_an_error():
    with pytest.raises(JointMapError, match=r"does not have: L_Thigh$"):
        map_skeleton(list(SCHEMES["cmu"].values()), mapping={"left_thigh": "L_Thigh"})


def test_load_mapping_rejects_a_value_that_is_not_a_joint_name(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text('{"hips": 3}')

    with pytest.raises(JointMapError, match=r"rig\.json: 'hips' must map to a joint name"):
        load_mapping(path)


def test_scheme_detection_ignores_a_prefix_every_joint_shares():
    names = ["Character1_" + n for n in SCHEMES["cmu"].values()]

    jm = map_skeleton(names)

    assert jm.scheme == "cmu" and jm.joints["left_foot"] == ["Character1_LeftFoot"]


def test_parents_order_split_parts_proximal_first():
    joints = manipnet_hand()
    names = [j.name for j in joints]
    parents = [-1 if j.parent is None else names.index(j.parent) for j in joints]
    fe, aa = names.index("THUMB_CMC_FE"), names.index("THUMB_CMC_AA")
    names[fe], names[aa] = "THUMB_CMC_AA", "THUMB_CMC_FE"  # AA is now the proximal part

    jm = map_skeleton(names, parents)

    assert jm.joints["thumb_cmc"] == ["THUMB_CMC_AA", "THUMB_CMC_FE"]


def _clip(folder: str):
    path = shared_data_dir() / "mocap" / folder
    if not path.is_dir():
        pytest.skip(f"real data absent: {path} (set REWIND_DATA)")
    return sorted(path.glob("*.bvh.gz"))[0]


@pytest.mark.realdata
def test_a_bandai_namco_clip_maps_as_bandai_namco():
    m = read_bvh(_clip("bandai_namco_1"))

    jm = map_skeleton(m.names, m.parents)

    assert (jm.scheme, jm.kind) == ("bandai_namco", "body")
    assert set(BODY_REQUIRED) <= set(jm.joints)
    assert jm.spine_chain == ("Spine", "Chest")


@pytest.mark.realdata
def test_a_manipnet_clip_maps_as_a_hand():
    m = read_bvh(_clip("manipnet_hands"))

    jm = map_skeleton(m.names, m.parents)

    assert (jm.scheme, jm.kind) == ("manipnet", "hand")
    assert set(HAND_REQUIRED) <= set(jm.joints)
    assert jm.joints["thumb_cmc"] == ["THUMB_CMC_FE", "THUMB_CMC_AA"]
