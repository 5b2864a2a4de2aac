"""An interrupted write never leaves a partial file under its final name: every writer of the
package goes through maglev.output's temp-file-and-rename helpers (checked on the sources), and
each helper, interrupted mid-write, leaves the old file (or none) and no temp file behind."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

from maglev import output

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("maglev", "verify", "studies", "lmi")

#: Direct file writes outside maglev/output.py, each with why it may bypass the helpers.
ALLOWED = {
    ("maglev/kernelgen.py", "probe.write_text"): "a probe of the cache directory, empty by design",
    ("maglev/kernelgen.py", 'os.fdopen(fd, "w")'): "the kernel cache's own temp + rename",
    ("maglev/kernelgen.py", 'fh = open(path, "a")'): "a first compile's lock file: flock'd, never written",
    ("verify/bench/sections.py", "path.write_text"): "a throw-away module in a temp directory, imported at once",
    ("studies/checkpoints.py", "open(chunk_dir / INDEX, \"a\""): "the checkpoint journal, append-only: a line cut "
    "by a kill is dropped when read and only makes its chunk be recomputed (tests/studies/test_checkpoints.py)",
}
WRITES = re.compile(r"\.write_text\(|\.write_bytes\(|\.savefig\(|np\.savetxt\(|\bjson\.dump\(|"
                    r"\bopen\([^)]*[\"'][wax]b?[\"']|os\.fdopen\(fd, \"w\"\)")


def test_every_writer_goes_through_the_atomic_helpers():
    found = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel == "maglev/output.py" or "/testing/" in rel:
                continue
            for n, line in enumerate(path.read_text().splitlines(), 1):
                if WRITES.search(line) and not any(rel == f and snip in line for f, snip in ALLOWED):
                    found.append(f"{rel}:{n}: {line.strip()}")
    assert not found, "writes that bypass maglev.output (a kill would leave half a file):\n" + "\n".join(found)


class Killed(BaseException):
    """Stands for the signal that ends the process in the middle of a write."""


def _leftovers(d: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name not in keep)


@pytest.mark.parametrize("writer", ["text", "json", "csv"])
def test_an_interrupted_text_write_keeps_the_old_file_and_no_temp(writer, tmp_path, monkeypatch):
    target = tmp_path / "out.txt"
    target.write_text("the old, complete file\n")

    def killed(fd):
        raise Killed()   # after the bytes are written, before they are renamed into place

    monkeypatch.setattr(os, "fsync", killed)
    with pytest.raises(Killed):
        {"text": lambda: output.atomic_write_text(target, "new " * 10_000),
         "json": lambda: output.write_json(target, {"x": list(range(1000))}),
         "csv": lambda: output.write_csv(target, {"t": np.arange(1000.0)})}[writer]()
    assert target.read_text() == "the old, complete file\n"
    assert _leftovers(tmp_path, {"out.txt"}) == []


def test_an_interrupted_figure_leaves_no_png_under_its_name(tmp_path):
    class HalfFigure:
        def savefig(self, path, **kw):
            Path(path).write_bytes(b"\x89PNG\r\n\x1a\n half")   # what a kill mid-savefig leaves
            raise Killed()

    with pytest.raises(Killed):
        output.save_figure(HalfFigure(), tmp_path / "trajectory.png")
    assert _leftovers(tmp_path, set()) == []


def test_a_completed_figure_is_readable_by_others(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    output.save_figure(fig, tmp_path / "f.png")
    plt.close(fig)
    p = tmp_path / "f.png"
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (p.stat().st_mode & 0o044) == 0o044
    assert _leftovers(tmp_path, {"f.png"}) == []
