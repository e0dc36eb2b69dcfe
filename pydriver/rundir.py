"""Run directories: what the driver writes, how it recognises its own, and the
rules that keep a user's files and finished results safe.

- A run directory is the driver's when it holds the marker `.peri-unsat-run`
  (JSON: the scene hash, the state `staging` or `complete`).  The driver
  writes the marker before anything else and never deletes or overwrites a
  directory without it (an existing empty directory is the one exception:
  it is taken over).
- A run is written into a fresh staging directory next to its target,
  `.<name>.staging-<pid>-<random>`, and moved into place only when complete
  (result.json written): the target is always either a complete run or
  absent, and nothing of an earlier run is ever read by a later one.
- A run directory is locked (`fcntl.flock` on `.<name>.lock` next to it)
  while it is written: a second writer is refused at once.  The lock dies
  with its process, so a killed run leaves no stale lock.
- A run is identified by the hash of its complete resolved scene
  (`scene_hash`), stored in the marker and in result.json.
- A target is checked before anything is computed (`usable_target`): its
  path is resolved (a symlink is followed, `.` is the current directory), it
  must be a directory or absent, its parent writable, its name short enough
  for the staging name, and it must not be a mount point or hold the current
  directory of the shell from above.  The current directory itself is
  replaced in place (its entries are swapped, the folder stays), so a shell
  inside it keeps seeing the run.
- A rerun replaces a run directory only if every entry in it is one the
  driver writes (`DRIVER_FILES`); any other file (a user's notes) makes the
  rerun refuse, naming the files, before anything is computed.
- A finished run is never lost at the final move: if moving it into place
  fails, it stays complete in its staging directory, which the error names
  and no later run removes.
"""

from __future__ import annotations

import errno
import fcntl
import fnmatch
import hashlib
import json
import os
import re
import shutil
import tempfile
import time
import uuid
from pathlib import Path

MARKER = ".peri-unsat-run"
HASH_LENGTH = 16
# the entries of a run directory the driver writes ({name}: the scene's name)
DRIVER_FILES = (MARKER, "result.json", "steps.csv", "metrics.csv", "log.lammps", "dumps",
                "maps", "{name}.data", "{name}.in", "{name}.json", "{name}.*.vtk")
STAGING_SUFFIX = len(".staging-4194304-0123abcd") + 1      # what a staging name adds


class RunDirError(RuntimeError):
    """A run directory cannot be used; the message says why and what to do."""


class BusyError(RunDirError):
    """The directory is locked by another process that is writing it."""


def canonical(data) -> str:
    """Canonical JSON of a resolved scene: sorted keys, floats as repr (exact)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def scene_hash(scene) -> str:
    """Identity of a state point: the hash of its complete resolved scene."""
    data = scene.data if hasattr(scene, "data") else scene
    return hashlib.sha256(canonical(data).encode()).hexdigest()[:HASH_LENGTH]


def read_marker(path: Path) -> dict | None:
    """The marker of a run directory, or None if it is not the driver's."""
    f = Path(path) / MARKER
    try:
        return json.loads(f.read_text())
    except (OSError, ValueError):
        return None


def is_ours(path: Path) -> bool:
    return read_marker(path) is not None


def is_complete(path: Path, expect_hash: str | None = None) -> bool:
    """A finished run (of the given scene hash, if given)."""
    m = read_marker(path)
    if not m or m.get("state") != "complete" or not (Path(path) / "result.json").is_file():
        return False
    return expect_hash is None or m.get("scene_hash") == expect_hash


