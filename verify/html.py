"""The verdict page ``results/verify/index.html``: one self-contained HTML file.

It holds what claims.md holds, for a reader rather than a diff: the verdict table (each claim's
words, its Signal Temporal Logic formula, the evidence, the command that reproduces its
counterexample and the counterexample's figure), the bounds of the deep profile (Clopper-Pearson
upper bounds on the share of each parameter box where a claim fails, ``deep/claims.json``), the
falsifier comparison (``falsifiers.json``), the tolerances and the provenance.

It is generated from the same document as claims.md and claims.json (:func:`page` takes that
document), so the two cannot disagree; the deep run and the falsifier comparison are read from
their own committed JSON beside it when they are there. The page needs nothing but itself: no
script, no font, no stylesheet from anywhere; every figure is embedded as a ``data:`` URI.

Regenerate it from the committed JSON without running anything (``python3 -m verify.html
results/verify``); ``maglev-ftc verify`` writes it with every report. ``python3 -m verify.html
--screenshot DIR PNG`` renders DIR/index.html in headless Chromium (Debian's ``chromium``), cut off
from the network as the browser test is, and writes the top of the page as a small PNG
(docs/img/verdict-page.png).
"""

from __future__ import annotations

import base64
import html
import json
import sys
from pathlib import Path
from typing import Any

from maglev import output

__all__ = ["page", "write", "screenshot", "chromium", "CHROMIUM_FLAGS", "PAGE_NAME", "VERDICT_MEANING", "main"]

PAGE_NAME = "index.html"

#: What each verdict means (docs/verify.md says how each is decided).
VERDICT_MEANING = {
    "holds": "the computation agrees with the claim everywhere it looked",
    "holds-under-premises": "true only where a premise holds that the paper leaves implicit (named with the verdict)",
    "falsified": "a counterexample, confirmed by an independent scipy integrator (the oracle) on a trajectory "
                 "that agrees with the kernel's",
    "not-reproduced": "a number or figure the paper reports that the simulation does not give",
}

_COLOURS = {"holds": "#1b7837", "holds-under-premises": "#5aae61", "falsified": "#c51b7d",
            "not-reproduced": "#e08214"}

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em auto; max-width: 78em;
       padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; width: 100%; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.35em 0.5em; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
