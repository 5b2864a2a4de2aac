"""Study specs: every bad spec is refused before anything runs, with the key named."""

import math
import textwrap

import numpy as np
import pytest

from studies.spec import (SpecError, builtin_names, builtin_path, design, load_spec, parse_spec,
                          sample_seeds)

GOOD = """
question = "q?"
[base]
"solver.t_end" = 3.0
"reference.t_command" = 0.5
[sampler]
kind = "random"
samples = 8
seed = 3
[dimensions."fault_left.degree"]
low = 0.1
high = 1.0
[dimensions."gains.lam"]
low = 10.0
high = 1.0e4
distribution = "log-uniform"
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_the_good_spec_loads(tmp_path):
    sp = load_spec(_write(tmp_path, GOOD))
    assert sp.name == "s" and sp.n_samples() == 8
    assert sp.dimension("gains.lam").log


@pytest.mark.parametrize("edit, key", [
    (('"fault_left.degree"', '"fault_left.degre"'), "fault_left.degre"),          # unknown parameter
    (("high = 1.0\n", "high = 0.1\n"), "high"),                                      # empty range
    (("high = 1.0\n", "high = 0.05\n"), "inverted"),                                 # inverted range
    (("samples = 8", "samples = 0"), "sampler.samples"),                             # N <= 0
    (("samples = 8", "samples = -5"), "sampler.samples"),
    (('kind = "random"', 'kind = "halton"'), "sampler.kind"),
    (('distribution = "log-uniform"', 'distribution = "normal"'), "distribution"),
    (("low = 10.0", "low = 0.0"), "low"),                                            # log-uniform needs > 0
    (('"solver.t_end" = 3.0', '"solver.tend" = 3.0'), "base.solver.tend"),           # unknown base key
    (('"solver.t_end" = 3.0', '"solver.t_end" = -3.0'), "solver.t_end"),             # bad base value
    (("high = 1.0\n", "high = 1.5\n"), "fault_left.degree"),                         # value the core refuses
    (("seed = 3", "seed = -1"), "sampler.seed"),
])
def test_bad_specs_are_refused_naming_the_key(tmp_path, edit, key):
    text = GOOD.replace(*edit)
    assert text != GOOD
    with pytest.raises(SpecError, match=key):
        load_spec(_write(tmp_path, text))


def test_malformed_toml_is_refused(tmp_path):
    with pytest.raises(SpecError, match="malformed TOML"):
        load_spec(_write(tmp_path, GOOD + "\n[sampler\n"))


@pytest.mark.parametrize("extra, key", [
    ('[output]\nmetrics = ["peak_error"]\n', "output.metrics"),
    ('[boundary]\nalong = "gains.k"\n', "boundary.along"),
    ('[[figures]]\nkind = "heatmap"\nx = "gains.lam"\n', "figures\\[0\\].y"),
    ('[output]\nmetrics = ["steps"]\n[sobol]\nmetrics = ["v_final"]\n', "sobol.metrics"),
    ('[failure]\nmetric = "steps"\n', "failure.above"),
    ('bogus = 1\n', "bogus"),
    ('[output]\nmetrics = ["infeasible_steps_1"]\n', "output.metrics"),         # the old kernel's name
    ('[failure]\nstatuses = ["ok"]\n', "failure.statuses"),
    ('[failure]\nstatuses = ["timeout"]\n', "failure.statuses"),
    ('[output]\nmetrics = ["method", "steps"]\n[failure]\nmetric = "method"\nabove = 1.0\n', "failure.metric"),
    ('[output]\nmetrics = ["lifted_1"]\n[[figures]]\nkind = "cdf"\nmetric = "lifted_1"\n', "figures\\[0\\].metric"),
])
def test_bad_sections_are_refused(tmp_path, extra, key):
    head, _, tail = GOOD.partition("[base]")
    with pytest.raises(SpecError, match=key):
        load_spec(_write(tmp_path, head + extra + "[base]" + tail))


@pytest.mark.parametrize("key, text, got", [
    ("question", "question = 5\n", "an integer"),
    ("question", "question = [\"q?\"]\n", "an array"),
    ("name", "name = 3\nquestion = \"q?\"\n", "an integer"),
    ("description", "question = \"q?\"\ndescription = 1.5\n", "a float"),
    ("preset", "question = \"q?\"\npreset = true\n", "a boolean"),
])
def test_a_top_level_string_of_another_type_says_it_must_be_a_string(tmp_path, key, text, got):
    with pytest.raises(SpecError, match=rf"{key}: must be a string .*got {got}"):
        load_spec(_write(tmp_path, text))
    with pytest.raises(SpecError, match="question: missing"):
        load_spec(_write(tmp_path, "name = \"x\"\n"))


def test_a_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + textwrap.dedent(GOOD).encode())
    sp = load_spec(p)   # an editor's mark, not 'malformed TOML: Invalid statement (at line 1, column 1)'
    assert sp.question == "q?" and sp.n_samples() == 8 and sp.hash() == load_spec(_write(tmp_path, GOOD)).hash()


def test_numbers_as_strings_are_refused_naming_the_parameter(tmp_path):
    for text in ('"350"', '"\u0663\u0665\u0660"', '"1_000"'):
        edited = GOOD.replace('"solver.t_end" = 3.0', f'"solver.t_end" = 3.0\n"plant.m1" = {text}')
        with pytest.raises(SpecError, match=r"base\.plant\.m1: must be a number"):
            load_spec(_write(tmp_path, edited))


def test_samples_from_the_command_line_supply_a_spec_without_them(tmp_path, capsys, study_main, monkeypatch):
    p = _write(tmp_path, GOOD.replace("samples = 8\n", ""))
    with pytest.raises(SpecError, match="sampler.samples: a random sampler needs the number of samples.*--samples"):
        load_spec(p)
    sp = load_spec(p, samples=16)
    assert sp.sampler.samples == 16 and sp.n_samples() == 16
    assert load_spec(_write(tmp_path, GOOD, "own.toml"), samples=16).sampler.samples == 8   # the spec's own stays
    with pytest.raises(SpecError, match="^--samples"):
        load_spec(p, samples=0)
    import studies.study

    seen = {}

    def stop(spec, **kw):
        seen.update(samples=spec.n_samples(), partial=kw["partial"])
        raise SystemExit(0)

    monkeypatch.setattr(studies.study, "run_study", stop)
    with pytest.raises(SystemExit):
        study_main(["study", str(p), "--samples", "16"])
    assert seen == {"samples": 16, "partial": None}   # the flag gives the spec's missing count: not a partial run
    assert study_main(["study", str(p)]) == 2
    assert "--samples" in capsys.readouterr().err


def test_the_cli_rejects_a_bad_spec_with_one_line_and_exit_2(tmp_path, capsys, study_main):
    main = study_main
    p = _write(tmp_path, GOOD.replace("samples = 8", "samples = 0"))
    assert main(["study", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "sampler.samples" in err
    assert main(["study", str(_write(tmp_path, GOOD)), "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err
    assert main(["study", "no-such-study"]) == 2


def test_failure_statuses_are_the_cores_and_error(tmp_path):
    from maglev.simulate import ERROR_STATUS, STATUS_NAMES

    head, _, tail = GOOD.partition("[base]")
    every = [st for st in (*STATUS_NAMES, ERROR_STATUS) if st != "ok"]
    assert {"step-limit", "no-liftoff", "error"} <= set(every)
    sp = load_spec(_write(tmp_path, head + f"[failure]\nstatuses = {every!r}\n".replace("'", '"') + "[base]" + tail))
    assert sp.failure.statuses == tuple(every)
    assert load_spec(_write(tmp_path, GOOD)).failure.statuses == tuple(every)   # default: any status but ok


def test_metrics_are_those_of_the_law_simulated(tmp_path):
    from maglev import Scenario
    from maglev.simulate import metric_names

    head, _, tail = GOOD.partition("[base]")
    # the default: every metric of the base's law, without status, plus the core's extra keys
    sp = load_spec(_write(tmp_path, GOOD))
    from maglev.simulate import result_fields

    assert sp.metrics == tuple(f for f in result_fields(Scenario().law) if f != "status")
    assert "infeasible_time_s_1" in sp.metrics and "zeta_hat_final_1" in sp.metrics
    zeta = head + '[output]\nmetrics = ["zeta_hat_final_1"]\n[base]' + tail
    load_spec(_write(tmp_path, zeta))
    with pytest.raises(SpecError, match="output.metrics.*zeta_hat_final_1.*passive"):   # not a passive-law metric
        load_spec(_write(tmp_path, zeta.replace("[base]\n", '[base]\n"controller" = "passive"\n')))
    # a controller dimension: the metrics of any of its laws (NaN for the samples of the others)
    both = zeta.replace("[base]\n", '[base]\n"controller" = "passive"\n') + '[dimensions."controller"]\nvalues = ["passive", "adaptive"]\n'
    assert load_spec(_write(tmp_path, both)).metrics == ("zeta_hat_final_1",)


def test_the_new_solver_parameters_are_settable_and_dt_needs_rk4(tmp_path):
    sp = load_spec(_write(tmp_path, GOOD + '[dimensions."solver.atol.position"]\nvalues = [1.0e-10, 1.0e-9]\n'
                          '[dimensions."solver.method"]\nvalues = ["auto", "rodas4"]\n'))
    assert sp.base_scenario().with_updates({"solver.atol.position": 1e-9}).atol.position == 1e-9
    with pytest.raises(SpecError, match="solver.atol.position"):
        load_spec(_write(tmp_path, GOOD + '[dimensions."solver.atol.position"]\nvalues = [0.1]\n'))
    with pytest.raises(SpecError, match="base.solver.dt.*rk4"):     # a fixed step without rk4
        load_spec(_write(tmp_path, GOOD.replace('"solver.t_end" = 3.0', '"solver.t_end" = 3.0\n"solver.dt" = 0.001')))
    load_spec(_write(tmp_path, GOOD.replace('"solver.t_end" = 3.0', '"solver.t_end" = 3.0\n"solver.dt" = 0.001\n"solver.method" = "rk4"')))


def test_every_builtin_spec_is_valid():
    names = builtin_names()
    assert {"fault-gain-map", "mass-load", "gain-sensitivity", "current-limit", "sample-rate",
            "sensor-noise", "track-irregularity", "liftoff"} <= set(names)
    for n in names:
        sp = load_spec(builtin_path(n))
        assert sp.name == n and sp.n_samples() > 0 and sp.figures


def test_seeds_are_spawned_not_added():
    seeds = sample_seeds(5, 100)
    ref = [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in np.random.SeedSequence(5).spawn(100)]
    assert seeds == ref
    assert len(set(seeds)) == 100 and all(0 <= s < 2**63 for s in seeds)
    assert sample_seeds(5, 10) == seeds[:10]   # a longer study extends, never reshuffles, the seeds


@pytest.mark.parametrize("kind", ["random", "sobol", "lhs"])
def test_samplers_stay_in_range_and_are_reproducible(tmp_path, kind):
    sp = load_spec(_write(tmp_path, GOOD.replace('kind = "random"', f'kind = "{kind}"').replace("samples = 8", "samples = 64")))
    rows, blocks = design(sp)
    again, _ = design(sp)
    assert rows == again and len(rows) == 64 and set(blocks) == {""}
    x = np.array([r["fault_left.degree"] for r in rows])
    lam = np.array([r["gains.lam"] for r in rows])
    assert x.min() >= 0.1 and x.max() < 1.0 and lam.min() >= 10 and lam.max() < 1e4
    if kind == "lhs":  # one point in each of the 64 strata of every dimension
        strata = np.floor((np.log(lam) - math.log(10)) / (math.log(1e4) - math.log(10)) * 64)
        assert sorted(strata) == list(range(64))
    other, _ = design(sp.with_overrides(seed=4))
    assert other != rows


def test_grid_and_samples_override(tmp_path):
    text = (GOOD.replace('kind = "random"', 'kind = "grid"').replace("samples = 8\n", "")
            .replace("high = 1.0\n", "high = 1.0\npoints = 4\n").replace('"log-uniform"', '"log-uniform"\npoints = 3'))
    sp = load_spec(_write(tmp_path, text))
    rows, _ = design(sp)
    assert len(rows) == 12 and sorted({r["gains.lam"] for r in rows}) == pytest.approx([10, 100, 1000, 1e4][:1] + [10**2.5, 1e4])
    assert len(design(sp.with_overrides(samples=25))[0]) == 25
    with pytest.raises(SpecError, match="sampler.samples"):
        load_spec(_write(tmp_path, text.replace("seed = 3", "seed = 3\nsamples = 5")))


def test_sobol_design_is_saltelli(tmp_path):
    sp = load_spec(_write(tmp_path, GOOD.replace('kind = "random"', 'kind = "sobol"').replace("samples = 8", "samples = 16")
                          + '[output]\nmetrics = ["steps"]\n[sobol]\nmetrics = ["steps"]\n'))
    rows, blocks = design(sp)
    assert sp.n_samples() == len(rows) == 16 * 4
    a, b = rows[:16], rows[16:32]
    ab1, ab2 = rows[32:48], rows[48:64]
    assert blocks[:16] == ["A"] * 16 and blocks[48:] == ["AB2"] * 16
    for i in range(16):
        assert ab1[i]["fault_left.degree"] == b[i]["fault_left.degree"] and ab1[i]["gains.lam"] == a[i]["gains.lam"]
        assert ab2[i]["gains.lam"] == b[i]["gains.lam"] and ab2[i]["fault_left.degree"] == a[i]["fault_left.degree"]
    with pytest.raises(SpecError, match="power of 2"):
        sp.with_overrides(samples=12)


def test_a_preset_goes_under_the_base_updates(tmp_path):
    from maglev.presets import REALISTIC

    sp = load_spec(_write(tmp_path, 'preset = "realistic"\n' + GOOD.replace('"solver.t_end" = 3.0', '"solver.t_end" = 3.0\n"limits.i_max" = 80.0')))
    sc = sp.base_scenario()
    assert sc.model.plant == "full" and sc.control.rate_hz == REALISTIC["control.rate_hz"]
    assert sc.limits.i_max == 80.0            # the spec's base overrides the preset
    with pytest.raises(SpecError, match="preset"):
        load_spec(_write(tmp_path, 'preset = "rig"\n' + GOOD))
