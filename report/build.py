"""Build the lab report: read results/, make figures and tables, render report.html and report.pdf."""

from __future__ import annotations

import argparse
import concurrent.futures
import datetime
import multiprocessing
import os
import re
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from report import formulas
from report.figures import FigureBook
from report.results import Run, load_runs

PACKAGE_DIR = Path(__file__).resolve().parent
TEMPLATES_DIR = PACKAGE_DIR / "templates"
CSS_PATH = PACKAGE_DIR / "static" / "report.css"
NA = "n/a"


@dataclass
class Report:
    """What a build produced: the files, the figures (matplotlib objects kept), the sections' contexts,
    and the PDF's page counts (``pages``: total, main body before the appendix, appendix)."""

    html_path: Path
    pdf_path: Path | None
    book: FigureBook
    context: dict
    timings_s: dict[str, float] = field(default_factory=dict)
    pages: dict[str, int] = field(default_factory=dict)


APPENDIX_ANCHOR = "appendix"
"""The id of the appendix's section: the main body is every page before the one holding it."""
OPTIONAL = {
    "ex1_dropout": "nox -s robustness",
    "ex1_dropout_nan": "nox -s robustness",
}
"""Runs the main command (``nox -s ex1 ex2 ex3 report``) does not produce, and what does: the report
shows their parts only when they exist, and says so once in the summary."""


def optional_runs(runs: dict, robustness: dict) -> list[dict]:
    """The optional parts: name, the command that produces it, whether it is in this report."""
    out = [{"name": n, "command": c, "present": n in runs} for n, c in OPTIONAL.items()]
    out.append(
        {
            "name": "the randomized sweeps (results/robustness/robustness.json)",
            "command": "nox -s robustness",
            "present": bool(robustness.get("available")),
        }
    )
    return out


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES_DIR),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    # A number the run did not produce (None in summary.json) prints as "n/a", never as a guess.
    env.filters["mm"] = lambda x: NA if x is None else f"{1e3 * x:.3g} mm"
    env.filters["g"] = lambda x, digits=3: NA if x is None else f"{x:.{digits}g}"
    env.filters["sci"] = lambda x: NA if x is None else f"{x:.2e}"
    env.globals["formula"] = lambda key: jinja2.filters.Markup(formulas.formula_svg(key))
    return env


RECORDINGS_DIR = "recordings"
"""Recordings live beside the report (``<out>/recordings/<run>.html``): its links keep working when
the report folder is moved or copied as a whole."""


def _place_recording(source: Path, target: Path) -> None:
    """``target`` becomes the same file as ``source``: a hard link where the file system allows one
    (no second copy of a 10-30 MB file), else a copy; written under a temporary name first."""
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.link(source, tmp)
    except OSError:
        shutil.copyfile(source, tmp)
    os.replace(tmp, target)


class _RecordingLinks:
    """``run -> href`` of its recording inside ``out_dir`` (``None`` when the run has none), each
    placed once; ``prune()`` removes the recordings of runs no longer in the results."""

    def __init__(self, out_dir: Path):
        self._folder = out_dir / RECORDINGS_DIR
        self._placed: set[str] = set()

    def __call__(self, run: Run) -> str | None:
        rec = run.recording
        if rec is None:
            return None
        name = f"{run.name}.html"
        if name not in self._placed:
            self._folder.mkdir(parents=True, exist_ok=True)
            _place_recording(rec, self._folder / name)
            self._placed.add(name)
        return f"{RECORDINGS_DIR}/{name}"

    def prune(self) -> None:
        for old in self._folder.glob("*.html") if self._folder.is_dir() else ():
            if old.name not in self._placed:
                old.unlink()


def _start_screenshots(results_dir: Path, names: list[str], out_dir: Path, enabled: bool):
    """Render the screenshots in a worker process (Drake's VTK renderer and the figures then share the
    two cores); returns a function that waits for them: name -> shots or the reason there are none."""
    from report.screenshots import render_runs

    if not enabled or not names:
        return lambda: {}
    pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
    future = pool.submit(render_runs, str(results_dir), names, str(out_dir))

    def wait() -> dict:
        try:
            return future.result()
        except Exception as e:  # the worker died: say so in the report
            return dict.fromkeys(names, f"{type(e).__name__}: {e}")
        finally:
            pool.shutdown()

    return wait


