"""Environment variables the project's libraries read at import (iorac_mj.environment):
a value that would make an import fail is one line naming the variable, exit code 2,
nothing written (or a working fallback: matplotlib's backend, numba's cache folder); a
non-ASCII --out works in the C locale."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from iorac_mj import environment, runtime
from iorac_mj.errors import UserError

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k not in env}
    full.setdefault("MUJOCO_GL", "egl")
    full.update(env)
    full["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, env=full, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    "variable, value, message",
    [
        ("MUJOCO_GL", "garbage", "MUJOCO_GL='garbage': not a rendering backend MuJoCo knows"),
        ("NUMBA_NUM_THREADS", "0", "NUMBA_NUM_THREADS='0': must be a whole number of threads, at least 1"),
    ],
)
def test_a_variable_that_breaks_an_import_is_one_line_exit_2(variable, value, message, tmp_path):
    out = tmp_path / "out"
    for module in ("experiments.arm4d_link34", "iorac_mj.replay"):
        args = ["--duration", "0.2", "--out", str(out)] if module.startswith("experiments") else ["x.mcap"]
        res = _run(["-m", module, *args], tmp_path, **{variable: value})
        assert res.returncode == 2, res.stderr[-2000:]
        assert res.stderr.count("\n") == 1 and message in res.stderr, res.stderr[-2000:]
        assert not out.exists()
    # imported by other code: an exception saying the same (no exit)
    res = _run(["-c", "import iorac_mj"], tmp_path, **{variable: value})
    assert res.returncode == 1 and f"EnvironmentProblem: {message[:20]}" in res.stderr


def test_an_unknown_matplotlib_backend_falls_back_to_files(tmp_path):
    out = tmp_path / "é-out"  # and a non-ASCII folder name in the C locale
    res = _run(
        ["-m", "experiments.arm4d_link34", "--duration", "0.2", "--no-progress", "--out", str(out)],
        tmp_path,
        MPLBACKEND="garbage",
        LC_ALL="C",
        PYTHONUTF8="0",
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert (out / "figures" / "link34.png").stat().st_size > 1000
    assert sorted(runtime.read_manifest(out)["files"]) == [
        "figures/link34.png",
        "iorac.layout.json",
        "iorac.mcap",
        "iorac.npz",
        "metrics.json",
    ]


def test_a_gl_platform_that_the_backend_cannot_use_is_refused(monkeypatch):
    monkeypatch.setenv("PYOPENGL_PLATFORM", "garbage")
    with pytest.raises(UserError, match="PYOPENGL_PLATFORM='garbage': MuJoCo's egl backend"):
        environment.check_gl_platform("egl")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "EGL")
    environment.check_gl_platform("egl")  # the same name: fine
    monkeypatch.delenv("PYOPENGL_PLATFORM")
    environment.check_gl_platform("egl")


def test_the_numba_cache_falls_back_to_the_temporary_folder(tmp_path):
    """A read-only package (its kernels' __pycache__ a plain file) and a HOME under a plain
    file: NUMBA_CACHE_DIR goes to the temporary folder, the kernels compile and cache."""
    import shutil

    parent = tmp_path / "site"
    shutil.copytree(ROOT / "iorac_mj", parent / "iorac_mj", ignore=shutil.ignore_patterns("__pycache__"))
    (parent / "iorac_mj" / "kernels" / "__pycache__").write_text("not a folder")
    (tmp_path / "plain").write_text("a file, not a folder")
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    probe = (
        "import json, os, numpy as np, iorac_mj\n"
        "from iorac_mj.kernels import iorac_chain as K\n"
        "n = 2; eps, zeta, zeta_dot, xi = np.empty((4, n)); q = np.arange(n, dtype=float)\n"
        "K.tracking_errors(q, q, 0.5 * q, q, q, 4.0 * np.eye(n), eps, zeta, zeta_dot, xi)\n"
        "print(json.dumps({'cache': os.environ.get('NUMBA_CACHE_DIR'), 'xi': xi.tolist()}))\n"
    )
    env = {
        k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "PYTHONPATH")
    }
    env.update(HOME=str(tmp_path / "plain" / "home"), TMPDIR=str(temporary), PYTHONPATH=str(parent))
    res = subprocess.run(
        [sys.executable, "-c", probe], cwd=parent, env=env, capture_output=True, text=True, timeout=600
    )
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads(res.stdout.strip().splitlines()[-1])
    assert Path(doc["cache"]).parent == temporary and doc["xi"] == [0.0, 2.0]
    assert any(Path(doc["cache"]).rglob("*.nbi"))


def test_ctrl_c_while_a_command_imports_is_one_line(capsys):
    import signal
    import time

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        environment._quiet_interrupt("replay")
        with pytest.raises(SystemExit) as info:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)  # as if inside `import mujoco`
        assert info.value.code == 130
        assert capsys.readouterr().err == "replay: interrupted by the user\n"
    finally:
        signal.signal(signal.SIGINT, previous)
