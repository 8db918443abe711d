"""report.html: one self-contained file with sortable tables, the plots and a strip
of marked frames per cell embedded, and links to each cell's video and recording."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from spot_framework.cli import main

SQUARES = "synthetic-squares:frames=20,size=64,squares=2,contrast=30"


class Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tables: list[dict[str, list]] = []
        self.images: list[str] = []
        self.links: list[str] = []
        self.external: list[str] = []
        self._in: str | None = None

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        if tag == "table":
            self.tables.append({"class": attributes.get("class"), "headers": [], "rows": []})
        elif tag == "th":
            self._in = "th"
        elif tag == "tr" and self.tables:
            self.tables[-1]["rows"].append([])
        elif tag == "td":
            self._in = "td"
        elif tag == "img":
            self.images.append(attributes.get("src", ""))
        elif tag == "a":
            self.links.append(attributes.get("href", ""))
        if tag in ("script", "link", "img") and any(
            (v or "").startswith(("http:", "https:", "//")) for v in attributes.values()
        ):
            self.external.append(tag)

    def handle_endtag(self, tag):
        if tag in ("th", "td"):
            self._in = None

    def handle_data(self, data):
        if self._in == "th":
            self.tables[-1]["headers"].append(data)
        elif self._in == "td":
            self.tables[-1]["rows"][-1].append(data)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("html") / "run"
    main(["run", "--methods", "fd,mog2", "--datasets", SQUARES, "--out", str(out), "--preview"])
    return out


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def test_report_html_holds_the_tables_plots_and_a_strip_per_cell(run):
    page = parse(run / "report.html")
    lines, cells = page.tables
    assert lines["class"] == cells["class"] == "sortable"
    assert lines["headers"][:3] == ["method", "dataset", "precision"]
    body = [row for row in cells["rows"] if row]
    assert sorted(row[0] for row in body) == ["fd", "mog2"]
    # three plots and one strip per cell, all embedded: the file stands alone
    embedded = [src for src in page.images if src.startswith("data:image/")]
    assert len(embedded) == len(page.images) == 3 + 2
    assert page.external == []
    assert "table.sortable th" in (run / "report.html").read_text()  # the sorter is inline


def test_its_links_reach_each_cells_video(run, tmp_path, capsys):
    page = parse(run / "report.html")
    videos = [link for link in page.links if link.endswith(".mp4")]
    assert len(videos) == 2 and all((run / link).is_file() for link in videos)
    # a merged report elsewhere links back into the runs it merged
    main(["report", str(run), str(run), "--out", str(tmp_path)])
    capsys.readouterr()
    merged = parse(tmp_path / "report.html")
    videos = [link for link in merged.links if link.endswith(".mp4")]
    assert videos and all((tmp_path / link).resolve().is_file() for link in videos)


BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")

PROBE = """
<script>
// after the page's own script: sort the cell table by its precision column twice,
// then say what the browser made of the page
var table = document.querySelectorAll("table.sortable")[1];
var header = table.tHead.rows[0].cells[3];
function column() {
  return Array.prototype.map.call(table.tBodies[0].rows, function (row) {
    return parseFloat(row.cells[3].getAttribute("data-value"));
  });
}
header.click();
var down = column();
header.click();
var up = column();
window.addEventListener("load", function () {
  var images = Array.prototype.map.call(document.images, function (image) {
    return image.naturalWidth > 0;
  });
  var probe = document.createElement("pre");
  probe.id = "probe";
  probe.textContent = JSON.stringify({
    down: down, up: up, order: header.getAttribute("data-order"), images: images
  });
  document.body.appendChild(probe);
});
</script>
"""


@pytest.mark.slow
@pytest.mark.skipif(BROWSER is None, reason="no headless Chromium (apt-get install chromium)")
def test_report_html_renders_and_sorts_in_a_headless_browser(run, tmp_path):
    page = tmp_path / "report.html"
    text = (run / "report.html").read_text(encoding="utf-8")
    page.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    done = subprocess.run(
        [
            BROWSER,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--virtual-time-budget=5000",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    found = re.search(r'<pre id="probe">(.*?)</pre>', done.stdout)
    assert found, done.stderr[-2000:]
    probe = json.loads(html.unescape(found.group(1)))
    assert probe["down"] == sorted(probe["down"], reverse=True)
    assert probe["up"] == sorted(probe["up"])
    assert probe["order"] == "up"
    assert len(probe["images"]) == 3 + 2 and all(probe["images"])  # plots and strips drawn
