from body import skeleton


def test_layout_is_16_body_then_20_left_then_20_right_finger_keypoints():
    names = skeleton.KEYPOINT_NAMES
    assert len(names) == 56 and len(set(names)) == 56
    assert names[:4] == ("head", "neck", "left_shoulder", "right_shoulder")
    assert names[14:16] == ("left_toe", "right_toe")
    assert names[16:20] == ("left_thumb_cmc", "left_thumb_mcp", "left_thumb_ip", "left_thumb_tip")
    assert names[20] == "left_index_mcp" and names[35] == "left_pinky_tip"
    assert names[36] == "right_thumb_cmc" and names[55] == "right_pinky_tip"


def test_hand_sets_are_21_keypoints_in_mano_order_wrist_first():
    for side, hand in zip(("left", "right"), skeleton.HANDS):
        assert len(hand) == 21
        assert skeleton.KEYPOINT_NAMES[hand[0]] == f"{side}_wrist"
        assert skeleton.KEYPOINT_NAMES[hand[4]] == f"{side}_thumb_tip"
        assert skeleton.KEYPOINT_NAMES[hand[5]] == f"{side}_index_mcp"


def test_mirror_swaps_sides_and_is_an_involution():
    m = skeleton.MIRROR
    assert all(m[m[i]] == i for i in range(56))
    assert skeleton.KEYPOINT_NAMES[m[skeleton.INDEX["left_index_tip"]]] == "right_index_tip"
    assert m[skeleton.INDEX["head"]] == skeleton.INDEX["head"]


def test_bones_form_a_tree_per_part_and_the_graph_connects_everything():
    assert len(skeleton.BODY_BONES) == 12 and len(skeleton.HAND_BONES) == 40
    children = [b for _, b in skeleton.BONES]
    assert len(children) == len(set(children)), "each keypoint has at most one parent bone"
    reached, frontier = {0}, [0]
    neighbours = {i: set() for i in range(56)}
    for a, b in skeleton.GRAPH_EDGES:
        neighbours[a].add(b)
        neighbours[b].add(a)
    while frontier:
        for n in neighbours[frontier.pop()] - reached:
            reached.add(n)
            frontier.append(n)
    assert reached == set(range(56))


def test_upper_body_is_head_neck_shoulders_elbows_wrists():
    names = {skeleton.KEYPOINT_NAMES[i] for i in skeleton.UPPER_BODY}
    assert names == {"head", "neck"} | {f"{s}_{p}" for s in ("left", "right") for p in ("shoulder", "elbow", "wrist")}


def test_subset_edges_reindexes_into_the_subset():
    edges = skeleton.subset_edges(skeleton.GRAPH_EDGES, skeleton.LEFT_HAND)
    assert len(edges) == 20 and all(0 <= a < 21 and 0 <= b < 21 for a, b in edges)
