"""Everything that touches files or the environment: provenance, JSON, CSV, figures.

Kept apart from the physics (params, kernel, simulate, oracle) so that those stay pure. The
plotting import is lazy: nothing here pulls matplotlib in unless a figure is drawn.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["versions", "provenance", "to_jsonable", "write_json", "write_csv", "atomic_write_text",
           "plot_trajectory", "repo_root"]


def versions() -> dict[str, str]:
    """Versions of Python and of every package a number here depends on."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("maglev-ftc", "numpy", "scipy", "numba", "cvxpy", "clarabel", "hypothesis", "joblib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def repo_root() -> Path:
    """The checkout this package was imported from (results/ lives there)."""
    return Path(__file__).resolve().parent.parent


def _git_commit() -> str | None:
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_root(), capture_output=True,
                             text=True, timeout=5)
        if res.returncode == 0:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                   cwd=repo_root(), capture_output=True, text=True, timeout=5).stdout.strip()
            return res.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return None


def provenance(**extra: Any) -> dict[str, Any]:
    """What produced a result: versions, commit, host, date, plus whatever the caller adds."""
    return {"versions": versions(), "git_commit": _git_commit(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            **extra}


def to_jsonable(obj: Any) -> Any:
    """numpy scalars and arrays to Python; NaN to None; infinities to strings."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write a file so that a reader never sees half of it (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be read by others
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_text(path, json.dumps(to_jsonable(obj), indent=2, sort_keys=False) + "\n")


def write_csv(path: str | os.PathLike, columns: dict[str, np.ndarray], fmt: str = "%.10g") -> None:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names]) if names else np.zeros((0, 0))
    lines = [",".join(names)]
    lines += [",".join(fmt % v for v in row) for row in data]
    atomic_write_text(path, "\n".join(lines) + "\n")


def plot_trajectory(result, path: str | os.PathLike, title: str | None = None) -> None:
    """The paper's layout for one run: air gap, coil current and zeta_hat against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.signals
    sc = result.scenario
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True)
    t = s["t"]
    ax = axes[0]
    ax.plot(t, 1e3 * s["gap1"], label="left gap")
    ax.plot(t, 1e3 * s["gap2"], label="right gap", alpha=0.7)
    ax.plot(t, 1e3 * s["x_d"], "k--", lw=1, label="target x_d")
    ax.set_ylabel("air gap [mm]")
    ax.invert_yaxis()
    ax = axes[1]
    ax.plot(t, s["i_act1"], label="left current")
    ax.plot(t, s["i_act2"], label="right current", alpha=0.7)
    ax.set_ylabel("coil current [A]")
    ax = axes[2]
    ax.plot(t, s["zeta_hat1"], label="left zeta_hat")
    ax.plot(t, s["zeta_hat2"], label="right zeta_hat", alpha=0.7)
    ax.set_ylabel("zeta_hat [kg]")
    ax.set_xlabel("time [s]")
    tf = sc.first_fault_time
    for ax in axes:
        if tf is not None:
            ax.axvline(tf, color="r", ls=":", lw=1, label="fault onset" if ax is axes[0] else None)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title or f"{sc.controller} controller, {sc.reference.kind} reference: {result.status}")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
