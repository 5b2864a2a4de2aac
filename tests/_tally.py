"""Counting what a fuzz test's examples did, so that the test can fail when too few got through.

A fuzz test of the form "refused in one line, or runs" passes trivially for a validator that
refuses everything: each refused example returns early. Each such test counts its accepted and
refused examples in a :class:`Tally` and, after hypothesis has run them all, asserts a floor on
the accepted share. The floors sit well below the shares measured at the ``ci`` profile (each
test states both), so they hold for the random ``thorough`` profile too, and fail for a
validator that accepts (almost) nothing.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Tally:
    accepted: int = 0
    refused: int = 0

    def accept(self) -> None:
        self.accepted += 1

    def refuse(self) -> None:
        self.refused += 1

    @property
    def total(self) -> int:
        return self.accepted + self.refused

    def assert_accepted_at_least(self, share: float) -> None:
        assert self.total > 0, "no example ran"
        got = self.accepted / self.total
        print(f"accepted {self.accepted} of {self.total} ({got:.0%})")   # shown by pytest -s / on failure
        assert got >= share, (f"only {self.accepted} of {self.total} drawn inputs were accepted "
                              f"({got:.0%} < {share:.0%}): the test no longer reaches the code past validation")
