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
RECORDED = ("ex1", "ex2")
"""The short runs that write a recording (a UVMS scene and the Panda cell)."""
RECORDING_MAX_BYTES = 10e6
"""Issue 20: every recording of the main command at most 10 MB."""
SHORT_RUN_RECORDING_MAX_BYTES = 7e6
"""A short run's recording leaves room for a whole run's longer animation: the main command's
recordings measured 4.7-6.2 MB (the largest ex2_stress, 25 s at 32 frames/s), about 4.5 MB of them the
viewer and the meshes."""
HIERARCHY_TABLES = {
    "tab-m2-hierarchy": (("ex2", "ex2_stress"), "tpik"),
    "tab-m1-hierarchy": (("ex1",), "tpik"),
}
"""Each one-solve hierarchy table of the report, the scenarios and the controller whose table it must
equal (mission 3's two-solve table: ``test_mission3_hierarchy_table_holds_both_solves``)."""
MAIN_BODY_MAX_PAGES = 25
"""Issue 23: the PDF's main body (every page before the appendix's) at most this many pages."""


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
        scenario.recording.meshcat_recording = name in RECORDED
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
    assert set(tables) == {*HIERARCHY_TABLES, "tab-m3-hierarchy"}, sorted(tables)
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


def test_mission3_hierarchy_table_holds_both_solves(html):
    """One table for both agents (their controllers' tables are equal), the actions holding the
    cooperative twist in two columns: the non-cooperative solve (coop_twist off, every other task one
    rank higher: it is alone on the top level) and the cooperative solve (the controller's ranks)."""
    rows = parse(html).tables["tab-m3-hierarchy"]
    scenario = load_scenario(ROOT / "scenarios" / "ex3.yaml")
    scenario.recording.meshcat_recording = False
    hs = build(scenario).hierarchies
    left, right = ([(r.task, r.type, r.priorities) for r in hs[a].table()] for a in ("left", "right"))
    assert left == right
    header, body = rows[0], rows[1:]
    assert [r[:2] for r in body] == [[t, k] for t, k, _ in left]
    coop = [a for a in hs["left"].actions if "coop_twist" in hs["left"].actions[a].tasks]
    assert coop, "no action holds coop_twist"
    expected_header = ["task", "type"]
    for a in hs["left"].actions:
        expected_header += [f"{a}: non-coop. solve", f"{a}: coop. solve"] if a in coop else [a]
    assert header == expected_header
    for row, (task, _, prio) in zip(body, left, strict=True):
        cells = dict(zip(header[2:], row[2:], strict=True))
        for a in hs["left"].actions:
            want = "" if prio[a] is None else str(prio[a])
            if a in coop:
                assert cells[f"{a}: coop. solve"] == want, (task, a)
                off = "" if task == "coop_twist" or prio[a] is None else str(prio[a] - 1)
                assert cells[f"{a}: non-coop. solve"] == off, (task, a)
            else:
                assert cells[a] == want, (task, a)


def test_main_body_fits_its_page_budget(report):
    """The PDF's main body (the pages before the appendix's anchor, counted by weasyprint from the
    built document) is at most 25 pages, and the count is the page holding the appendix."""
    pages = report.pages
    assert pages["main"] + pages["appendix"] == pages["total"]
    assert 0 < pages["main"] <= MAIN_BODY_MAX_PAGES, pages
    assert sum(pages["sections"].values()) == pages["main"], pages
    assert pages["appendix"] >= 1


@pytest.mark.skipif(
    not os.environ.get("TPIK_REPORT_RESULTS"),
    reason="set TPIK_REPORT_RESULTS to a results folder of the main command (nox -s ex1 ex2 ex3)",
)
def test_main_body_of_the_full_report_fits_its_page_budget(tmp_path):
    """The same budget on the main command's whole results (every run, long durations, screenshots)."""
    r = build_report(os.environ["TPIK_REPORT_RESULTS"], tmp_path / "build")
    assert r.pages["main"] <= MAIN_BODY_MAX_PAGES, r.pages


