"""Command-line plumbing shared by every experiment (the pipeline that uses it is
:func:`iorac_mj.studies.base.run_study`).

* :func:`common_parser`: the options every experiment has (--duration, --seed,
  --reference, --out, --overwrite, --progress/--no-progress, --video, --no-mcap).
* :func:`run_main`: runs an experiment's ``main``; user errors become one line on stderr
  with exit code 2 (no traceback), a diverged run exit code 3; SIGINT, SIGTERM and SIGHUP
  stop the run the way Ctrl-C does (logs finalised, each ending with an error record
  saying why), exit code 128 + signal.
* :class:`OutputDir`: the output folder. Used as a context manager it is claimed for the
  run: created (a default folder gets a unique name), locked against a second run
  (``.iorac.lock``, an ``flock``), given a manifest of the files the run writes
  (``.iorac-manifest.json``), refused when it already holds files unless ``--overwrite``
  (which removes exactly the files a manifest lists, docs/safety.md), and removed again
  when a failing run leaves nothing in it. Files are written atomically (a unique
  temporary name in the same folder, then ``os.replace``), so every file in it is
  complete.
* :func:`mujoco_log`: MuJoCo's own log (``MUJOCO_LOG.TXT``) into the run's folder, never
  into the current one.
* :func:`format_table`, :func:`print_outputs`: the printed summary.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import json
import os
import re
import secrets
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj.errors import Interrupted, SimulationError, UserError, describe_signal

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

#: the largest accepted ``--seed`` (numpy's SeedSequence takes any non-negative integer;
#: 2**63 - 1 keeps it an int64 wherever a seed is stored)
MAX_SEED = 2**63 - 1
#: the most runs one sweep or benchmark plans (each run has a status record, a summary
#: row and a folder: more is a typo rather than a plan, and would fill memory and disk
#: before the first run ends)
MAX_RUNS = 100_000
#: exit code of bad input (an option, a file, a folder): one line on stderr says what
EXIT_BAD_INPUT = 2
#: exit code of a run that diverged or failed numerically (one line says where)
EXIT_DIVERGED = 3
#: name of the lock file a run holds in its output folder (removed when the run ends)
LOCK_NAME = ".iorac.lock"
#: name of MuJoCo's log in a run's output folder
MUJOCO_LOG_NAME = "MUJOCO_LOG.TXT"
#: hidden folder (inside the output folder) holding what ``--overwrite`` replaces until the
#: run is past its input checks (a typo then loses nothing)
_STASH_PREFIX = ".iorac-overwritten."
#: name of the manifest of an output folder: what it is and the files the run wrote
#: (``--overwrite`` removes only those; see :class:`OutputDir`)
MANIFEST_NAME = ".iorac-manifest.json"


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line on stderr (exit code 2).

    Attributes:
        long_options: every ``--name`` option added so far, by its name without ``--``,
            also those added to an argument group (tools such as the sweep check option
            names against it).
    """

    @property
    def long_options(self) -> dict[str, argparse.Action]:
        # argparse's own table: an option added through a group is in it too
        return {
            option[2:]: action
            for option, action in self._option_string_actions.items()
            if option.startswith("--")
        }

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


# ---------------------------------------------------------------------------------------
# Option types
# ---------------------------------------------------------------------------------------
def positive_float(text: str) -> float:
    """A finite number > 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def seed_value(text: str) -> int:
    """A seed: an integer 0 ≤ seed ≤ :data:`MAX_SEED` (argparse type)."""
    try:
        value = int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be between 0 and 2**63 - 1, got {text.strip()}")
    return value


def output_folder(text: str) -> Path:
    """An output folder name, not empty (an empty ``--out`` would write into the current
    folder) (argparse type)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "give a folder name (an empty name would write into the current folder)"
        )
    if "\0" in text:
        raise argparse.ArgumentTypeError("the folder name contains a NUL character")
    return Path(text).expanduser()


def common_parser(
    prog: str, description: str, default_duration: float, default_seed: int = 0
) -> OneLineParser:
    """Parser with the options shared by every experiment."""
    p = OneLineParser(prog=prog, description=description)
    p.add_argument(
        "--duration",
        type=positive_float,
        default=default_duration,
        help=f"simulated duration per run [s] (default {default_duration:g})",
    )
    p.add_argument(
        "--seed",
        type=seed_value,
        default=default_seed,
        help="seed (0 to 2**63 - 1) of the numpy Generator drawing references and disturbances "
        f"(default {default_seed})",
    )
    p.add_argument(
        "--reference",
        type=Path,
        default=None,
        metavar="CSV",
        help="reference CSV (t, r_*, rd_*, rdd_*[, w_*]) replacing the generated one "
        "(w_* columns replace the disturbance)",
    )
    p.add_argument(
        "--out",
        type=output_folder,
        default=None,
        metavar="DIR",
        help=f"output folder (default runs/{prog}/<timestamp>); refused while another run uses it "
        "or when it already holds files (see --overwrite)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the outputs an earlier run recorded in --out (its .iorac-manifest.json); a folder "
        "holding anything else is refused, nothing else is ever removed (docs/safety.md)",
    )
    bar = p.add_mutually_exclusive_group()
    bar.add_argument(
        "--progress", action="store_true", help="progress bar even when stderr is not a terminal"
    )
    bar.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--video", action="store_true", help="also render <out>/<run>.mp4 (offscreen, EGL)")
    p.add_argument("--no-mcap", action="store_true", help="do not write <out>/<run>.mcap")
    return p


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars: ``--progress`` forces them, ``--no-progress`` turns them off, and by
    default they are drawn only when stderr is a terminal (a bar written into a log file
    is a stream of carriage returns)."""
    if args.progress:
        return True
    if args.no_progress:
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # closed or replaced stderr
        return False


def default_out_dir(name: str) -> Path:
    """``runs/<name>/<timestamp>``; :class:`OutputDir` with ``unique=True`` adds ``-2``,
    ``-3``, ... when a run started in the same second already took the name."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / name / stamp


