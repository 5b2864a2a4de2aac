"""The JAX transcription of the closed loop (verify/bench/peers/diffrax_jax.py), which the diffrax
peer of ``maglev-ftc bench`` integrates, held to the kernel it re-writes:

* its vector field equals the kernel's own compiled right-hand side (``rhs_w``, through
  :class:`maglev.pointwise.ClosedLoop`) at random states of scenarios with random parameters and
  every discrete choice the transcription covers (lift-off or step target, a fault on the force
  or on the current, one or two faulty magnets, the paper's update law or the projection, with
  and without current saturation);
* a short diffrax run follows the kernel's trajectory through a lift-off, a fault and the
  recovery.

Both are cheap (a few seconds, no long integration), so CI runs them: jax and diffrax are in the
``test`` extra. Without them (a user's ``pip install -e .``) the module skips, saying so.
"""

import math

import numpy as np
import pytest

pytest.importorskip("jax", reason="jax is not installed (pip install -e '.[test]' or '.[peers]')")
pytest.importorskip("diffrax", reason="diffrax is not installed (pip install -e '.[test]' or '.[peers]')")

from maglev.experiments import experiment, hold_scenario  # noqa: E402
from maglev.pointwise import ClosedLoop  # noqa: E402
from maglev.simulate import simulate  # noqa: E402
from verify.bench.peers import common, diffrax_jax  # noqa: E402
from verify.bench.peers.kernel import kernel_scenario  # noqa: E402

#: Component by component, relative (measured on the paper's two scenarios: ~2e-13 at worst; XLA
#: may fuse a multiply-add or reassociate a sum, so bitwise equality is not expected).
RTOL_VECTOR_FIELD = 1e-12


def _random_states(rng, cl: ClosedLoop, m: int) -> list[np.ndarray]:
    """States around the scenario's own: gaps from 30 % to 110 % of the rest gap, velocities up to
    0.3 m/s, estimates 0.3-3x their initial value; some resting on the skids, some with a
    negative estimate (the square root's argument < 0: the zero command)."""
    rest = float(cl.P[0]["rest_gap"])
    y0 = cl.initial_state()
    ys = []
    for i in range(m):
        z = rng.uniform(0.3 * rest, 1.1 * rest, 2)
        v = rng.uniform(-0.3, 0.3, 2)
        zh = y0[4:6] * rng.uniform(0.3, 3.0, 2)
        if i % 5 == 1:  # resting on the skids (moving down or at rest): the skids carry it
            z[0], v[0] = rest + rng.uniform(0.0, 1e-3), abs(v[0]) * (i % 2)
        if i % 7 == 2:
            zh[1] = -zh[1]
        ys.append(np.array([z[0], v[0], z[1], v[1], zh[0], zh[1]]))
    return ys


def _random_scenario(rng, i: int):
    """Experiment 1 case 2 with every physical parameter and gain drawn, and the transcription's
    discrete choices enumerated by the bits of ``i``."""
    inf = math.inf
    upd = {
        "plant.m1": rng.uniform(250.0, 450.0), "plant.m2": rng.uniform(250.0, 450.0),
        "plant.load_mass": rng.uniform(1500.0, 2700.0), "plant.ks": rng.uniform(5e6, 2e7),
        "plant.kappa1": rng.uniform(0.003, 0.005), "plant.kappa2": rng.uniform(0.003, 0.005),
        # the law's model differs from the plant (the law reads its own copy of the masses)
        "nominal.m1": rng.uniform(250.0, 450.0), "nominal.load_mass": rng.uniform(1500.0, 2700.0),
        "gains.k": rng.uniform(50.0, 400.0), "gains.c": rng.uniform(100.0, 1000.0),
        "gains.lam": rng.uniform(1000.0, 8000.0), "gains.zeta_hat0": rng.uniform(100.0, 2000.0),
        "reference.target": rng.uniform(0.009, 0.016), "reference.t_command": rng.uniform(0.5, 2.0),
        "fault_left.degree": rng.uniform(0.2, 1.0), "fault_left.time": rng.uniform(3.0, 6.0),
        "fault_left.stuck": rng.uniform(-2.0, 2.0),
        "gains.adaptation": ("paper", "projection")[i & 1],
        "model.fault_channel": ("force", "current")[(i >> 1) & 1],
        "reference.kind": ("liftoff", "step")[(i >> 2) & 1],
        "fault_right.kind": ("none", "abrupt")[(i >> 3) & 1],
        "fault_right.degree": rng.uniform(0.2, 1.0), "fault_right.time": rng.uniform(3.0, 6.0),
        "limits.i_max": inf if i % 3 else float(rng.uniform(40.0, 80.0)),  # saturation in a third
        "solver.t_end": 8.0,
    }
    return experiment(1, 2).with_updates(upd)


