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

from .errors import OutputError, UsageError
from .vocabulary import signal

__all__ = ["versions", "provenance", "to_jsonable", "write_json", "write_csv", "atomic_write_text",
           "plot_trajectory", "save_figure", "write_units", "repo_root", "check_out_dir", "check_out_file", "locked",
           "default_out_dir", "read_input", "read_earlier_json", "MIN_FREE_BYTES", "LOCK_NAME", "MAX_INPUT_BYTES", "source_checkout",
           "require_source_checkout", "partial_dir", "refuse_partial_over_complete", "remove_stale",
           "discard_created_dirs"]

#: An output directory needs at least this much free space to be accepted.
MIN_FREE_BYTES = 20 * 2**20
#: The lock file a command holds in its output directory while it writes there.
LOCK_NAME = ".maglev-ftc.lock"
#: The largest input file (a study spec, a scenario given with --from) a command reads: far above
#: any real one (kilobytes), far below what would exhaust memory.
MAX_INPUT_BYTES = 16 * 2**20


#: The packages whose versions every result's provenance names: the numerics (numpy, scipy, numba
#: and its code generator llvmlite), the LMI solvers, the sampling and parallel machinery, the
#: figures. constraints.txt pins all but maglev-ftc itself (tests/test_constraints.py).
VERSIONED = ("maglev-ftc", "numpy", "scipy", "numba", "llvmlite", "cvxpy", "clarabel", "hypothesis", "joblib",
             "matplotlib")


