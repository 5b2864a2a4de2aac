"""A standing fuzz target for the command line: hypothesis draws argument lists for every
subcommand from its documented grammar (``maglev-ftc CMD --help``), with malformed fault specs,
duplicated flags, extreme and non-numbers, unknown names and bad paths, and asserts that each
ends with exit code 0, 1 or 2, never an exception (a traceback on the real command line), a
refusal in one line, and within a bound.

``maglev.cli.main`` is called in-process (the real parser, validation and error handling), so
an exception it lets out is exactly what would print a traceback. What an accepted argument list
would then compute for minutes (claims, studies, the bench, the paper's matrix, LMI designs and
bisections) or write into the checkout (``lmi --write-default``/``--report``,
``reproduce --readme-only``) is replaced by a tripwire that stops it as "accepted"; ``simulate``
runs for real, each run bounded by a 2-s wall-clock budget. The ``ci`` profile (tests/conftest.py)
draws a modest number of examples per subcommand; ``HYPOTHESIS_PROFILE=thorough`` draws
thousands.
"""

import importlib
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from maglev.cli import main
from maglev.params import settable_parameters
from tests._preload import import_every_project_module
from tests._tally import Tally

#: A run of one drawn argument list may take at most this long [s] (a hang guard, not a speed
#: test: simulate's runs are bounded at 2 s of wall clock each).
BOUND_S = 60.0


#: The least share of drawn argument lists that must pass the parser and validation, per command:
#: about half the share measured at the ci profile (in the comment), so that a parser refusing
#: (nearly) everything fails. study's drawn lists pass rarely at the ci profile's seed (1 of 50;
#: 8 of 60 random draws): its floor asks for that one.
ACCEPTED_FLOOR = {"simulate": 0.08,   # 9 of 50
                  "params": 0.2,      # 23 of 50
                  "lmi": 0.15,        # 16 of 50
                  "study": 0.02,      # 1 of 50
                  "verify": 0.1,      # 10 of 50
                  "bench": 0.15,      # 18 of 50
                  "reproduce": 0.15}  # 17 of 50


class Accepted(Exception):
    """Raised by a tripwire: the arguments passed validation and the work would start."""


NUMBERS = (st.sampled_from(["0", "-0", "1", "-1", "0.5", "3", "15", "1e-300", "5e-324", "1e-30", "1e30",
                            "1e308", "-1e308", "1e309", "inf", "-inf", "nan", "NaN", "+inf", "0x10",
                            "1_000", "", " ", "abc", "1e", "--", "2**10", "½"])
           | st.floats(allow_nan=True, allow_infinity=True).map(repr)
           | st.integers(-2**70, 2**70).map(str))
#: Small positive counts: an integer option draws one of these as often as any other number, so
#: that argument lists with several such options still get through now and then.
COUNTS = st.sampled_from(["1", "2", "3", "8"])
KEYS = st.sampled_from(sorted(r["name"] for r in settable_parameters())) | st.sampled_from(
    ["plant", "plant.", ".m1", "plant.m1.x", "nope.x", "gains.K", "", "seed", "controller"])
SET_ITEMS = (st.builds(lambda k, v: f"{k}={v}", KEYS, NUMBERS | st.sampled_from(["adaptive", "rk4", "true", "x=y"]))
             | st.sampled_from(["plant.m1", "=3", "=", "plant.m1==3", "plant.m1 = 3"]) | st.text(max_size=12))
SIDES = st.sampled_from(["left", "right", "LEFT", "middle", "", "left:left"])
FAULT_OPTS = st.lists(st.builds(lambda k, v: f",{k}={v}", st.sampled_from(["ramp", "period", "duty", "stuck", "bogus", ""]),
                                NUMBERS) | st.sampled_from([",", ",ramp", ",,"]), max_size=3).map("".join)
FAULTS = (st.builds(lambda s, d, t, o: f"{s}:{d}@{t}{o}", SIDES, NUMBERS, NUMBERS, FAULT_OPTS)
          | st.sampled_from(["left", "left:", "left:0.5", "left:0.5@", "@5", "left:0.5@5@6", ":0.5@5"])
          | st.text(max_size=16))
