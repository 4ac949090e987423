"""Look at a report.html in a real headless browser: a full-page screenshot that shows its tables and figures.

Needs Chromium (Debian: ``apt-get install chromium``). Besides the PNG it prints what the rendered page holds (tables,
images that decoded, page height), read from the DOM the browser built, so that a check need not look at pixels.
Usage::

    python scripts/screenshot_report.py docs/results/quick/report.html report-quick.png
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
WIDTH = 1200

# run in the page once it has loaded: what a reader would see
_PROBE = """
<script>
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const info = {tables: document.querySelectorAll('table').length, images: imgs.length,
                decoded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
                height: document.documentElement.scrollHeight};
  document.title = 'PROBE ' + JSON.stringify(info);
});
</script>
"""


def browser() -> str | None:
    """The first Chromium-like browser on PATH, if any."""
    return next((path for name in BROWSERS if (path := shutil.which(name))), None)


def _chromium(exe: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    # --no-sandbox: root in a container has no user namespace for Chromium's sandbox
    return subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", *args],
                          capture_output=True, text=True, timeout=timeout)


def probe(page: Path, exe: str) -> dict:
    """Tables, images, decoded images and page height of ``page`` as the browser rendered it."""
    with tempfile.TemporaryDirectory() as tmp:
        probed = Path(tmp) / page.name
        probed.write_text(page.read_text(encoding="utf-8").replace("</body>", _PROBE + "</body>", 1), encoding="utf-8")
        res = _chromium(exe, "--virtual-time-budget=10000", "--dump-dom", probed.resolve().as_uri())
    start = res.stdout.find("PROBE ")
    if start < 0:
        raise RuntimeError(f"the browser rendered no page: {res.stderr.strip()[-500:]}")
    return json.loads(res.stdout[start + 6:res.stdout.index("</title>", start)].replace("&quot;", '"'))


def screenshot(page: Path, png: Path, exe: str | None = None) -> dict:
    """Write a full-page screenshot of ``page`` to ``png``; returns :func:`probe`'s findings."""
    exe = exe or browser()
    if exe is None:
        raise FileNotFoundError(f"no headless browser found (tried {', '.join(BROWSERS)}); apt-get install chromium")
    info = probe(page, exe)
    res = _chromium(exe, f"--screenshot={png.resolve()}", f"--window-size={WIDTH},{info['height']}",
                    "--virtual-time-budget=10000", page.resolve().as_uri())
    if not png.is_file():
        raise RuntimeError(f"no screenshot written: {res.stderr.strip()[-500:]}")
    return info


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    info = screenshot(Path(argv[0]), Path(argv[1]))
    print(f"{argv[1]}: {info['tables']} tables, {info['decoded']}/{info['images']} images decoded, "
          f"page {WIDTH} x {info['height']} px")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
