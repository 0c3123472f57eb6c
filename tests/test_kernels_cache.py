"""numba's on-disk cache of the compiled kernels (iorac_mj.kernels): it works when the
package folder cannot be written (numba falls back to the user's cache folder), and the
numbers do not depend on it: the same seed gives the same npz bytes in separate processes,
from a freshly compiled (cold) cache and from a loaded (warm) one.

Each check runs in subprocesses with its own cache folder, so neither the developer's
cache nor another test's compilation can make it pass.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from iorac_mj.kernels import SOURCES_DIGEST, sources_digest

ROOT = Path(__file__).resolve().parents[1]

# one kernel call and its dispatcher's cache statistics, as JSON on stdout
PROBE = """
import json
import numpy as np
import iorac_mj
from iorac_mj.kernels import iorac_chain as K

n = 4
eps, zeta, zeta_dot, xi = np.empty((4, n))
q = np.arange(n, dtype=float)
K.tracking_errors(q, q, 0.5 * q, q, q, 4.0 * np.eye(n), eps, zeta, zeta_dot, xi)
stats = K.tracking_errors.stats
print(json.dumps({"package": iorac_mj.__file__, "xi": xi.tolist(),
                  "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}))
"""


def run_probe(package_parent: Path, env: dict) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=package_parent,
        env={**env, "PYTHONPATH": str(package_parent)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def files_under(folder: Path, suffix: str) -> list[Path]:
    return [p for p in folder.rglob(f"*{suffix}") if p.is_file()]


def test_cache_falls_back_to_the_user_folder_when_the_package_is_read_only(tmp_path):
    """A copy of the package made read-only (and, since root ignores permission bits, with
    its kernels' ``__pycache__`` a plain file, so no folder can be made there): a first
    process compiles and caches in $XDG_CACHE_HOME/numba, a second loads from it; nothing is
    written into the package."""
    parent = tmp_path / "site"
    shutil.copytree(ROOT / "iorac_mj", parent / "iorac_mj", ignore=shutil.ignore_patterns("__pycache__"))
    (parent / "iorac_mj" / "kernels" / "__pycache__").write_text("not a folder")
    for path in [parent, *parent.rglob("*")]:
        mode = path.stat().st_mode
        path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    cache_home = tmp_path / "cache"
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update(XDG_CACHE_HOME=str(cache_home), HOME=str(tmp_path / "home"))
    try:
        first = run_probe(parent, env)
        second = run_probe(parent, env)
    finally:
        for path in [parent, *parent.rglob("*")]:
            path.chmod(path.stat().st_mode | stat.S_IWUSR)
    assert Path(first["package"]).is_relative_to(parent)
    assert first["misses"] == 1 and first["hits"] == 0
    assert second["hits"] == 1 and second["misses"] == 0, second
    assert files_under(cache_home / "numba", ".nbi") and files_under(cache_home / "numba", ".nbc")
    assert not files_under(parent, ".nbi") and not files_under(parent, ".nbc")
    assert first["xi"] == second["xi"] == [0.0, 2.0, 4.0, 6.0]  # ξ = q̇ − ṙ + K1 (q − r) = 2 q


def run_experiment(name: str, out: Path, cache: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, "-m", f"experiments.{name}", "--no-progress", "--no-mcap", "--out", str(out), *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )


#: every cold case compiles all the kernels its experiment uses (~1 min each here): one
#: runs by default, the others with IORAC_MJ_SLOW=1
SLOW = pytest.mark.skipif(
    os.environ.get("IORAC_MJ_SLOW") != "1", reason="another cold compile (~1 min); set IORAC_MJ_SLOW=1"
)


@pytest.mark.parametrize(
    "name, args",
    [
        ("arm4d_link34", ("--duration", "0.4")),
        pytest.param("arm4d_disturbance", ("--duration", "0.2", "--controllers", "smc"), marks=SLOW),
        pytest.param(
            "wam_joint_control",
            ("--duration", "3", "--controllers", "computed_torque", "--settings", "noisy", "--no-figures"),
            marks=SLOW,
        ),
    ],
)
def test_same_bytes_from_a_cold_and_a_warm_cache(tmp_path, name, args):
    """Two processes on one new cache folder: the first compiles every kernel it uses
    (cold), the second loads them (warm); the npz files are byte-identical."""
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        res = run_experiment(name, out, cache, *args)
        assert res.returncode == 0, res.stderr
        outs.append(out)
        if k == 0:
            # every kernel in the one folder of the current sources' digest (the cache rule)
            assert files_under(cache, ".nbc"), "the first run compiled into the cache"
            assert {p.relative_to(cache).parts[0] for p in files_under(cache, ".nbc")} == {
                f"iorac_mj-kernels-{SOURCES_DIGEST}"
            }
    names = sorted(p.name for p in outs[0].glob("*.npz"))
    assert names and names == sorted(p.name for p in outs[1].glob("*.npz"))
    for file in names:
        assert (outs[0] / file).read_bytes() == (outs[1] / file).read_bytes(), file


def test_a_change_to_any_kernel_file_moves_every_kernel_to_a_new_cache_folder(tmp_path):
    """The cache rule (iorac_mj.kernels): the folder is named after every kernel source, so
    changing a callee's file (the quaternion kernels the WKI filter calls) recompiles its
    callers too; an unchanged copy keeps the folder."""
    copy = tmp_path / "kernels"
    shutil.copytree(ROOT / "iorac_mj" / "kernels", copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert sources_digest(copy) == SOURCES_DIGEST
    rotations = copy / "rotations.py"
    rotations.write_text(rotations.read_text().replace("out[0] = pw * qw", "out[0] = qw * pw"))
    assert sources_digest(copy) != SOURCES_DIGEST
    (copy / "rotations.py").write_text((ROOT / "iorac_mj" / "kernels" / "rotations.py").read_text())
    (copy / "extra.py").write_text("")
    assert sources_digest(copy) != SOURCES_DIGEST  # a new kernel file counts too