# ---------------------------------------------------------------------------------------
# The output folder
# ---------------------------------------------------------------------------------------
#: the temporary names of this package's writers: ``.<file>.tmp<8 random>[<suffix>]``
#: (tempfile.mkstemp) and ``.<file>[.<token>].partial`` (MCAP logs, videos)
_TEMPORARY = re.compile(r"^\..+\.tmp[a-z0-9_]{8}(\.[A-Za-z0-9]+)?$|^\..+\.partial$")
#: what the manifest's ``format`` says (a file of another program with the same name is
#: not taken for one)
_MANIFEST_FORMAT = "iorac-mj outputs"
#: the kinds of folder a manifest describes: an experiment's run, a sweep, a benchmark
FOLDER_KINDS = ("run", "sweep", "bench")
#: at most this many names in a refusal's list (then "and N more")
_LISTED = 8


def _is_temporary(name: str) -> bool:
    """A temporary or leftover name of this package's writers (see ``_TEMPORARY``), the
    lock, or a stash of ``--overwrite``."""
    return name == LOCK_NAME or name.startswith(_STASH_PREFIX) or bool(_TEMPORARY.match(name))


def _own_temporary(name: str) -> re.Pattern[str]:
    """The temporary names the package's writers give while writing the file ``name``
    (``.<name>.tmp<8>[.<suffix>]``, ``.<name>[.<token>].partial``)."""
    stem = re.escape(name)
    return re.compile(rf"^\.{stem}\.tmp[a-z0-9_]{{8}}(\.[A-Za-z0-9]+)?$|^\.{stem}(\.[^/]+)?\.partial$")


def _describe_entries(entries: Sequence[Path]) -> str:
    names = sorted(p.name + ("/" if p.is_dir() else "") for p in entries)
    shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
    return f"{len(names)} {'entry' if len(names) == 1 else 'entries'} ({shown})"


def _list_names(names: Sequence[str]) -> str:
    """``a, b, c`` (at most :data:`_LISTED`, then ``and N more``)."""
    names = sorted(names)
    shown = ", ".join(names[:_LISTED])
    return shown + (f" and {len(names) - _LISTED} more" if len(names) > _LISTED else "")


def _file_digest(path: Path) -> dict[str, Any]:
    """Size [bytes] and SHA-256 of a file (what the manifest records of an output)."""
    import hashlib

    digest = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
            size += len(block)
    return {"size": size, "sha256": digest.hexdigest()}


