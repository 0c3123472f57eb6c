"""The output folder of a run, a sweep or a benchmark (:class:`OutputDir`): claimed and
locked for the run, a manifest of the files it writes (``--overwrite`` removes exactly
those), temporary files owned by the run that made them (docs/safety.md)."""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from iorac_mj.errors import UserError
from iorac_mj.runtime.atomic import write_atomic

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


#: name of the lock file a run holds in its output folder (removed when the run ends)
LOCK_NAME = ".iorac.lock"
#: hidden folder (inside the output folder) holding what ``--overwrite`` replaces until the
#: run is past its input checks (a typo then loses nothing)
_STASH_PREFIX = ".iorac-overwritten."
#: name of the manifest of an output folder: what it is and the files the run wrote
#: (``--overwrite`` removes only those; see :class:`OutputDir`)
MANIFEST_NAME = ".iorac-manifest.json"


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
        write_atomic(self.root / MANIFEST_NAME, lambda tmp: tmp.write_text(text))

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
