"""The report's SVGs (matplotlib's figures and mathtext's formulas) rewritten into an equivalent SVG that
weasyprint draws faster: the same shapes, colours and text, fewer nodes and no CSS to parse per node.

weasyprint draws an SVG node by node in Python: per node it parses the ``style`` attribute with a CSS
tokenizer, resolves ``<use>`` by copying the referenced tree and parsing its transforms, and saves and
restores the graphics state. matplotlib writes every line inside one to three ``<g id=...>`` wrappers,
every style as a ``style`` attribute, every tick mark as a ``<use>`` of one marker path, and a formula as
one ``<use>`` per glyph. ``slim`` rewrites exactly that:

- ``style`` attributes and the document's ``*{...}`` rule become presentation attributes, set on every
  element in the order weasyprint's cascade applies them (the rule first, the element's own ``style``
  over it), so every node ends with the attributes it had;
- a ``<use>`` of a ``<path>`` becomes a copy of that path carrying the same transforms, in the order
  and with the precision weasyprint applies them (``_inline_path_uses``; the path data is not touched:
  a glyph stays in font units);
- a ``<g>`` that carries nothing but an ``id`` nobody references (and what the ``*`` rule gave every
  element) is replaced by its children.

Anything outside the subset matplotlib writes (another CSS rule, ``!important``, a property that has no
presentation attribute) returns the document unchanged, and a ``<use>`` this does not rewrite exactly (a
clip, mask, filter or opacity on it, ``x``/``y`` with units, a rotation) stays a ``<use>``: slower, never
different."""

from __future__ import annotations

import functools
import re
import xml.etree.ElementTree as ET

SVG_NS = "http://www.w3.org/2000/svg"
XLINK_NS = "http://www.w3.org/1999/xlink"
_G, _PATH, _USE, _STYLE, _DEFS = (f"{{{SVG_NS}}}{t}" for t in ("g", "path", "use", "style", "defs"))
_HREF = f"{{{XLINK_NS}}}href"

PRESENTATION = frozenset(
    (
        "clip-path", "clip-rule", "color", "fill", "fill-opacity", "fill-rule", "font-family", "font-size",
        "font-stretch", "font-style", "font-variant", "font-weight", "opacity", "stroke", "stroke-dasharray",
        "stroke-dashoffset", "stroke-linecap", "stroke-linejoin", "stroke-miterlimit", "stroke-opacity",
        "stroke-width", "text-anchor", "visibility", "display",
    )
)  # fmt: skip
"""CSS properties that SVG also accepts as attributes (the ones matplotlib's styles use, and a few
more): a style holding any other keeps the document as it is."""
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
VERSION = 5
"""Bump when ``slim``'s output changes (the formulas' cache is keyed by it)."""


class Unsupported(ValueError):
    """The document holds something ``slim`` does not rewrite: it is kept as it is."""


def slim(svg: str) -> str:
    """``svg`` (a whole ``<svg>`` document) rewritten as the module says; ``svg`` itself when it holds
    anything outside the handled subset."""
    try:
        root = ET.fromstring(svg)
        _styles_to_attributes(root)
        _inline_path_uses(root)
        _unwrap_plain_groups(root)
        _drop_unused_defs(root)
        for path in root.iter(_PATH):  # one space between numbers (matplotlib ends each command with a
            if "d" in path.attrib:  # newline, which an attribute written back holds as "&#10;")
                path.set("d", " ".join(path.get("d").split()))
        return _serialise(root)
    except (Unsupported, ET.ParseError):
        return svg


def _serialise(root: ET.Element) -> str:
    """The tree as SVG text, SVG's namespace the default and XLink's ``xlink:`` (written here, not by
    ``ET.tostring``: its prefixes come from a registry any library in the process may change)."""
    from xml.sax.saxutils import escape, quoteattr

    prefixes = {SVG_NS: "", XLINK_NS: "xlink:", "http://www.w3.org/XML/1998/namespace": "xml:"}

    def name(qualified: str) -> str:
        if not qualified.startswith("{"):
            return qualified
        uri, local = qualified[1:].split("}", 1)
        if uri not in prefixes:
            raise Unsupported(f"namespace {uri}")
        return prefixes[uri] + local

    out: list[str] = []

    def write(el: ET.Element, top: bool) -> None:
        attrs = [f' xmlns="{SVG_NS}" xmlns:xlink="{XLINK_NS}"'] if top else []
        attrs += [f" {name(k)}={quoteattr(v)}" for k, v in el.attrib.items()]
        out.append(f"<{name(el.tag)}{''.join(attrs)}")
        if len(el) or el.text:
            out.append(">" + escape(el.text or ""))
            for child in el:
                write(child, False)
            out.append(f"</{name(el.tag)}>")
        else:
            out.append("/>")
        out.append(escape(el.tail or ""))

    write(root, True)
    return "".join(out)


