"""The paper reproduction (``maglev-ftc reproduce``, verify/reproduce.py), in rooms by job:

* :mod:`.runs` — the experiments' scenarios, their simulation, each run's numbers, the tolerance;
* :mod:`.judging` — the paper's reported figures against the simulated ones;
* :mod:`.markdown` — the table as markdown;
* :mod:`.docpage` — the generated block of docs/reproduce.md.

The calibration (:mod:`verify.calibrate`) and the figures (:mod:`verify.figures`) use the runs;
the command (:mod:`verify.reproduce`) uses them all.
"""