def _section_text(runs, module, template) -> str:
    """One mission's section rendered from ``runs`` (figures made, no screenshots), tags stripped."""
    from report.build import _environment
    from report.figures import FigureBook

    ctx = module.section(runs, FigureBook(), lambda run: None)
    html = (
        _environment()
        .get_template(template)
        .render(**{module.__name__.split(".")[-1]: ctx}, screenshots={}, screenshot_errors={})
    )
    return " ".join(re.sub(r"<[^>]+>", " ", html).split())


def _with_log(results: Path, tmp: Path, name: str, change) -> dict:
    """``load_runs`` of a copy of one run whose log ``change(log)`` altered in place."""
    from report.results import load_runs

    shutil.copytree(results / name, tmp / name)
    with np.load(tmp / name / "log.npz") as f:
        log = {k: f[k] for k in f.files}
    change(log)
    np.savez(tmp / name / "log.npz", **log)
    return load_runs(tmp)


def test_mission2_conclusion_follows_the_twist_gap_it_quotes(results, tmp_path):
    """ex2 as run: the carried object twist agrees with the desired one after the ramp, and the text
    says so; the same run with 0.05 m/s added to both carried twists over carry (a gap far above 1 %
    of the peak): the text quotes the gap and says they do not agree."""
    from report import mission2
    from report.results import load_runs

    ctx = mission2.numbers(load_runs(results))["nominal"]
    assert ctx["twist_gap"]["V_WO"]["linear_m_s"] is not None, "object_pose never fully active in carry"
    ok = _section_text(load_runs(results), mission2, "mission2.html.j2")
    assert ctx["agree"] and "the object moves with the desired twist" in ok

    def gap(log):
        carry = log["phase"] == [str(n) for n in log["phase_names"]].index("carry")
        for key in ("V_WO", "V_WO_right"):
            log[key][carry, 3] += 0.05

    runs = _with_log(results, tmp_path, "ex2", gap)
    bad = mission2.numbers(runs)["nominal"]
    assert not bad["agree"] and bad["twist_gap"]["V_WO"]["linear_m_s"] >= 0.05 - 1e-9
    text = _section_text(runs, mission2, "mission2.html.j2")
    assert "the object moves with the desired twist" not in text
    assert "they do not agree" in text and f"{bad['twist_gap']['V_WO']['linear_m_s']:.2e} m/s" in text


def test_mission3_conclusions_follow_the_twists_they_quote(results, tmp_path):
    """ex3 as run: the pair carries one twist and the broker's twist is the desired one; the right
    agent's achieved twist 0.05 m/s off and both sent twists 0.05 m/s off the desired one: the text
    quotes those gaps and says neither."""
    from report import mission3
    from report.results import load_runs

    good = mission3.numbers(load_runs(results))["runs"]["ex3"]
    assert good["gaps"]["sent"]["left"]["linear_m_s"] is not None, "object_pose never fully active"
    ok = _section_text(load_runs(results), mission3, "mission3.html.j2")
    assert good["one_twist"] and "the pair carries one twist" in ok
    assert good["coop_agrees"] and "the cooperative twist is the desired one" in ok

    def gap(log):
        coop = log["phase"] == [str(n) for n in log["phase_names"]].index("cooperate")
        log["V_WO_achieved_right"][coop, 3] += 0.05
        for arm in ("left", "right"):
            log[f"V_WO_sent_{arm}"][coop, 3] += 0.05

    runs = _with_log(results, tmp_path, "ex3", gap)
    bad = mission3.numbers(runs)["runs"]["ex3"]
    assert not bad["one_twist"] and not bad["coop_agrees"]
    text = _section_text(runs, mission3, "mission3.html.j2")
    assert "the pair carries one twist" not in text and "did not always carry one twist" in text
    assert "the cooperative twist is the desired one" not in text
    assert "the cooperative twist is not the desired one" in text
    assert f"{bad['pair']['linear_m_s']:.2e} m/s" in text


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
            data = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
            if len(data) > 1:  # an unlabelled line is a marker (an action switch) the caption names
                # small multiples: one legend for panels drawing the same series (in one of them)
                legends = [ax.get_legend()] if ax.get_legend() else [a.get_legend() for a in axes]
                # a long label wraps in the legend's column: the same words
                shown = [{" ".join(t.get_text().split()) for t in lg.get_texts()} for lg in legends if lg]
                assert shown, f"{f.key}: {len(ax.get_lines())} lines and no legend"
                assert set(data) in shown, f"{f.key}: legends {shown} vs lines {data}"
        svg = (report.html_path.parent / f.path).read_text()
        assert svg == f.svg and "<svg" in svg and svg.rstrip().endswith("</svg>")
    for f in report.book.figures:
        assert f'<figure id="{f.key}">' in report.html_path.read_text()


