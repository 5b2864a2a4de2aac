"""A study's rows: the columns of samples.csv, the worker task that simulates a chunk of
samples into CSV lines, and reading samples.csv back into typed rows.

Numbers are written as their shortest round-trip text (``repr``), an undefined metric as an
empty field (never 0), so that reading a row back gives the same doubles, and a resumed study
writes the same bytes as an uninterrupted one.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Sequence

from maglev.params import Scenario

from .failures import TEXT_COLUMNS
from .runner import ERROR_STATUS, _evaluate_chunk, error_message
from .spec import StudySpec

__all__ = ["columns_of", "read_samples"]


def columns_of(spec: StudySpec) -> list[str]:
    cols = ["sample"]
    if spec.sobol_metrics:
        cols.append("block")
    return cols + list(spec.dimension_names) + ["seed", "status", "error"] + list(spec.metrics)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return ""  # undefined for this run (e.g. the tail error of a run that stopped): empty, never 0
        return repr(v)  # shortest round-trip text: parsing it back gives the same double
    return str(v)


def _csv_lines(rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([_fmt(v) for v in r])
    return buf.getvalue()


def _run_chunk(base: Scenario, spec_fields: tuple, items: list[tuple]) -> str:
    """Worker task: ``items`` are (sample, block, row values, seed); returns the chunk's CSV text."""
    dim_names, metrics, with_block = spec_fields
    scenarios, slots, results = [], [], [None] * len(items)
    for k, (_, _, upd, _) in enumerate(items):
        try:
            scenarios.append(base.with_updates(upd))
            slots.append(k)
        except Exception as err:  # noqa: BLE001 - an invalid combination is a sample's error
            results[k] = {"status": ERROR_STATUS, "error": error_message(err)}
    for k, res in zip(slots, _evaluate_chunk(scenarios)):
        results[k] = res
    rows = []
    for (sample, block, upd, seed), res in zip(items, results):
        row = [sample] + ([block] if with_block else []) + [upd[n] for n in dim_names]
        row += [seed, res["status"], res.get("error", "")]
        row += [res.get(m, math.nan) for m in metrics]
        rows.append(row)
    return _csv_lines(rows)


def read_samples(path: str | Path) -> tuple[list[str], list[dict[str, Any]]]:
    """samples.csv back into typed rows: numbers as int/float (exactly as written), text as str."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = []
        for rec in reader:
            rows.append({k: _parse(k, v) for k, v in zip(header, rec)})
    return header, rows


def _parse(key: str, text: str):
    if key in ("status", "error", "block") + TEXT_COLUMNS:
        return text
    if text == "":
        return math.nan  # an undefined metric (written empty by _fmt)
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return {"true": True, "false": False}.get(text, text)
