"""Files written atomically: a reader sees the old file or the new one, never half of one.

Every file the project writes (maps, Q-tables, checkpoints, results, figures) goes through
these two functions: a temporary file ``.<name>.<pid>.<random>.tmp`` in the same folder, fsync,
then ``os.replace``. A process killed during a write (``kill -9``, power loss) leaves its
temporary file behind; the next write of the same file, or :func:`remove_stale_temporaries` on
the folder, removes it. Only files of exactly that pattern whose writer process is gone are
removed, so other files and writes in progress are never touched.

An OS error (full disk, read-only folder, a file where a folder should be) is raised with the
path of the file being written, so the message names it.

Files the project reads (maps, Q-tables, JSON records) go through :func:`read_bounded`: at
most a given number of bytes, every failure one error of the caller's type naming the file.
"""

from __future__ import annotations

import errno
import os
import re
import signal
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

_TMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[a-z0-9_]{8}\.tmp$")
_LEGACY_TMP = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")  # before the writer's pid
LEGACY_STALE_AFTER = 3600.0  # [s] a pid-less temporary file this old is stale


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder, then rename."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_csv(path: str | os.PathLike, rows: list[dict]) -> Path:
    """Write ``rows`` (dicts with the same keys, in the first row's order) as a CSV with a
    header line and Unix line ends, atomically (:func:`atomic_write_text`)."""
    import csv
    import io
    if not rows:
        raise ValueError(f"{path}: no rows to write")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return atomic_write_text(path, buf.getvalue())


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: readers see the old file or the new, never half.
    Removes stale temporary files of earlier, killed writes of ``path`` first."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)  # its error names the folder
    except FileExistsError as exc:  # a file is in the way
        raise NotADirectoryError(errno.ENOTDIR, "not a folder", exc.filename) from None
    remove_stale_temporaries(path.parent, only=path.name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp",
                                   dir=path.parent)
    except OSError as exc:  # it names the temporary file; the user knows the folder
        raise _with_path(exc, path.parent) from None
    if path.is_dir():
        os.close(fd)
        os.unlink(tmp)
        raise IsADirectoryError(errno.EISDIR, "is a folder", str(path))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise _with_path(exc, path) from None
        raise
    return path


def read_bounded(path: str | os.PathLike, limit: int, what: str,
                 error: Callable[[str], Exception], too_big: str | None = None) -> bytes:
    """The first bytes of ``path``, at most ``limit`` (a pipe works too: the read is bounded).

    Every failure is ``error(message)`` with a message naming the file and ``what`` it should
    be (``"map file"``): missing, a folder, permission denied, another OS error. With
    ``too_big`` (the reason, e.g. ``"a map file is at most 1024 x 1024 cells"``) a file of more
    than ``limit`` bytes is an error too; without it the first ``limit`` bytes are returned (a
    magic-number check). The one reader of the three bounded formats (maps, Q-tables, JSON)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + (too_big is not None))
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a {what}") from None
    except PermissionError:
        raise error(f"{path}: permission denied (cannot read the {what})") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if too_big is not None and len(data) > limit:
        size = f"{limit >> 20} MiB" if limit >= 1 << 20 else f"{limit} bytes"
        raise error(f"{path}: larger than {size}; {too_big}")
    return data


def _with_path(exc: OSError, path: Path | None) -> OSError:
    """``exc`` naming ``path`` (a write error carries no file name; a rename names the
    temporary file, which means nothing to the user)."""
    if path is None:
        return exc
    return type(exc)(exc.errno, exc.strerror or str(exc), str(path))


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # exists (another user's) or not a pid we can judge: leave it
    return True


def remove_stale_temporaries(folder: str | os.PathLike, only: str | None = None) -> list[Path]:
    """Remove the temporary files :func:`atomic_write_bytes` left in ``folder`` when its process
    was killed (``only``: just those of that file name). A file counts as stale when the pid in
    its name is not a running process (or, for the older pid-less names, after an hour).
    Returns what was removed; a missing folder is no error."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(os.fspath(folder)))
    except (FileNotFoundError, NotADirectoryError):
        return removed
    now = time.time()
    for e in entries:
        if not (e.name.startswith(".") and e.name.endswith(".tmp")):
            continue
        m = _TMP.match(e.name)
        if m is not None and (only is None or m["name"] == only):
            stale = not _process_alive(int(m["pid"]))
        else:
            m = _LEGACY_TMP.match(e.name)
            if m is None or (only is not None and m["name"] != only):
                continue
            try:
                stale = now - e.stat(follow_symlinks=False).st_mtime > LEGACY_STALE_AFTER
            except OSError:
                continue
        if stale and e.is_file(follow_symlinks=False):
            try:
                os.unlink(e.path)
                removed.append(Path(e.path))
            except FileNotFoundError:
                pass
    return removed


@contextmanager
def signals_deferred(signals=(signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block is done, then deliver them to the handlers that
    were there before: a file being built and written (a Q-table's zip archive) is never cut
    off half-way, which leaves nothing on disk but does leave library objects half-built
    (``ZipFile.__del__`` then prints an error). A no-op outside the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    old = {}
    for s in signals:
        old[s] = signal.signal(s, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(caught):
            signal.raise_signal(s)


# --- one writer per run folder -------------------------------------------------------------------
LOCK_NAME = ".hazard-relocation.lock"  # in a run folder while a tool writes there


class FolderInUse(ValueError):
    """Another process (train, benchmark, tune) is writing the same output folder."""


def _lock_holder(fd: int) -> dict:
    """What the lock file says about its holder (``tool``, ``pid``, ``started``), or ``{}``."""
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
    except OSError:  # pragma: no cover
        return {}
    out = {}
    for part in text.split():
        key, sep, value = part.partition("=")
        if sep:
            out[key] = value
    return out


@contextmanager
def folder_lock(folder: str | os.PathLike, tool: str, note=None) -> Iterator[Path]:
    """Hold an advisory lock on ``folder`` (made if missing) while inside: a second writer,
    in this or another process, gets :class:`FolderInUse` naming the holder (tool, pid, start
    time). The lock is ``fcntl.flock`` on ``folder/.hazard-relocation.lock``, so the kernel
    drops it when its process dies, however it dies; the file then still names the dead
    process, and the next holder takes it over and says so through ``note`` (a callable
    given one line; default: print to stderr)."""
    import fcntl
    import sys
    folder = Path(folder)
    made = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise NotADirectoryError(errno.ENOTDIR, "not a folder", exc.filename) from None
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            h = _lock_holder(fd)
            who = f"{h.get('tool', 'another run')} (pid {h.get('pid', '?')}, started " \
                  f"{h.get('started', '?')})" if h else "another run"
            raise FolderInUse(f"{folder} is being written by {who}; wait until it ends or "
                              f"use another output folder") from None
        old = _lock_holder(fd)
        pid = old.get("pid", "")
        if pid.isdigit() and int(pid) != os.getpid() and not _process_alive(int(pid)):
            line = (f"note: {folder}: the lock of {old.get('tool', 'a run')} (pid {pid}, started "
                    f"{old.get('started', '?')}) is stale, that process is gone; taking it over")
            (note or (lambda s: print(s, file=sys.stderr)))(line)
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"tool={tool} pid={os.getpid()} started={started}\n".encode(), 0)
        try:
            yield path
        finally:
            try:
                os.ftruncate(fd, 0)  # a clean end leaves no holder to report as stale
            except OSError:  # pragma: no cover
                pass
            if made and [e.name for e in os.scandir(folder)] == [LOCK_NAME]:
                # a run that failed before writing anything leaves no folder behind
                os.unlink(path)
                os.rmdir(folder)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