code, pre { font-family: ui-monospace, "DejaVu Sans Mono", monospace; font-size: 0.85em; }
pre { white-space: pre-wrap; word-break: break-all; background: #f7f7f7; padding: 0.5em; margin: 0.3em 0; }
.verdict { font-weight: bold; white-space: nowrap; }
.claim { margin: 1.2em 0; padding: 0.6em 0.8em; border: 1px solid #ddd; border-left: 6px solid #999; }
.claim h3 { margin: 0 0 0.4em 0; font-size: 1.05em; }
figure { margin: 0.5em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
.small { font-size: 0.85em; color: #555; }
"""


def _e(text: Any) -> str:
    return html.escape("" if text is None else str(text))


def _num(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and v != v):
        return "-"
    return format(v, spec) if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def _data_uri(path: Path) -> str | None:
    """The PNG at ``path`` as a data: URI, or None when it is not there."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _figure(out_dir: Path, name: str | None, alt: str) -> str:
    if not name:
        return ""
    uri = _data_uri(out_dir / name)
    if uri is None:
        return f'<p class="small">(figure {_e(name)} is not in {_e(out_dir)})</p>'
    return f'<figure><img src="{uri}" alt="{_e(alt)}"><figcaption class="small">{_e(name)}</figcaption></figure>'


def _verdict(v: str) -> str:
    return f'<span class="verdict" style="color:{_COLOURS.get(v, "#333")}">{_e(v)}</span>'


def _formulas(c: dict) -> str:
    req = c.get("requirement") or {}
    parts = []
    for name, text in (req.get("formulas") or {}).items():
        label = name.split("/", 1)[1] + ": " if "/" in name else ""
        parts.append(f"{_e(label)}<code>{_e(text)}</code>")
    return "<br>".join(parts) or "-"


def _read(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _provenance(doc: dict) -> str:
    prov = doc.get("provenance") or {}
    run = doc.get("run") or {}
    versions = prov.get("versions") or doc.get("versions") or {}
    rows = [("profile", doc.get("profile")), ("law", run.get("law") or doc.get("controller")),
            ("simulations", run.get("simulations")), ("seconds (wall clock of the run)", run.get("seconds")),
            ("sampler", run.get("sampler")), ("falsifier", run.get("falsifier")), ("engine", run.get("engine")),
            ("git commit", prov.get("git_commit")), ("date", prov.get("date")), ("machine", prov.get("machine")),
            ("cpus", prov.get("cpus")),
            ("versions", ", ".join(f"{k} {v}" for k, v in versions.items()))]
    gains = run.get("gains")
    if gains:  # verify --gains: the passive design is a file's, not lmi/'s
        rows.insert(2, ("passive gains (--gains)", f"{gains['file']}, sha256 {gains['sha256']}: {gains['used_by']}"))
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v) if v is not None else '-'}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def _bounds(deep: dict) -> str:
    rows = []
    for c in deep.get("claims", []):
        for sp in (c.get("bounds") or {}).get("spaces", []):
            st, im = sp["stated"], sp["implicit"]
            rows.append(
                f"<tr><td><code>{_e(c['id'])}</code></td><td>{_verdict(c['verdict'])}</td><td>{_e(sp['space'])}</td>"
                f"<td>{st['n']}</td><td>{st['failed']}</td><td>{_num(st.get('upper_bound'), '.2g')}</td>"
                f"<td>{im['n']}</td><td>{im['failed']}</td><td>{_num(im.get('upper_bound'), '.2g')}</td></tr>")
    if not rows:
        return "<p>No sampled bounds in this report.</p>"
    run = deep.get("run") or {}
    prov = deep.get("provenance") or {}
    head = (f"<p>Profile <code>{_e(deep.get('profile'))}</code>: {_e(run.get('simulations'))} simulations "
            f"(commit {_e(prov.get('git_commit'))}, {_e(prov.get('date'))}). N: random samples meeting the claim's "
            "stated premises; then those also meeting the implicit ones. Upper bound: exact one-sided 95 % "
            "Clopper&ndash;Pearson bound on the share of the parameter box (the measure of verify/space.py) where "
            "the claim fails; with no failure in N samples about 3/N.</p>")
    return head + ("<table><tr><th>claim</th><th>verdict</th><th>space</th><th>N stated</th><th>failed</th>"
                   "<th>upper bound</th><th>N implicit too</th><th>failed</th><th>upper bound</th></tr>"
                   + "".join(rows) + "</table>")


def _falsifiers(fz: dict) -> str:
    labels = fz.get("labels") or {}
    rows = []
    for r in fz.get("rows", []):
        rows.append(f"<tr><td><code>{_e(r['property'])}</code></td><td>{_e(r.get('instance'))}</td>"
                    f"<td>{_e(labels.get(r['falsifier'], r['falsifier']))}</td><td>{_num(r['falsification_rate'], '.2f')}</td>"
                    f"<td>{_num(r.get('median_simulations_to_falsify'))}</td><td>{_num(r.get('confirmed_rate'), '.2f')}</td>"
                    f"<td>{_num(r.get('best_robustness'))}</td></tr>")
    if not rows:
        return "<p>No falsifier comparison.</p>"
    prov = fz.get("provenance") or {}
    head = (f"<p>Each falsifier searches each claim's STL formula over its space, {_e(fz.get('seeds'))} runs &times; "
            f"{_e(fz.get('budget'))} simulations (commit {_e(prov.get('git_commit'))}). Rate: runs that falsified; "
            "confirmed: falsifying inputs the oracle reproduces; robustness: the most negative found "
            "(negative = the formula is violated).</p>")
    return head + ("<table><tr><th>formula</th><th>space</th><th>falsifier</th><th>falsification rate</th>"
                   "<th>median simulations to falsify</th><th>confirmed rate</th><th>best robustness</th></tr>"
                   + "".join(rows) + "</table>")


def page(doc: dict, out_dir: str | Path, deep: dict | None = None, falsifiers: dict | None = None) -> str:
    """The HTML page of the verify document ``doc`` (what claims.json holds), with the figures of
    ``out_dir`` embedded, the deep run's bounds (``deep``, default: ``out_dir/deep/claims.json``
    when there is one, else ``doc``'s own) and the falsifier comparison (``falsifiers``, default:
    ``out_dir/falsifiers.json`` when there is one)."""
    out = Path(out_dir)
    if deep is None:
        deep = _read(out / "deep" / "claims.json") or doc
    if falsifiers is None:
        falsifiers = _read(out / "falsifiers.json")
    claims = doc.get("claims", [])
    counts: dict[str, int] = {}
    for c in claims:
        counts[c["verdict"]] = counts.get(c["verdict"], 0) + 1
    summary = ", ".join(f"{n} {_verdict(v)}" for v, n in sorted(counts.items()))
    table = "".join(
        f'<tr><td><a href="#{_e(c["id"])}"><code>{_e(c["id"])}</code></a></td><td>{_e(c["source"])}</td>'
        f"<td>{_verdict(c['verdict'])}" + (f"<br><span class='small'>premise: {_e(c['premise_needed'])}</span>"
                                           if c.get("premise_needed") else "") + "</td>"
        f"<td>{_e(c.get('applies_to') or '-')}</td></tr>" for c in claims)
    sections = []
    for c in claims:
        cx = c.get("counterexample")
        parts = [f'<div class="claim" id="{_e(c["id"])}" style="border-left-color:{_COLOURS.get(c["verdict"], "#999")}">',
                 f"<h3><code>{_e(c['id'])}</code> &mdash; {_verdict(c['verdict'])}</h3>",
                 f"<p><b>{_e(c['source'])}</b>: &ldquo;{_e(c['statement'])}&rdquo;</p>",
                 f"<p><b>Requirement (STL)</b>: {_formulas(c)}</p>",
                 f"<p><b>Evidence</b>: {_e(c['evidence'])}</p>"]
        if cx:
            o = cx.get("oracle") or {}
            parts.append(f"<p><b>Counterexample</b> ({_e(cx.get('kind'))}; oracle confirmed: "
                         f"{_e(o.get('confirmed'))}); reproduce:</p><pre>{_e(cx['command'])}</pre>")
            parts.append(_figure(out, cx.get("figure"), f"counterexample of {c['id']}"))
        else:
            parts.append(f"<p class='small'>Re-run: <code>maglev-ftc verify --only {_e(c['id'])}</code></p>")
        for sp in (c.get("bounds") or {}).get("spaces", []):
            fig = (sp.get("failure_region") or {}).get("figure")
            if fig:
                parts.append(_figure(out, fig, f"failures of {c['id']} on {sp['space']}"))
        parts.append("</div>")
        sections.append("".join(parts))
    glossary = "".join(f"<tr><td>{_verdict(v)}</td><td>{_e(m)}</td></tr>" for v, m in VERDICT_MEANING.items())
    tolerances = "".join(f"<tr><td><code>{_e(k)}</code></td><td>{_num(v, 'g')}</td></tr>"
                         for k, v in (doc.get("tolerances") or {}).items())
    partial = ("<p><b>Partial report</b>: not the verdict table of the paper's claims.</p>" if doc.get("partial") else "")
    title = "maglev-ftc: the paper's claims, checked by computation"
    return "\n".join([
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        # no request may leave the page: nothing but inline styles and data: images
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
        "style-src 'unsafe-inline'\">",
        f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_e(title)}</h1>", partial,
        f"<p>Sun, Li, Lin, Xu, He: adaptive fault-tolerant control of a high-speed maglev suspension under partial "
        f"actuator failure. {len(claims)} claims, profile <code>{_e(doc.get('profile'))}</code>: {summary}. "
        "Generated by <code>maglev-ftc verify</code> from the same document as claims.md and claims.json.</p>",
        '<h2 id="verdicts">Verdicts</h2>',
        f"<table id='verdict-table'><tr><th>claim</th><th>where in the paper</th><th>verdict</th><th>applies to</th></tr>"
        f"{table}</table>",
        f"<table style='margin-top:0.8em'><tr><th>verdict</th><th>means</th></tr>{glossary}</table>",
        '<h2 id="claims">Each claim: formula, evidence, counterexample</h2>', *sections,
        '<h2 id="bounds">How strong is each verdict: the deep profile\'s bounds</h2>', _bounds(deep),
        '<h2 id="falsifiers">The falsifiers compared</h2>',
        _falsifiers(falsifiers) if falsifiers else "<p>No falsifier comparison beside this report.</p>",
        '<h2 id="tolerances">Tolerances</h2>',
        f"<table><tr><th>name</th><th>value</th></tr>{tolerances}</table>"
        "<p class='small'>verify/tolerances.py gives the reason behind each value.</p>",
        '<h2 id="provenance">Provenance</h2>', _provenance(doc),
        "</body></html>", ""])


def write(doc: dict, out_dir: str | Path) -> Path:
    """Write ``out_dir/index.html`` for ``doc`` (atomically)."""
    path = Path(out_dir) / PAGE_NAME
    output.atomic_write_text(path, page(doc, out_dir))
    return path


#: Headless Chromium with the browser's own services turned off and every connection it still
#: tries sent to a closed port of this machine (a proxy at 127.0.0.1:9, names unresolvable): a
#: rendering never reaches the network, whatever the page or the browser asks for.
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--no-first-run", "--hide-scrollbars", "--disable-sync",
                  "--disable-default-apps", "--disable-extensions", "--disable-domain-reliability", "--no-pings",
                  "--disable-features=Translate,OptimizationHints,MediaRouter,SpellcheckService",
                  "--proxy-server=127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND")

#: The window a screenshot shows: the title, the verdict table and the verdicts' meanings.
SCREENSHOT_SIZE = (1280, 1260)


def chromium() -> str | None:
    """The Chromium executable on the PATH (Debian: ``chromium``), or None."""
    import shutil

    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(html_path: str | Path, png: str | Path, size: tuple[int, int] = SCREENSHOT_SIZE,
               timeout_s: float = 180.0) -> Path:
    """Render ``html_path`` in headless Chromium (:data:`CHROMIUM_FLAGS`, a throw-away profile)
    at ``size`` = (width, height) CSS pixels, one device pixel each, and write the window to
    ``png``, reduced to a 256-colour palette (a page of text and line plots loses nothing a
    reader sees, and the file is a fraction of the size). RuntimeError if there is no Chromium or
    it wrote nothing."""
    import subprocess
    import tempfile

    exe = chromium()
    if exe is None:
        raise RuntimeError("no chromium on the PATH (Debian: apt-get install chromium)")
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory() as profile:
        res = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}",
                              f"--window-size={size[0]},{size[1]}", "--force-device-scale-factor=1",
                              Path(html_path).resolve().as_uri()], capture_output=True, text=True, timeout=timeout_s,
                             check=False)  # its exit code means little: the file it wrote is the answer
    if not png.exists():
        raise RuntimeError(f"chromium wrote no screenshot (exit {res.returncode}): {res.stderr.strip()[-300:]}")
    from PIL import Image

    with Image.open(png) as im:
        small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    small.save(png, optimize=True)
    return png


