"""The GP parts of the states an arm's compiled walk checked, remembered for the edges and
state checks that come back to them (CompiledWalk): an arm's planner checks a state, then the
edge from it, and grows its trees from states it checked edges to.

A state's GP part r = h - d_geom (a lower bound of it: h >= 0 there) is kept by the state's
exact value in an open-addressing hash table, and the last RECENT_STATES of them in a ring
for the next state checks (compiled_h.h_near bounds from those). Arrays that the compiled
walk reads and writes itself: a Python dict by the state's bytes, with the per-call array
work around it, cost about as much as the compiled walk of a short edge.
"""

from __future__ import annotations

import numba
import numpy as np

KNOWN_STATES = 1 << 16  # forgotten all at once past this many (the table has twice the slots)
RECENT_STATES = 4  # the states a state check bounds its GP part from


class KnownStates:
    """The arrays of the module docstring for states of `dim` values: `memory` is what the
    compiled functions take (table states, table parts (NaN: empty), ring states, ring parts
    (NaN: empty), and counters: states in the table, the ring's next slot)."""

    def __init__(self, dim: int, enabled: bool = True) -> None:
        slots = 2 * KNOWN_STATES if enabled else 1
        self.memory = (
            np.zeros((slots, dim)),
            np.full(slots, np.nan),
            np.zeros((RECENT_STATES, dim)),
            np.full(RECENT_STATES, np.nan),
            np.zeros(2, dtype=np.int64),
        )

    def clear(self) -> None:
        """Forget every state."""
        _, parts, _, recent_parts, counters = self.memory
        parts[:], recent_parts[:], counters[:] = np.nan, np.nan, 0


@numba.njit(cache=True)
def _slot(x, slots):
    """The state's first slot: FNV-1a over its coordinates' bits (slots: a power of two)."""
    key = np.uint64(14695981039346656037)
    for bits in x.view(np.uint64):
        key = (key ^ bits) * np.uint64(1099511628211)
    key ^= key >> np.uint64(29)
    return np.int64(key & np.uint64(slots - 1))  # (uint64 + int64 is a float in numba)


@numba.njit(cache=True)
def _find(states, parts, x):
    """The slot that holds the state x, or the empty one where it would go (linear probing)."""
    slot = _slot(x, len(parts))
    while parts[slot] == parts[slot]:  # not NaN: taken
        same = True
        for d in range(len(x)):
            same = same and states[slot, d] == x[d]
        if same:
            break
        slot = (slot + 1) & (len(parts) - 1)
    return slot


@numba.njit(cache=True)
def known_part(memory, x):
    """The GP part remembered for the state x (D,), NaN if none."""
    return memory[1][_find(memory[0], memory[1], x)]


@numba.njit(cache=True)
def remember(memory, x, part):
    """Keep the GP part of the state x (D,) in the table and the ring (NaN: nothing known)."""
    if part != part:
        return
    states, parts, recent, recent_parts, counters = memory
    if len(parts) > 1:  # a table (KnownStates enabled)
        if counters[0] >= KNOWN_STATES:
            parts[:] = np.nan
            counters[0] = 0
        slot = _find(states, parts, x)
        counters[0] += parts[slot] != parts[slot]  # a new state
        states[slot, :] = x
        parts[slot] = part
    ring = counters[1] % RECENT_STATES
    recent[ring, :] = x
    recent_parts[ring] = part
    counters[1] += 1
