"""The Python snippets of the README and of the docs/ pages run verbatim: each ```python
block, as a script in a fresh interpreter started outside the checkout (the checkout's
iorac_mj first on the path)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def snippets(page: Path) -> dict[str, str]:
    """A page's python blocks, by the heading they sit under (README headings as they are,
    a docs page's prefixed with its file name)."""
    text = page.read_text()
    prefix = "" if page == ROOT / "README.md" else f"{page.relative_to(ROOT).as_posix()}: "
    out: dict[str, str] = {}
    for match in BLOCK.finditer(text):
        heading = prefix + re.findall(r"^#+ (.*)$", text[: match.start()], re.M)[-1]
        key = heading if heading not in out else f"{heading} ({len(out)})"
        out[key] = match.group(1)
    return out


SNIPPETS = {
    k: v
    for page in (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
    for k, v in snippets(page).items()
}


def test_the_controller_snippet_is_found():
    assert "Your own controller" in SNIPPETS and "simulate(" in SNIPPETS["Your own controller"]


@pytest.mark.parametrize("heading", sorted(SNIPPETS))
def test_readme_snippet_runs(heading, tmp_path):
    script = tmp_path / "snippet.py"
    script.write_text(SNIPPETS[heading])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    env.setdefault("MUJOCO_GL", "egl")
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, f"snippet under {heading!r} failed:\n{proc.stderr[-3000:]}"
