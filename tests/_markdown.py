"""Markdown helpers for the documentation tests: GitHub's heading anchors and the links of a
page (outside code), as GitHub renders them."""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

FENCE = re.compile(r"^ {0,3}(```|~~~)")
HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
#: an inline link or image: [text](target) or [text](target "title"), target maybe in <>
INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*(<[^>]*>|[^\s)]+)(?:\s+\"[^\"]*\")?\s*\)")
#: a link reference definition: [label]: target
REFERENCE_DEFINITION = re.compile(r"^ {0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)")


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: the rendered text (link targets and code-span
    backticks dropped), lower case, punctuation dropped (letters, marks, digits, connector
    punctuation such as ``_``, spaces and hyphens kept), spaces to hyphens."""
    text = re.sub(r"!?\[((?:[^\[\]]|\[[^\]]*\])*)\]\([^)]*\)", r"\1", heading)
    kept = (
        ch
        for ch in text.strip().lower()
        if ch in " -" or unicodedata.category(ch)[0] in "LMN" or unicodedata.category(ch) == "Pc"
    )
    return "".join(kept).replace(" ", "-")


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) of every line outside fenced code blocks."""
    out, fence = [], None
    for lineno, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if fence is None and m:
            fence = m.group(1)
        elif fence is not None and m and m.group(1) == fence:
            fence = None
        elif fence is None:
            out.append((lineno, line))
    return out


def headings(text: str) -> list[tuple[int, int, str]]:
    """(line number, level, text) of every ATX heading outside code."""
    return [
        (lineno, len(m.group(1)), m.group(2))
        for lineno, line in prose_lines(text)
        if (m := HEADING.match(line))
    ]


def anchors(doc: Path) -> set[str]:
    """Every heading anchor of a page, with GitHub's ``-1``, ``-2`` … for repeated slugs."""
    seen: dict[str, int] = {}
    out = set()
    for _, _, text in headings(doc.read_text()):
        base = slug(text)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


@dataclass(frozen=True)
class Link:
    """A link target as written on a page, and where."""

    lineno: int
    target: str


def links(text: str) -> list[Link]:
    """Inline links, images and reference definitions outside code (fenced blocks and spans)."""
    out = []
    for lineno, line in prose_lines(text):
        if m := REFERENCE_DEFINITION.match(line):
            out.append(Link(lineno, m.group(1).strip("<>")))
            continue
        bare = CODE_SPAN.sub(lambda s: "code", line)
        out.extend(Link(lineno, m.group(1).strip("<>")) for m in INLINE_LINK.finditer(bare))
    return out


def tables(text: str) -> list[tuple[int, list[list[str]]]]:
    """(first line number, rows of cells) of every pipe table outside code, the header row
    first and the delimiter row left out."""
    out: list[tuple[int, list[list[str]]]] = []
    current: list[list[str]] = []
    start = prev = 0
    for lineno, line in prose_lines(text):
        if current and (not line.startswith("|") or lineno != prev + 1):
            out.append((start, current))
            current = []
        if line.startswith("|"):
            if not current:
                start = lineno
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                current.append(cells)
            prev = lineno
    if current:
        out.append((start, current))
    return out
