"""The seed's streams (v2i/rng.py): appending a stream shifts none of the others."""

import numpy as np

from v2i.rng import STREAMS, Streams


def test_streams_are_the_seed_sequence_children_in_order():
    s = Streams.from_seed(7)
    children = np.random.SeedSequence(7).spawn(len(STREAMS))
    for k, name in enumerate(STREAMS):
        assert getattr(s, name).random(3).tolist() == np.random.default_rng(children[k]).random(3).tolist(), name


def test_the_priority_stream_leaves_the_first_five_as_they_were():
    # the five streams that existed before the election's priority-clock offsets
    old = np.random.SeedSequence(7).spawn(5)
    s = Streams.from_seed(7)
    for k, name in enumerate(("demand", "traffic", "comm", "control", "app")):
        assert getattr(s, name).random(3).tolist() == np.random.default_rng(old[k]).random(3).tolist(), name
