"""LMI baseline gains of the passive fault-tolerant controller (eq 27), generated.

Do not edit: regenerate with `maglev-ftc lmi --write-default` (lmi/design.py), which
writes results/lmi/gains.json and this file from the same certified design.
Delta i_j = KP e_j + KD de_j/dt + KP_CROSS e_other + KD_CROSS de_other/dt  (SI: A/m, A s/m).
"""

KP = 9302.99
KD = 109.202
KP_CROSS = 0.0
KD_CROSS = 0.0
VARPI_MIN = 0.4
ALPHA = 10.0
STRUCTURE = 'decentralized'
CERTIFIED = True
SOURCE = "results/lmi/gains.json"