def write_atomic(path: Path, text: str):
    tmp = Path(path).with_name(f".{Path(path).name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_marker(path: Path, scene_hash_: str, state: str, extra: dict | None = None):
    rec = {"tool": "pydriver", "scene_hash": scene_hash_, "state": state,
           "pid": os.getpid(), "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    rec.update(extra or {})
    write_atomic(Path(path) / MARKER, json.dumps(rec, indent=1))


def foreign_entries(path: Path) -> list[str]:
    """Entries of a run directory of ours that the driver does not write."""
    m = read_marker(path) or {}
    name = m.get("name", "*")
    pats = [p.format(name=name) for p in DRIVER_FILES]
    return sorted(e.name for e in Path(path).iterdir()
                  if not any(fnmatch.fnmatchcase(e.name, p) for p in pats))


def check_target(target: Path):
    """Refuse a target that exists and is not the driver's (or not a directory),
    or a run directory of ours that holds files the driver did not write."""
    target = Path(target)
    if not target.exists():
        return
    if not target.is_dir():
        raise RunDirError(f"{target}: exists and is not a directory; choose another output "
                          "directory")
    if is_ours(target):
        extra = foreign_entries(target)
        if extra:
            shown = ", ".join(extra[:10]) + (f" and {len(extra) - 10} more" if len(extra) > 10
                                             else "")
            raise RunDirError(f"{target}: a run directory of the driver that also holds files "
                              f"the driver did not write ({shown}); a rerun replaces the "
                              "whole directory, so it is left untouched. Move them out "
                              "first, or choose another output directory")
        return
    if any(target.iterdir()):
        raise RunDirError(f"{target}: exists and holds files the driver did not write (no "
                          f"{MARKER} marker); it is left untouched. Choose another output "
                          "directory, or empty this one")


def _existing_ancestor(p: Path) -> Path:
    """The nearest existing ancestor (or p itself); a RunDirError if it is not
    a directory (-o FILE/sub)."""
    q = p
    while not q.exists():
        q = q.parent
    if not q.is_dir():
        raise RunDirError(f"{p}: {q} is a file, not a directory; choose another output "
                          "directory")
    return q


def _probe(p: Path, base: Path, what: str):
    """Make and remove a directory in base: read-only, permissions, a full disk."""
    try:
        Path(tempfile.mkdtemp(prefix=".peri-unsat-probe-", dir=base)).rmdir()
    except OSError as exc:
        raise RunDirError(f"{p}: cannot write in {base} ({exc.strerror}); choose another "
                          f"{what}") from None


def writable_path(target, what: str = "output directory") -> Path:
    """The absolute, resolved path of a directory the driver will write (absent
    or a directory, in a writable place), checked before anything is computed:
    a RunDirError (exit 2) says what is wrong and what to do."""
    raw = os.fspath(target)
    if raw == "":
        raise RunDirError(f"-o '': an empty {what} path; give a directory, or leave -o out "
                          "for the default")
    if not raw.isprintable():
        raise RunDirError(f"{raw!r}: the {what} path holds a control character (a newline?); "
                          "the driver writes it into inputs and scripts: choose another")
    p = Path(os.path.realpath(raw))
    if p.parent == p:
        raise RunDirError(f"{raw}: is the root directory; choose a directory below it")
    try:
        name_max = os.pathconf(_existing_ancestor(p.parent), "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    for part in p.parts[1:]:
        if len(os.fsencode(part)) > name_max:
            raise RunDirError(f"{raw}: the name {part[:40]}... has {len(os.fsencode(part))} "
                              f"bytes; names on this file system have at most {name_max}")
    if len(os.fsencode(p.name)) + STAGING_SUFFIX > name_max:
        raise RunDirError(f"{raw}: its last name has {len(os.fsencode(p.name))} bytes; the "
                          f"driver's staging name beside it adds {STAGING_SUFFIX}, at most "
                          f"{name_max} in all: choose a shorter name")
    if len(os.fsencode(str(p))) + STAGING_SUFFIX + 64 > 4096:
        raise RunDirError(f"{raw}: the path is too long ({len(os.fsencode(str(p)))} bytes; "
                          "the run's files below it need at most 4096 in all)")
    if p.exists() and not p.is_dir():
        raise RunDirError(f"{p}: exists and is not a directory; choose another {what}")
    _probe(p, _existing_ancestor(p), what)
    return p


def usable_target(target, what: str = "run directory") -> Path:
    """`writable_path`, and a target the driver can replace as a whole: not a
    mount point, not above the current directory, its parent writable."""
    p = writable_path(target, what)
    if p.is_dir() and os.path.ismount(p):
        raise RunDirError(f"{p}: is a mount point; the driver replaces a run directory as a "
                          "whole, which a mount point cannot be: give a folder inside it")
    cwd = Path(os.path.realpath(os.getcwd()))
    if p in cwd.parents:
        raise RunDirError(f"{p}: holds the current directory {cwd}; the driver replaces a "
                          "run directory as a whole: run from outside it")
    _probe(p, _existing_ancestor(p.parent), what)     # the staging directory goes beside it
    return p


class Lock:
    """Exclusive, non-blocking lock on `<parent>/.<name>.lock`; released when
    the holder exits, however it exits."""

    def __init__(self, target: Path, what: str = "run directory"):
        self.target = Path(target)
        self.path = self.target.parent / f".{self.target.name}.lock"
        self.what = what
        self.fd = None

    def acquire(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                holder = ""
                try:
                    holder = self.path.read_text().strip()
                except OSError:
                    pass
                raise BusyError(f"{self.target}: this {self.what} is being written by another "
                                  f"process{f' (pid {holder})' if holder else ''}; wait for it "
                                  "or stop it first") from None
            # the file may have been removed by a holder that just finished
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd
        return self

    def release(self):
        if self.fd is None:
            return
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


def _leftovers(target: Path):
    """Staging and replaced directories a killed run of this target left behind."""
    own = _own_names(target)
    for p in target.parent.iterdir() if target.parent.is_dir() else ():
        if own.fullmatch(p.name):
            m = read_marker(p)
            if p.is_dir() and m is not None and not m.get("kept"):
                yield p


def _own_names(target: Path):
    """The names of a target's staging and replaced directories, exactly: the
    target's name escaped, then `.staging-PID-HEX8` or `.old-PID` (so target
    `a` never matches the staging of a target `a.staging-1` or `*`)."""
    return re.compile(rf"\.{re.escape(target.name)}\.(staging-\d+-[0-9a-f]{{8}}|old-\d+)")


def staging_dirs(target: Path) -> list[Path]:
    """The staging directories of a target (for progress readers)."""
    target = Path(target)
    if not target.parent.is_dir():
        return []
    own = _own_names(target)
    return sorted(p for p in target.parent.iterdir()
                  if own.fullmatch(p.name) and ".staging-" in p.name)


class Staging:
    """Write a run into a fresh directory; `commit()` moves it onto the target.

    Use under the target's Lock, on a target from `usable_target`.  On an
    exception the staging directory is kept for inspection (its path is in
    `self.path`) and removed by the next run of the same target.
    """

    def __init__(self, target: Path, scene_hash_: str, name: str = "*"):
        self.target = Path(target)
        self.hash = scene_hash_
        self.name = name
        check_target(self.target)
        for p in _leftovers(self.target):
            shutil.rmtree(p, ignore_errors=True)
        self.path = self.target.parent / (f".{self.target.name}.staging-{os.getpid()}-"
                                          f"{uuid.uuid4().hex[:8]}")
        self.path.mkdir(parents=True)
        _write_marker(self.path, self.hash, "staging", {"name": name})

    def discard(self):
        """Remove the staging directory (a run that cannot finish: a full disk)."""
        shutil.rmtree(self.path, ignore_errors=True)

    def commit(self, extra: dict | None = None):
        """Mark complete and move into place; the old target (ours) is removed.
        If the move fails, the complete run stays where it is and the
        RunDirError names it."""
        rec = {"name": self.name, **(extra or {})}
        _write_marker(self.path, self.hash, "complete", rec)
        try:
            check_target(self.target)        # nobody put files there meanwhile
        except RunDirError as exc:
            _write_marker(self.path, self.hash, "complete", {**rec, "kept": True})
            raise RunDirError(f"{exc}; the finished run is complete and kept in {self.path} (no "
                              "later run removes it)") from None
        try:
            if self.target.exists() and self.target == Path(os.path.realpath(os.getcwd())):
                self._swap_in_place(rec)
            else:
                self._rename_onto_target()
        except OSError as exc:
            _write_marker(self.path, self.hash, "complete", {**rec, "kept": True})
            raise RunDirError(f"{self.target}: the finished run could not be moved into place "
                              f"({exc.strerror}); it is complete and kept in {self.path} "
                              f"(no later run removes it): move it there with mv") from None
        self.path = self.target
        return self.target

    def _rename_onto_target(self):
        old = None
        if self.target.exists():
            old = self.target.parent / f".{self.target.name}.old-{os.getpid()}"
            if not is_ours(self.target):      # empty (check_target): take it over
                self.target.rmdir()
            else:
                os.rename(self.target, old)
        try:
            os.rename(self.path, self.target)
        except OSError:
            if old is not None and not self.target.exists():
                os.rename(old, self.target)   # the earlier run back in place
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _swap_in_place(self, rec):
        """The target is the current directory: swap its entries, keep the folder
        (a shell inside it sees the new run).  Marked `replacing` first, so an
        interrupted swap leaves a directory of ours, incomplete."""
        _write_marker(self.target, self.hash, "replacing", {"name": self.name})
        old = self.target.parent / f".{self.target.name}.old-{os.getpid()}"
        old.mkdir()
        _write_marker(old, self.hash, "replacing")
        for e in list(self.target.iterdir()):
            if e.name != MARKER:
                os.rename(e, old / e.name)
        for e in list(self.path.iterdir()):
            if e.name != MARKER:
                os.rename(e, self.target / e.name)
        _write_marker(self.target, self.hash, "complete", rec)
        shutil.rmtree(self.path, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