def read_manifest(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The manifest (``<folder>/.iorac-manifest.json``) of an output folder: ``kind`` (one
    of :data:`FOLDER_KINDS`), ``program`` (the experiment, ``sweep`` or ``bench``),
    ``complete`` (the run ended without an error) and ``files`` (path relative to the
    folder → ``{"size", "sha256"}``, or ``None`` for a file the run was writing when it
    was killed). ``None`` when the folder has no manifest, or one that is not this
    package's (unreadable, malformed)."""
    path = Path(folder) / MANIFEST_NAME
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if (
        not isinstance(doc, dict)
        or doc.get("format") != _MANIFEST_FORMAT
        or doc.get("kind") not in FOLDER_KINDS
        or not isinstance(doc.get("files"), dict)
    ):
        return None
    return doc


def _inside(path: Path, folder: Path) -> bool:
    return folder == path or folder in path.parents


class OutputDir:
    """A run's output folder.

    Used as a context manager (:func:`iorac_mj.studies.base.run_study` does), entering
    *claims* the folder (see :meth:`claim`) and leaving releases it: this run's stray
    temporary files are removed (only those of files it was writing: a nested run's
    are not touched); when the block raised and nothing was written, the folder is put
    back as it was (created folders removed, what ``overwrite`` moved aside restored).
    Without the context manager the folder is created on first use (no lock, no
    manifest).

    A claimed folder holds a manifest, ``.iorac-manifest.json`` (see
    :func:`read_manifest`): what the folder is (``kind``, ``program``) and every file the
    run wrote, with its size and SHA-256 once the run ended. It is rewritten (atomically)
    whenever the run starts writing a new file, so that a killed run's files are listed
    too. ``overwrite`` removes exactly the files a manifest lists (unchanged since they
    were written) and refuses, naming them, any other file in the folder; a folder without
    a manifest (written by hand, or by a version of this package before manifests) is
    never cleared. A folder inside another run's folder (one whose manifest says
    ``run`` or ``bench``) is refused; a sweep's folder holds its runs' folders.

    Args:
        path: the folder.
        overwrite: a folder holding an earlier run's outputs is cleared (instead of
            refused).
        unique: ``path`` is a default name: when it exists, ``-2``, ``-3``, ... is appended
            until a new folder is created (runs started in the same second).
        kind: what the folder holds, one of :data:`FOLDER_KINDS` (``overwrite`` clears only
            a folder of the same kind).
        program: the program writing it (an experiment's name, ``sweep``, ``bench``);
            recorded in the manifest.
        resume: a folder whose manifest is of the same ``kind`` and ``program`` is
            continued (nothing removed; its listed files stay listed); any other
            non-empty folder is refused.
        refusal_hint: what the message refusing a non-empty folder suggests.

    Attributes:
        root: the folder (with its suffix once claimed with ``unique``).
        written: the files written in it so far, in the order :meth:`add` was given them
            (the outputs listing printed at the end of a run).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        overwrite: bool = False,
        unique: bool = False,
        kind: str = "run",
        program: str | None = None,
        resume: bool = False,
        refusal_hint: str = "add --overwrite to replace them, or choose another --out",
    ):
        if kind not in FOLDER_KINDS:
            raise ValueError(f"kind must be one of {FOLDER_KINDS}, got {kind!r}")
        self.root = Path(path)
        self.overwrite = overwrite
        self.unique = unique
        self.kind = kind
        self.program = program or kind
        self.resume = resume
        self.refusal_hint = refusal_hint
        self._created: list[Path] = []  # folders made here, outermost first
        self._lock_fd: int | None = None
        self._stash: Path | None = None
        self._files: dict[str, dict[str, Any] | None] = {}  # the manifest's files
        self._carried: set[str] = set()  # listed by the manifest continued (resume)
        self.written: list[Path] = []

    # -- claiming ------------------------------------------------------------------------
    def __enter__(self) -> OutputDir:
        self.claim()
        return self

    def claim(self) -> None:
        """Create the folder (``unique``: under a new name), lock it for this run, check
        what it holds and write its manifest.

        Raises:
            UserError: the folder cannot be created or written; it lies inside another
                run's folder; another run holds it; it already holds files and
                ``overwrite`` is off; or ``overwrite`` is on but it holds files no run
                recorded as its outputs.
        """
        if self._lock_fd is not None:
            return
        try:
            self._claim()
        except OSError as exc:  # e.g. a name too long for the file system
            raise UserError(f"{self.root}: cannot use the output folder ({exc.strerror or exc})") from None

    def _claim(self) -> None:
        self.check_writable()
        self._check_not_nested()
        base = self.root
        suffix, vanished = 1, 0
        while suffix < 1000:
            root = base if suffix == 1 else base.with_name(f"{base.name}-{suffix}")
            try:
                new_leaf = self._make_folders(root)
                if self.unique and not new_leaf:
                    suffix += 1
                    continue
                fd = _lock_folder(root)
            except FileNotFoundError as exc:
                # the folder (or one above it) vanished meanwhile, e.g. another run's clean-up:
                # make it again; a folder that cannot be made at all ends here
                vanished += 1
                if vanished > 3:
                    raise UserError(f"{root}: cannot create the output folder ({exc.strerror})") from None
                continue
            except BlockingIOError:
                raise UserError(
                    f"{root}: output folder in use by another run ({_lock_holder(root)}); "
                    "wait for it to end or choose another --out"
                ) from None
            self.root = root
            self._lock_fd = fd
            try:
                self._check_contents()
                self._write_manifest(complete=False)
            except BaseException:
                if self._stash is not None:
                    self._restore()
                self._release()
                raise
            return
        raise UserError(f"{base}: could not create a new output folder next to it")

    def _check_not_nested(self) -> None:
        """Refuse a folder inside another run's or benchmark's output folder (its clean-up
        and a later ``--overwrite`` of it would meet this run's files)."""
        try:
            here = self.root.resolve()
        except (OSError, RuntimeError):  # a symlink loop: the folder cannot be made anyway
            return
        for above in here.parents:
            manifest = read_manifest(above)
            if manifest is not None and manifest["kind"] != "sweep":
                what = _manifest_what(manifest)
                raise UserError(
                    f"{self.root}: inside the output folder of {what} ({above}); choose a folder outside it"
                )

    def _make_folders(self, root: Path) -> bool:
        """Make ``root`` and its missing parents (recorded in ``_created``); True when the
        leaf is new."""
        missing = []
        probe = root
        while not probe.exists():
            missing.append(probe)
            probe = probe.parent
        new_leaf = False
        for folder in reversed(missing):
            try:
                folder.mkdir()
            except FileExistsError:
                continue
            except FileNotFoundError:
                raise
            except OSError as exc:
                raise UserError(f"{root}: cannot create the output folder ({exc.strerror})") from None
            self._created.append(folder)
            new_leaf = folder == root
        if not root.is_dir():
            raise UserError(f"{root}: cannot create the output folder (it is not a folder)")
        return new_leaf

    def _check_contents(self) -> None:
        entries = list(self.root.iterdir())
        # leftovers of a run that was killed (we hold the lock: nobody else writes them)
        for entry in entries:
            if entry.name != LOCK_NAME and _is_temporary(entry.name):
                _remove(entry)
        manifest = read_manifest(self.root)
        others = [e for e in entries if not _is_temporary(e.name) and e.name != MANIFEST_NAME]
        if self.resume and manifest is not None:
            if manifest["kind"] != self.kind or manifest.get("program") != self.program:
                raise UserError(
                    f"{self.root}: holds the outputs of {_manifest_what(manifest)}, not of "
                    f"{_manifest_what({'kind': self.kind, 'program': self.program})}; choose another --out"
                )
            self._files = dict(manifest["files"])
            self._carried = set(self._files)
            return
        if not others:
            return
        if self.resume:
            raise UserError(
                f"{self.root}: holds {_describe_entries(others)} but no record of "
                f"{_manifest_what({'kind': self.kind, 'program': self.program})} to continue; "
                "choose another --out"
            )
        if not self.overwrite:
            raise UserError(
                f"{self.root}: output folder already holds {_describe_entries(others)}; {self.refusal_hint}"
            )
        self._check_clearable(others)
        if manifest is None:
            raise UserError(
                f"{self.root}: --overwrite removes only the files a run recorded as its outputs "
                f"({MANIFEST_NAME}) and this folder has no such record (written by hand or by an older "
                f"version); it holds {_describe_entries(others)}; remove them yourself or choose another --out"
            )
        if manifest["kind"] != self.kind:
            raise UserError(
                f"{self.root}: holds the outputs of {_manifest_what(manifest)}, which --overwrite does "
                "not replace; choose another --out"
            )
        listed = self._listed_outputs(manifest)
        foreign, leftovers = self._foreign_entries(set(listed), set(manifest["files"]))
        if foreign:
            raise UserError(
                f"{self.root}: --overwrite removes only an earlier run's outputs and this folder also "
                f"holds {len(foreign)} other {'entry' if len(foreign) == 1 else 'entries'} "
                f"({_list_names(foreign)}); move them or choose another --out"
            )
        for leftover in leftovers:  # a killed run's temporary files of its listed outputs
            _remove(leftover)
        stash = self.root / f"{_STASH_PREFIX}{secrets.token_hex(4)}"
        stash.mkdir()
        self._stash = stash
        for rel in [*listed, MANIFEST_NAME]:
            source = self.root / rel
            if not source.exists():
                continue
            target = stash / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            os.rename(source, target)
        # the folders the old outputs were in, now empty (e.g. figures/)
        for rel in sorted({Path(r).parent for r in manifest["files"]}, key=lambda p: -len(p.parts)):
            for folder in (rel, *rel.parents):
                if folder != Path("."):
                    with contextlib.suppress(OSError):
                        (self.root / folder).rmdir()

    def _listed_outputs(self, manifest: dict[str, Any]) -> list[str]:
        """The manifest's files that are present, each checked: a plain file inside the
        folder, unchanged since the run recorded it."""
        present = []
        for rel, record in manifest["files"].items():
            path = self.root / rel
            parts = Path(rel).parts
            if not parts or Path(rel).is_absolute() or ".." in parts:
                raise UserError(
                    f"{self.root}/{MANIFEST_NAME}: lists {rel!r}, outside the folder; remove it by hand"
                )
            if not (path.exists() or path.is_symlink()):
                continue
            if (
                path.is_symlink()
                or not path.is_file()
                or any((self.root / p).is_symlink() for p in Path(rel).parents)
            ):
                continue  # not what the run wrote: left as it is, and so reported as foreign
            if (
                isinstance(record, dict)
                and "sha256" in record
                and _file_digest(path)
                != {
                    "size": record.get("size"),
                    "sha256": record["sha256"],
                }
            ):
                raise UserError(
                    f"{self.root}: {rel} was changed since the run that wrote it ended; --overwrite does "
                    "not remove it; move it or choose another --out"
                )
            present.append(rel)
        return present

    def _foreign_entries(self, listed: set[str], recorded: set[str]) -> tuple[list[str], list[Path]]:
        """Everything in the folder that is not a listed output (``listed``: present and
        checked), the manifest, the lock, a temporary, or a folder of the recorded files
        (``recorded``: every name of the manifest): relative names, a folder holding only
        foreign entries named once. Also returns the temporary files of recorded names
        below the top level (a killed run's), which are not foreign."""
        keep_dirs = {p.as_posix() for rel in recorded for p in Path(rel).parents if p != Path(".")}
        patterns: dict[str, list[re.Pattern[str]]] = {}
        for rel in recorded:
            parent = Path(rel).parent.as_posix()
            patterns.setdefault("" if parent == "." else f"{parent}/", []).append(
                _own_temporary(Path(rel).name)
            )
        foreign: list[str] = []
        leftovers: list[Path] = []

        def walk(folder: Path, prefix: str) -> None:
            for entry in sorted(folder.iterdir()):
                rel = f"{prefix}{entry.name}"
                if not prefix and (entry.name == MANIFEST_NAME or _is_temporary(entry.name)):
                    continue
                if rel in listed:
                    continue
                if rel in keep_dirs and entry.is_dir() and not entry.is_symlink():
                    walk(entry, f"{rel}/")
                    continue
                if entry.is_file() and any(p.match(entry.name) for p in patterns.get(prefix, ())):
                    leftovers.append(entry)
                    continue
                foreign.append(rel + ("/" if entry.is_dir() and not entry.is_symlink() else ""))

        walk(self.root, "")
        return foreign, leftovers

    def _check_clearable(self, entries: Sequence[Path]) -> None:
        here = self.root.resolve()
        cwd = Path.cwd().resolve()
        home = Path.home().resolve()
        if here == cwd or here in cwd.parents or here == home or here == Path(here.anchor):
            raise UserError(
                f"{self.root}: --overwrite does not clear the current folder, one above it or the "
                "home folder; choose another --out"
            )

    def commit(self) -> None:
        """The run is past its input checks: what ``overwrite`` moved aside is deleted."""
        if self._stash is not None:
            shutil.rmtree(self._stash, ignore_errors=True)
            self._stash = None

    # -- the manifest --------------------------------------------------------------------
    def _relative(self, path: Path) -> str | None:
        """``path`` relative to the folder (POSIX form), ``None`` when outside it."""
        path = Path(path)
        if not path.is_absolute():
            with contextlib.suppress(ValueError):
                return path.relative_to(self.root).as_posix()
        try:
            return path.resolve().relative_to(self.root.resolve()).as_posix()
        except (ValueError, OSError, RuntimeError):
            return None

    def _register(self, path: Path) -> None:
        """List ``path`` in the manifest (before it is written: a killed run's file is
        listed too)."""
        if self._lock_fd is None:
            return
        rel = self._relative(path)
        if rel is None or rel in ("", ".") or rel in self._files and rel not in self._carried:
            return
        self._carried.discard(rel)
        self._files[rel] = None
        self._write_manifest(complete=False)

    def _write_manifest(self, complete: bool) -> None:
        doc = {
            "format": _MANIFEST_FORMAT,
            "version": 1,
            "kind": self.kind,
            "program": self.program,
            "complete": complete,
            "files": dict(sorted(self._files.items())),
        }
        text = json.dumps(doc, indent=2) + "\n"
        _atomic(self.root / MANIFEST_NAME, lambda tmp: tmp.write_text(text))

    def _seal_manifest(self, complete: bool) -> None:
        """The manifest with every written file's size and SHA-256 (the files listed but
        never written are left out)."""
        files: dict[str, dict[str, Any] | None] = {}
        for rel, record in self._files.items():
            path = self.root / rel
            if not path.is_file() or path.is_symlink():
                continue
            files[rel] = record if rel in self._carried and record else _file_digest(path)
        self._files = files
        self._write_manifest(complete)

    # -- releasing -----------------------------------------------------------------------
    def __exit__(self, exc_type, exc, tb) -> None:
        if self._lock_fd is None:
            return
        if not self.root.exists():
            self._release()
            return
        self._remove_own_temporaries()
        wrote_nothing = not any(
            (self.root / rel).is_file() for rel in self._files if rel not in self._carried
        )
        if exc_type is not None and wrote_nothing and not self._carried:
            with contextlib.suppress(OSError):
                (self.root / MANIFEST_NAME).unlink()
            if self._stash is not None:
                self._restore()
            elif self._created:
                self._release()
                self._remove_created_folders()
                self._created = []
        else:
            with contextlib.suppress(OSError):
                self._seal_manifest(complete=exc_type is None)
        self.commit()
        self._release()

    def _remove_own_temporaries(self) -> None:
        """The temporary files of the files this run wrote (nobody else's)."""
        by_folder: dict[Path, list[re.Pattern[str]]] = {}
        for rel in [*self._files, MANIFEST_NAME]:
            path = self.root / rel
            by_folder.setdefault(path.parent, []).append(_own_temporary(path.name))
        for folder, patterns in by_folder.items():
            try:
                names = os.listdir(folder)
            except OSError:
                continue
            for name in names:
                if any(p.match(name) for p in patterns):
                    _remove(folder / name)

    def _remove_created_folders(self) -> None:
        """After a run that wrote nothing: the folders it created, where empty (empty
        sub-folders it made, e.g. figures/, go too; anything else stays)."""
        leaf = self._created[-1]
        if leaf.is_dir() and not leaf.is_symlink():
            for dirpath, _dirnames, _filenames in os.walk(leaf, topdown=False):
                with contextlib.suppress(OSError):
                    os.rmdir(dirpath)
        for folder in reversed(self._created[:-1]):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when nothing else appeared in it

    def _restore(self) -> None:
        stash = self._stash
        assert stash is not None
        for dirpath, _dirnames, filenames in os.walk(stash):
            for name in filenames:
                source = Path(dirpath) / name
                target = self.root / source.relative_to(stash)
                with contextlib.suppress(OSError):
                    target.parent.mkdir(parents=True, exist_ok=True)
                if target.is_dir() and not any(target.iterdir()):
                    target.rmdir()
                if not target.exists():
                    os.rename(source, target)
        shutil.rmtree(stash, ignore_errors=True)
        self._stash = None

    def _release(self) -> None:
        fd, self._lock_fd = self._lock_fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            (self.root / LOCK_NAME).unlink()  # unlinked while still locked: see _lock_folder
        os.close(fd)

    # -- using ---------------------------------------------------------------------------
    def check_writable(self) -> None:
        """Fail early (one line) when the folder cannot be created or written."""
        probe = self.root
        try:
            while not probe.exists():
                probe = probe.parent
        except OSError as exc:  # e.g. a name too long for the file system
            raise UserError(f"{self.root}: cannot use the output folder ({exc.strerror or exc})") from None
        if not probe.is_dir():
            raise UserError(f"{self.root}: cannot create the output folder ({probe} is not a folder)")
        if not os.access(probe, os.W_OK | os.X_OK):
            raise UserError(f"{self.root}: output folder is not writable")

    @property
    def path(self) -> Path:
        """The folder (created here when it was not claimed)."""
        if not self.root.exists():
            try:
                self.root.mkdir(parents=True)
            except OSError as exc:
                raise UserError(f"{self.root}: cannot create the output folder ({exc.strerror})") from None
            self._created.append(self.root)
        return self.root

    def file(self, name: str) -> Path:
        """``<folder>/<name>`` (``name`` may contain sub-folders, created here), listed in
        the manifest as one of the run's outputs."""
        target = self.path / name
        target.parent.mkdir(parents=True, exist_ok=True)
        self._register(target)
        return target

    def add(self, *paths: Path) -> None:
        """Add written files to :attr:`written` (and to the manifest)."""
        for p in paths:
            self._register(Path(p))
        self.written.extend(Path(p) for p in paths)


def _manifest_what(manifest: Mapping[str, Any]) -> str:
    kind, program = manifest.get("kind"), manifest.get("program")
    if kind == "sweep":
        return f"a sweep of {program}"
    if kind == "bench":
        return "a benchmark"
    return f"a run of {program}"


def remove_recorded_outputs(folder: str | os.PathLike) -> bool:
    """Remove what the manifest of ``folder`` lists (and their temporary files, the
    manifest), then the folders left empty; anything else in it stays. Nothing is
    removed while a run holds the folder. A sweep clears a cancelled or incomplete run's
    folder so. Returns whether the folder was cleared (it is gone when it held nothing
    else)."""
    root = Path(folder)
    manifest = read_manifest(root)
    if manifest is None:
        return not root.exists()
    try:
        fd = _lock_folder(root)
    except BlockingIOError:
        return False  # a run still writes it
    except OSError:
        return False
    try:
        for rel in [*manifest["files"], MANIFEST_NAME]:
            parts = Path(rel).parts
            if not parts or Path(rel).is_absolute() or ".." in parts:
                continue
            path = root / rel
            if path.is_file() and not path.is_symlink():
                with contextlib.suppress(OSError):
                    path.unlink()
            pattern = _own_temporary(path.name)
            with contextlib.suppress(OSError):
                for name in os.listdir(path.parent):
                    if pattern.match(name):
                        _remove(path.parent / name)
    finally:
        with contextlib.suppress(OSError):
            (root / LOCK_NAME).unlink()
        os.close(fd)
    for dirpath, _dirnames, _filenames in os.walk(root, topdown=False):
        with contextlib.suppress(OSError):
            os.rmdir(dirpath)
    return True


def refuse_input_as_output(
    output: str | os.PathLike, inputs: Iterable[str | os.PathLike], option: str
) -> None:
    """Refuse (UserError, one line) an output file that is one of the command's inputs
    (the same path, or the same file through a link): writing it would destroy what is
    being read."""
    target = Path(output)
    for source in inputs:
        source = Path(source)
        try:
            same = target.exists() and source.exists() and os.path.samefile(target, source)
        except OSError:
            same = False
        with contextlib.suppress(OSError, RuntimeError):
            same = same or target.resolve() == source.resolve()
        if same:
            raise UserError(f"{option} {output}: that is the input {source}; writing it would destroy it")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


def _lock_folder(root: Path) -> int:
    """An ``flock``-ed descriptor of ``<root>/.iorac.lock`` holding this process id.

    Raises BlockingIOError when another process holds it. The holder unlinks the file
    while still holding the lock when its run ends; a process that opened the old file
    just before would then lock an orphan, so the lock counts only when the path still
    names the locked file (else: open again).
    """
    path = root / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        if fcntl is None:  # pragma: no cover
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            if not root.is_dir():
                raise FileNotFoundError(root)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd


def _lock_holder(root: Path) -> str:
    try:
        pid = (root / LOCK_NAME).read_text().strip()
    except OSError:
        pid = ""
    return f"pid {pid}" if pid.isdigit() else "another process"


# ---------------------------------------------------------------------------------------
# Atomic writers
# ---------------------------------------------------------------------------------------
def _atomic(path: Path, write: Callable[[Path], None], suffix: str = "") -> Path:
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.tmp", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; outputs are ordinary files
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_npz_atomic(path: str | os.PathLike, **arrays: Any) -> Path:
    """An ``.npz`` (readable by ``np.load``) written to a temporary name, then renamed.

    Unlike ``np.savez`` the zip entries carry a fixed timestamp, so identical arrays give
    a bit-identical file (determinism checks compare bytes).
    """
    import zipfile

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for key, value in arrays.items():
                info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                with zf.open(info, "w", force_zip64=True) as fh:
                    np.lib.format.write_array(fh, np.asanyarray(value), allow_pickle=False)

    return _atomic(Path(path), write)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Strict JSON (RFC 8259: no NaN or Infinity; write undefined values as ``None``, e.g.
    with :func:`iorac_mj.scenarios.metrics.strict_document`), written atomically.

    Raises:
        ValueError: ``obj`` holds a NaN or an infinity.
    """
    text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n"
    return _atomic(Path(path), lambda tmp: tmp.write_text(text))


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """A text file written to a unique temporary name beside it, then renamed."""
    return _atomic(Path(path), lambda tmp: tmp.write_text(text))


def save_figure_atomic(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """``fig.savefig`` to a temporary name, then rename; closes the figure."""
    import matplotlib.pyplot as plt

    path = Path(path)

    def write(tmp: Path) -> None:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")

    try:
        return _atomic(path, write, suffix=path.suffix)
    finally:
        plt.close(fig)


# ---------------------------------------------------------------------------------------
# MuJoCo's log
# ---------------------------------------------------------------------------------------
@contextlib.contextmanager
def mujoco_log(path: str | os.PathLike | None) -> Iterator[None]:
    """Within the block MuJoCo's log goes to ``path`` only: its warnings (such as "Nan, Inf
    or huge value in QACC", which MuJoCo otherwise prints on the console and appends to
    ``MUJOCO_LOG.TXT`` in the *current* folder) and its errors; nothing on the console (a
    run reports them in its own log and messages). The warnings are intercepted with
    ``mujoco.set_mju_user_warning`` (so also when another library, e.g. dm_control,
    installed its own handler), the rest through ``mujoco.MjLogConfig``.

    ``path=None``: no log file at all (the console and any installed warning handler stay
    as they are). The previous settings are restored after the block.
    """
    import mujoco

    previous = mujoco.MjLogConfig.get()
    saved = (previous.logfile, previous.logto_file, previous.logto_console)
    previous_warning = mujoco.get_mju_user_warning()
    config = mujoco.MjLogConfig.get()
    config.logto_file = path is not None
    if path is not None:
        target = Path(path).resolve()
        try:
            config.logfile = os.fspath(target)
        except (TypeError, UnicodeError):
            # a name MuJoCo cannot take (undecodable bytes in the C locale): its errors are
            # exceptions here anyway, and its warnings reach the file through the handler below
            config.logto_file = False
        config.logto_console = False

        def warning(message: str) -> None:
            try:
                with open(target, "a") as fh:
                    fh.write(f"WARNING {_dt.datetime.now().ctime()}: {message}\n\n")
            except OSError:  # the folder is gone: nowhere to write it
                pass

        mujoco.set_mju_user_warning(warning)
    config.set()
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous_warning)
        config = mujoco.MjLogConfig.get()
        config.logfile, config.logto_file, config.logto_console = saved
        config.set()


# ---------------------------------------------------------------------------------------
# Printed summary
# ---------------------------------------------------------------------------------------
def format_table(
    rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None, floatfmt: str = ".4g"
) -> str:
    """A plain-text table (first row's keys as columns unless given); an undefined value
    (``None``, NaN) is shown as ``-``."""
    if not rows:
        return "(no rows)"
    columns = list(columns or rows[0].keys())

    def fmt(v: Any) -> str:
        if v is None:
            return "-"
        if isinstance(v, (float, np.floating)):
            return "-" if np.isnan(v) else format(float(v), floatfmt)
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=False))
    sep = "  ".join("-" * w for w in widths)
    body = ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=False)) for row in cells]
    return "\n".join([line, sep, *body])


def print_outputs(out_dir: Path, files: Iterable[Path]) -> None:
    """Print the output folder and the files written in it (relative to it)."""
    root = Path(out_dir).resolve()
    print(f"\noutputs in {root}")
    for f in files:
        path = Path(f).resolve()
        try:
            print(f"  {path.relative_to(root)}")
        except ValueError:
            print(f"  {path}")


# ---------------------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------------------
#: the signals that stop a run like Ctrl-C (SIGHUP: the terminal went away)
STOP_SIGNALS = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s
)


class _StopState:
    """What the stop-signal handler knows (one per process: signal handlers are global)."""

    stopping = False  # a stop was raised: repeats are ignored while the run winds down
    deferred = 0  # depth of stop_at_safe_points blocks
    pending: int | None = None  # a signal that came inside such a block, not raised yet
    received: list[int] = []  # every stop signal that came (run_main's exit code follows it)


_STOP = _StopState()


def _stop_handler(signum: int, frame: Any) -> None:
    _STOP.received.append(signum)
    if _STOP.stopping:
        return
    if _STOP.deferred:
        if _STOP.pending is None:
            _STOP.pending = signum
        return
    _STOP.stopping = True
    raise Interrupted(signum)


def raise_pending_stop() -> None:
    """Raise :class:`~iorac_mj.errors.Interrupted` when a stop signal came inside a
    :func:`stop_at_safe_points` block (and none was raised yet)."""
    if _STOP.pending is not None and not _STOP.stopping:
        _STOP.stopping = True
        raise Interrupted(_STOP.pending)


@contextlib.contextmanager
def stop_at_safe_points() -> Iterator[None]:
    """Within the block a stop signal does not interrupt whatever runs (it could cut a log
    writer in the middle of a record); it is raised at the next sample by
    :class:`StopAtNextSample` among the run's recorders, or at the end of the block."""
    _STOP.deferred += 1
    try:
        yield
    finally:
        _STOP.deferred -= 1
    raise_pending_stop()


class StopAtNextSample:
    """Recorder (put it before the file recorders) that ends a run at the next sample once
    a stop signal came inside :func:`stop_at_safe_points`: the runner then finishes every
    log with the reason."""

    def start(self, info: Any) -> None:
        raise_pending_stop()

    def record(self, sample: Any) -> None:
        raise_pending_stop()

    def finish(self, ok: bool, reason: str | None) -> None:
        pass


@contextlib.contextmanager
def stop_signals_raise() -> Iterator[None]:
    """Within the block SIGINT, SIGTERM and SIGHUP raise :class:`~iorac_mj.errors.Interrupted`
    (a ``KeyboardInterrupt``), so the runner finishes every log with an error record saying
    why and the output folder is released; inside :func:`stop_at_safe_points` the raise
    waits for the next sample. Repeated signals while the run winds down are ignored (so
    that a second Ctrl-C does not cut a log short; SIGKILL still ends it).

    A signal that is ignored when the block starts (``nohup``, a background job) stays
    ignored; off the main thread nothing is installed.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _STOP.stopping, _STOP.deferred, _STOP.pending, _STOP.received = False, 0, None, []
    previous = {}
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, _stop_handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_DFL if old is None else old)  # None: set outside Python
        _STOP.stopping, _STOP.deferred, _STOP.pending = False, 0, None


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr gone (SIGHUP: the terminal closed)
        pass


def run_main(
    main: Callable[[Sequence[str] | None], int],
    argv: Sequence[str] | None = None,
    prog: str | None = None,
) -> int:
    """Run ``main(argv)`` and return its exit code (``prog``, default the script's name,
    starts every message):

    * :data:`EXIT_BAD_INPUT` (2): bad input, ``<prog>: error: <one line>`` on stderr;
    * :data:`EXIT_DIVERGED` (3): a run diverged or failed numerically
      (:class:`~iorac_mj.errors.SimulationError`, a singular matrix, a floating-point
      error), one line;
    * ``128 + signal``: stopped by SIGINT, SIGTERM or SIGHUP (see
      :func:`stop_signals_raise`), ``<prog>: <why>``; also when a signal came but the
      code it interrupted swallowed it (never 0 after a stop signal);
    * 1: a full disk or exhausted memory (one line), or ``main``'s own non-zero code.
    """
    if prog is None:
        prog = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else "iorac-mj"
    try:
        with stop_signals_raise():
            code = int(main(argv) or 0)
            received = list(_STOP.received)
        if received and code < 128:  # the stop was caught on its way (a library's except)
            _say(f"{prog}: {describe_signal(received[0])}")
            return 128 + received[0]
        return code
    except SimulationError as exc:
        _say(f"{prog}: error: {exc}")
        return EXIT_DIVERGED
    except (np.linalg.LinAlgError, FloatingPointError) as exc:
        _say(f"{prog}: error: the computation failed numerically ({type(exc).__name__}: {exc})")
        return EXIT_DIVERGED
    except UserError as exc:
        _say(f"{prog}: error: {exc}")
        return EXIT_BAD_INPUT
    except (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as exc:
        _say(f"{prog}: error: {exc.filename or ''}: {exc.strerror}")
        return EXIT_BAD_INPUT
    except Interrupted as exc:
        _say(f"{prog}: {exc}")
        return exc.exit_code
    except KeyboardInterrupt:
        _say(f"{prog}: interrupted by the user")
        return 130
    except MemoryError:
        _say(f"{prog}: error: out of memory (try a shorter --duration)")
        return 1
    except OSError as exc:  # e.g. no space left on the device
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"{prog}: error: {where}{exc.strerror or exc}")
        return 1
