"""The verdict page results/verify/index.html (verify/html.py): generated from the same document
as claims.md, self-contained, and, in a real browser (slow), a table with every figure loaded and
no request to the network."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from verify import html as page

ROOT = Path(__file__).resolve().parents[2]
VERIFY = ROOT / "results" / "verify"


def _doc() -> dict:
    return json.loads((VERIFY / "claims.json").read_text())


def test_the_committed_page_is_what_the_committed_json_gives():
    """Regenerate with python3 -m verify.html results/verify after the JSON or a figure changed."""
    assert (VERIFY / page.PAGE_NAME).read_text() == page.page(_doc(), VERIFY), (
        "results/verify/index.html is stale: python3 -m verify.html results/verify")


def test_the_page_holds_every_claim_verdict_formula_and_figure():
    doc = _doc()
    text = page.page(doc, VERIFY)
    table = text[text.index("id='verdict-table'"):text.index("</table>", text.index("id='verdict-table'"))]
    for c in doc["claims"]:
        assert f'href="#{c["id"]}"' in table and c["verdict"] in table
        assert f'id="{c["id"]}"' in text
        for formula in ((c.get("requirement") or {}).get("formulas") or {}).values():
            assert page._e(formula) in text
    figures = [c["counterexample"]["figure"] for c in doc["claims"] if c["counterexample"] and c["counterexample"]["figure"]]
    assert figures and text.count('<img src="data:image/png;base64,') >= len(figures)
    assert "Clopper&ndash;Pearson" in text and "falsification rate" in text and "git commit" in text


def test_the_page_needs_nothing_outside_itself():
    text = page.page(_doc(), VERIFY)
    assert "<script" not in text and "<link" not in text and "@import" not in text and "url(" not in text
    refs = re.findall(r'(?:src|href)="([^"]*)"', text)
    assert refs and all(r.startswith(("data:", "#")) for r in refs), [r[:40] for r in refs if not r.startswith(("data:", "#"))]
    assert "default-src 'none'" in text  # and the browser is told so


def test_a_missing_figure_is_said_not_hidden(tmp_path):
    doc = _doc()
    text = page.page(doc, tmp_path, deep=doc, falsifiers={})
    assert "is not in" in text and '<img src="data:' not in text


def test_python_m_verify_html_rewrites_the_page(tmp_path):
    shutil.copy(VERIFY / "claims.json", tmp_path / "claims.json")
    assert page.main([str(tmp_path)]) == 0
    assert (tmp_path / "index.html").read_text().startswith("<!DOCTYPE html>")
    assert page.main([str(tmp_path / "none")]) == 2


CHROMIUM = page.chromium()
FLAGS = list(page.CHROMIUM_FLAGS)  # the browser's own services off, every connection to a closed port

# Appended to a copy of the page for the check only (the page itself has no script): after load,
# write into the DOM how many images there are, how many decoded to a non-empty picture, the
# verdict table's rows, and every resource the page fetched that is not inline data.
_PROBE = ("<script>window.addEventListener('load', () => { const im = [...document.images]; "
          "const ok = im.filter(i => i.complete && i.naturalWidth > 0).length; "
          "const t = document.getElementById('verdict-table'); "
          "const ext = performance.getEntriesByType('resource').map(e => e.name).filter(n => !n.startsWith('data:')); "
          "document.body.setAttribute('data-probe', `images=${im.length} loaded=${ok} "
          "rows=${t ? t.rows.length : -1} fetched=${ext.length}`); });</script>")


def _chromium(args: list[str], profile: Path, timeout: int = 180) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                          timeout=timeout)


def _page_requests(netlog: Path) -> list[str]:
    """The URLs a page asked the network stack for, from the browser's net log: requests with an
    initiator (the browser's own service requests have 'not an origin')."""
    data = json.loads(netlog.read_text() or "{}") if netlog.exists() else {}
    start = (data.get("constants") or {}).get("logEventTypes", {}).get("URL_REQUEST_START_JOB")
    urls = []
    for ev in data.get("events", []):
        params = ev.get("params") or {}
        if ev.get("type") == start and params.get("initiator") != "not an origin":
            url = str(params.get("url", ""))
            if url and not url.startswith(("data:", "file:")):
                urls.append(url)
    return urls


def _probe(html_text: str, tmp_path: Path, name: str) -> dict:
    probe = tmp_path / f"{name}.html"
    text = html_text.replace("default-src 'none';", "default-src 'none'; script-src 'unsafe-inline';")
    probe.write_text(text.replace("</body>", _PROBE + "</body>"))
    netlog = tmp_path / f"{name}-netlog.json"
    res = _chromium(["--dump-dom", "--virtual-time-budget=10000", f"--log-net-log={netlog}", probe.as_uri()],
                    tmp_path / f"profile-{name}")
    m = re.search(r'data-probe="images=(\d+) loaded=(\d+) rows=(-?\d+) fetched=(\d+)"', res.stdout)
    assert m, res.stderr[-2000:]
    images, loaded, rows, fetched = map(int, m.groups())
    return {"images": images, "loaded": loaded, "rows": rows, "fetched": fetched, "requests": _page_requests(netlog)}


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_the_page_in_a_browser(tmp_path):
    """Headless Chromium: a screenshot of the committed page (tmp_path/index.png, to look at),
    the verdict table present, every figure decoded, and nothing asked of the network; the same
    probe on a page with one external image sees it (the check can fail)."""
    doc = _doc()
    shot = tmp_path / "index.png"
    res = _chromium([f"--screenshot={shot}", "--window-size=1400,2400", (VERIFY / page.PAGE_NAME).as_uri()],
                    tmp_path / "profile-shot")
    assert shot.exists() and shot.stat().st_size > 10_000, res.stderr[-2000:]

    text = (VERIFY / page.PAGE_NAME).read_text()
    seen = _probe(text, tmp_path, "page")
    n_figures = text.count('<img src="data:image/png;base64,')
    assert seen["images"] == n_figures > 0 and seen["loaded"] == n_figures, seen
    assert seen["rows"] == len(doc["claims"]) + 1, seen  # the header row and one per claim
    assert seen["fetched"] == 0 and seen["requests"] == [], seen

    # an external image (the CSP relaxed so that it is requested; the proxy refuses it)
    leaky = text.replace("default-src 'none';", "default-src 'none'; img-src data: http:;").replace(
        "</h1>", '</h1><img src="http://127.0.0.1:9/x.png" alt="external">', 1)
    seen = _probe(leaky, tmp_path, "leaky")
    assert seen["loaded"] == seen["images"] - 1 and (seen["fetched"] >= 1 or seen["requests"]), seen


def test_a_screenshot_needs_a_page_and_a_picture(tmp_path, capsys):
    assert page.main(["--screenshot", str(tmp_path)]) == 2
    assert page.main(["--screenshot", str(tmp_path), str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "expected DIR PNG" in err and f"no index.html in {tmp_path}" in err and err.count("\n") == 2


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_python_m_verify_html_screenshots_the_page(tmp_path):
    """docs/img/verdict-page.png is made this way: the top of the committed page, small."""
    from PIL import Image

    png = tmp_path / "shot.png"
    assert page.main(["--screenshot", str(VERIFY), str(png)]) == 0
    with Image.open(png) as im:
        assert im.size == page.SCREENSHOT_SIZE and im.mode == "P"
        # not a blank window: the page's text and its verdict colours are there
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 16) or ()) > 16
    assert 10_000 < png.stat().st_size < 300_000