def _shown(shots, which):
    """The screenshots of a run the report shows: all (``which`` None), or those at the indices in
    ``which`` (an int or a list of them; -1 the last), in that order."""
    if isinstance(shots, str) or which is None:
        return shots
    picks = [which] if isinstance(which, int) else list(which)
    return [shots[i] for i in picks if -len(shots) <= i < len(shots)]


def build_report(
    results_dir: str | Path = "results",
    out_dir: str | Path = "report/build",
    pdf: bool = True,
    screenshots: bool = True,
) -> Report:
    """Write ``out_dir/report.html`` (and ``report.pdf``) from every run under ``results_dir``."""
    from report import mission1, mission2, mission3

    timings: dict[str, float] = {}
    cpu: dict[str, float] = {}  # the same stages' CPU time [s] of this process
    t0, cpu0 = time.perf_counter(), time.process_time()
    results_dir, out_dir = Path(results_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = load_runs(results_dir)
    wanted = [n for mod in (mission1, mission2, mission3) for n in mod.SCREENSHOTS if n in runs]
    job = _start_screenshots(results_dir, wanted, out_dir, screenshots)
    book = FigureBook()
    links = _RecordingLinks(out_dir)
    sections = {}
    for key, module in (("mission1", mission1), ("mission2", mission2), ("mission3", mission3)):
        t, c = time.perf_counter(), time.process_time()
        sections[key] = module.section(runs, book, links)
        timings[key] = time.perf_counter() - t
        cpu[key] = time.process_time() - c
    from report import appendix, dynamics, robustness, summary, uvms_dynamics

    t, c = time.perf_counter(), time.process_time()
    sections["dynamics"] = dynamics.section(runs, book, links)
    timings["dynamics"] = time.perf_counter() - t
    cpu["dynamics"] = time.process_time() - c
    sections["robustness"] = robustness.section(results_dir)
    t, c = time.perf_counter(), time.process_time()
    sections["summary"] = summary.section(runs)
    sections["appendix"] = appendix.section(runs)
    timings["summary_appendix"] = time.perf_counter() - t
    cpu["summary_appendix"] = time.process_time() - c
    sections["appendix"]["tasks"] = [
        sections[k]["tasks"] for k in ("mission1", "mission2", "mission3") if "tasks" in sections[k]
    ]
    sections["summary"]["optional"] = optional_runs(runs, sections["robustness"])
    links.prune()
    t, c = time.perf_counter(), time.process_time()
    sections["uvms_dynamics"] = uvms_dynamics.section(runs, book)
    timings["uvms_dynamics"] = time.perf_counter() - t
    cpu["uvms_dynamics"] = time.process_time() - c
    t, c = time.perf_counter(), time.process_time()
    book.render(out_dir)
    timings["svg"] = time.perf_counter() - t
    cpu["svg"] = time.process_time() - c
    t, c = time.perf_counter(), time.process_time()
    shots = job() if wanted else {}
    shown = {n: sel for mod in (mission1, mission2, mission3) for n, sel in mod.SHOWN.items()}
    shots = {n: _shown(v, shown.get(n)) for n, v in shots.items()}
    timings["screenshots_wait"] = time.perf_counter() - t
    cpu["screenshots_wait"] = time.process_time() - c
    context = {
        "screenshots": {n: v for n, v in shots.items() if not isinstance(v, str)},
        "screenshot_errors": {n: v for n, v in shots.items() if isinstance(v, str)},
        **sections,
        "figures": book.figures,
        "results_dir": os.path.relpath(results_dir.resolve(), out_dir.resolve()),
        "runs": sorted(runs),
        "css": CSS_PATH.read_text(),
        "built": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }
    t, c = time.perf_counter(), time.process_time()
    template = _environment().get_template("report.html.j2")
    html = template.render(**context)
    # Figures are numbered in the order the text shows them (the sections make them in another order).
    order = {key: i for i, key in enumerate(re.findall(r'<figure id="([^"]+)">', html))}
    for f in book.figures:
        f.number = order.get(f.key, len(order)) + 1
    book.figures.sort(key=lambda f: f.number)
    html = template.render(**context)
    html_path = out_dir / "report.html"
    html_path.write_text(html)
    timings["html"] = time.perf_counter() - t
    cpu["html"] = time.process_time() - c
    pdf_path, pages = None, {}
    if pdf:
        t, c = time.perf_counter(), time.process_time()
        pdf_path, pages = write_pdf(html, out_dir)
        timings["pdf"] = time.perf_counter() - t
        cpu["pdf"] = time.process_time() - c
    timings["total"] = time.perf_counter() - t0
    timings["cpu_main"] = time.process_time() - cpu0  # the wall time on an idle machine, about
    timings.update({f"cpu_{k}": v for k, v in cpu.items()})
    return Report(html_path, pdf_path, book, context, timings, pages)


def write_pdf(html: str, out_dir: Path) -> tuple[Path, dict[str, int]]:
    """The PDF of the same HTML with weasyprint (local styles and fonts, no network), and its page
    counts: ``total``, ``main`` (the pages before the one holding ``APPENDIX_ANCHOR``; all of them if
    there is no appendix) and ``appendix``."""
    import logging

    import weasyprint

    logging.getLogger("weasyprint").setLevel(logging.ERROR)
    logging.getLogger("fontTools").setLevel(logging.ERROR)

    from weasyprint.urls import URLFetcher

    # Local files and inline data only: any other URL stops the build instead of reaching the network.
    fetcher = URLFetcher(allowed_protocols={"file", "data"}, fail_on_errors=True)
    path = out_dir / "report.pdf"
    base = out_dir.resolve()
    document = weasyprint.HTML(string=html, base_url=str(base), url_fetcher=fetcher).render()
    # weasyprint resolves every link against base_url (file:///...): written back relative, the
    # PDF's links follow the report folder wherever it is moved.
    for page in document.pages:
        page.links = [(kind, _relative_to(target, base), *rest) for kind, target, *rest in page.links]
    tmp = path.with_name(f".{path.name}.tmp")
    document.write_pdf(tmp)
    os.replace(tmp, path)
    total = len(document.pages)
    start = next((i for i, p in enumerate(document.pages) if APPENDIX_ANCHOR in p.anchors), total)
    sections = _section_pages(document)
    return path, {"total": total, "main": start, "appendix": total - start, "sections": sections}


SECTION_ANCHORS = (
    "summary",
    "method",
    "mission1",
    "m1-dynamics",
    "mission2",
    "mission3",
    "dynamics",
    "robustness",
)
"""The main body's sections in the order of the report (``_section_pages`` counts each one's pages)."""


def _section_pages(document) -> dict[str, float]:
    """Pages [-] of each section of ``SECTION_ANCHORS`` present: from the page holding its anchor to the
    page before the one holding the next anchor (a page two sections share counts for the later one)."""
    first = {}
    for i, page in enumerate(document.pages):
        for a in (*SECTION_ANCHORS, APPENDIX_ANCHOR):
            if a in page.anchors and a not in first:
                first[a] = i
    order = sorted(first.items(), key=lambda kv: kv[1])
    out = {}
    for (name, i), (_, j) in zip(order, order[1:] + [("end", len(document.pages))], strict=True):
        if name != APPENDIX_ANCHOR:
            out[name] = float(j - i)
    return out


def _relative_to(target: str, base: Path) -> str:
    """``file:///<base>/x/y.html#a`` -> ``x/y.html#a``; any other target as it is."""
    prefix = base.as_uri() + "/"
    return target[len(prefix) :] if isinstance(target, str) and target.startswith(prefix) else target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m report.build", description=__doc__)
    parser.add_argument("--results", default="results", help="results folder (default results/)")
    parser.add_argument("--out", default="report/build", help="output folder (default report/build/)")
    args = parser.parse_args(argv)
    report = build_report(args.results, args.out)
    p = report.pages
    print(
        f"report: {report.html_path} and {report.pdf_path} in {report.timings_s['total']:.1f} s "
        f"({p.get('main')} pages of main body, {p.get('appendix')} of appendix)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
