"""The lab report built from short real runs: structure, tables equal to the controllers', figures with
units and legends (checked on the matplotlib objects), numbers from summary.json, no external URL, and
"not run" notes for missing missions."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from diagrams.cli import EXIT_OK, main
from diagrams.run import build, run_scenario
from diagrams.scenario import load_scenario
from report.build import build_report

ROOT = Path(__file__).resolve().parents[1]
UNIT = re.compile(r"\[[^\]]+\]")
QUESTIONS = {"mission1": 6, "mission2": 4, "mission3": 2}
SHORT_S = {"ex2": 8.5, "ex2_stress": 8.0, "ex1": 2.0, "ex3": 8.0, "ex1_dropout": 6.5}
"""Long enough to reach carry (the grasp switch is near 6.9 s), short enough for the suite; mission 1
only navigates in 2 s (its later questions then say what the run did not reach); ex1_dropout's first
outage (4-6 s, during navigation) is over by 6.5 s."""
HIERARCHY_TABLES = {
    "tab-m2-hierarchy": (("ex2", "ex2_stress"), "tpik"),
    "tab-m1-hierarchy": (("ex1",), "tpik"),
    "tab-m3-hierarchy-left": (("ex3",), "left"),
    "tab-m3-hierarchy-right": (("ex3",), "right"),
}
"""Each hierarchy table of the report, the scenarios and the controller whose table it must equal."""


class ReportParser(HTMLParser):
    """Headings (tag, id, text), hierarchy tables (key -> rows of cells), every URL-bearing attribute."""

    def __init__(self):
        super().__init__()
        self.headings: list[tuple[str, str, str]] = []
        self.tables: dict[str, list[list[str]]] = {}
        self.urls: list[str] = []
        self.sections: list[str] = []
        self._heading = None
        self._table = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for name in ("href", "src", "xlink:href", "data"):
            if name in a:
                self.urls.append(a[name])
        if tag == "section":
            self.sections.append(a.get("id", ""))
        if tag in ("h1", "h2", "h3"):
            self._heading = [tag, a.get("id", ""), ""]
        if tag == "table" and "data-hierarchy" in a:
            self._table = self.tables.setdefault(a["data-hierarchy"], [])
        if self._table is not None and tag == "tr":
            self._table.append([])
        if self._table is not None and tag in ("td", "th"):
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("h1", "h2", "h3") and self._heading:
            self.headings.append(tuple(self._heading))
            self._heading = None
        if tag in ("td", "th") and self._cell is not None:
            self._table[-1].append(self._cell.strip())
            self._cell = None
        if tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._heading:
            self._heading[2] += data
        if self._cell is not None:
            self._cell += data


def parse(html: str) -> ReportParser:
    p = ReportParser()
    p.feed(html)
    return p


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """Short runs of each available mission's scenarios, written as results folders."""
    out = tmp_path_factory.mktemp("results")
    for name, duration in SHORT_S.items():
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        scenario.duration_s = duration
        scenario.recording.meshcat_recording = name == "ex2"
        run_scenario(scenario, out / name, compare_variants=name == "ex2")
    return out


@pytest.fixture(scope="module")
def report(results, tmp_path_factory):
    return build_report(results, tmp_path_factory.mktemp("build"))


@pytest.fixture(scope="module")
def html(report) -> str:
    return report.html_path.read_text()


def test_every_section_and_question_is_present(html):
    p = parse(html)
    assert [s for s in p.sections if s.startswith("mission")] == ["mission1", "mission2", "mission3"]
    for mission, n in QUESTIONS.items():
        m = mission[-1]
        for q in range(1, n + 1):
            found = [h for h in p.headings if h[1] == f"m{m}-q{q}"]
            assert found, f"{mission}: no heading for Q{q}"
            assert found[0][2].startswith(f"Q{q}"), (
                f"{mission} Q{q}: the heading carries no label: {found[0]}"
            )


def test_hierarchy_tables_equal_the_controllers(html, results):
    tables = parse(html).tables
    assert set(tables) == set(HIERARCHY_TABLES), sorted(tables)
    for key, (names, controller) in HIERARCHY_TABLES.items():
        for name in names:
            rows = tables[key]
            scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
            scenario.recording.meshcat_recording = False
            h = build(scenario).hierarchies[controller]
            actions = list(h.actions)
            expected = [["task", "type", *actions]] + [
                [r.task, r.type, *("" if r.priorities[a] is None else str(r.priorities[a]) for a in actions)]
                for r in h.table()
            ]
            assert rows == expected, f"{key} differs from the controller's table of {name}"


