"""The remembered GP parts (planning/compiled_known.py) against a Python dict by state."""

import numpy as np

from ccgp_torch.planning.compiled_known import RECENT_STATES, KnownStates, known_part, remember


def test_remembered_parts_are_a_dict_by_exact_state_with_a_ring_of_the_last():
    rng = np.random.default_rng(0)
    known = KnownStates(7)
    states = rng.normal(size=(3000, 7))
    states[1000:2000] = states[0]  # states one coordinate apart share most of their bits
    states[1000:2000, 3] += np.arange(1, 1001) * 1e-12
    truth = {}
    for i in rng.integers(0, len(states), 6000):  # repeats overwrite
        part = float(rng.normal())
        remember(known.memory, states[i], part)
        truth[states[i].tobytes()] = part
    remember(known.memory, states[1], np.nan)  # NaN: nothing known, nothing kept
    for state in states:
        expected = truth.get(state.tobytes(), np.nan)
        np.testing.assert_equal(known_part(known.memory, state), expected)
    assert known.memory[4][0] == len(truth)  # states in the table
    last = [states[i] for i in rng.choice(2000, RECENT_STATES, replace=False)]
    for j, state in enumerate(last):
        remember(known.memory, state, float(j))
    ring = {s.tobytes(): p for s, p in zip(known.memory[2], known.memory[3], strict=True)}
    assert ring == {s.tobytes(): float(j) for j, s in enumerate(last)}
    known.clear()
    assert np.isnan(known_part(known.memory, states[0]))
