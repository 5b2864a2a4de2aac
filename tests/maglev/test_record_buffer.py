"""A recorded run writes into a buffer its thread keeps for the next one (maglev.simulate.
_record_buffer): what a run returns must stay the caller's, whatever runs come after, on any
thread, and a record above the kept size must come out the same."""

import importlib
import threading

import numpy as np

from maglev import simulate
from maglev.experiments import experiment

S = importlib.import_module("maglev.simulate")  # the module (maglev.simulate is also the function's name)


def _short(case: int, degree: float):
    return experiment(1, case).with_updates({"solver.t_end": 8.0, "fault_left.degree": degree})


def _signals(r):
    return {k: v.copy() for k, v in r.signals.items()}


def _same(a, b):
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def test_a_returned_record_is_not_changed_by_later_runs():
    first = simulate(_short(2, 0.4))
    kept = _signals(first)
    later = simulate(_short(1, 0.9))  # another trajectory through the same thread's buffer
    assert not _same(_signals(later), kept)  # they differ, so an aliased buffer would show
    simulate(_short(2, 0.7))
    assert _same(_signals(first), kept)


def test_a_record_above_the_kept_size_is_the_same(monkeypatch):
    sc = _short(2, 0.5)
    kept = _signals(simulate(sc))
    monkeypatch.setattr(S, "RECORD_BUFFER_KEEP_BYTES", 1024)
    assert _same(_signals(simulate(sc)), kept)


def test_threads_recording_at_once_each_get_their_own_trajectory():
    scs = [_short(1 + i % 2, 0.3 + 0.1 * i) for i in range(4)]
    alone = [_signals(simulate(sc)) for sc in scs]
    out = [None] * len(scs)

    def work(i):  # each run compared: one shared buffer shows once two runs overlap
        out[i] = all(_same(_signals(simulate(scs[i])), alone[i]) for _ in range(8))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(scs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == [True] * len(scs)
