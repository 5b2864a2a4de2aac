"""The run's events: contact with the track ends it; a magnet reaching its skids ends it as a
drop if it had lifted off, and is otherwise an inelastic landing (velocity reset to zero, the run
goes on). The integrator locates them (:mod:`maglev.integrate`); these are its hooks.
"""

from __future__ import annotations

from . import signals as S
from .integrate import leaf
from .layout import (
    E_ZG1, E_ZG2, E_ZGD1, E_ZGD2, J_LIFTED, NJ, SKID_SAME_INSTANT_M, STATUS_CONTACT, STATUS_DROP, W_EX,
    W_TRACK)

__all__ = ['events', 'event_rates', 'on_event', 'EVENT_ATOL_FACTOR']


# ---------------------------------------------------------------------------------------------
# Events
# ---------------------------------------------------------------------------------------------


@leaf
def events(t, y, c, g):
    p = c[0]
    w = c[2]
    zg1, _, zg2, _ = S.track(p, w[W_TRACK:], t)
    gap1 = y[0] - zg1
    gap2 = y[2] - zg2
    g[0] = min(gap1, gap2) - p.min_gap
    g[1] = p.rest_gap - gap1
    g[2] = p.rest_gap - gap2


#: The integrator searches a step for a dip of a gap event through zero only where the event
#: function is above this many position tolerances (solver.atol.position) at both ends: at rest
#: on its skids a magnet's gap wobbles about rest_gap by about one tolerance (measured: 9e-14 m at
#: atol 1e-13 m), and a "landing" found at every wobble restarted the integration for nothing.
EVENT_ATOL_FACTOR = 100.0


@leaf
def event_rates(t, y, dy, c, gd):
    """d/dt of :func:`events` at (t, y), given dy = f(t, y) and called right after that
    evaluation: the track's heights and rates are those the vector field left in the work
    array (the integrator's search for grazes inside a step uses them)."""
    w = c[2]
    r1 = dy[0] - w[W_EX + E_ZGD1]
    r2 = dy[2] - w[W_EX + E_ZGD2]
    gd[0] = r1 if y[0] - w[W_EX + E_ZG1] <= y[2] - w[W_EX + E_ZG2] else r2
    gd[1] = -r1
    gd[2] = -r2


@leaf
def on_event(k, t, y, c):
    p = c[0]
    w = c[2]
    ms = c[3]
    if k == 0:
        return STATUS_CONTACT
    side = k - 1
    if ms[side * NJ + J_LIFTED] > 0.0:
        return STATUS_DROP
    # A magnet that never lifted off lands on its skids again: inelastic, the run goes on. The
    # other magnet may land at the same instant (before a fault the two are symmetric): its
    # surface is crossed too, and it would never trigger an event of its own.
    zg1, _, zg2, _ = S.track(p, w[W_TRACK:], t)
    for j in range(2):
        zg = zg1 if j == 0 else zg2
        landing = j == side or (y[2 * j] - zg >= p.rest_gap - SKID_SAME_INSTANT_M and y[2 * j + 1] > 0.0)
        if landing:
            if j != side and ms[j * NJ + J_LIFTED] > 0.0:
                return STATUS_DROP
            y[2 * j] = p.rest_gap + zg
            y[2 * j + 1] = min(y[2 * j + 1], 0.0)
    return 0