def _compare_vector_fields(sc, rng, m: int = 24):
    jax = diffrax_jax.jax_with_float64()
    import jax.numpy as jnp

    vf, y0_of = diffrax_jax.jax_model(diffrax_jax.structure_of(sc))
    params = {k: jnp.asarray(v) for k, v in diffrax_jax.jax_params(sc).items()}
    cl = ClosedLoop(sc)
    ys = _random_states(rng, cl, m)
    np.testing.assert_array_equal(np.asarray(y0_of(params)), cl.initial_state())
    f = jax.jit(vf)
    bps = common.breakpoints(sc)
    times = list(rng.uniform(0.0, sc.solver.t_end, len(ys) - 2 * len(bps)))
    for b in bps:  # on both sides of every jump and at it
        times += [b * (1 - 1e-12), b]
    got = np.array([np.asarray(f(jnp.asarray(t), jnp.asarray(y), params)) for t, y in zip(times, ys)])
    want = np.array([cl.rhs(float(t), y) for t, y in zip(times, ys)])
    assert np.all(np.isfinite(want))
    np.testing.assert_allclose(got, want, rtol=RTOL_VECTOR_FIELD, atol=0.0, err_msg=str(sc.to_dict()))
    return ys, want


@pytest.mark.parametrize("which", ["experiment1_case2", "hold"])
def test_the_transcription_is_the_kernels_vector_field_on_the_papers_scenarios(which):
    sc = experiment(1, 2) if which == "experiment1_case2" else hold_scenario()
    ys, want = _compare_vector_fields(sc, np.random.default_rng(12), m=40)
    # the cases the random states were built to reach did occur
    assert any(w[0] == 0.0 for w in want) and any(y[5] < 0 for y in ys)


def test_the_transcription_is_the_kernels_vector_field_at_random_parameters():
    """Every combination of the transcription's five discrete choices but one (32 structures would
    cost 32 jit compilations; these 16 cover each choice both ways, and each pair of them), with
    every physical parameter and gain drawn."""
    rng = np.random.default_rng(2028)
    structures = set()
    for i in range(16):
        sc = _random_scenario(rng, i)
        structures.add(diffrax_jax.structure_of(sc))
        _compare_vector_fields(sc, rng)
    # each discrete choice was taken both ways (ref kind, fault 1, fault 2, channel, projection)
    for pos in (0, 2, 3, 4):
        assert len({s[pos] for s in structures}) == 2, pos


def test_a_short_diffrax_run_follows_the_kernels_trajectory():
    """Experiment 1 case 2 compressed into 1.2 s (lift-off at 0.1 s, fault at 0.6 s), both
    integrators at rtol 1e-10 with the same per-state atol: each is meant to be within
    TARGET_GAP_ERROR_M (1e-9 m) of the exact trajectory at that setting (the bench's ladder), so
    the two gaps may differ by twice that, on the 1-ms grid, no more."""
    sc = experiment(1, 2).with_updates({"reference.t_command": 0.1, "reference.liftoff_duration": 0.3,
                                        "fault_left.time": 0.6, "solver.t_end": 1.2})
    rtol = 1e-10
    res = simulate(kernel_scenario(sc, rtol), record=True)
    assert res.status == "ok"
    t = np.asarray(res.signals["t"])
    ys, accepted, _ = diffrax_jax.diffrax_solve(sc, rtol, t)
    assert accepted > 0
    gap = np.abs(ys[:, [0, 2]] - np.column_stack([res.signals["gap1"], res.signals["gap2"]]))
    assert np.max(gap) <= 2 * common.TARGET_GAP_ERROR_M, np.max(gap)
    # the run did what it was compressed to do: it lifted off from the skids (20 mm) to the target
    assert res.signals["gap1"][0] == pytest.approx(0.02) and np.min(res.signals["gap1"]) < 0.013