def test_thresholds_are_drawn_where_a_task_has_one(report, results):
    summary = json.loads((results / "ex2_stress" / "summary.json").read_text())
    h_min = summary["scenario"]["cell"]["min_altitude"]["h_min_m"]
    (fig,) = [f.figure for f in report.book.figures if f.key == "fig-ex2_stress-heights"]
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


def _local_targets(urls: list[str]) -> list[str]:
    """The URLs that name a file (not an anchor in the page, not inline data)."""
    return [u.split("#")[0] for u in urls if not u.startswith(("#", "data:")) and u.split("#")[0]]


def _pdf_links(pdf: Path) -> list[str]:
    """Every ``/URI`` of the PDF's link annotations, in plain objects or inside compressed object
    streams (weasyprint writes them as literal strings)."""
    import zlib

    data = pdf.read_bytes()
    chunks = [data]
    for m in re.finditer(rb"stream\r?\n", data):
        try:
            chunks.append(zlib.decompressobj().decompress(data[m.end() :]))
        except zlib.error:
            continue
    return [u.decode() for c in chunks for u in re.findall(rb"/URI\s*\(([^)]*)\)", c)]


def test_every_link_resolves_inside_the_report_folder(report, results, tmp_path):
    """Figures, screenshots and the recordings are files of the report folder: moved as a whole
    (here: copied elsewhere, the results folder out of reach), every link of report.html and
    report.pdf still resolves, and the recording is the run's own."""
    html_links = _local_targets(parse(report.html_path.read_text()).urls)
    pdf_links = _local_targets(_pdf_links(report.pdf_path))
    assert "recordings/ex2.html" in html_links and "recordings/ex2.html" in pdf_links
    assert any(u.startswith("figures/") for u in html_links)
    moved = tmp_path / "elsewhere" / "report"
    shutil.copytree(report.html_path.parent, moved)
    for link in html_links + pdf_links:
        target = (moved / link).resolve()
        assert target.is_file(), f"{link} does not resolve in the moved report folder"
        assert target.is_relative_to(moved.resolve()), f"{link} points outside the report folder"
    placed = report.html_path.parent / "recordings" / "ex2.html"
    assert placed.read_bytes() == (results / "ex2" / "recording.html").read_bytes()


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
    # no sweep: no robustness section, the summary names the command that makes it
    assert '<section id="robustness"' not in text
    summary = text.split('<section id="summary"', 1)[1].split("</section>", 1)[0]
    assert "No runs" in summary
    assert "nox -s robustness" in summary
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


@pytest.mark.parametrize("name", RECORDED)
def test_recording_loads_in_chromium_without_errors(browser, results, tmp_path, name):
    recording = results / name / "recording.html"
    seen = _visit(browser, recording.resolve().as_uri(), tmp_path / "recording.png", settle_ms=3000)
    assert not seen["console"] and not seen["pageerror"], seen
    assert not seen["failed"] and not seen["external"], seen
    _not_blank(tmp_path / "recording.png")


@pytest.mark.parametrize("name", RECORDED)
def test_recording_is_small(results, name):
    size = (results / name / "recording.html").stat().st_size
    assert size <= SHORT_RUN_RECORDING_MAX_BYTES < RECORDING_MAX_BYTES, f"{name}: {size / 1e6:.1f} MB"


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


