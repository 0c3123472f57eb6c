"""The README and the pages of docs/ hold together: every relative link (and image) names an
existing file, every ``#anchor`` one of that page's headings (GitHub's slugs), the README
stays short enough to read (at most 400 lines) and reaches every page, the numbers of its
results tables are the study pages' numbers, and every table on a results page sits in a
section that gives the command that reruns it."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest
from _markdown import anchors, headings, links, slug, tables

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
README_MAX_LINES = 400
#: pages whose tables are measurements: each needs the command that reruns it
MEASUREMENT_PAGES = ("results-arm4d.md", "results-tawe.md", "results-wam.md", "benchmark.md", "speed.md")
COMMAND = re.compile(r"`(?:python|bash) [^`]+`")
#: a measured value as written in a table: a decimal fraction or a power of ten
NUMBER = re.compile(r"\d+\.\d+(?:e[+-]?\d+)?|\d+e[+-]?\d+")


def pages() -> list[Path]:
    return [README, *sorted(DOCS.glob("*.md"))]


def _shown(page: Path) -> str:
    try:
        return page.relative_to(ROOT).as_posix()
    except ValueError:
        return page.name


def broken_links(page: Path) -> list[str]:
    """The links of ``page`` that do not resolve, as ``file:line: target (why)``."""
    bad = []
    for link in links(page.read_text()):
        target = link.target
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("//"):
            continue  # http:, https:, mailto: — not checked offline
        path_part, _, anchor = target.partition("#")
        dest = (page.parent / unquote(path_part)).resolve() if path_part else page
        where = f"{_shown(page)}:{link.lineno}: {target}"
        if not dest.exists():
            bad.append(f"{where} (no such file)")
        elif anchor and dest.suffix == ".md" and unquote(anchor) not in anchors(dest):
            bad.append(f"{where} (no such heading in {dest.name})")
    return bad


def test_github_slugs():
    assert slug("A7 Simulation protocol") == "a7-simulation-protocol"
    assert slug("T16 The human–exoskeleton attachment") == "t16-the-humanexoskeleton-attachment"
    assert slug("Study law vs the robust update (`--adaptation robust`)") == (
        "study-law-vs-the-robust-update---adaptation-robust"
    )
    assert slug("Results: the default benchmark, seeds 0–7") == "results-the-default-benchmark-seeds-07"
    assert slug("See [the notes](docs/arm4d.md) here") == "see-the-notes-here"


def test_the_checker_finds_broken_links(tmp_path):
    """A missing file, a missing heading, a repeated heading's suffix and links inside code."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "other.md").write_text("# Other\n\n## Results\n\n## Results\n")
    page = tmp_path / "docs" / "page.md"
    page.write_text(
        "# Page\n\n"
        "[ok](other.md#results-1) [self](#page) ![img](other.md) [web](https://example.org/x)\n"
        "[gone](missing.md) [bad anchor](other.md#results-2) [bad self](#nowhere)\n"
        "`[in code](missing.md)`\n\n"
        "```\n[fenced](missing.md)\n```\n\n"
        "[ref]: other.md#other\n[ref2]: nothere.md\n"
    )
    bad = broken_links(page)
    assert [b.split(": ", 1)[1] for b in bad] == [
        "missing.md (no such file)",
        "other.md#results-2 (no such heading in other.md)",
        "#nowhere (no such heading in page.md)",
        "nothere.md (no such file)",
    ]


@pytest.mark.parametrize("page", pages(), ids=lambda p: p.name if p.parent == DOCS else "README")
def test_every_relative_link_resolves(page):
    bad = broken_links(page)
    assert bad == [], "\n".join(bad)


def test_the_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES})"


def _linked_pages(page: Path) -> set[Path]:
    out = set()
    for link in links(page.read_text()):
        path_part = link.target.partition("#")[0]
        if path_part and not re.match(r"^[a-z][a-z0-9+.-]*:", path_part, re.I):
            dest = (page.parent / unquote(path_part)).resolve()
            if dest.suffix == ".md" and dest.is_file():
                out.add(dest)
    return out


def test_every_docs_page_is_reachable_from_the_readme():
    """Through the README or the docs index it links: no page only a search finds."""
    index = DOCS / "README.md"
    assert index.resolve() in _linked_pages(README)
    reachable = _linked_pages(README) | _linked_pages(index)
    orphans = [p.name for p in sorted(DOCS.glob("*.md")) if p.resolve() not in reachable | {index.resolve()}]
    assert orphans == [], f"docs pages linked from neither README.md nor docs/README.md: {orphans}"


def _sections(text: str) -> list[tuple[str, int, int, str]]:
    """(heading, level, first line, body) of every section, a section ending at the next
    heading of any level."""
    lines = text.splitlines()
    marks = headings(text)
    out = []
    for i, (lineno, level, title) in enumerate(marks):
        end = marks[i + 1][0] - 1 if i + 1 < len(marks) else len(lines)
        out.append((title, level, lineno, "\n".join(lines[lineno:end])))
    return out


def test_the_readme_results_tables_are_the_study_pages_numbers():
    """Each study's short table under "Results" links its page, and every measured value
    in it is written on that page (moved there with its command, never retyped here)."""
    text = README.read_text()
    start = text.index("\n## Results\n")
    end = text.find("\n## ", start + 1)
    results = [s for s in _sections(text[start : end if end > 0 else None]) if s[1] == 3]
    assert len(results) >= 3, "a short results table per study (Arm4D, TAWE, WAM)"
    for title, _, _, body in results:
        linked = re.search(r"\]\((docs/results-[\w-]+\.md)", body)
        assert linked, f"README results section {title!r} links no docs/results-*.md page"
        target = ROOT / linked.group(1)
        page = target.read_text()
        found = tables(body)
        assert found, f"README results section {title!r} has no table"
        assert COMMAND.search(body), f"README results section {title!r} gives no command"
        missing = [
            (cell, number)
            for _, rows in found
            for row in rows[1:]
            for cell in row
            for number in NUMBER.findall(cell)
            if not re.search(rf"(?<![\d.]){re.escape(number)}(?!\d)", page)
        ]
        assert missing == [], f"README {title!r}: values not on {target.name}: {missing}"


@pytest.mark.parametrize("name", MEASUREMENT_PAGES)
def test_every_measured_table_comes_with_its_command(name):
    text = (DOCS / name).read_text()
    bare = []
    for title, _, start, body in _sections(text):
        for lineno, _ in tables(body):
            if not COMMAND.search(body):
                bare.append(f"{name}:{start + lineno} (section {title!r})")
    assert bare == [], "tables without the command that reruns them:\n" + "\n".join(bare)