def test_every_figure_has_units_on_both_axes_and_legends(report):
    assert len(report.book.figures) >= 8
    for f in report.book.figures:
        axes = f.figure.get_axes()
        assert axes, f.key
        for ax in axes:
            ylabel = ax.get_ylabel()
            assert UNIT.search(ylabel), f"{f.key}: y label {ylabel!r} has no unit"
            # shared time axes carry their label on the bottom plot of the column
            xlabels = [
                a.get_xlabel() for a in axes if a.get_subplotspec().colspan == ax.get_subplotspec().colspan
            ]
            assert any(UNIT.search(x) for x in xlabels), f"{f.key}: no x label with a unit in {xlabels}"
            if len(ax.get_lines()) > 1:
                assert ax.get_legend() is not None, f"{f.key}: {len(ax.get_lines())} lines and no legend"
                shown = {t.get_text() for t in ax.get_legend().get_texts()}
                data = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
                assert shown == set(data), f"{f.key}: legend {shown} vs lines {data}"
        svg = (report.html_path.parent / f.path).read_text()
        assert svg == f.svg and "<svg" in svg and svg.rstrip().endswith("</svg>")
    for f in report.book.figures:
        assert f'<figure id="{f.key}">' in report.html_path.read_text()


def test_thresholds_are_drawn_where_a_task_has_one(report, results):
    summary = json.loads((results / "ex2" / "summary.json").read_text())
    h_min = summary["scenario"]["cell"]["min_altitude"]["h_min_m"]
    (fig,) = [f.figure for f in report.book.figures if f.key == "fig-ex2-heights"]
    (ax,) = fig.get_axes()
    flat = [ln for ln in ax.get_lines() if np.ptp(ln.get_ydata()) == 0 and len(set(ln.get_xdata())) > 1]
    assert any(np.isclose(ln.get_ydata()[0], h_min) for ln in flat), (
        "no line at the minimum-altitude threshold"
    )


def test_no_external_url(html, report):
    for f in report.book.figures:  # the figures' SVG files: namespace declarations only
        assert not re.findall(r"https?://", re.sub(r'xmlns(:\w+)?="[^"]*"', "", f.svg)), f.key
    p = parse(html)
    external = [u for u in p.urls if re.match(r"^(https?:)?//", u.strip())]
    assert not external, external
    # outside attributes too (CSS url(), text): only SVG/XLink namespace declarations may name a URL
    stripped = re.sub(r'xmlns(:\w+)?="[^"]*"', "", html)
    assert not re.search(r"(https?:)?//[\w.-]+\.\w", re.sub(r"<!--.*?-->", "", stripped, flags=re.S)), (
        re.findall(r".{40}https?://.{40}", stripped)
    )


def test_no_number_is_nan_or_a_template_leftover(html):
    text = re.sub(r"<[^>]+>", " ", re.sub(r"<style>.*?</style>", "", html, flags=re.S))
    assert not re.search(r"\b(nan|inf|None|Undefined)\b", text), re.findall(
        r".{60}\b(?:nan|inf|None)\b.{20}", text
    )
    assert "{{" not in text and "{%" not in text


def test_numbers_in_the_text_come_from_the_summary(html, results):
    m = json.loads((results / "ex2" / "summary.json").read_text())["metrics"]
    assert f"{1e3 * m['object_final_error_m']:.3g} mm" in html
    assert f"{1e3 * m['rigid_grasp']['max_drift_m']:.3g} mm" in html
    lab = m["rigid_grasp"]["lab_variant_zero_reference"]["max_drift_m"]
    assert f"{1e3 * lab:.3g} mm" in html
    sw = json.loads((results / "ex2" / "summary.json").read_text())["switches"][0]
    assert f"go_to &rarr; carry at t = {sw['t_s']:.4g} s" in html


def test_recording_is_linked_relative(html, results, report):
    p = parse(html)
    links = [u for u in p.urls if u.endswith("recording.html")]
    assert links, "the ex2 run's recording is not linked"
    for link in links:
        assert (report.html_path.parent / link).resolve() == (results / "ex2" / "recording.html").resolve()