# ----- the summary: its numbers from the results, its text from its numbers -----------------------
def _independent_row(folder: Path) -> dict:
    """What the summary must say of one results folder, read here from summary.json and log.npz."""
    s = json.loads((folder / "summary.json").read_text())
    with np.load(folder / "log.npz") as f:
        log = {k: f[k] for k in f.files}
    safety = {}
    for controller, rows in s["hierarchy"].items():
        for row in rows:
            name = row["task"] if controller == "tpik" else f"{controller}/{row['task']}"
            if row["type"] == "I" and f"A/{name}" in log:
                safety[name] = float(np.nanmax(log[f"A/{name}"]))
    return {
        "final_error_m": s["metrics"]["goal"]["final_distance_m"],
        "outcome": s["metrics"]["goal"]["status"],
        "rtf": s["run"]["real_time_factor"],
        "safety": {n: a for n, a in safety.items() if a >= 0.5},
    }


def test_summary_rows_equal_what_the_results_say(results, html):
    from report.results import load_runs
    from report.summary import summary_rows

    rows = {r.scenario: r for r in summary_rows(load_runs(results))}
    assert set(rows) == set(SHORT_S)
    for name, row in rows.items():
        want = _independent_row(results / name)
        assert row.outcome == want["outcome"] and row.final_error_m == want["final_error_m"], name
        assert row.real_time_factor == want["rtf"], name
        assert dict(row.safety) == want["safety"], name
        if row.final_error_m is not None:
            assert f"{1e3 * row.final_error_m:.3g} mm" in html
    stress = json.loads((results / "ex2_stress" / "summary.json").read_text())["metrics"]["rigid_grasp"]
    assert rows["ex2_stress"].drift_m == stress["max_drift_m"]


def test_summary_text_changes_with_the_numbers_it_quotes(results, tmp_path):
    """A results folder altered by hand (ex2 did not reach its goal, 123 mm off; a safety task at
    0.9): the summary's row and conclusion say so."""
    from report.build import _environment
    from report.results import load_runs
    from report.summary import section

    altered = tmp_path / "results"
    shutil.copytree(results / "ex2", altered / "ex2")
    summary_path = altered / "ex2" / "summary.json"
    s = json.loads(summary_path.read_text())
    s["metrics"]["goal"].update(reached=False, status="goal not reached", final_distance_m=0.123)
    summary_path.write_text(json.dumps(s))
    with np.load(altered / "ex2" / "log.npz") as f:
        log = {k: f[k] for k in f.files}
    log["A/min_altitude_left"] = np.full_like(log["A/min_altitude_left"], 0.9)
    np.savez(altered / "ex2" / "log.npz", **log)

    text = _environment().get_template("summary.html.j2").render(summary=section(load_runs(altered)))
    assert "0 of 1 runs reached their goal" in text
    assert (
        "123 mm" in text and "expectation not met" in text and "did not meet their expectation: ex2" in text
    )
    assert "min_altitude_left (0.9)" in text


