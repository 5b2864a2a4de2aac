"""The committed gains (results/lmi/gains.json, maglev/data/passive_gains.json) against a regeneration."""

import json

import numpy as np
import pytest

from maglev import output, paper
from maglev.params import Scenario
from lmi.certify import certify
from lmi.design import DATA_PATH, DEFAULT, GAINS_PATH, design_and_certify, passive_gains_text
from lmi.linearize import rational_model

ROOT = output.repo_root()
#: Regenerated gains may differ from the committed ones by solver-version noise and by one unit
#: in the 6th significant digit of the rounding: relative 1e-4 on K, 1e-4 on the Jacobi-scaled P.
K_RTOL = 1e-4
P_ATOL_SCALED = 1e-4


@pytest.fixture(scope="module")
def committed():
    return json.loads((ROOT / GAINS_PATH).read_text())


@pytest.fixture(scope="module")
def regenerated():
    return design_and_certify(spec=DEFAULT)


def _jacobi(P):
    P = np.asarray(P, dtype=float)
    s = 1.0 / np.sqrt(np.diag(P))
    return P * np.outer(s, s)


def test_committed_design_is_the_default(committed):
    assert committed["status"] == "certified"
    assert (committed["varpi_min"], committed["alpha"], committed["structure"]) == \
        (DEFAULT.varpi_min, DEFAULT.alpha, DEFAULT.structure)
    assert committed["solver"]["name"] == "Clarabel" and committed["solver"]["status"] == "optimal"
    assert committed["certificate"]["passed"] is True
    for key in ("cvxpy", "clarabel"):
        assert committed["versions"][key]
    assert committed["date"] and committed["provenance"]["versions"]


def test_regeneration_equals_committed(committed, regenerated):
    assert regenerated.certified
    assert np.allclose(regenerated.K, np.array(committed["K"]), rtol=K_RTOL, atol=0)
    assert np.allclose(_jacobi(regenerated.P), _jacobi(committed["P"]), atol=P_ATOL_SCALED, rtol=0)
    assert np.allclose(np.diag(regenerated.P), np.diag(committed["P"]), rtol=K_RTOL)
    assert regenerated.synthesis.objective == pytest.approx(committed["objective"], rel=1e-4)


def test_committed_values_certify_exactly(committed):
    """The certificate is re-run on the numbers as they are in the file, not on a fresh solve."""
    c = certify(committed["K"], committed["P"], rational_model(), committed["varpi_min"], committed["alpha"])
    assert c.passed
    assert c.achieved_margin == pytest.approx(committed["certificate"]["achieved_relative_margin"], rel=1e-6)


def test_data_file_equals_json(committed):
    """The core's copy (maglev.paper.passive_gains(), the passive law's defaults) is the
    certified document's, byte for byte as write_default writes it."""
    assert paper.PASSIVE_GAINS_PATH.resolve() == (ROOT / DATA_PATH).resolve()
    assert (ROOT / DATA_PATH).read_text() == passive_gains_text(committed)
    g, core = committed["gains"], paper.passive_gains()
    assert {k: core[k] for k in g} == g
    assert (core["kp"], core["kd"]) == (committed["K"][0][0], committed["K"][0][1])
    assert (core["kp_cross"], core["kd_cross"]) == (committed["K"][0][2], committed["K"][0][3])
    assert (core["varpi_min"], core["alpha"], core["structure"]) == \
        (committed["varpi_min"], committed["alpha"], committed["structure"])
    assert core["status"] == "certified"
    ps = Scenario().passive
    assert (ps.kp, ps.kd, ps.kp_cross, ps.kd_cross) == (g["kp"], g["kd"], g["kp_cross"], g["kd_cross"])


def test_write_default_writes_both_files(tmp_path, committed):
    from lmi.design import write_default

    res = write_default(tmp_path)
    doc = json.loads((tmp_path / GAINS_PATH).read_text())
    assert doc["K"] == res.K.tolist() and doc["status"] == "certified"
    assert (tmp_path / DATA_PATH).read_text() == passive_gains_text(doc)
    data = json.loads((tmp_path / DATA_PATH).read_text())
    assert data["gains"] == res.gains() == doc["gains"]
    assert np.allclose(doc["K"], committed["K"], rtol=K_RTOL)
    # the same format the core reads: every key of the committed data file, nothing else
    committed_data = json.loads((ROOT / DATA_PATH).read_text())
    assert set(data) == set(committed_data) and set(data["gains"]) == set(committed_data["gains"])
