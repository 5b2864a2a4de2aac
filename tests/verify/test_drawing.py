"""verify.drawing: a figure drawn by the background worker is the inline one, byte for byte; a
drawing's error reaches the parent; a worker that dies has its figures drawn by the parent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from maglev.errors import OutputError
from maglev.experiments import experiment
from maglev.output import plot_trajectory
from maglev.simulate import simulate
from verify.drawing import Drawer


def _die_unless_parent(parent: int, path: str) -> None:
    if os.getpid() != parent:
        os._exit(3)  # the worker, killed mid-figure
    Path(path).write_text("drawn by the parent")


def _full_disk(path: str) -> None:
    raise OutputError(28, f"{path}: no space left on the device (kept: nothing)")


def _write(path: str, text: str) -> None:
    Path(path).write_text(text)


def test_background_figure_is_the_inline_figure(tmp_path):
    res = simulate(experiment(1, 1), record=True)
    plot_trajectory(res, tmp_path / "inline.png", "a run")
    with Drawer(background=True) as d:
        d.draw(plot_trajectory, res, tmp_path / "background.png", "a run")
        assert d._pool is not None  # it went to the worker
        d.finish()
    assert (tmp_path / "background.png").read_bytes() == (tmp_path / "inline.png").read_bytes()


def test_a_drawings_error_is_raised_after_the_others_finished(tmp_path):
    with Drawer(background=True) as d:
        d.draw(_full_disk, str(tmp_path / "a.png"))
        d.draw(_write, str(tmp_path / "b.txt"), "b")
        with pytest.raises(OutputError, match="no space left"):
            d.finish()
    assert (tmp_path / "b.txt").read_text() == "b"


def test_a_dead_workers_figure_is_drawn_by_the_parent(tmp_path):
    path = tmp_path / "f.txt"
    with Drawer(background=True) as d:
        d.draw(_die_unless_parent, os.getpid(), str(path))
        d.finish()
    assert path.read_text() == "drawn by the parent"


def test_inline_draws_at_once(tmp_path, monkeypatch):
    monkeypatch.setenv("MAGLEV_VERIFY_ONE_PROCESS", "1")
    d = Drawer()
    assert not d.background
    d.draw(_write, str(tmp_path / "c.txt"), "c")
    assert (tmp_path / "c.txt").read_text() == "c"  # before finish
    d.finish()
    assert d._pool is None


_ABANDON = """
import sys, time
from verify.drawing import Drawer
d = Drawer(background=True)
with d:
    for _ in range(4):
        d.draw(time.sleep, 2.0)
    time.sleep(float(sys.argv[1]))
    pid = list(d._pool._processes)[0]
    print(pid, flush=True)
    raise KeyboardInterrupt
"""


@pytest.mark.parametrize("after", [0.5, 2.5])
def test_an_interrupted_run_gives_up_its_figures_quietly(after):
    """Leaving the block by an exception with figures still queued: the worker is gone at once,
    and nothing is printed (loky's own kill_workers left a KeyError traceback of its manager
    thread, or a worker that the interpreter's exit then waited on)."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", _ABANDON, str(after)], capture_output=True, text=True, timeout=60)
    assert p.returncode == -2  # the KeyboardInterrupt, raised through the block (Python exits by SIGINT)
    assert p.stderr.strip().splitlines()[-1] == "KeyboardInterrupt"
    assert "Exception in thread" not in p.stderr and "KeyError" not in p.stderr
    worker = int(p.stdout.split()[0])
    assert not Path(f"/proc/{worker}").exists() or "zombie" in Path(f"/proc/{worker}/status").read_text()