def main(argv: list[str] | None = None) -> int:
    """``python3 -m verify.html [DIR]``: regenerate DIR/index.html (default results/verify) from
    DIR/claims.json and the figures beside it, without running anything.
    ``python3 -m verify.html --screenshot DIR PNG``: write the top of DIR/index.html as rendered
    by headless Chromium to PNG (:func:`screenshot`)."""
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "--screenshot":
        if len(args) != 3:
            print("verify.html: --screenshot: expected DIR PNG (the directory of index.html, the picture to write)",
                  file=sys.stderr)
            return 2
        html_path = Path(args[1]) / PAGE_NAME
        if not html_path.is_file():
            print(f"verify.html: --screenshot: no {PAGE_NAME} in {args[1]}", file=sys.stderr)
            return 2
        try:
            print(f"wrote {screenshot(html_path, args[2])}")
        except (RuntimeError, OSError) as err:  # no browser, or an unwritable PNG: one line
            print(f"verify.html: --screenshot: {err}", file=sys.stderr)
            return 2
        return 0
    out_dir = Path(args[0] if args else "results/verify")
    doc = _read(out_dir / "claims.json")
    if doc is None:
        print(f"verify.html: no readable claims.json in {out_dir}", file=sys.stderr)
        return 2
    print(f"wrote {write(doc, out_dir)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