# ----- figures an examiner can read --------------------------------------------------------------
def _figure_problems(fig) -> list[str]:
    """What is drawn outside the canvas (clipped in the page), and legends over plotted data."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    problems = []
    drawn = fig.get_tightbbox(renderer)  # [in]: every artist drawn (tick labels beyond the view are not)
    w, h = fig.get_size_inches()
    if drawn.x0 < -0.01 or drawn.y0 < -0.01 or drawn.x1 > w + 0.01 or drawn.y1 > h + 0.01:
        problems.append(f"drawn over {drawn.bounds} on a {w} x {h} in canvas")
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        for line in ax.get_lines():
            xy = line.get_xydata()
            if len(xy) < 3:  # a threshold or a switch marker (two points across the axes)
                continue
            px = ax.transData.transform(xy)
            inside = (px[:, 0] > box.x0) & (px[:, 0] < box.x1) & (px[:, 1] > box.y0) & (px[:, 1] < box.y1)
            if inside.any():
                problems.append(f"legend covers {int(inside.sum())} points of {line.get_label()!r}")
    return problems


def test_no_figure_is_clipped_and_no_legend_covers_data(report):
    bad = {f.key: p for f in report.book.figures if (p := _figure_problems(f.figure))}
    assert not bad, bad


def test_the_clipping_check_sees_a_clipped_label_and_a_legend_on_data():
    """The check above fails on what it guards against (a label past the canvas, a legend on a line)."""
    from report import figures as F

    fig, (ax,) = F.new_figure(1, 1, 2.0)
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, t, label="a")
    ax.plot(t, 1 - t, label="b")
    ax.set_ylabel("a label long enough to run past the top and the bottom of a short figure [m]")
    ax.legend(loc="center")
    problems = _figure_problems(fig)
    assert any("drawn over" in p for p in problems) and any("legend covers" in p for p in problems)


def test_one_colour_per_arm_agent_and_task():
    from report.figures import PALETTE, colour

    assert colour("joint_limits_left") == colour("right/joint_limits") == PALETTE["joint_limits"]
    assert colour("left") != colour("right")
    named = [v for k, v in PALETTE.items() if k not in ("rigid_grasp", "coop_twist", "vehicle_frozen")]
    assert colour("an_unknown_task") == colour("an_unknown_task")
    assert len({PALETTE[k] for k in ("left", "right", "object_pose", "tool_pose", "joint_limits")}) == 5
    assert named


# ----- the appendix: defaults once, then what each run changes -----------------------------------
def test_appendix_lists_only_what_differs_from_the_defaults(results, html):
    import dataclasses

    from diagrams.scenario import Scenario
    from report.appendix import differences, section
    from report.results import load_runs

    runs = load_runs(results)
    stress = runs["ex2_stress"]
    default_cell = dataclasses.asdict(Scenario().cell)
    changed = {p for p, _, _ in differences(stress)}
    # independently: the cell fields of the stress file's scenario that are not the default's
    run_cell = json.loads((results / "ex2_stress" / "summary.json").read_text())["scenario"]["cell"]
    expected = {f"cell.{k}" for k, v in run_cell.items() if not isinstance(v, dict) and v != default_cell[k]}
    assert expected and expected <= changed
    assert all(
        p.split(".")[0] in ("cell", "dt_s", "duration_s", "hold_s", "transition_time_s", "seed", "solver")
        for p in changed
    ), changed  # nothing of the UVMS or the broker in a mission-2 table
    assert "duration_s" in changed  # the suite shortens every run
    for p, v, d in differences(stress):
        assert v != d, p
    tables = section(runs)
    assert {t.key for t in tables["defaults"]} == {
        "tab-defaults-bimanual",
        "tab-defaults-cooperative",
        "tab-defaults-uvms",
    }
    assert 'id="tab-ex2_stress-parameters"' in html and 'id="tab-defaults-bimanual"' in html
    body = html[: html.index('id="appendix"')]
    assert "parameters" not in re.findall(r'<table id="tab-[^"]*parameters"', body)  # none in the body
    assert not re.findall(r'<table id="tab-[^"]*-parameters"', body)


def test_a_family_of_runs_is_one_summary_row():
    """Q4's 36 landings are one row of the summary: counts of goals reached and expectations met,
    the largest final error of those reached, every safety task that acted."""
    from report.summary import SummaryRow, group_row

    def row(name, outcome, met=True, err=0.001, expected=None, safety=()):
        return SummaryRow("uvms", name, "", outcome, expected, met, err, None, None, safety, 5.0)

    rows = [
        row("ex1_q4_a", "goal reached", err=0.002, expected="goal reached", safety=(("min_altitude", 0.6),)),
        row("ex1_q4_b", "goal not reached", met=False, expected="goal reached"),
        row("ex1_q4_c", "goal reached", err=0.004, safety=(("min_altitude", 0.9),)),
    ]
    g = group_row("ex1_q4_", "Q4", rows)
    assert g.scenario == "ex1_q4_* (3 runs)" and g.outcome == "2 of 3 reached their goal"
    assert g.expected == "2 state an expectation; not met: ex1_q4_b" and not g.met_expectation
    assert g.final_error_m == 0.004 and g.safety == (("min_altitude", 0.9),)


def test_every_cached_formula_is_the_one_its_text_renders():
    """The formulas' SVG files (report/static/formulas, read instead of running mathtext's parser) are
    what their current text renders: a changed formula gets a new file, never an old picture."""
    from report import formulas

    for key in formulas.FORMULAS:
        path = formulas._cache_path(key, 11.0)
        if path.is_file():
            assert path.read_text() == formulas.render_formula(key), key
