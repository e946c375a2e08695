"""The documentation site: it builds with no warnings, its scenario reference lists every field,
it draws every LeafSystem's port diagram, and every link in it (and from the README) resolves."""

import dataclasses
import html.parser
import http.server
import inspect
import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest
from pydrake.systems.framework import LeafSystem

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))

from pydrake_system import parse_block, port_diagram_html  # noqa: E402 (after docs/_ext goes on sys.path)
from scenario_reference import dataclass_tree, reference_rows  # noqa: E402 (after docs/_ext goes on sys.path)

import tbz_drake.systems  # noqa: E402 (after docs/_ext goes on sys.path)
from tbz_drake.scenario import Scenario  # noqa: E402 (after docs/_ext goes on sys.path)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", str(DOCS), str(out)], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "WARNING" not in done.stderr, done.stderr[-3000:]
    return out


@pytest.mark.slow  # the site's build, about a minute, and a browser per page
def test_the_site_builds_with_no_warnings(site):
    for page in ("index", "getting-started", "scenarios", "cli", "cameras", "controllers",
                 "sweeps", "reliability", "benchmarks", "reproduction", "design", "project",
                 "api/library", "api/systems", "api/application", "tutorials/first_hour"):
        assert (site / f"{page}.html").stat().st_size > 1000, page


@pytest.mark.slow  # the site's build, about a minute, and a browser per page
def test_every_scenario_field_has_a_docstring_and_a_row(site):
    text = (site / "scenarios.html").read_text()
    classes = dataclass_tree(Scenario)
    assert {c.__name__ for c in classes} >= {
        "Scenario", "Intrinsics", "Pose", "Gains", "FeatureFault", "Zooming", "Showing", "Ideal",
        "Rendered", "Detection", "Klt", "Tbz", "Ibvs", "Pbvs", "Hbvs", "Planar",
        "VanishingPoints", "ImageRefine", "NoRefine", "FixedDepth", "AdaptiveDepth",
        "Simulated", "Discs", "Grid", "Points"}
    for cls in classes:
        rows = reference_rows(cls)
        assert [r[0] for r in rows] == [f.name for f in dataclasses.fields(cls)]
        for name, _kind, _default, doc in rows:
            assert doc, f"{cls.__name__}.{name} has no docstring"
            assert f'<span class="pre">{name}</span>' in text, f"{cls.__name__}.{name}"
    assert "!AdaptiveDepth</span>" in text and "!FixedDepth</span>" in text


def leaf_systems():
    return [obj for _, obj in inspect.getmembers(tbz_drake.systems, inspect.isclass)
            if issubclass(obj, LeafSystem) and obj.__module__.startswith("tbz_drake.systems")]


@pytest.mark.slow  # the site's build, about a minute, and a browser per page
def test_every_leaf_system_has_its_port_diagram_on_the_site(site):
    text = (site / "api" / "systems.html").read_text()
    systems = leaf_systems()
    assert len(systems) >= 14
    for cls in systems:
        doc = inspect.getdoc(cls) or ""
        assert ".. pydrake_system::" in doc, f"{cls.__name__} has no pydrake_system block"
        block = doc.split(".. pydrake_system::", 1)[1].split("\n\n")[1]
        name, inputs, outputs = parse_block(block)
        assert name == cls.__name__
        assert f'<td class="pydrake-name">{name}</td>' in text, name
        # The diagram lists the system's real ports.
        assert inputs or outputs


def test_the_port_diagram_directive():
    name, inputs, outputs = parse_block("name: S\ninput_ports:\n- a\n- b\noutput_ports:\n- y\n")
    assert (name, inputs, outputs) == ("S", ["a", "b"], ["y"])
    page = port_diagram_html(name, inputs, outputs)
    assert page.index("pydrake-inputs") < page.index("pydrake-name") < page.index(
        "pydrake-outputs")
    assert page.count('class="pydrake-port"') == 3
    for bad, message in (("- a", "needs a mapping"), ("name: S\nports: [a]", "unknown key"),
                         ("name: S\ninput_ports: a", "must be lists"), ("name: [", "not YAML")):
        with pytest.raises(ValueError, match=message):
            parse_block(bad)