def test_pdf_is_written(report):
    data = report.pdf_path.read_bytes()
    assert data.startswith(b"%PDF") and len(data) > 50_000


def test_missing_missions_give_their_not_run_note(tmp_path, results):
    # only the stress run exists: missions 1 and 3 are not run, mission 2 names what is missing
    only = tmp_path / "results"
    only.mkdir()
    (only / "ex2_stress").symlink_to(results / "ex2_stress", target_is_directory=True)
    r = build_report(only, tmp_path / "build", pdf=False)
    text = r.html_path.read_text()
    for mission in ("mission1", "mission3"):
        body = text.split(f'<section id="{mission}"', 1)[1].split("</section>", 1)[0]
        assert 'class="not-run"' in body and "Not run" in body, mission
        assert "Not reported" not in body, mission
    m2 = text.split('<section id="mission2"', 1)[1].split("</section>", 1)[0]
    assert "Not run: ex2" in m2 and "fig-ex2_stress-twists" in m2 and "fig-ex2-twists" not in m2


def test_results_of_another_version_give_a_note_not_a_crash(tmp_path, results):
    # a folder named like mission 3's run but written by mission 2: the section says so, the rest builds
    root = tmp_path / "results"
    root.mkdir()
    (root / "ex2").symlink_to(results / "ex2", target_is_directory=True)
    (root / "ex3").symlink_to(results / "ex2", target_is_directory=True)
    r = build_report(root, tmp_path / "build", pdf=False)
    text = r.html_path.read_text()
    m3 = text.split('<section id="mission3"', 1)[1].split("</section>", 1)[0]
    assert "Not reported" in m3 and "nox -s ex3" in m3
    assert not any(f.key.startswith("fig-ex3") for f in r.book.figures)
    assert [f.number for f in r.book.figures] == list(range(1, len(r.book.figures) + 1))


def test_mission1_from_a_short_run_reports_what_it_reached(html, results):
    m1 = html.split('<section id="mission1"', 1)[1].split("</section>", 1)[0]
    assert "Not reported" not in m1
    summary = json.loads((results / "ex1" / "summary.json").read_text())
    assert summary["metrics"]["manipulation"] is None  # 2 s: navigation only
    assert "did not reach <code>fixed_base_manipulation</code>" in m1
    assert f"{summary['metrics']['min_true_altitude_m']:.3g} m" in m1


def test_report_from_no_results_says_so_everywhere(tmp_path):
    r = build_report(tmp_path / "nothing", tmp_path / "build", pdf=False)
    text = r.html_path.read_text()
    for mission in QUESTIONS:
        body = text.split(f'<section id="{mission}"', 1)[1].split("</section>", 1)[0]
        assert "Not run" in body, mission
    body = text.split('<section id="robustness"', 1)[1].split("</section>", 1)[0]
    assert "Not run" in body and "nox -s robustness" in body
    assert not r.book.figures


def test_robustness_table_holds_the_sweep_totals(tmp_path):
    """A real one-draw sweep written where nox -s robustness writes it: the report's table shows its
    totals, one column per sweep."""
    from diagrams.sweep import SWEEPS, make_draws, run_draws, totals, write_robustness

    spec = SWEEPS["mission2_goals"]
    records = run_draws(make_draws(spec, runs=1, duration_s=0.5))
    summary = totals(spec, records)
    write_robustness(
        tmp_path / "results" / "robustness" / "robustness.json",
        {spec.name: {"master_seed": 0, "totals": summary, "draws": records}},
    )
    text = build_report(
        tmp_path / "results", tmp_path / "build", pdf=False, screenshots=False
    ).html_path.read_text()
    body = text.split('<section id="robustness"', 1)[1].split("</section>", 1)[0]
    assert 'id="tab-robustness"' in body and "mission2 goals" in body and "Targets met" in body
    cells = re.findall(r"<tr><td>([^<]*)</td><td>([^<]*)</td></tr>", body)
    rows = dict(cells)
    assert rows["runs"] == "1" and rows["NaN commands"] == str(summary["nan_commands"]) == "0"
    assert rows["joint-limit crossings"] == "0" and rows["errors"] == "0"


