"""The generated block of docs/reproduce.md: how to run, the table, the calibration's best fits,
two figures and the hand-written interpretation. Only the block between the markers is
rewritten; the rest of the page is hand-written and kept."""

from __future__ import annotations

import json
from pathlib import Path

from maglev import output

DOC_FIGURES = (8, 13)  # the adaptive law's fault transient (Exp 1) and the passive one's (Exp 2)
DOC_BEGIN, DOC_END = "<!-- BEGIN reproduce -->", "<!-- END reproduce -->"
#: The page whose generated block :func:`update_doc` rewrites, relative to the checkout's root.
DOC_PAGE = Path("docs") / "reproduce.md"


def docs_block(out_dir: Path, interpretation: str) -> str:
    """The generated block of ``docs/reproduce.md``: how to run, the table, the calibration, two
    figures and ``interpretation`` (the paragraph on what the comparison means)."""
    table = (out_dir / "table.md").read_text().split("\n", 2)[2].strip()
    cal_path = out_dir / "calibration.json"
    cal_lines = []
    if cal_path.exists():
        cal = json.loads(cal_path.read_text())
        for name, f in cal["fits"].items():
            b = f.get("best")
            if not b:
                cal_lines.append(f"- {name}: no grid point keeps the magnet up through the fault window")
                continue
            vals = ", ".join(f"`{k}` = {v}" for k, v in b["values"].items())
            res = ", ".join(f"{100 * r:+.0f} %" for r in b["residual_rel"])
            cal_lines.append(f"- {name}: best {vals}; residuals {res} (RMS {b['rms_rel']:.2f}); "
                             f"{f['n_within_tolerance']} of {f['n_points']} grid points within tolerance")
    try:  # links relative to the page (docs/ of the checkout) when the results live inside it
        rel = Path("..") / out_dir.resolve().relative_to(output_root())
    except ValueError:
        rel = out_dir.resolve()
    figs = "\n".join(f"![Fig. {n} simulated]({rel.as_posix()}/fig{n:02d}.png)" for n in DOC_FIGURES)
    parts = [
        "`maglev-ftc reproduce` (most of its time is the calibration grid; `--quick`: a coarse grid; "
        "`--no-calibrate`: none, the table and figures only) "
        "runs Experiments 1 and 2, cases 1 and 2, with the adaptive law and the passive law (certified LMI "
        "gains; the paper's K_f read in SI) on the design model (eq 12) and the realistic model "
        "(`maglev.presets.REALISTIC`), and writes `./results/paper/` of the current directory: "
        "`table.md`/`table.json`, `fig04.png` ... "
        "`fig17.png` (one per paper figure), `calibration.md`/`calibration.json`. "
        "The committed copy below is `results/paper/`.", "",
        table, "",
        "Calibration (FITTED values, not measured; `results/paper/calibration.md` has the profiles and ranges):", "",
        *cal_lines, "",
        figs, "",
        interpretation.strip(), "",
    ]
    return "\n".join(parts)


def output_root() -> Path:
    return output.repo_root()


def update_doc(block: str, page: Path | None = None) -> None:
    """Replace only the ``reproduce`` block of ``docs/reproduce.md`` (read, replace, write in one
    step); everything outside the markers is hand-written and kept."""
    page = page or output.repo_root() / DOC_PAGE
    text = page.read_text()
    i, j = text.find(DOC_BEGIN), text.find(DOC_END)
    if i < 0 or j < i:
        raise ValueError(f"{page}: no {DOC_BEGIN} ... {DOC_END} block")
    output.atomic_write_text(page, text[:i + len(DOC_BEGIN)] + "\n" + block.strip() + "\n" + text[j:])