class _Links(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        for key in ("href", "src"):
            if attrs.get(key) and tag in ("a", "img", "link", "script"):
                self.links.append(attrs[key])


def _parse(path):
    parser = _Links()
    parser.feed(path.read_text())
    return parser


@pytest.mark.slow  # the site's build, about a minute, and a browser per page
def test_every_link_inside_the_site_resolves(site):
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    checked = 0
    for page, parsed in pages.items():
        for link in parsed.links:
            url = urlparse(link)
            if url.scheme or link.startswith("//") or link.startswith("mailto:"):
                continue
            target = page if not url.path else (page.parent / unquote(url.path)).resolve()
            assert target.exists(), f"{page.relative_to(site)}: {link}"
            if url.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                assert url.fragment in ids, f"{page.relative_to(site)}: {link}"
            checked += 1
    assert checked > 200


def github_slug(heading):
    """The anchor GitHub (and MyST's heading anchors) give a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def test_every_link_from_the_readme_and_the_pages_resolves():
    checked = 0
    for source in [ROOT / "README.md", *DOCS.glob("*.md")]:
        text = re.sub(r"```.*?```", "", source.read_text(), flags=re.S)
        for label, link in re.findall(r"\[([^]]*)\]\(([^)\s]+)\)", text):
            url = urlparse(link)
            if url.scheme:
                continue
            if re.search(r"section \d", label):  # "design.md section 10" opens section 10
                assert url.fragment, f"{source.name}: [{label}]({link}) needs its #anchor"
            target = source if not url.path else (source.parent / url.path).resolve()
            assert target.exists(), f"{source.name}: {link}"
            if url.fragment:
                headings = re.findall(r"^#+ (.*)$", target.read_text(), flags=re.M)
                assert url.fragment in {github_slug(h) for h in headings}, (
                    f"{source.name}: {link}")
            checked += 1
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    for page in ("getting-started", "scenarios", "cli", "cameras", "controllers", "sweeps",
                 "reliability", "benchmarks", "reproduction", "design", "project"):
        assert f"(docs/{page}.md)" in readme, page
    assert checked > 20


@pytest.mark.slow  # the site's build, about a minute, and a browser per page
def test_the_tutorial_notebook_ran_on_the_site_and_its_text_holds(site):
    """The site build executes docs/tutorials/first_hour.ipynb (myst-nb, through nbclient); its
    page has every output, no error, and the comparison its text describes."""
    import json

    notebook = json.loads((DOCS / "tutorials" / "first_hour.ipynb").read_text())
    cells = [c for c in notebook["cells"] if c["cell_type"] == "code"]
    assert cells and all(not c["outputs"] for c in cells), "commit the notebook without outputs"
    page = (site / "tutorials" / "first_hour.html").read_text()
    text = html.unescape(re.sub(r"<[^>]+>", "", page))
    assert "Traceback" not in text and "Error" not in text
    assert page.count('src="../_images/') >= 4  # two diagram pictures and two plots
    for path in re.findall(r'src="\.\./(_images/[^"]+)"', page):
        assert (site / path).stat().st_size > 5000, path
    assert "converged: True (converged)" in text
    rows = {m.group(1): (m.group(2), float(m.group(3)), float(m.group(4)), float(m.group(5)))
            for m in re.finditer(r"^(TBZ \(default\)|IBVS|PBVS)\s+(True|False)\s+(\S+)\s+(\S+)"
                                 r"\s+(\S+) s$", text, flags=re.M)}
    assert set(rows) == {"TBZ (default)", "IBVS", "PBVS"}, rows
    tbz, ibvs, pbvs = rows["TBZ (default)"], rows["IBVS"], rows["PBVS"]
    # "all three reach the goal ... TBZ gets there first and lands at the best image ... IBVS
    # ... lands above it ... PBVS stops further still"
    assert all(r[0] == "True" for r in rows.values()), rows
    assert tbz[3] < min(ibvs[3], pbvs[3]), rows
    assert tbz[2] < 1.01 and ibvs[2] > 1.05 * tbz[2], rows
    assert pbvs[2] > 1.1 * max(tbz[2], ibvs[2]), rows


def test_the_tutorials_controller_cell_says_what_its_picture_shows():
    """"Inside the controller box: one LeafSystem, `tbz_controller`, ... and a Demultiplexer":
    the default controller's Diagram holds exactly those; the run is recorded for Meshcat."""
    import json

    from tbz_drake.controllers.base import Calibration
    from tbz_drake.controllers.tbz import Tbz
    from tbz_drake.scenario import Scenario

    notebook = json.loads((DOCS / "tutorials" / "first_hour.ipynb").read_text())
    texts = ["".join(c["source"]) for c in notebook["cells"]]
    k = next(i for i, t in enumerate(texts) if t.startswith("Inside the controller box"))
    said = set(re.findall(r"`(\w+)`", texts[k]))
    diagram = Tbz().build(Calibration.of(Scenario())).diagram
    systems = {system.get_name(): type(system).__name__ for system in diagram.GetSystems()}
    assert said & set(systems) == {"tbz_controller"} and len(systems) == 2, systems
    assert "Demultiplexer" in texts[k] and "Demultiplexer" in systems.values()
    assert any("record=True" in t for t in texts)  # the Meshcat run can be replayed


WIDTH_PROBE = """<!DOCTYPE html>
<html><body style="margin: 0">
<pre id="tbz-width-probe"></pre>
<script>
var pages = PAGES, selector = SELECTOR, found = {}, left = pages.length;
function measure(doc) {
  var article = doc.querySelector('article').getBoundingClientRect();
  var out = {viewport: doc.documentElement.clientWidth, article: article.right, wide: []};
  doc.querySelectorAll(selector).forEach(function (el) {
    var box = el.getBoundingClientRect(), wrapper = el.parentElement;
    // wider than the text column, past the window's edge, or scrolling sideways (itself or
    // in its wrapper, which is where a clipped table's columns go)
    if (box.width > article.width + 1 || box.right > out.viewport
        || el.scrollWidth > el.clientWidth + 1 || wrapper.scrollWidth > wrapper.clientWidth + 1) {
      out.wide.push({tag: el.tagName, right: box.right, scroll: el.scrollWidth,
                     client: el.clientWidth, text: el.textContent.trim().slice(0, 60)});
    }
  });
  return out;
}
pages.forEach(function (page) {
  var frame = document.createElement('iframe');
  frame.style.cssText = 'display: block; border: 0; width: WIDTHpx; height: 900px';
  frame.onload = function () { setTimeout(function () {
    found[page] = measure(frame.contentDocument);
    if (--left === 0) {
      document.getElementById('tbz-width-probe').textContent = JSON.stringify(found);
    }
  }, 300); };
  frame.src = page;
  document.body.appendChild(frame);
});
</script>
</body></html>
"""


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def overflowing(site, pages, selector, width=1280):
    """``{page: [element, ...]}``: what of each page (elements matching ``selector``) is wider
    than the text column, or scrolls sideways, in a ``width`` px window: every page in an
    iframe that wide, in one headless Chromium, the site served on loopback so that the probe
    page can read each frame."""
    import functools
    import json
    import shutil
    import threading

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    assert browser, "chromium not found: apt-get install chromium (.ci/run installs it)"
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(site)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    probe = site / "_width_probe.html"
    probe.write_text(WIDTH_PROBE.replace("PAGES", json.dumps(pages))
                     .replace("SELECTOR", json.dumps(selector)).replace("WIDTH", str(width)))
    try:
        done = subprocess.run(
            [browser, "--headless=new", "--no-sandbox", "--disable-gpu",
             f"--window-size={width + 40},900", "--virtual-time-budget=30000", "--dump-dom",
             f"http://127.0.0.1:{server.server_address[1]}/{probe.name}"],
            capture_output=True, text=True, timeout=300, check=False)
    finally:
        server.shutdown()
        probe.unlink()
    dom = done.stdout
    start = dom.index('<pre id="tbz-width-probe">') + len('<pre id="tbz-width-probe">')
    results = json.loads(html.unescape(dom[start:dom.index("</pre>", start)]))
    assert set(results) == set(pages), set(pages) - set(results)
    for page, out in results.items():
        assert out["viewport"] >= width - 20 and out["article"] > 0.5 * width, (page, out)
    return {page: out["wide"] for page, out in results.items()}


@pytest.mark.slow  # the site's build, about a minute, and a browser
def test_the_scenario_reference_and_every_block_fit_a_1280_px_window(site):
    """Nothing on the site scrolls sideways at 1280 px: the scenario reference's tables, and
    every table and code or result block of every page."""
    assert overflowing(site, ["scenarios.html"], "table") == {"scenarios.html": []}
    pages = sorted(str(p.relative_to(site)) for p in site.rglob("*.html")
                   if p.name not in ("genindex.html", "search.html", "py-modindex.html")
                   and "_static" not in p.parts)
    assert len(pages) >= 18
    wide = {page: found for page, found in overflowing(site, pages, "pre, table").items()
            if found}
    assert wide == {}, wide


def test_the_sweep_tables_on_the_pages_are_their_summary_csv():
    """Each Markdown table under a ``<!-- summary.csv: PATH -->`` marker is that sweep's
    ``summary.csv`` as :func:`~tbz_drake.app.sweep.summary.markdown_table` writes it."""
    from tbz_drake.app.sweep.summary import markdown_table, read_summary

    checked = 0
    for page in DOCS.glob("*.md"):
        text = page.read_text()
        for path, table in re.findall(r"<!-- summary.csv: (\S+) -->\n((?:\|.*\|\n)+)", text):
            expected = markdown_table(read_summary(ROOT / path))
            assert table.strip() == expected, f"{page.name}: {path}; the table is:\n{expected}"
            checked += 1
    assert checked >= 6