def versions() -> dict[str, str]:
    """Versions of Python and of every package a number here depends on."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in VERSIONED:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def default_out_dir(command: str) -> Path:
    """Where a command writes when no --out is given: ``./results/<command>`` of the current
    directory (never the installed package's location). ``command`` is the name of the
    directory, which for ``reproduce`` is ``paper`` and for ``study`` is ``studies/NAME``, the
    layout of the committed results (docs/regenerate.md)."""
    try:
        here = Path.cwd()
    except OSError as err:   # the current directory was deleted under us
        raise UsageError(f"--out: the current directory is gone ({err.strerror or type(err).__name__}): "
                         "give --out, or cd into an existing directory") from None
    return here / "results" / command


def partial_dir(base: Path, selection: dict[str, Any]) -> Path:
    """The subdirectory of ``base`` a partial run writes to when no --out is given:
    ``partial-<selection>``, e.g. ``partial-only-exp1-liftoff``, so that it never lands beside
    (or over) the complete report in ``base``. A selection too long for a readable name is
    named by a hash of it (the report itself lists the selection)."""
    import hashlib
    import re

    words = []
    for key, val in selection.items():
        vals = val if isinstance(val, (list, tuple)) else ([] if val is True else [val])
        words.append("-".join([key, *map(str, vals)]))
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", "-".join(words)).strip("-.") or "selection"
    if len(slug) > 64:
        digest = hashlib.sha256(json.dumps(selection, sort_keys=True, default=str).encode()).hexdigest()
        slug = slug[:40].rstrip("-.") + "-" + digest[:10]
    return Path(base) / f"partial-{slug}"


def refuse_partial_over_complete(out_dir: Path, report: str, partial: bool, flag: str = "--out") -> None:
    """A partial run never replaces a complete report: UsageError naming ``flag`` when
    ``out_dir/report`` (a JSON report) exists and does not say ``"partial": true`` while this run
    is ``partial``. A report that cannot be read is treated as complete (nothing is lost by
    refusing)."""
    path = Path(out_dir) / report
    if not partial or not path.exists():
        return
    try:
        was_partial = json.loads(path.read_text()).get("partial") is True
    except (OSError, ValueError, AttributeError):
        was_partial = False
    if not was_partial:
        raise UsageError(f"{flag}: {str(path)!r} is a complete report and this run is partial; "
                         "give another --out (or no --out: partial runs go to their own partial-* subdirectory)")


def remove_stale(out_dir: Path, names: set[str], keep: set[str]) -> list[Path]:
    """Delete from ``out_dir`` the files this suite writes (``names``, the names a complete run
    may write there) that the run just finished did not write (``keep``): a figure of a claim
    that was not run, or no longer has a counterexample, must not sit beside the new report.
    Nothing outside ``names`` is touched."""
    removed = []
    for name in sorted(names - keep):
        path = Path(out_dir) / name
        if path.is_file():
            path.unlink()
            removed.append(path)
    return removed
def _check_path(path, flag: str, what: str) -> Path:
    """``path`` as a Path, refused when empty, not a valid name, or under a file."""
    if path is None or str(path).strip() == "":
        raise UsageError(f"{flag}: must name a {what}, got {str(path)!r}")
    text = str(path)
    if "\0" in text:
        raise UsageError(f"{flag}: {text!r} is not a valid path (it holds a NUL character)")
    p = Path(text).expanduser()
    for parent in p.parents:
        if parent.exists() and not parent.is_dir():
            raise UsageError(f"{flag}: {str(p)!r} is under a file ({parent}); give a {what} path")
    return p


def unwritable(folder: Path) -> str | None:
    """Why a file cannot be created in ``folder`` (made if missing), or None if it can: a real
    probe file, created and removed (permissions alone do not tell: a read-only mount, root)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        return err.strerror or type(err).__name__
    return None


def check_out_dir(path: str | os.PathLike | None, flag: str = "--out") -> Path:
    """An output directory that can be used, created if needed, before any computation; a
    UsageError naming ``flag`` and the reason otherwise (empty, a file, under a file, not
    writable, no space)."""
    try:
        return _check_out_dir(_check_path(path, flag, "directory"), flag)
    except OSError as err:   # the path itself cannot be used: a name too long, a loop of links
        discard_created_dirs()
        p = str(path)
        shown = p if len(p) <= 200 else f"{p[:200]}... ({len(p)} characters)"
        raise UsageError(f"{flag}: cannot use {shown!r} ({err.strerror or type(err).__name__})") from None


def _check_out_dir(p: Path, flag: str) -> Path:
    if p.exists() and not p.is_dir():
        raise UsageError(f"{flag}: {str(p)!r} is a file; give a directory")
    try:
        absolute = Path(os.path.abspath(p))
    except OSError as err:   # a relative path, and the current directory is gone
        raise UsageError(f"{flag}: cannot resolve {str(p)!r} ({err.strerror or type(err).__name__}): the current "
                         "directory is gone; give an absolute path or cd into an existing directory") from None
    missing = [d for d in [absolute, *absolute.parents] if not d.exists()]
    _CREATED.extend(d for d in reversed(missing) if d not in _CREATED)
    why = unwritable(p)
    if why:
        discard_created_dirs()
        raise UsageError(f"{flag}: cannot write into {str(p)!r} ({why})") from None
    import shutil

    free = shutil.disk_usage(p).free
    if free < MIN_FREE_BYTES:
        discard_created_dirs()
        raise UsageError(f"{flag}: only {free / 2**20:.1f} MiB free in {str(p)!r}, need {MIN_FREE_BYTES / 2**20:.0f} MiB")
    return p


#: The directories :func:`check_out_dir` created in this process (parents first).
_CREATED: list[Path] = []


def discard_created_dirs() -> list[Path]:
    """Remove the directories this process created for its output that are still empty
    (deepest first): a refused or failed run leaves no empty directory behind. A directory
    that holds anything (a result, a checkpoint, a file of someone else's) stays."""
    removed = []
    for d in reversed(list(_CREATED)):
        try:
            d.rmdir()   # only an empty directory
            removed.append(d)
        except OSError:
            continue
    for d in removed:
        _CREATED.remove(d)
    return removed


def check_out_file(path: str | os.PathLike | None, flag: str = "--out") -> Path:
    """A file that can be written (its directory created if needed, writable, with space), before
    any computation; a UsageError naming ``flag`` and the reason otherwise."""
    try:
        p = _check_path(path, flag, "file")
        is_dir = p.is_dir()
    except OSError as err:   # a name too long, a loop of links
        text = str(path)
        shown = text if len(text) <= 200 else f"{text[:200]}... ({len(text)} characters)"
        raise UsageError(f"{flag}: cannot use {shown!r} ({err.strerror or type(err).__name__})") from None
    if is_dir:
        raise UsageError(f"{flag}: {str(p)!r} is a directory; give a file name")
    check_out_dir(p.parent, flag)
    return p


def read_input(path: str | os.PathLike, flag: str, limit: int | None = None) -> bytes:
    """The bytes of an input file, read only if it is a regular file of at most ``limit`` bytes
    (default :data:`MAX_INPUT_BYTES`):
    a device (/dev/zero, /dev/urandom), a FIFO or a directory would otherwise be read forever or
    fail obscurely. A UsageError naming ``flag`` otherwise."""
    import stat

    limit = MAX_INPUT_BYTES if limit is None else limit
    text = str(path)
    if not text.strip() or "\0" in text:
        raise UsageError(f"{flag}: must name a file, got {text!r}")
    try:
        # stat before opening: opening a FIFO for reading would block until someone writes to it
        mode = os.stat(text).st_mode
        if not stat.S_ISREG(mode):
            what = "a directory" if stat.S_ISDIR(mode) else "not a regular file"
            raise UsageError(f"{flag}: {text!r} is {what}; give a file")
        with open(text, "rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise UsageError(f"{flag}: no such file {text!r}") from None
    except IsADirectoryError:
        raise UsageError(f"{flag}: {text!r} is a directory; give a file") from None
    except OSError as err:
        raise UsageError(f"{flag}: cannot read {text!r} ({err.strerror or type(err).__name__})") from None
    if len(data) > limit:
        size = f"{limit / 2**20:g} MiB" if limit >= 2**20 else f"{limit} bytes"
        raise UsageError(f"{flag}: {text!r} is larger than {size}; not an input of maglev-ftc")
    return data


def read_earlier_json(path: str | os.PathLike) -> Any:
    """An earlier run's JSON output read back as data (a progress estimate's prior: a replaced
    ``claims.json`` or ``bench.json``), with :func:`read_input`'s checks (a regular file of
    bounded size: never a FIFO that blocks or a device that never ends); None for anything that
    is not readable JSON, never an error."""
    try:
        return json.loads(read_input(path, "earlier output"))
    except (UsageError, ValueError, RecursionError):
        return None


class locked:
    """Hold ``directory/.maglev-ftc.lock`` while writing there, so that a second run into the same
    directory is refused naming the holder (its pid and command) instead of interleaving files.

    The lock is an exclusive ``flock`` on the lock file, which the kernel drops when its process
    ends in any way (SIGKILL included): a lock file left behind by a dead process is simply taken
    over. The file itself only tells the next comer who holds it. ``directory`` None: nothing to
    lock.
    """

    def __init__(self, directory: Path | None, command: str = ""):
        self.path = None if directory is None else Path(directory) / LOCK_NAME
        self.command = command
        self._fd: int | None = None

    def __enter__(self):
        import fcntl

        if self.path is None:
            return self
        for _ in range(10):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
            except OSError as err:
                raise UsageError(f"--out: cannot create the lock {str(self.path)!r} ({err.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 256, 0).decode(errors="replace").split()
                os.close(fd)
                pid = holder[0] if holder else "unknown"
                what = " ".join(holder[1:]) or "a maglev-ftc command"
                raise UsageError(f"--out: {str(self.path.parent)!r} is in use by process {pid} "
                                 f"(maglev-ftc {what}); wait for it or choose another directory") from None
            # the file may have been removed by its previous holder between our open and our
            # lock: then the lock is on an orphan inode, and another process could lock the new file
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            text = f"{os.getpid()} {self.command}\n".encode()
            os.pwrite(fd, text, 0)
            os.ftruncate(fd, len(text))
            self._fd = fd
            return self
        raise UsageError(f"--out: could not take the lock {str(self.path)!r}")

    def __exit__(self, *exc):
        if self._fd is not None:
            try:
                os.unlink(self.path)  # while still holding it: nobody can hold the old inode
            except OSError:
                pass
            os.close(self._fd)
            self._fd = None
        return False


def repo_root() -> Path:
    """The directory above the imported package: the source checkout for an editable install,
    site-packages otherwise. Only developer actions and the tests of the committed results use
    it; a command's default output is :func:`default_out_dir` of the current directory."""
    return Path(__file__).resolve().parent.parent


def source_checkout() -> Path | None:
    """The source checkout this package is imported from, or None when it is installed from a
    wheel: :func:`repo_root` when it holds git metadata and this project's pyproject.toml."""
    root = repo_root()
    pp = root / "pyproject.toml"
    try:
        ours = pp.is_file() and 'name = "maglev-ftc"' in pp.read_text()
    except OSError:
        ours = False
    return root if ours and (root / ".git").exists() else None


def require_source_checkout(what: str) -> Path:
    """The checkout's root for a developer action ``what`` that rewrites files of the source
    (package data, committed results); UsageError unless maglev-ftc runs from a source checkout
    and the current directory is its root."""
    root = source_checkout()
    if root is None:
        raise UsageError(f"{what}: a developer action that rewrites files of the source checkout, but this "
                         f"maglev-ftc is installed at {str(repo_root())!r}, not in a checkout (git clone the "
                         "repository, pip install -e it and run this from its root)")
    if Path.cwd().resolve() != root:
        raise UsageError(f"{what}: a developer action that rewrites files of the source checkout; run it from "
                         f"the checkout's root {str(root)!r} (current directory {str(Path.cwd())!r})")
    return root


#: Local changes under these paths do not make a result's commit ``+dirty``: they are the
#: suite's outputs (regenerating them one after another changes them), not what produced them.
_OUTPUT_PATHS = ("results",)


def _git_commit() -> str | None:
    """The commit of the source checkout the code runs from (``+dirty`` with local changes
    outside ``results/``); None when installed from a wheel (no checkout: not the git state of
    whatever directory holds site-packages)."""
    root = source_checkout()
    if root is None:
        return None
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=5)
        if res.returncode == 0:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                    *(f":(exclude){p}" for p in _OUTPUT_PATHS)],
                                   cwd=root, capture_output=True, text=True, timeout=5).stdout.strip()
            return res.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return None


