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
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import shutil
import time
import uuid
from pathlib import Path

MARKER = ".peri-unsat-run"
HASH_LENGTH = 16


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


def check_target(target: Path):
    """Refuse a target that exists and is not the driver's (or not a directory)."""
    target = Path(target)
    if not target.exists():
        return
    if not target.is_dir():
        raise RunDirError(f"{target}: exists and is not a directory; choose another output "
                          "directory")
    if is_ours(target):
        return
    if any(target.iterdir()):
        raise RunDirError(f"{target}: exists and holds files the driver did not write (no "
                          f"{MARKER} marker); it is left untouched. Choose another output "
                          "directory, or empty this one")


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
    parent, name = target.parent, target.name
    for pattern in (f".{name}.staging-*", f".{name}.old-*"):
        for p in parent.glob(pattern):
            if p.is_dir() and is_ours(p):
                yield p


def staging_dirs(target: Path) -> list[Path]:
    """The staging directories of a target (for progress readers)."""
    target = Path(target)
    return sorted(target.parent.glob(f".{target.name}.staging-*"))


class Staging:
    """Write a run into a fresh directory; `commit()` moves it onto the target.

    Use under the target's Lock.  On an exception the staging directory is
    kept for inspection (its path is in `self.path`) and removed by the next
    run of the same target.
    """

    def __init__(self, target: Path, scene_hash_: str):
        self.target = Path(target)
        self.hash = scene_hash_
        check_target(self.target)
        for p in _leftovers(self.target):
            shutil.rmtree(p, ignore_errors=True)
        self.path = self.target.parent / (f".{self.target.name}.staging-{os.getpid()}-"
                                          f"{uuid.uuid4().hex[:8]}")
        self.path.mkdir(parents=True)
        _write_marker(self.path, self.hash, "staging")

    def commit(self, extra: dict | None = None):
        """Mark complete and move into place; the old target (ours) is removed."""
        _write_marker(self.path, self.hash, "complete", extra)
        check_target(self.target)            # nobody put files there meanwhile
        old = None
        if self.target.exists():
            old = self.target.parent / f".{self.target.name}.old-{os.getpid()}"
            if not is_ours(self.target):      # empty (check_target): take it over
                self.target.rmdir()
            else:
                os.rename(self.target, old)
        os.rename(self.path, self.target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self.path = self.target
        return self.target
