"""The report's PDF path: the SVG rewrite weasyprint draws faster (``report.svgslim``: the same pixels as
matplotlib's own SVG, checked by rendering both), the formulas as files beside the report, and the PDF
written by the build's worker process (and by the build itself when the worker has died)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from report import svgslim
from tests.browser import need

DPI = 150
"""Resolution of the pixel comparisons [dots per inch]: a 1 pt stroke is 2 pixels wide."""


def _pixels(svgs: list[str], tmp: Path, name: str) -> list[np.ndarray]:
    """Each SVG document drawn by weasyprint (an ``<img>`` per page, as the report shows them) and
    rasterised by pdftoppm at ``DPI``: one RGB array per SVG."""
    import weasyprint
    from PIL import Image

    need([] if shutil.which("pdftoppm") else ["pdftoppm"])
    folder = tmp / name
    folder.mkdir()
    for i, svg in enumerate(svgs):
        (folder / f"{i}.svg").write_text(svg)
    body = "".join(f'<p style="break-after: page"><img src="{i}.svg"></p>' for i in range(len(svgs)))
    html = weasyprint.HTML(string=f"<html><body>{body}</body></html>", base_url=str(folder) + "/")
    html.write_pdf(folder / "out.pdf")
    pdf = folder / "out.pdf"
    subprocess.run(["pdftoppm", "-r", str(DPI), "-png", str(pdf), str(folder / "p")], check=True)
    pages = sorted(folder.glob("p-*.png"))
    assert len(pages) == len(svgs)
    return [np.asarray(Image.open(p).convert("RGB")).astype(int) for p in pages]


def _figure():
    """A figure with what the report's figures hold: two shared-x panels, lines of palette colours,
    a dashed threshold, dash-dotted switches with action names, a grid, tick marks, a legend."""
    from report import figures as F

    fig, (a, b) = F.new_figure(2, 1, 1.6)
    t = np.linspace(0.0, 10.0, 400)
    a.plot(t, np.sin(t), color=F.colour("left"), label="left arm")
    a.plot(t, np.cos(t), color=F.colour("right"), label="right arm")
    a.axhline(0.5, label="threshold", **F.THRESHOLD_STYLE)
    switches = [{"t_s": 3.0, "to": "carry"}, {"t_s": 7.0, "to": "end"}]
    F.time_axes(a, "joint rate [rad/s]", switches, xlabel=False)
    F.annotate_actions(a, t, switches, "go_to")
    F.finish(a)
    b.plot(t, np.exp(-t), color=F.colour("x"), label="x")
    F.time_axes(b, "error [m]", switches)
    return fig


def _raw_svg(fig, salt: str, monkeypatch) -> str:
    """matplotlib's SVG as ``figures.to_svg`` writes it, without the rewrite."""
    from report import figures as F

    with monkeypatch.context() as m:
        m.setattr(svgslim, "slim", lambda svg: svg)
        return F.to_svg(fig, salt)


def test_slimmed_figure_draws_the_same_pixels(tmp_path, monkeypatch):
    """matplotlib's SVG and its rewrite, both drawn by weasyprint: not one pixel differs; and the rewrite
    did its work (no style attribute, no <use>, under half the groups): equal pixels from an unchanged
    document would prove nothing."""
    raw = _raw_svg(_figure(), "fig-test", monkeypatch)
    slim = svgslim.slim(raw)
    assert "style=" in raw and "<use" in raw
    assert "style=" not in slim and "<use" not in slim and "<style" not in slim
    assert slim.count("<g") < raw.count("<g") / 2, (slim.count("<g"), raw.count("<g"))
    before, after = _pixels([raw, slim], tmp_path, "fig")
    assert before.shape == after.shape
    changed = int(np.any(before != after, axis=2).sum())
    assert changed == 0, f"{changed} pixels differ at {DPI} dpi"
    assert np.any(before != 255), "blank drawing"


def test_slimmed_formula_draws_the_same_pixels(tmp_path, monkeypatch):
    """A formula with sub- and superscripts (glyphs scaled 0.7), a fraction and a root-free sum: mathtext's
    SVG and the cached rewrite draw the same pixels; every glyph <use> became a path."""
    from report import formulas

    key = "coop_weights"
    with monkeypatch.context() as m:
        m.setattr(svgslim, "slim", lambda svg: svg)
        raw = formulas.render_formula(key)
    slim = formulas.render_formula(key)
    assert slim == svgslim.slim(raw) and raw.count("<use") > 20 and "<use" not in slim
    assert "scale(0.7)" in slim, "no scaled glyph: the test would not cover the two-matrix case"
    before, after = _pixels([raw, slim], tmp_path, "formula")
    changed = int(np.any(before != after, axis=2).sum())
    assert changed == 0, f"{changed} pixels differ at {DPI} dpi"
    assert np.any(before != 255), "blank drawing"


SVG_HEAD = (
    '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
    'width="10pt" height="10pt">'
)


