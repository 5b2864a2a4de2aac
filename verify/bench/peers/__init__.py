"""The peers a user could pick instead of this suite, each on the same closed loop, side by side.

Every peer integrates the same problem (one scenario: the design model eq 12 with the adaptive
law eqs 19-21) from the same initial state, stops at the same breakpoints, and is judged the same
way (:mod:`~verify.bench.peers.common`):

* **accuracy**: the largest difference of either gap from a tight oracle (scipy DOP853, rtol
  1e-13, atol 1e-4 x the kernel's, on the kernel's own vector field) on the 1-ms grid over the
  whole horizon;
* **setting**: from the ladder ``RTOL_LADDER`` (rtol 1e-6 ... 1e-12, each state's atol the
  scenario's own scaled by rtol / solver.rtol, so the ratios the suite chose per state are kept),
  the loosest rung whose accuracy is <= ``TARGET_GAP_ERROR_M``; if no rung meets it the tightest
  is timed and the dict says ``meets_target: False``;
* **time**: the median wall time of ``repeats`` runs at that setting with minimal output (the
  kernel: its metrics only; LSODA and diffrax: the end state of each segment or of the run;
  scipy: its own steps), measured apart from the accuracy run, after compilation (the machines
  are shared and noisy: medians, and the load average is recorded).

The peers, one file each:

1. :mod:`~verify.bench.peers.numbalsoda_lsoda`: LSODA (numbalsoda) on the kernel's compiled
   vector field through one ``numba.cfunc`` per (plant, law), which reads the scenario's records
   through their addresses; a compiled loop over a batch;
2. :mod:`~verify.bench.peers.scipy_ivp`: scipy ``solve_ivp`` (LSODA, DOP853) on the kernel's
   vector field (``rhs_w``), a Python call per evaluation;
3. :mod:`~verify.bench.peers.diffrax_jax`: diffrax Tsit5 with a PID controller and the
   breakpoints as jump times, on a JAX transcription of the model (tested against the kernel's
   vector field; its accuracy is measured like every other peer's, so a transcription error
   shows up as an error), jit-compiled before timing; and a ``jax.vmap`` batch;
4. :mod:`~verify.bench.peers.kernel`: the suite's own kernel, ``simulate(sc, record=False)`` (and,
   for reference, its compiled run alone, packed once); its batch rate through
   ``simulate_batch`` on 1 thread and on all cores.

:mod:`~verify.bench.peers.compare` puts them side by side: one run each (``compare_single``) and
batch rates (``compare_batch``), each peer at the setting its ladder picks on the paper's case
over the same horizon, re-checked on the batch's two extremes.

A peer whose package is missing returns ``available: False`` with how to install it; no peer
function raises for a run that fails: the dict says what went wrong. numbalsoda, jax and
diffrax are optional (``pip install -e '.[peers]'``) and imported only inside the functions
that use them.
"""
