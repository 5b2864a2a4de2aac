"""lmi: linearisation of the design model, LMI synthesis of the passive fault-tolerant gains
(cvxpy + Clarabel) and their a-posteriori certification."""
