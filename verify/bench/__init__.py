"""``maglev-ftc bench``: speed, memory and accuracy, side by side with the peers, in one run.

Every figure is measured in this run, on this machine: timings are medians of repeats (the
machines are shared and noisy; the load average is recorded with each section) and the goals
are ratios against peers measured in the same run. Nothing here is asserted in tests.

Sections (``--only`` selects some; ``--quick`` shrinks every sample):

* ``compile``: time to an answer, each in a fresh process as a user meets it: a fresh
  installation's first ``simulate`` with empty caches (the kernel's core compiles, once per
  installation), a new law's first run with the core cached (its unit alone compiles), the same
  law's first run after an edit of one default value, and ``maglev-ftc verify`` (quick) with warm
  caches and with empty ones (not with ``--quick``). Goals: <= 60 s, <= 10 s, <= 10 s, <= 60 s,
  <= 120 s.

* ``single``: one trajectory, the hold scenario and Experiment 1 case 2, each integrator at the
  loosest tolerance that meets 1e-9 m against a tight oracle (:mod:`verify.bench.peers`): this kernel,
  LSODA compiled in numba (numbalsoda) on the kernel's own vector field, scipy ``solve_ivp``
  (LSODA, DOP853), diffrax (JAX). Goals: >= 2x faster than numbalsoda, >= 100x than solve_ivp.
* ``batch``: trajectory-seconds per second of a batch of Experiment 1 case 2 variants, at the
  default tolerances and at the ladder's setting; numbalsoda's compiled loop and diffrax's vmap
  beside it. Goals: >= 20 000 traj-s/s on 2 cores, ahead of diffrax, 2 threads / 1 >= 1.8.
* ``memory``: peak RSS of a fresh process running 10 000 trajectories (goal <= 500 MB).
* ``transients``: cost per trajectory-second of the global space's violent transients, of the
  full model and of 10-kHz sampled control, against the design model's hold.
* ``agreement``: :mod:`verify.agreement` over random points of every space and study spec
  (target: 100 % agreement on status and convergence class).
* ``external-law``: the paper's law registered from a file outside the package against the same
  law built in (goal >= 0.9 of its throughput): the median, over 25 rounds of one batch of each
  in alternating order, of the round's built-in time over its external time.
* ``testing``: a downstream property test of :mod:`verify.testing` against the bare kernel calls
  for the same examples (goal <= 1.2x).
* ``runner``: the study runner's throughput against the bare batch kernel and its scaling.
* ``lmi``: the LMI design and its exact certificate.
* ``stl``: the Monte Carlo batch with the kernel's compiled STL monitors of the claims' formulas
  over the theorem space against the same batch without them, on the integrator's accepted
  points (the default; goal: >= 0.9 of the throughput) and on a 1-ms uniform grid; RTAMT's own
  offline cost per trajectory beside it, for reference (:func:`verify.bench.stl.measure_monitor_cost`).
* ``levers``: where the deep profile's time goes (:mod:`verify.bench.levers`): whether Tsit5's
  steps on sampled points of its spaces are held by stability or by accuracy, the real
  stability interval per evaluation of Tsit5 and of Verner's 7(6) pair, and the kernel's
  evaluations and time against numbalsoda's LSODA (a multistep stiff method that keeps its
  Jacobian) at the same tolerances; beside them the committed deep run's own wall time (goal
  <= 15 min), which the bench cannot afford to measure itself.

The package, one job per file:

* :mod:`~verify.bench.cli`: the command's parser and driver (``register`` is the entry point);
* :mod:`~verify.bench.goals`: the sections' names and the goals;
* :mod:`~verify.bench.harness`: medians of repeats, interleaved timings, the load average;
* :mod:`~verify.bench.sections`: one function per section, and :func:`~verify.bench.sections.run_all`;
* :mod:`~verify.bench.report`: the headline (goal against figure), bench.md, docs/core.md's table;
* :mod:`~verify.bench.peers`: the other integrators on the same closed loop, one file each;
* :mod:`~verify.bench.runner`, :mod:`~verify.bench.stl`, :mod:`~verify.bench.testing_overhead`:
  what the study runner, the compiled STL monitors and the testing API cost;
  :mod:`~verify.bench.levers`: the deep profile's levers;
* ``python3 -m verify.bench --docs`` (:mod:`~verify.bench.__main__`): docs/core.md's table from
  the committed results/bench/bench.json.
"""

from __future__ import annotations

from .cli import register

__all__ = ["register"]
