"""lmi: linearisation of the design model, LMI synthesis of the passive fault-tolerant gains
(cvxpy + Clarabel) and their a-posteriori certification.

Public entry point: :func:`design_and_certify` (what ``maglev-ftc bench`` times).
"""

from .design import DEFAULT, DesignResult, design_and_certify

__all__ = ["design_and_certify", "DesignResult", "DEFAULT"]