#: The checkout's commit as a command found it when it started (:func:`pin_commit`), or _UNPINNED.
_UNPINNED = object()
_PINNED_COMMIT: Any = _UNPINNED


def pin_commit(pin: bool = True) -> None:
    """Record the checkout's commit now, for every later :func:`provenance` of this command (or
    forget it, ``pin=False``). A command calls it as it starts: a long run has loaded its code
    then, and a commit made, or a file edited, while it runs is not the code that produced it."""
    global _PINNED_COMMIT
    _PINNED_COMMIT = _git_commit() if pin else _UNPINNED


def provenance(**extra: Any) -> dict[str, Any]:
    """What produced a result: versions, commit (as the command found it when it started, where
    it pinned it), host, date, plus whatever the caller adds."""
    commit = _git_commit() if _PINNED_COMMIT is _UNPINNED else _PINNED_COMMIT
    return {"versions": versions(), "git_commit": commit, "machine": platform.machine(),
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
    except BaseException as err:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(err, OSError) and not isinstance(err, OutputError):
            raise _output_error(path, err) from None
        raise


def write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_text(path, json.dumps(to_jsonable(obj), indent=2, sort_keys=False) + "\n")


def write_csv(path: str | os.PathLike, columns: dict[str, np.ndarray], fmt: str = "%.10g") -> None:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names]) if names else np.zeros((0, 0))
    lines = [",".join(names)]
    lines += [",".join(fmt % v for v in row) for row in data]
    atomic_write_text(path, "\n".join(lines) + "\n")