def test_slim_applies_the_cascade_in_weasyprints_order():
    """The document's ``*`` rule lands on every element and an element's own style over it; a use's
    copy keeps the path's own attributes over the use's and the transforms in order; id-only groups go,
    referenced ones stay."""
    svg = (
        SVG_HEAD + "<defs><style>*{stroke-linecap: butt}</style>"
        '<path id="m" d="M 0 0 L 0 3" style="stroke: #000000"/></defs>'
        '<g id="plain"><path d="M 0 0 L 1 1" style="stroke-linecap: square; stroke: #ff0000"/></g>'
        '<g id="clip-target"><path d="M 1 1 L 2 2"/></g>'
        '<g id="ticks"><use xlink:href="#m" x="2.5" y="4" style="stroke: #00ff00; stroke-width: 0.8"/></g>'
        '<rect clip-path="url(#clip-target)" width="1" height="1"/></svg>'
    )
    out = svgslim.slim(svg)
    paths = re.findall(r"<path [^>]*>", out)
    assert 'stroke-linecap="square"' in paths[0] and 'stroke="#ff0000"' in paths[0]
    assert all('stroke-linecap="butt"' in p for p in paths[1:])
    tick = next(p for p in paths if "translate(2.5 4)" in p)
    assert 'stroke="#000000"' in tick and 'stroke-width="0.8"' in tick, tick
    assert 'id="plain"' not in out and 'id="ticks"' not in out and 'id="clip-target"' in out
    assert "<use" not in out and "style" not in out


def test_slim_keeps_a_subscript_glyph_in_two_matrices():
    """A glyph scaled 0.7 of a font at 1/64: one matrix would need 0.0109375 (7 decimals; weasyprint
    writes 6): the copy gets a group with the use's transform and keeps its own; an unscaled glyph's
    product (1/64 = 0.015625) is exact: one path."""
    svg = (
        SVG_HEAD
        + '<defs><path id="g" d="M 1031 -72 Q 741 -72 566 140 z" transform="scale(0.015625)"/></defs>'
        '<use xlink:href="#g" transform="translate(10.5 2) scale(0.7)"/>'
        '<use xlink:href="#g" transform="translate(20.25 2)"/></svg>'
    )
    out = svgslim.slim(svg)
    group = r'<g [^>]*transform="translate\(10.5 2\) scale\(0.7\)"[^>]*>'
    assert re.search(group + r'<path [^>]*transform="scale\(0.015625\)"', out), out
    assert re.search(r'<path [^>]*transform="translate\(20.25 2\) scale\(0.015625\)"', out), out
    assert "M 1031 -72 Q 741 -72 566 140 z" in out  # the glyph's data as it was


@pytest.mark.parametrize(
    "body",
    [
        "<defs><style>.a{fill: red}</style></defs><path class='a' d='M 0 0 L 1 1'/>",
        "<path d='M 0 0 L 1 1' style='fill: red !important'/>",
        "<path d='M 0 0 L 1 1' style='mix-blend-mode: multiply'/>",
        "<p>not an svg",
    ],
)
def test_slim_keeps_a_document_it_cannot_rewrite_exactly(body):
    svg = SVG_HEAD + body + "</svg>"
    assert svgslim.slim(svg) == svg


def test_slim_keeps_a_use_drawn_in_its_own_space():
    """A use with a clip (applied after the use's transform, before its x/y) or a rotation stays a use."""
    svg = (
        SVG_HEAD + '<defs><path id="m" d="M 0 0 L 0 3"/>'
        '<clipPath id="c"><rect width="5" height="5"/></clipPath></defs>'
        '<use xlink:href="#m" x="1" y="1" clip-path="url(#c)"/>'
        '<use xlink:href="#m" transform="rotate(30)"/></svg>'
    )
    assert svgslim.slim(svg).count("<use") == 2


def test_formulas_are_files_beside_the_report(tmp_path):
    """Each formula the templates show is an <img> of ``formulas/<key>.svg``, written from the cache;
    a formula the report no longer shows loses its file."""
    from report import build, formulas

    keys: set[str] = set()
    env = build._environment(keys)
    html = env.from_string('{{ formula("bells") }} {{ formula("frozen") }}').render()
    assert html.count('<img src="formulas/') == 2 and keys == {"bells", "frozen"}
    stale = tmp_path / formulas.FORMULAS_DIR / "old_formula.svg"
    stale.parent.mkdir()
    stale.write_text("<svg/>")
    build._write_formulas(tmp_path, keys)
    written = sorted(p.name for p in (tmp_path / formulas.FORMULAS_DIR).iterdir())
    assert written == ["bells.svg", "frozen.svg"]
    assert (tmp_path / "formulas" / "bells.svg").read_text() == formulas.formula_svg("bells")


def test_the_worker_writes_the_pdf(tmp_path):
    """The build's PDF comes from its worker process (weasyprint imported there while the HTML was
    made), and it is the document this process writes from the same HTML: the same pages."""
    from report.build import build_report
    from report.pdf import write_pdf

    r = build_report(tmp_path / "no-results", tmp_path / "build")
    assert r.pdf_pid is not None and r.pdf_pid != os.getpid()
    assert r.pdf_path.is_file() and r.pdf_path.read_bytes().startswith(b"%PDF")
    again = tmp_path / "again"
    shutil.copytree(tmp_path / "build", again)
    _, pages = write_pdf(r.html_path.read_text(), again)
    assert pages == r.pages and pages["total"] >= 1


def test_a_dead_worker_leaves_the_pdf_to_the_build(tmp_path):
    """The worker died (here: it exits inside a job, as a crash in Drake's renderer would): the PDF is
    written by the build's own process instead of failing the build."""
    import concurrent.futures

    from report.build import _pdf, _Worker

    worker = _Worker()
    try:
        with pytest.raises(concurrent.futures.process.BrokenProcessPool):
            worker.submit(os._exit, 3).result()
        path, pages, how = _pdf(worker, "<html><body><p>a page</p></body></html>", tmp_path)
    finally:
        worker.close()
    assert how["pid"] == os.getpid() and path.is_file() and pages["total"] == 1
