"""The paper's Figs 4-17 (Section 5) redrawn from simulation, one PNG per paper figure.

Each figure shows the left magnet, as the paper's do: air gap delta_1 (eq 1), coil current i_1
or the adaptation estimate zeta_hat_1 (eq 21) against time, with the design-model (eq 12) and the
realistic-model runs overlaid, the target x_d drawn and the fault onset marked. The passive
figures overlay both passive gain sets (certified LMI gains, the paper's K_f read in SI).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from maglev.output import save_figure

from .reproduction.runs import MODELS, run_key

#: Paper figure number -> (experiment, case, controllers, quantity, the paper's caption).
PAPER_FIGURES: dict[int, tuple[int, int, tuple[str, ...], str, str]] = {
    4: (1, 1, ("adaptive",), "gap", "Air gap tracking response in normal condition (static levitation without actuator failure)"),
    5: (1, 1, ("adaptive",), "current", "Control current response in normal condition (static levitation without actuator failure)"),
    6: (1, 2, ("passive-lmi", "passive-paper-kf"), "gap", "Passive FTC: air gap response with partial actuator failure (varpi_1 = 0.5)"),
    7: (1, 2, ("passive-lmi", "passive-paper-kf"), "current", "Passive FTC: current response with partial actuator failure (varpi_1 = 0.5)"),
    8: (1, 2, ("adaptive",), "gap", "Proposed FTC: air gap response with partial actuator failure (varpi_1 = 0.5)"),
    9: (1, 2, ("adaptive",), "current", "Proposed FTC: current response with partial actuator failure (varpi_1 = 0.5)"),
    10: (1, 2, ("adaptive",), "zeta", "Proposed FTC: adaptation gain zeta_hat_1 (varpi_1 = 0.5)"),
    11: (2, 1, ("adaptive",), "gap", "Air gap tracking response in normal condition (track tracking without actuator failure)"),
    12: (2, 1, ("adaptive",), "current", "Control current response in normal condition (track tracking without actuator failure)"),
    13: (2, 2, ("passive-lmi", "passive-paper-kf"), "gap", "Passive FTC: air gap tracking response with partial actuator failure (varpi_1 = 0.5)"),
    14: (2, 2, ("passive-lmi", "passive-paper-kf"), "current", "Passive FTC: tracking current response with partial actuator failure (varpi_1 = 0.5)"),
    15: (2, 2, ("adaptive",), "gap", "Proposed FTC: air gap tracking response with partial actuator failure (varpi_1 = 0.5)"),
    16: (2, 2, ("adaptive",), "current", "Proposed FTC: tracking current response with partial actuator failure (varpi_1 = 0.5)"),
    17: (2, 2, ("adaptive",), "zeta", "Proposed FTC: adaptation gain zeta_hat_1 in Experiment 2 (varpi_1 = 0.5)"),
}

_LABELS = {"adaptive": "adaptive", "passive-lmi": "passive, LMI gains", "passive-paper-kf": "passive, paper K_f (SI)"}
_STYLE = {("design", 0): dict(color="tab:blue", lw=1.6), ("realistic", 0): dict(color="tab:orange", lw=1.0, alpha=0.85),
          ("design", 1): dict(color="tab:green", lw=1.6, ls="--"),
          ("realistic", 1): dict(color="tab:red", lw=1.0, ls="--", alpha=0.85)}
_YLABEL = {"gap": "air gap $\\delta_1$ [mm] (up: farther from the track)", "current": "coil current $i_1$ [A]",
           "zeta": "adaptation estimate $\\hat\\zeta_1$ [kg]"}


def figure_file(number: int) -> str:
    return f"fig{number:02d}.png"


def _zoom_window(case: int, t_cmd: float, t_fault: float | None) -> tuple[float, float]:
    """The interval the right-hand panel magnifies: the lift-off, or the fault transient."""
    if case == 2 and t_fault is not None:
        return t_fault - 0.3, t_fault + 2.0
    return t_cmd - 0.2, t_cmd + 1.5


def draw_figure(number: int, runs: dict[str, Any], path: Path) -> dict[str, Any]:
    """Draw paper figure ``number`` from ``runs`` (verify.reproduction.runs.run_matrix) into ``path``.

    Left panel: the whole run, as the paper shows it. Right panel: the same curves magnified on
    the lift-off (case 1) or on the fault transient (case 2), where the differences are.
    """
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    exp, case, controllers, qty, caption = PAPER_FIGURES[number]
    fig, (ax, az) = plt.subplots(1, 2, figsize=(11.0, 4.6), gridspec_kw={"width_ratios": [1.6, 1.0]})
    used, notes = [], []
    t_fault = t_cmd = None
    curves = []  # (t, y, ok) of every drawn run, for the zoom limits
    ref_drawn = False
    for ci, ctl in enumerate(controllers):
        for model in MODELS:
            run = runs.get(run_key(exp, case, ctl, model))
            if run is None:
                continue
            s, sc = run.result.signals, run.scenario
            t_fault = sc.first_fault_time
            t_cmd = sc.reference.t_command
            t = s["t"]
            if qty == "zeta" and "zeta_hat1" not in s:
                continue
            y = 1e3 * s["gap1"] if qty == "gap" else (s["i_act1"] if qty == "current" else s["zeta_hat1"])
            ok = run.result.status == "ok"
            label = f"{_LABELS[ctl]}, {model} model"
            if not ok:
                label += f" ({run.result.status} at {run.result.metrics['t_end_s']:.2f} s)"
            for a in (ax, az):
                a.plot(t, y, label=label, **_STYLE[(model, ci)])
            curves.append((t, y, ok))
            used.append(run.key)
            if not ref_drawn and qty == "gap":
                for a in (ax, az):
                    a.plot(t, 1e3 * s["x_d"], "k:", lw=1.2, label="target $x_d$")
                curves.append((t, 1e3 * s["x_d"], True))
                ref_drawn = True
            if not ref_drawn and qty == "zeta" and t_fault is not None:
                # The true zeta_1 = M_1 / varpi_1 that the estimate should approach (eq 21).
                m1, w = sc.plant.m1, sc.fault_left.degree
                tt = np.array([0.0, t_fault, t_fault, sc.solver.t_end])
                zz = np.array([m1, m1, m1 / w, m1 / w])
                for a in (ax, az):
                    a.plot(tt, zz, color="k", ls=":", lw=1.2, label="true $\\zeta_1 = M_1/\\varpi_1$")
                curves.append((tt, zz, True))
                ref_drawn = True
    for a in (ax, az):
        if t_cmd is not None:
            a.axvline(t_cmd, color="0.5", ls="-.", lw=0.8,
                      label=f"suspension command ({t_cmd:g} s)" if a is ax else None)
        if t_fault is not None:
            a.axvline(t_fault, color="r", ls="--", lw=1.0,
                      label=f"fault onset ($\\varpi_1$ = 0.5 at {t_fault:g} s)" if a is ax else None)
        a.set_xlabel("time [s]")
        a.set_ylabel(_YLABEL[qty])
        a.grid(alpha=0.3)
    if qty == "gap":
        ax.set_ylim(0.0, 22.0)  # the physical range: track at 0, landing skids at 20 mm
    else:
        # Runs that failed leave the axis (their legend entry says so) instead of squashing the rest.
        okv = [y[np.isfinite(y)] for t, y, ok in curves if ok]
        okv = [v for v in okv if v.size]
        if okv:
            vmin, vmax = min(float(v.min()) for v in okv), max(float(v.max()) for v in okv)
            pad = 0.15 * (vmax - vmin) + 1e-3 * max(abs(vmax), 1e-9)
            ax.set_ylim(min(0.0, vmin - pad), vmax + pad)
    if t_cmd is not None:
        lo, hi = _zoom_window(case, t_cmd, t_fault)
        az.set_xlim(lo, hi)
        vals = [y[(t >= lo) & (t <= hi)] for t, y, ok in curves if ok]
        vals = [v[np.isfinite(v)] for v in vals if v.size]
        if vals:
            vmin = min(float(v.min()) for v in vals if v.size)
            vmax = max(float(v.max()) for v in vals if v.size)
            pad = 0.1 * (vmax - vmin) + 1e-3 * max(abs(vmax), 1e-9)
            az.set_ylim(vmin - pad, vmax + pad)
        az.set_title("magnified: " + ("fault transient" if case == 2 else "lift-off"), fontsize=9)
    ax.legend(loc="best", fontsize=7.5)
    # the symbols as the legends draw them (the caption itself stays plain text in table.json)
    shown = caption.replace("varpi_1", r"$\varpi_1$").replace("zeta_hat_1", r"$\hat\zeta_1$")
    fig.suptitle("\n".join(textwrap.wrap(f"Fig. {number} (simulated, left magnet): {shown}", 110)), fontsize=10)
    if notes:
        fig.text(0.01, 0.005, "; ".join(notes), fontsize=7.5, color="0.3", va="bottom")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return {"figure": number, "file": path.name, "caption": caption, "runs": used}


def draw_all(runs: dict[str, Any], out_dir: Path) -> list[dict[str, Any]]:
    return [draw_figure(n, runs, Path(out_dir) / figure_file(n)) for n in PAPER_FIGURES]
