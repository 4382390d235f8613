import numpy as np
import pytest

from sim.seeding import stream, trial_seed_sequence


def _draw(base, participant, speed, trial, name):
    seq = trial_seed_sequence(base, participant=participant, speed=speed, trial=trial)
    return stream(seq, name).standard_normal(8)


def test_same_key_same_numbers():
    a = _draw(7, "p1", "fast", 3, "sensor")
    b = _draw(7, "p1", "fast", 3, "sensor")
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "other",
    [
        (8, "p1", "fast", 3, "sensor"),
        (7, "p2", "fast", 3, "sensor"),
        (7, "p1", "slow", 3, "sensor"),
        (7, "p1", "fast", 4, "sensor"),
        (7, "p1", "fast", 3, "motion"),
    ],
)
def test_every_key_part_changes_the_stream(other):
    assert not np.array_equal(_draw(7, "p1", "fast", 3, "sensor"), _draw(*other))


def test_negative_seed_is_refused():
    with pytest.raises(ValueError, match="seed"):
        trial_seed_sequence(-1, participant="p1", speed="fast", trial=0)
