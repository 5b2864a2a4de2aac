"""The built-in control laws, registered exactly as a user's law is (see :mod:`maglev.registry`):

* :mod:`maglev.laws.adaptive`: the paper's adaptive fault-tolerant law, eqs (19)-(21);
* :mod:`maglev.laws.passive`: the passive fault-tolerant baseline, eq (27).
"""