@functools.lru_cache(maxsize=4096)
def _declarations(css: str) -> tuple[tuple[str, str], ...]:
    """``(name, value)`` of each declaration of a ``style`` attribute (matplotlib repeats a few styles
    thousands of times: each parsed once)."""
    return _parse_declarations(css)


def _parse_declarations(css) -> tuple[tuple[str, str], ...]:
    """``(name, value)`` of each declaration in ``css`` (text or a rule's tokens), each value serialised
    as weasyprint's SVG cascade does."""
    import tinycss2

    out = []
    for d in tinycss2.parse_blocks_contents(css):
        if d.type in ("whitespace", "comment"):
            continue
        if d.type != "declaration" or d.important or d.lower_name not in PRESENTATION:
            raise Unsupported(f"declaration {tinycss2.serialize([d])!r}")
        out.append((d.lower_name, tinycss2.serialize(d.value).strip()))
    return tuple(out)


def _styles_to_attributes(root: ET.Element) -> None:
    import tinycss2

    rule: tuple[tuple[str, str], ...] = ()
    sheets = list(root.iter(_STYLE))
    for sheet in sheets:
        if sheet.get("type", "text/css") != "text/css" or len(sheet):
            raise Unsupported("style element")
        for r in tinycss2.parse_stylesheet(sheet.text or "", skip_comments=True, skip_whitespace=True):
            if r.type != "qualified-rule" or tinycss2.serialize(r.prelude).strip() != "*":
                raise Unsupported("CSS rule other than '*'")
            rule += _parse_declarations(r.content)
    parents = _parents(root)
    for sheet in sheets:
        parents[sheet].remove(sheet)
    for el in root.iter():
        own = el.attrib.pop("style", None)
        for name, value in rule + (_declarations(own) if own else ()):
            el.set(name, value)


def _parents(root: ET.Element) -> dict[ET.Element, ET.Element]:
    return {child: parent for parent in root.iter() for child in parent}


def _inline_path_uses(root: ET.Element) -> None:
    """Each ``<use>`` of a ``<path>`` -> a copy of that path. weasyprint draws a use as the use's
    ``transform``, then a translation by its ``x``/``y``, then the path with its own ``transform``, each
    a PDF ``cm`` operator whose numbers it writes with 6 decimals; and its cascade gives the copy the
    use's attributes where the path has none of its own. When the product of those transforms has
    exact 6-decimal entries (a tick mark's translation; a glyph at its font size) the copy carries the
    whole list and the use's attributes under its own: one node, the same matrix. Otherwise (a glyph
    scaled for a subscript: 0.7 / 64 has 7 decimals) a ``<g>`` carries the use's transform, translation
    and attributes, and the copy its own transform: the same two matrices, the same cascade."""
    ids = {el.get("id"): el for el in root.iter() if el.get("id")}
    parents = _parents(root)
    for use in list(root.iter(_USE)):
        href = use.get(_HREF, use.get("href", ""))
        target = ids.get(href[1:]) if href.startswith("#") else None
        if target is None or target.tag != _PATH or len(target) or "id" in use.attrib:
            continue
        if any(k in el.attrib for el in (use, target) for k in _OWN_SPACE):
            continue  # a clip, mask, filter or group opacity is drawn in the use's own space: keep it
        try:
            x, y = float(use.get("x", "0")), float(use.get("y", "0"))
            outer, inner = _matrix(use.get("transform")), _matrix(target.get("transform"))
        except ValueError:
            continue  # units, percentages, a rotation or a skew: weasyprint resolves them, keep the use
        steps = [use.get("transform", "").strip()]
        if x or y:
            steps.append(f"translate({use.get('x', '0').strip()} {use.get('y', '0').strip()})")
            outer = _compose(outer, (1.0, 0.0, 0.0, 1.0, x, y))
        own = target.get("transform", "").strip()
        use_attrs = {k: v for k, v in use.attrib.items() if k not in (_HREF, "href", "x", "y", "transform")}
        copy = {k: v for k, v in target.attrib.items() if k not in ("id", "transform")}
        if _exact(_compose(outer, inner)):
            transform = " ".join(t for t in (*steps, own) if t)
            node = ET.Element(_PATH, {**use_attrs, **copy, **({"transform": transform} if transform else {})})
        elif _exact(outer):
            transform = " ".join(t for t in steps if t)
            node = ET.Element(_G, {**use_attrs, **({"transform": transform} if transform else {})})
            ET.SubElement(node, _PATH, {**copy, **({"transform": own} if own else {})})
        else:
            continue
        node.tail = use.tail
        parent = parents[use]
        parent.insert(list(parent).index(use), node)
        parent.remove(use)