def plain_log_ticks(ax) -> None:
    """On each log-scaled axis of ``ax`` spanning less than two decades, plain tick labels (200,
    500, 1000; 0.5, 1, 2) at 1, 2 and 5 times each power of ten: matplotlib's default labels
    some minor ticks there as 3x10^2 4x10^2, side by side and overlapping. Call after the limits
    are set; wider axes keep the default powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() != "log":
            continue
        lo, hi = sorted(axis.get_view_interval())
        if not (lo > 0 and hi / lo < 100):
            continue
        plain = FuncFormatter(lambda v, _pos: f"{v:g}")
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(plain)
        axis.set_minor_locator(LogLocator(subs=(3.0, 4.0, 6.0, 7.0, 8.0, 9.0)))
        axis.set_minor_formatter(NullFormatter())


def save_figure(fig, path: str | os.PathLike, **kwargs) -> None:
    """Save a matplotlib figure so that its final name never holds half a file (temp + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, **kwargs)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as err:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(err, OSError) and not isinstance(err, OutputError):
            raise _output_error(path, err) from None
        raise


def write_units(path: str | os.PathLike, names) -> None:
    """The units sidecar of a CSV: one row per column of it, ``name,unit,label,meaning``
    (maglev.vocabulary), so that the CSV itself stays one header row of plain names."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["name", "unit", "label", "meaning"])
    for n in names:
        q = signal(n)
        w.writerow([n, q.unit, q.label, q.meaning])
    atomic_write_text(path, buf.getvalue())


#: The error panel of :func:`plot_trajectory` around a fault: it ends ``FAULT_ZOOM`` times later
#: than the last time the error is above ``FAULT_SETTLED`` of its post-fault peak (so that the
#: transient fills the panel), between ``FAULT_SPAN_S`` after the onset; it starts a fifth of its
#: span before the onset.
FAULT_ZOOM, FAULT_SETTLED, FAULT_SPAN_S = 3.0, 0.02, (0.05, 5.0)


def _error_window(result) -> tuple[float, float, str]:
    """The time span of the error panel and what it shows: around the first fault, else from the
    end of the lift-off (where the lift-off's own error would hide the rest) to the end."""
    sc = result.scenario
    t = result.signals["t"]
    cols = result.columns()
    t_end = float(t[-1])
    tf = sc.first_fault_time
    if tf is not None and tf < t_end:
        after = t >= tf
        err = np.maximum(np.abs(cols["e1"]), np.abs(cols["e2"]))[after]
        peak = float(np.nanmax(err)) if err.size else 0.0
        above = np.nonzero(err > FAULT_SETTLED * peak)[0] if peak > 0 else np.array([], dtype=int)
        last = float(t[after][above[-1]]) - tf if above.size else 0.0
        span = min(max(FAULT_ZOOM * last, FAULT_SPAN_S[0]), FAULT_SPAN_S[1])
        return max(float(t[0]), tf - 0.2 * span), min(t_end, tf + span), "around the fault"
    ref = sc.reference
    start = ref.t_command + (ref.liftoff_duration if ref.kind != "step" else 0.0)
    if not (start < t_end):
        start = float(t[0])
    return start, t_end, "after the command" if start > t[0] else "whole run"


def _output_error(path: Path, err: OSError) -> OutputError:
    """A failed write as one line naming the file (a full disk, most often)."""
    return OutputError(err.errno, f"cannot write {path} ({err.strerror or type(err).__name__})")


def plot_trajectory(result, path: str | os.PathLike, title: str | None = None) -> None:
    """One run in four panels: the air gaps against the target; the tracking error e = x - x_d
    in mm and in % of the target, zoomed on the first fault when there is one; the coil currents;
    the law's states with their units (zeta_hat in kg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.signals
    sc = result.scenario
    cols = result.columns()
    t = s["t"]
    fig = plt.figure(figsize=(7.5, 9.5), layout="constrained")
    gs = fig.add_gridspec(4, 1, height_ratios=[1.2, 1.0, 1.0, 0.9])
    ax_gap = fig.add_subplot(gs[0])
    ax_err = fig.add_subplot(gs[1])
    ax_cur = fig.add_subplot(gs[2], sharex=ax_gap)
    ax_law = fig.add_subplot(gs[3], sharex=ax_gap)
    tf = sc.first_fault_time

    ax_gap.plot(t, 1e3 * s["gap1"], label="left gap")
    ax_gap.plot(t, 1e3 * s["gap2"], label="right gap", alpha=0.7)
    ax_gap.plot(t, 1e3 * s["x_d"], "k--", lw=1, label="target x_d")
    ax_gap.set_ylabel("air gap [mm]")
    ax_gap.set_title("air gap (up: farther from the track)", fontsize=9, loc="left")

    lo, hi, what = _error_window(result)
    inside = (t >= lo) & (t <= hi)
    target = sc.reference.target
    for j, side, alpha in ((1, "left", 1.0), (2, "right", 0.7)):
        ax_err.plot(t[inside], 1e3 * cols[f"e{j}"][inside], label=f"{side} e{j}", alpha=alpha)
    ax_err.axhline(0.0, color="k", lw=0.8)
    ax_err.set_xlim(lo, hi)
    ax_err.set_ylabel("error e = x - x_d [mm]")
    ax_err.set_title(f"tracking error, {what} (t = {lo:.3g}-{hi:.3g} s)", fontsize=9, loc="left")
    sec = ax_err.secondary_yaxis("right", functions=(lambda mm: 100.0 * mm * 1e-3 / target,
                                                     lambda pct: pct * target / 100.0 * 1e3))
    sec.set_ylabel(f"% of the {1e3 * target:.3g}-mm target")

    ax_cur.plot(t, s["i_act1"], label="left current")
    ax_cur.plot(t, s["i_act2"], label="right current", alpha=0.7)
    ax_cur.set_ylabel("coil current [A]")

    names = sc.law.state_names()
    units = sorted({signal(n).unit for n in names})
    for name in names:
        ax_law.plot(t, s[name], label=signal(name).label)
    if names:
        ax_law.set_ylabel("law states" + (f" [{units[0]}]" if len(units) == 1 and units[0] not in ("", "?") else ""))
    else:
        ax_law.text(0.5, 0.5, f"law {sc.controller!r} has no states", transform=ax_law.transAxes, ha="center")
        ax_law.set_ylabel("law states")
    ax_law.set_xlabel("time [s]")
    for ax in (ax_gap, ax_err, ax_cur, ax_law):
        if tf is not None:
            ax.axvline(tf, color="r", ls=":", lw=1, label="fault onset" if ax in (ax_gap, ax_err) else None)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    for ax in (ax_gap, ax_cur):
        ax.tick_params(labelbottom=False)
    fig.align_ylabels([ax_gap, ax_err, ax_cur, ax_law])
    fig.suptitle(title or f"{sc.controller} controller, {sc.reference.kind} reference: {result.status}")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
