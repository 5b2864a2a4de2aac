"""verify.bench.harness.median_times_interleaved: one time per function per round, in round order;
with ``alternate`` every other round runs the functions in the reverse order."""

from verify.bench import harness


def test_interleaved_rounds_keep_their_order_and_alternate_on_request():
    for alternate in (False, True):
        calls = []
        fns = {"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}
        timed = harness.median_times_interleaved(fns, 4, alternate=alternate)
        rounds = ["".join(calls[i:i + 2]) for i in range(0, 8, 2)]
        assert rounds == (["ab", "ba", "ab", "ba"] if alternate else ["ab"] * 4)
        assert set(timed) == {"a", "b"} and all(len(v[1]) == 4 and v[0] >= 0.0 for v in timed.values())
