"""The docs site as a reader sees it at 1280 px: headless Chromium renders the index, quick
start and command-line pages, and a small script in the page measures every code block. No
block may be wider than its box (its lines wrap: docs/stylesheets/extra.css), so nothing is cut
at the right. Chromium is Debian's ``chromium`` package (.ci/run installs it)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ("index.html", "quickstart/index.html", "cli/index.html")
#: Writes what it measures into the DOM, which ``--dump-dom`` prints once the page has loaded.
PROBE = """<script>
window.addEventListener("load", () => {
  const blocks = [...document.querySelectorAll("pre > code")];
  const cut = blocks.filter(c => c.scrollWidth > c.clientWidth + 1)
                    .map(c => c.textContent.split("\\n")[0].slice(0, 80));
  const width = document.documentElement.clientWidth;
  document.body.setAttribute("data-probe", JSON.stringify({blocks: blocks.length, cut, width}));
});
</script>"""


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--site-dir", str(out)], cwd=ROOT, check=True,
        capture_output=True, timeout=600, env=os.environ | {"NO_MKDOCS_2_WARNING": "1"},
    )  # fmt: skip
    return out


def measure(page: Path) -> dict:
    """The probe's numbers for one page rendered at 1280 x 900."""
    probed = page.with_name("probed_" + page.name)
    probed.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    done = subprocess.run(
        [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--window-size=1280,900",
         "--virtual-time-budget=5000", "--dump-dom", probed.as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    found = re.search(r'data-probe="([^"]*)"', done.stdout)
    assert found, done.stderr[-2000:]
    return json.loads(found[1].replace("&quot;", '"').replace("&amp;", "&"))


@pytest.mark.skipif(chromium() is None, reason="needs Debian's chromium package")
@pytest.mark.parametrize("page", PAGES)
def test_no_code_line_is_cut_at_1280_px(site, page):
    probe = measure(site / page)
    assert probe["width"] >= 1200  # the window's width (less a scroll bar), not a phone's
    assert probe["blocks"] >= 1
    assert probe["cut"] == []
