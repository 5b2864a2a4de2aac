"""The reproduction table as markdown (results/paper/table.md): one row per reported figure,
the design and realistic models' values with their deviations and verdicts, and the other
reading of the percentage errors beneath."""

from __future__ import annotations

from typing import Any

from .runs import MODELS, TOLERANCE, Tolerance

def _fmt_cell(c: dict[str, Any]) -> str:
    t = c.get("t_event_s")
    if c["status"].startswith("ok-then-"):
        return f"{c['value']:.3g} (then {c['status'][8:]} at {t:.2f} s)"
    if c["status"] != "ok":
        return f"{c['status']}" + (f" at {t:.2f} s" if t is not None else "")
    v = c["value"]
    if v is None:
        return "never settled"
    txt = f"{v:.3g}"
    if "deviation_rel" in c:
        txt += f" ({100 * c['deviation_rel']:+.1f} %)"
    if "note" in c:
        txt += f" ({c['note']})"
    o = c.get("over_seeds")
    if o:
        txt += (f" [{o['n']} other noise seeds: {o['mean']:.3g} +- {o['std']:.2g}"
                + (f", {o['n_failed']} failed" if o["n_failed"] else "") + "]")
    return txt


def _verdict(c: dict[str, Any]) -> str:
    return "yes" if c["reproduced"] else "no"


def render_table_md(rows: list[dict[str, Any]], tol: Tolerance = TOLERANCE) -> str:
    lines = ["| paper's figure | paper | design model (eq 12) | reproduced | realistic model | reproduced |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        p = r["paper"]
        ptxt = ("<= 1 % (none)" if r["kind"] == "overshoot" else
                (f"<= {p:g}" if r["kind"] == "bound" else f"{p:g}"))
        lines.append(f"| {r['text']} | {ptxt} | {_fmt_cell(r['design'])} | {_verdict(r['design'])} | "
                     f"{_fmt_cell(r['realistic'])} | {_verdict(r['realistic'])} |")
    lines.append("")
    other = "target" if tol.error_denominator == "reference" else "reference"
    sens = []
    for r in rows:
        if r["kind"] != "pct":
            continue
        vals = []
        for model in MODELS:
            v = r[model].get("of_target_pct" if other == "target" else "of_reference_pct")
            vals.append(f"{model} {'-' if v is None else format(v, '.3g')}")
        sens.append(f"{r['id']}: {', '.join(vals)}")
    if sens:
        lines.append(f"The error at 5 s read as % of {'the 12-mm target gap' if other == 'target' else 'x_d(t)'} "
                     "instead (the paper does not say which; `Tolerance.error_denominator`): " + "; ".join(sens) + ".")
        lines.append("")
    lines.append(f"Reproduction tolerance (fixed in `verify/reproduction/runs.py:TOLERANCE`): {tol.describe()}. "
                 "In brackets after a percentage: its deviation from the paper's value. "
                 "With sensor noise (realistic model) the verdict is on the drawn run shown in the figures; "
                 "the spread over other seeds is given beside it.")
    return "\n".join(lines) + "\n"
