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
from typing import TYPE_CHECKING

from report.pdf import (  # noqa: F401 (write_pdf, the anchors: part of this module's API)
    APPENDIX_ANCHOR,
    SECTION_ANCHORS,
    load_weasyprint,
    write_pdf,
    write_pdf_job,
)

if TYPE_CHECKING:  # imported where used: the worker starts before this process loads matplotlib
    import jinja2

    from report.figures import FigureBook
    from report.results import Run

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
    pdf_pid: int | None = None
    """The process that wrote the PDF: the build's worker, or this one when the worker had died."""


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


def _environment(formula_keys: set[str] | None = None) -> jinja2.Environment:
    """The templates' environment; each formula the templates show is added to ``formula_keys``."""
    import jinja2

    from report import formulas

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

    def formula(key: str) -> jinja2.filters.Markup:
        if formula_keys is not None:
            formula_keys.add(key)
        return jinja2.filters.Markup(formulas.formula_img(key))

    env.globals["formula"] = formula
    return env


def _write_formulas(out_dir: Path, keys: set[str]) -> None:
    """``out_dir/formulas/<key>.svg`` of each formula the report shows (the ``<img>`` of
    ``formulas.formula_img``); files of formulas it no longer shows are removed."""
    from report import formulas

    folder = out_dir / formulas.FORMULAS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.svg"):
        if old.stem not in keys:
            old.unlink()
    for key in sorted(keys):
        text = formulas.formula_svg(key)
        target = folder / f"{key}.svg"
        if not target.is_file() or target.read_text() != text:
            target.write_text(text)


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


class _Worker:
    """The build's second process, spawned (Drake's VTK renderer and weasyprint load there, not in the
    process that makes the figures). It runs its jobs one after another in the order given: the
    screenshots, weasyprint's import, then the PDF once the HTML exists; on two cores the figures
    are made meanwhile."""

    def __init__(self):
        context = multiprocessing.get_context("spawn")
        self._pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=context)

    def submit(self, fn, *args) -> concurrent.futures.Future:
        return self._pool.submit(fn, *args)

    def close(self) -> None:
        self._pool.shutdown(cancel_futures=True)


def _start_screenshots(worker: _Worker | None, results_dir: Path, names: list[str], out_dir: Path):
    """Render the screenshots in the worker (Drake's VTK renderer and the figures then share the two
    cores); returns a function that waits for them: name -> shots or the reason there are none."""
    from report.screenshots import render_runs

    if worker is None or not names:
        return lambda: {}
    future = worker.submit(render_runs, str(results_dir), names, str(out_dir))

    def wait() -> dict:
        try:
            return future.result()
        except Exception as e:  # the worker died: say so in the report
            return dict.fromkeys(names, f"{type(e).__name__}: {e}")

    return wait


def _pdf(worker: _Worker | None, html: str, out_dir: Path) -> tuple[Path, dict, dict]:
    """The PDF written by the worker (its weasyprint already imported), or by this process when there is
    no worker or it died (a crash while rendering the screenshots); ``(path, pages, how)``, ``how``
    holding the writing process's ``pid`` and its ``wall_s`` and ``cpu_s``."""
    if worker is not None:
        try:
            return worker.submit(write_pdf_job, html, str(out_dir)).result()
        except concurrent.futures.process.BrokenProcessPool:
            pass
    return write_pdf_job(html, str(out_dir))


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
    timings: dict[str, float] = {}
    cpu: dict[str, float] = {}  # the same stages' CPU time [s] of this process
    t0, cpu0 = time.perf_counter(), time.process_time()
    results_dir, out_dir = Path(results_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    from report.results import load_runs

    runs = load_runs(results_dir)
    worker = _Worker() if pdf or (screenshots and runs) else None
    try:
        if screenshots and runs:
            from report.screenshots import load_modules

            worker.submit(load_modules)  # the worker imports Drake's renderer while this process imports
        from report import mission1, mission2, mission3

        wanted = [n for mod in (mission1, mission2, mission3) for n in mod.SCREENSHOTS if n in runs]
        job = _start_screenshots(worker if screenshots else None, results_dir, wanted, out_dir)
        if pdf:
            worker.submit(load_weasyprint)  # after the screenshots, before the HTML is ready
        report = _build(runs, results_dir, out_dir, job, worker if pdf else None, timings, cpu)
    finally:
        if worker is not None:
            worker.close()
    timings["total"] = time.perf_counter() - t0
    timings["cpu_main"] = time.process_time() - cpu0  # the wall time on an idle machine, about
    timings.update({f"cpu_{k}": v for k, v in cpu.items()})
    return report


def _build(runs, results_dir: Path, out_dir: Path, job, pdf_worker, timings: dict, cpu: dict) -> Report:
    """``build_report`` once its worker runs: the sections and figures, the HTML, then the PDF
    (``pdf_worker`` None: no PDF)."""
    from report import mission1, mission2, mission3
    from report.figures import FigureBook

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
    shots = job()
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
    formula_keys: set[str] = set()
    template = _environment(formula_keys).get_template("report.html.j2")
    html = template.render(**context)
    # Figures are numbered in the order the text shows them (the sections make them in another order).
    order = {key: i for i, key in enumerate(re.findall(r'<figure id="([^"]+)">', html))}
    for f in book.figures:
        f.number = order.get(f.key, len(order)) + 1
    book.figures.sort(key=lambda f: f.number)
    html = template.render(**context)
    html_path = out_dir / "report.html"
    html_path.write_text(html)
    _write_formulas(out_dir, formula_keys)
    timings["html"] = time.perf_counter() - t
    cpu["html"] = time.process_time() - c
    pdf_path, pages, pid = None, {}, None
    if pdf_worker is not None:
        t, c = time.perf_counter(), time.process_time()
        pdf_path, pages, how = _pdf(pdf_worker, html, out_dir)
        timings["pdf"] = time.perf_counter() - t
        cpu["pdf"] = time.process_time() - c
        timings["pdf_writer_wall"], timings["pdf_writer_cpu"], pid = how["wall_s"], how["cpu_s"], how["pid"]
    return Report(html_path, pdf_path, book, context, timings, pages, pid)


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