_NUMBER_RE = re.compile(_NUMBER)
_TRANSFORM = re.compile(r"\s*(\w+)\s*\(([^)]*)\)\s*,?")


def _matrix(transform: str | None) -> tuple[float, ...]:
    """The affine map (a, b, c, d, e, f) of an SVG ``transform`` of translations, scales and matrices;
    ``ValueError`` for anything else."""
    m = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    text, pos = transform or "", 0
    for match in _TRANSFORM.finditer(text):
        if match.start() != pos:
            raise ValueError(text)
        pos = match.end()
        name, args = match.group(1), [float(v) for v in _NUMBER_RE.findall(match.group(2))]
        if name == "translate" and len(args) in (1, 2):
            step = (1.0, 0.0, 0.0, 1.0, args[0], args[1] if len(args) == 2 else 0.0)
        elif name == "scale" and len(args) in (1, 2):
            step = (args[0], 0.0, 0.0, args[-1], 0.0, 0.0)
        elif name == "matrix" and len(args) == 6:
            step = tuple(args)
        else:
            raise ValueError(text)
        m = _compose(m, step)
    if text[pos:].strip():
        raise ValueError(text)
    return m


def _compose(m: tuple[float, ...], n: tuple[float, ...]) -> tuple[float, ...]:
    """``m`` then ``n`` in SVG's order (``transform="m n"``: ``n`` applies to the coordinates first)."""
    a, b, c, d, e, f = m
    p, q, r, s, t, u = n
    return (a * p + c * q, b * p + d * q, a * r + c * s, b * r + d * s, a * t + c * u + e, b * t + d * u + f)


def _exact(m: tuple[float, ...]) -> bool:
    """Every entry written with 6 decimals as it is (weasyprint's PDF operators carry 6)."""
    return all(abs(v - round(v, 6)) <= 1e-9 * max(1.0, abs(v)) for v in m)


_OWN_SPACE = ("clip-path", "mask", "filter", "opacity")


def _referenced_ids(root: ET.Element) -> set[str]:
    refs = set()
    for el in root.iter():
        for name, value in el.attrib.items():
            refs.update(re.findall(r"url\(\s*#([^)\s]+)\s*\)", value))
            if name in (_HREF, "href") and value.startswith("#"):
                refs.add(value[1:])
    return refs


def _unwrap_plain_groups(root: ET.Element) -> None:
    """Replace each ``<g>`` carrying only an unreferenced ``id`` and the ``*`` rule's attributes (which
    every child carries itself, so none inherits them from the group) by its children."""
    refs = _referenced_ids(root)
    everywhere = {k: v for k, v in root.attrib.items() if k in ("stroke-linejoin", "stroke-linecap")}

    def plain(g: ET.Element) -> bool:
        extra = {k: v for k, v in g.attrib.items() if k != "id"}
        return (
            g.tag == _G
            and g.get("id") not in refs
            and extra == {k: everywhere[k] for k in extra if k in everywhere}
            and not (g.text or "").strip()
            and all(k in c.attrib for c in g for k in extra)
        )

    def visit(el: ET.Element) -> None:
        children = []
        for child in el:
            visit(child)
            children.extend(list(child) if plain(child) else [child])
        el[:] = children

    visit(root)


def _drop_unused_defs(root: ET.Element) -> None:
    """Paths in ``<defs>`` that nothing references any more (the inlined glyphs and tick marks)."""
    refs = _referenced_ids(root)
    for defs in list(root.iter(_DEFS)):
        for child in list(defs):
            if child.tag == _PATH and child.get("id") not in refs:
                defs.remove(child)