CONTROLLERS = st.sampled_from(["adaptive", "passive", "", "nope", "Adaptive", "os.path:join",
                               "no_such_pkg.mod:LAW", "/nonexistent/law.py:LAW", "law.py:", ":X"])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz-files")
    (d / "a-file").write_text("just text\n")
    (d / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (d / "bad.json").write_text("{not json")
    (d / "list.json").write_text("[1, 2, 3]\n")
    (d / "params.json").write_text('{"plant.m1": 1e308, "gains.k": "nan"}\n')
    (d / "bad.toml").write_text('question = "x"\n[sampler]\nkind = 3\n')
    (d / "dir").mkdir()
    return d


def _paths(d):
    return st.sampled_from(["", " ", "/proc", "/proc/maglev-fuzz/x", "/nonexistent/x.toml", str(d / "a-file"),
                            str(d / "a-file" / "sub"), str(d / "binary.toml"), str(d / "bad.json"),
                            str(d / "list.json"), str(d / "params.json"), str(d / "bad.toml"), str(d / "dir"),
                            str(d / "new" / "deeper"), "x\0y"])


def _grammar(d):
    """Each subcommand's options: flag -> strategy of its value (None: a switch)."""
    paths = _paths(d)
    claim_ids = st.sampled_from(["exp1-fault", "global-stability", "no-such-claim", "", "--json"])
    return {
        "simulate": {"--controller": CONTROLLERS, "--reference": st.sampled_from(["liftoff", "step", "sine", "ramp", ""]),
                     "--model": st.sampled_from(["simplified", "full", "exact"]), "--fault": FAULTS,
                     "--t-end": NUMBERS, "--seed": NUMBERS, "--set": SET_ITEMS, "--from": paths,
                     "--json": None, "--out": paths},
        "params": {"--json": None, "--laws": None, "--controller": CONTROLLERS},
        "lmi": {"--varpi-min": NUMBERS, "--alpha": NUMBERS,
                "--structure": st.sampled_from(["decentralized", "full", "dense", ""]), "--out": paths,
                "--json": None, "--limits": None, "--write-default": None, "--report": None},
        "study": {"": st.sampled_from(["liftoff", "sample-rate", "mass-load"]) | st.sampled_from(["no-such-study", ""]) | paths, "--list": None,
                  "--samples": COUNTS | NUMBERS, "--seed": COUNTS | NUMBERS, "--n-jobs": COUNTS | NUMBERS,
                  "--chunk-size": COUNTS | NUMBERS, "--resume": None, "--strict": None,
                  "--backend": st.sampled_from(["loky", "loky", "dask", "mpi"]),
                  "--scheduler": st.sampled_from(["tcp://127.0.0.1:1", "", "not an address", "tcp://[::1"]),
                  "--out": paths, "--json": None},
        "verify": {"--profile": st.sampled_from(["quick", "thorough", "slow"]), "--only": claim_ids,
                   "--list": None, "--controller": CONTROLLERS, "--json": None, "--out": paths},
        "bench": {"--quick": None, "--only": st.sampled_from(["kernel", "no-such-section", ""]), "--json": None,
                  "--out": paths},
        "reproduce": {"--out": paths, "--json": None, "--quick": None, "--no-figures": None, "--no-calibrate": None,
                      "--threads": NUMBERS, "--readme-only": None},
    }


@st.composite
def argv_for(draw, command, grammar):
    """Up to 6 options of ``command`` drawn with repetition (so duplicated flags occur), in any
    order, each followed by a drawn value if it takes one; now and then a stray token. A command
    with a positional argument (key "") usually gets one first, then perhaps another."""
    opts = grammar[command]
    argv = [command]
    if "" in opts and draw(st.integers(0, 3)):   # a positional argument, usually given first as users do
        argv.append(draw(opts[""]))
    for _ in range(draw(st.integers(0, 6))):
        flag = draw(st.sampled_from(sorted(opts)))
        if flag:
            argv.append(flag)
        if opts[flag] is not None:
            argv.append(draw(opts[flag]))
    if draw(st.integers(0, 9)) == 0:
        argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from(["--nope", "-x", "extra", "--", "-"])))
    return argv


@pytest.fixture
def tripwires(monkeypatch, tmp_path):
    """Replace minutes of work, and every write into the checkout, by ``Accepted``; bound each
    simulation at 2 s of wall clock; run from an empty directory (defaults write under ./results)."""
    core = importlib.import_module("maglev.simulate")
    real = core.simulate

    def bounded(sc, *a, **k):
        return real(sc.with_updates({"solver.max_wall_s": min(2.0, sc.solver.max_wall_s)}), *a, **k)

    def trip(*a, **k):
        raise Accepted()

    patched = (("lmi.design", ["design_and_certify", "write_default"]),
               ("lmi.report", ["write_report"]), ("lmi.limits", ["smallest_varpi_min", "largest_alpha"]),
               ("studies.study", ["_run_locked"]), ("verify.claims", ["run_claims"]),
               ("verify.bench.sections", ["run_all"]), ("verify.reproduce", ["reproduce", "update_doc"]))
    # Every module first, then the patches (tests/_preload.py): lmi.limits, imported here while
    # lmi.design was patched, kept the tripwire, and tests/lmi/test_cli.py failed after this file.
    import_every_project_module()
    mods = {name: importlib.import_module(name) for name, _ in patched}
    monkeypatch.setattr(core, "simulate", bounded)
    for modname, attrs in patched:
        for attr in attrs:
            monkeypatch.setattr(mods[modname], attr, trip)
    monkeypatch.chdir(tmp_path)


def _check(argv, capsys) -> int:
    t0 = time.monotonic()
    try:
        rc = main(argv)
    except Accepted:
        rc = 0
    except SystemExit as exc:   # --help, --version
        rc = exc.code if isinstance(exc.code, int) else 2
    elapsed = time.monotonic() - t0
    _, err = capsys.readouterr()
    assert rc in (0, 1, 2), (argv, rc, err)
    assert "Traceback" not in err, (argv, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("maglev-ftc"), (argv, err)
    assert elapsed < BOUND_S, (argv, elapsed)
    return rc


@pytest.mark.parametrize("command", ["simulate", "params", "lmi", "study", "verify", "bench", "reproduce"])
def test_any_argument_list_ends_with_0_1_or_2_in_one_line_without_a_traceback(command, files, tripwires, capsys):
    grammar = _grammar(files)

    @settings(max_examples=2 * settings.default.max_examples, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(argv=argv_for(command, grammar))
    def run(argv):
        if _check(argv, capsys) == 2:
            tally.refuse()
        else:
            tally.accept()

    tally = Tally()
    run()
    # a parser that refused every argument list would pass the checks above: some must get
    # through to the work (its tripwire) or to a clean exit 0/1
    tally.assert_accepted_at_least(ACCEPTED_FLOOR[command])
