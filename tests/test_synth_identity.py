"""Synthetic identities: bodies, ways of moving and their ground-truth priors."""

import numpy as np
import pytest

from body.identity import canonicalize
from synth.grounding import pose_sequence
from synth.identity import POPULATION_HEIGHT_RANGE_M, SyntheticIdentity

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def people(anny_body):
    return [SyntheticIdentity.from_seed(seed, anny_body) for seed in range(6)]


def test_an_identity_is_reproducible_from_its_seed(anny_body, people):
    again = SyntheticIdentity.from_seed(3, anny_body)
    assert again == people[3]
    assert np.array_equal(again.prior(anny_body).exemplars, people[3].prior(anny_body).exemplars)


def test_identities_have_adult_heights_both_genders_and_their_exact_height(anny_body, people):
    assert all(POPULATION_HEIGHT_RANGE_M[0] <= p.height_m <= POPULATION_HEIGHT_RANGE_M[1] for p in people)
    assert {p.shape[0] for p in people} == {0.0, 1.0}
    for p in people[:3]:
        assert float(anny_body.standing_height(p.shape_tensor())) == pytest.approx(p.height_m, abs=1e-3)


def test_the_prior_holds_ten_exemplars_and_the_true_bone_lengths(anny_body, people):
    prior = people[0].prior(anny_body)
    assert prior.num_exemplars == 10 and prior.height_m == people[0].height_m
    assert np.allclose(prior.bone_lengths, anny_body.bone_lengths(people[0].shape_tensor())[0].numpy(), atol=1e-6)
    spread = np.linalg.norm(prior.exemplars[:, None] - prior.exemplars[None], axis=-1).mean(-1)
    assert spread[~np.eye(10, dtype=bool)].min() > 0.005, "exemplars are distinct poses"


def test_a_persons_exemplars_predict_their_motion_better_than_anyone_elses(anny_body, people):
    """The body and style are strong enough to matter: a person's clip frames lie
    nearer (16 body keypoints) to their own exemplar poses than to anyone else's."""
    body = slice(0, 16)
    exemplars = [p.prior(anny_body).exemplars[:, body] for p in people]
    recognised = 0
    for k, person in enumerate(people):
        frames = canonicalize(pose_sequence(anny_body, person.shape_tensor(), person.natural_motion(anny_body, 6.0, 1)))
        nearest = [np.linalg.norm(frames[:, None, body] - e[None], axis=-1).mean(-1).min(1).mean() for e in exemplars]
        recognised += int(np.argmin(nearest)) == k
    assert recognised >= len(people) - 1
