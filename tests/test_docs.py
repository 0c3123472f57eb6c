"""References into docs/ resolve: every ``docs/<file>.md#<anchor>`` written anywhere in the
repository names an existing file and one of its headings (GitHub's heading slugs)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from _markdown import anchors, slug

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = re.compile(r"docs/([\w.-]+\.md)(?:#([\w\-]+))?")


def _text_files() -> list[Path]:
    try:
        listed = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files", "--cached", "--others", "--exclude-standard"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    suffixes = {".py", ".md", ".xml", ".toml", ".txt", ".cfg", ""}
    return [ROOT / f for f in listed if Path(f).suffix in suffixes and (ROOT / f).is_file()]


def test_slug_rule():
    assert slug("A7 Simulation protocol") == "a7-simulation-protocol"
    assert slug("T14.4 c_w argument of the controller's constraint row") == (
        "t144-c_w-argument-of-the-controllers-constraint-row"
    )


def test_every_docs_reference_resolves():
    bad = []
    cache: dict[str, set[str]] = {}
    for path in _text_files():
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            for m in REFERENCE.finditer(line):
                doc, anchor = m.group(1), m.group(2)
                target = ROOT / "docs" / doc
                where = f"{path.relative_to(ROOT)}:{lineno}: {m.group(0)}"
                if not target.is_file():
                    bad.append(f"{where} (no such file)")
                elif anchor is not None:
                    if doc not in cache:
                        cache[doc] = anchors(target)
                    if anchor not in cache[doc]:
                        bad.append(f"{where} (no such heading)")
    assert bad == [], "\n".join(bad)


def test_the_robot_notes_have_their_stable_section_prefixes():
    for doc, letter in (("arm4d.md", "A"), ("tawe.md", "T"), ("wam.md", "W")):
        found = anchors(ROOT / "docs" / doc)
        assert any(a.startswith(f"{letter.lower()}1-") for a in found), doc
        prefixes = [a.split("-")[0] for a in found if a[:1] == letter.lower() and a[1:2].isdigit()]
        assert len(prefixes) == len(set(prefixes)), f"{doc}: duplicate section prefix"
