"""Headless Chromium for the report tests (importable helper, not a test file).

:func:`chromium` finds the browser (Debian's ``chromium``; ``make install`` and ``.ci/run``
install it where apt-get is available); tests skip with a reason when it is absent.
:func:`check_page` loads a copy of a page with a small script that writes what the browser
measured into the DOM (read back with ``--dump-dom``): the page's scroll width against the
window's, and every image's ``naturalWidth``.  :func:`screenshot` saves a PNG of the page.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Flags that work in a container as root, with no network and no GPU.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", "--disable-dev-shm-usage")
WIDTH_PX = 1100
TIMEOUT_S = 120

_PROBE = """<script>
window.addEventListener("load", () => {
  const imgs = Array.from(document.images);
  const out = {
    scroll_width: document.documentElement.scrollWidth,
    body_scroll_width: document.body.scrollWidth,
    inner_width: window.innerWidth,
    height: document.documentElement.scrollHeight,
    images: imgs.length,
    broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
    empty: Array.from(document.querySelectorAll("section"))
      .filter(s => !s.querySelector("p, table, img, pre") || s.innerText.trim().length < 40)
      .map(s => s.id),
  };
  const pre = document.createElement("pre");
  pre.id = "browser-probe";
  pre.style.display = "none";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def chromium() -> str | None:
    """Path of a Chromium binary, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(args: list[str]) -> str:
    exe = chromium()
    assert exe is not None
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        res = subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args],
                             capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    if res.returncode != 0:
        raise AssertionError(f"chromium exit {res.returncode}: {res.stderr[-2000:]}")
    return res.stdout


def check_page(html: Path, width_px: int = WIDTH_PX) -> dict:
    """What the browser measured on ``html``: ``scroll_width``, ``inner_width``, ``height``,
    ``images``, ``broken`` (alt texts of images that did not load) and ``empty`` (ids of
    sections with no paragraph, table, figure or preformatted text under their heading)."""
    html = Path(html)
    probe = html.with_name(html.stem + ".probe.html")
    text = html.read_text(encoding="utf-8")
    probe.write_text(text.replace("</body>", _PROBE + "</body>", 1), encoding="utf-8")
    try:
        dom = _run([f"--window-size={width_px},900", "--virtual-time-budget=20000",
                    "--dump-dom", probe.as_uri()])
    finally:
        probe.unlink()
    m = re.search(r'<pre id="browser-probe"[^>]*>(.*?)</pre>', dom, re.S)
    assert m, "the page script did not run (no probe in the DOM)"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def screenshot(html: Path, png: Path, height_px: int, width_px: int = WIDTH_PX) -> Path:
    """A PNG of the page in a window ``width_px`` wide and ``height_px`` tall (at most
    16000 px: the whole page for most reports)."""
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    h = max(600, min(int(height_px), 16000))
    _run([f"--window-size={width_px},{h}", "--virtual-time-budget=20000",
          f"--screenshot={png}", Path(html).as_uri()])
    assert png.is_file() and png.stat().st_size > 0, "no screenshot written"
    return png


#: Where the browser tests keep their screenshots (git-ignored).
SCREENSHOTS = Path(__file__).resolve().parent.parent / "reports" / "screenshots"


def check_report_page(html: Path, n_figures: int, name: str) -> tuple[dict, Path]:
    """Assert a report page lays out in the browser (no horizontal overflow of the body,
    ``n_figures`` images, none broken, no section without content) and keep a screenshot
    ``SCREENSHOTS/<name>.png``; returns the page measurements and the screenshot's path."""
    got = check_page(html)
    assert got["scroll_width"] <= got["inner_width"], got
    assert got["images"] == n_figures and got["broken"] == [], got
    assert got["empty"] == [], got
    return got, screenshot(html, SCREENSHOTS / f"{name}.png", got["height"])
