"""The report's PDF: weasyprint renders the report's HTML (``write_pdf``). The build runs it in its worker
process (``report.build``): there weasyprint is imported while this process still makes the figures, so
neither its import nor its rendering waits for the other. This module imports nothing heavy at its top:
the worker loads it before it has anything to render."""

from __future__ import annotations

import os
import time
from pathlib import Path

APPENDIX_ANCHOR = "appendix"
"""The id of the appendix's section: the main body is every page before the one holding it."""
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


def load_weasyprint() -> float:
    """Import weasyprint (a worker's first job, while the figures are made elsewhere); its CPU time [s]."""
    c = time.process_time()
    import weasyprint  # noqa: F401

    return time.process_time() - c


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
    out_dir = Path(out_dir)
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


def write_pdf_job(html: str, out_dir: str) -> tuple[Path, dict, dict]:
    """``write_pdf`` as the worker's job: also the process that wrote it and its times
    (``pid``, ``wall_s``, ``cpu_s``)."""
    t, c = time.perf_counter(), time.process_time()
    path, pages = write_pdf(html, Path(out_dir))
    how = {"pid": os.getpid(), "wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c}
    return path, pages, how


def _section_pages(document) -> dict[str, float]:
    """Pages [-] of each section of ``SECTION_ANCHORS`` present: from the page holding its anchor to the
    page before the one holding the next anchor (a page two sections share counts for the later one)."""
    first = {}
    for i, page in enumerate(document.pages):
        for a in (*SECTION_ANCHORS, APPENDIX_ANCHOR):
            if a in page.anchors and a not in first:
                first[a] = i
    order = sorted(first.items(), key=lambda kv: kv[1])
    out: dict[str, float] = {}
    if not order:  # a document without any section (none of the report's)
        return out
    for (name, i), (_, j) in zip(order, order[1:] + [("end", len(document.pages))], strict=True):
        if name != APPENDIX_ANCHOR:
            out[name] = float(j - i)
    return out


def _relative_to(target: str, base: Path) -> str:
    """``file:///<base>/x/y.html#a`` -> ``x/y.html#a``; any other target as it is."""
    prefix = base.as_uri() + "/"
    return target[len(prefix) :] if isinstance(target, str) and target.startswith(prefix) else target
