"""The environment variables the project's libraries read at import, checked before they
are imported (``iorac_mj/__init__.py`` calls :func:`prepare_environment` first thing).

A value those libraries would fail on, deep inside an import and with a traceback, is
reported here in one line naming the variable (:class:`EnvironmentProblem`); where a
working fallback exists it is applied instead:

* ``MUJOCO_GL``: MuJoCo's rendering backend; an unknown value makes ``import mujoco``
  fail (every command, with or without ``--video``): refused.
* ``NUMBA_NUM_THREADS``: numba's thread count; anything but a whole number ≥ 1 makes
  ``import numba`` fail: refused.
* ``MPLBACKEND``: matplotlib's backend; an unknown value makes ``import matplotlib`` fail
  after the whole simulation. The project only writes figure files, so the value is
  replaced by ``agg`` (a file backend) for this process.
* the numba cache: kernels are cached in the user's cache folder (:mod:`iorac_mj.kernels`);
  when it cannot be written (an unwritable ``HOME``) and ``NUMBA_CACHE_DIR`` is not set,
  it is set to a folder in the system's temporary folder.

A command's Ctrl-C while it is still importing its libraries is one line (exit code 130),
not a traceback from inside an import.

``PYOPENGL_PLATFORM`` matters only for rendering: :func:`check_gl_platform` is called
before a GL context is made (``--video``, replay).

When the process is one of the project's commands (``python -m experiments.…``,
``python -m iorac_mj.…``), a refused value ends it at import with the line on stderr and
exit code 2; imported from other code it raises :class:`EnvironmentProblem`.
"""

from __future__ import annotations

import os
import platform
import sys
import tempfile
from pathlib import Path

__all__ = ["EnvironmentProblem", "check_gl_platform", "environment_problems", "prepare_environment"]

#: MuJoCo's accepted ``MUJOCO_GL`` values on this system (mujoco/rendering/classic/gl_context.py)
_MUJOCO_GL_VALUES = {
    "Linux": ("glx", "egl", "osmesa"),
    "Windows": ("wgl",),
    "Darwin": ("cgl",),
}
_MUJOCO_GL_COMMON = (
    "disable",
    "disabled",
    "off",
    "false",
    "0",
    "enable",
    "enabled",
    "on",
    "true",
    "1",
    "glfw",
)
#: matplotlib's built-in backends (matplotlib.backends.registry), lower case
_MPL_BACKENDS = (
    "gtk3agg gtk3cairo gtk4agg gtk4cairo macosx nbagg notebook qtagg qtcairo qt5agg qt5cairo tkagg "
    "tkcairo webagg wx wxagg wxcairo agg cairo pdf pgf ps svg template inline ipympl widget"
).split()


class EnvironmentProblem(RuntimeError):
    """An environment variable holds a value a library of the project cannot start with."""


def _mujoco_gl_problem(environ: dict[str, str]) -> str | None:
    value = environ.get("MUJOCO_GL")
    if value is None or "mujoco" in sys.modules:
        return None
    key = value.lower().strip()
    valid = _MUJOCO_GL_COMMON + _MUJOCO_GL_VALUES.get(platform.system(), ())
    if key in valid or key == "":
        return None
    return (
        f"MUJOCO_GL={value!r}: not a rendering backend MuJoCo knows (here: "
        f"{', '.join(_MUJOCO_GL_VALUES.get(platform.system(), ()) + ('glfw',))}); unset it or choose one"
    )


def _numba_threads_problem(environ: dict[str, str]) -> str | None:
    value = environ.get("NUMBA_NUM_THREADS")
    if value is None or "numba" in sys.modules:
        return None
    try:
        ok = int(value.strip()) >= 1
    except ValueError:
        ok = False
    if ok:
        return None
    return f"NUMBA_NUM_THREADS={value!r}: must be a whole number of threads, at least 1; unset it or give one"


def environment_problems(environ: dict[str, str] | None = None) -> list[str]:
    """One line per variable that would make a library of the project fail at import."""
    env = dict(os.environ if environ is None else environ)
    return [p for p in (_mujoco_gl_problem(env), _numba_threads_problem(env)) if p]


def _fallback_matplotlib_backend() -> None:
    value = os.environ.get("MPLBACKEND")
    if not value or "matplotlib" in sys.modules:
        return
    if value.lower().strip() in _MPL_BACKENDS or value.startswith("module://"):
        return
    os.environ["MPLBACKEND"] = "agg"  # figures are files: a file backend draws them


def _writable_folder(folder: Path) -> bool:
    """``folder`` (or the nearest existing folder above it) can take new files."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)


def _fallback_numba_cache() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if _writable_folder(Path(home) / "numba"):
        return  # the user's cache folder (iorac_mj.kernels caches there)
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), f"iorac-mj-numba-cache-{os.getuid()}")


def check_gl_platform(backend: str | None = None) -> None:
    """Refuse (:class:`~iorac_mj.errors.UserError`, one line) a ``PYOPENGL_PLATFORM`` that
    MuJoCo's ``egl`` or ``osmesa`` backend (``backend``, default ``MUJOCO_GL``) cannot
    start with: it must then be unset or the same name."""
    from iorac_mj.errors import UserError

    backend = (backend or os.environ.get("MUJOCO_GL") or "").lower().strip()
    value = os.environ.get("PYOPENGL_PLATFORM")
    if backend in ("egl", "osmesa") and value and value.lower().strip() != backend:
        raise UserError(
            f"PYOPENGL_PLATFORM={value!r}: MuJoCo's {backend} backend (MUJOCO_GL) needs it unset or "
            f"{backend!r}; unset it"
        )


def _project_command() -> str | None:
    """The name of the project's command this process runs (``arm4d_link34``,
    ``replay``), ``None`` when the package is imported by other code. Looked up in the
    interpreter's own arguments: under ``python -m`` the package is imported before the
    command's module is ``__main__``."""
    argv = list(getattr(sys, "orig_argv", None) or [])
    if "-m" in argv and argv.index("-m") + 1 < len(argv):
        module = argv[argv.index("-m") + 1]
        if module.split(".")[0] in ("experiments", "iorac_mj"):
            return module.rsplit(".", 1)[-1]
        return None
    script = Path(sys.argv[0]) if sys.argv and sys.argv[0] not in ("", "-c") else None
    if script is not None and script.suffix == ".py" and script.resolve().parent.name == "experiments":
        return script.stem
    return None


def _quiet_interrupt(prog: str) -> None:
    """While a command imports its libraries (before its entry wrapper takes the signals
    over), Ctrl-C ends it with one line and exit code 130 instead of a traceback from
    deep inside an import."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return  # ignored (a background job) or someone else's handler

    def stop(signum: int, frame: object) -> None:
        try:
            print(f"{prog}: interrupted by the user", file=sys.stderr, flush=True)
        except (OSError, ValueError):
            pass
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGINT, stop)


def prepare_environment() -> None:
    """Apply the fallbacks and refuse what has none (see the module's docstring)."""
    _fallback_matplotlib_backend()
    _fallback_numba_cache()
    prog = _project_command()
    if prog is not None:
        _quiet_interrupt(prog)
    problems = environment_problems()
    if not problems:
        return
    if prog is not None:
        for line in problems:
            print(f"{prog}: error: {line}", file=sys.stderr)
        raise SystemExit(2)
    raise EnvironmentProblem("; ".join(problems))