def test_cli_report_subcommand(tmp_path, capsys):
    assert main(["report", "--results", str(tmp_path / "none"), "--out", str(tmp_path / "out")]) == EXIT_OK
    assert (tmp_path / "out" / "report.html").is_file() and (tmp_path / "out" / "report.pdf").is_file()
    assert "report:" in capsys.readouterr().out


# --- in a browser and as PDF pages (Debian's chromium driven by Playwright; pdftoppm) ------------------

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]


def _need(tool_missing: list[str]) -> None:
    """Skip with a clear message outside CI; in CI a missing tool is a failure (.ci/run installs them)."""
    if tool_missing:
        message = "the browser/PDF test needs " + ", ".join(tool_missing)
        if os.environ.get("CI"):
            pytest.fail(message + " (.ci/run installs them)")
        pytest.skip(message + ": apt-get install chromium poppler-utils; pip install playwright")


@pytest.fixture(scope="module")
def browser():
    missing = [] if CHROMIUM.is_file() else [str(CHROMIUM)]
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing.append("the playwright Python package")
    _need(missing)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _visit(browser, url: str, shot: Path, settle_ms: int = 0) -> dict:
    """Load ``url``; return console errors, page errors, failed and non-local requests; screenshot."""
    seen = {"console": [], "pageerror": [], "failed": [], "external": []}
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    page.on("console", lambda m: m.type == "error" and seen["console"].append(m.text))
    page.on("pageerror", lambda e: seen["pageerror"].append(str(e)))
    page.on("requestfailed", lambda r: seen["failed"].append(f"{r.url} {r.failure}"))

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            seen["external"].append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(url, wait_until="load", timeout=120_000)
    page.wait_for_load_state("networkidle", timeout=120_000)
    if settle_ms:
        page.wait_for_timeout(settle_ms)
    seen["images_ok"] = page.evaluate(
        "Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)"
    )
    seen["images"] = page.evaluate("document.images.length")
    page.screenshot(path=str(shot), full_page=False)
    page.close()
    return seen


def _not_blank(png: Path, min_fraction: float = 0.005) -> float:
    """Fraction of pixels that differ from the image's most common colour (the background)."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).reshape(-1, 3).astype(int)
    colours, counts = np.unique(a, axis=0, return_counts=True)
    background = colours[np.argmax(counts)]
    fraction = float(np.mean(np.any(np.abs(a - background) > 16, axis=1)))
    assert fraction > min_fraction, f"{png.name} is blank ({fraction:.4f} of the pixels differ)"
    return fraction


def test_report_loads_in_chromium_without_errors(browser, report, tmp_path):
    seen = _visit(browser, report.html_path.resolve().as_uri(), tmp_path / "report.png")
    assert not seen["console"] and not seen["pageerror"], seen
    assert not seen["failed"] and not seen["external"], seen
    assert seen["images_ok"] and seen["images"] >= len(report.book.figures), seen
    _not_blank(tmp_path / "report.png")


def test_recording_loads_in_chromium_without_errors(browser, results, tmp_path):
    recording = results / "ex2" / "recording.html"
    seen = _visit(browser, recording.resolve().as_uri(), tmp_path / "recording.png", settle_ms=3000)
    assert not seen["console"] and not seen["pageerror"], seen
    assert not seen["failed"] and not seen["external"], seen
    _not_blank(tmp_path / "recording.png")


def test_pdf_pages_are_not_blank(report, tmp_path):
    _need([] if shutil.which("pdftoppm") else ["pdftoppm"])
    subprocess.run(["pdftoppm", "-r", "40", "-png", str(report.pdf_path), str(tmp_path / "page")], check=True)
    pages = sorted(tmp_path.glob("page-*.png"))
    assert len(pages) >= 10
    for page in pages:
        _not_blank(page, 0.002)


def test_altimeter_outage_section_quotes_the_summary_and_shows_the_figure(html, results):
    summary = json.loads((results / "ex1_dropout" / "summary.json").read_text())
    a = summary["metrics"]["altimeter"]
    assert a["stale_samples"] > 300  # the 2 s outage, less the reading's max age
    text = re.sub(r"<[^>]+>", "", html[html.index('id="m1-dropout"') :])
    assert f"{a['stale_samples']} stale" in text and "ex1_dropout_nan" not in text.split("Figure")[0]
    assert 'id="fig-ex1-dropout"' in html
