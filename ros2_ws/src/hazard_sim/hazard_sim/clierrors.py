"""One error path for the command-line tools (``python -m hazard_sim``, ``train``, ``evaluate``,
``benchmark``).

Every *expected* failure prints one line and exits with a status a script can test:

* a bad argument: argparse's own ``prog: error: argument --pairs: ...`` and exit 2 (the
  ``type=`` validators below name the option through argparse);
* a bad file, a bad value found later, an OS error (a folder given as a file, permission
  denied, a full disk, ...): ``error: <path>: <what is wrong>`` and exit 2;
* an interruption: Ctrl-C (SIGINT) exits 130 and SIGTERM 143 (128 + the signal number, the
  shell's convention), after the tool has said what it kept and how to resume.

Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import errno
import math
import _thread
import os
import signal
import sys
import threading
from contextlib import contextmanager
from typing import Callable, Iterator

EXIT_ERROR = 2
EXIT_SIGINT = 128 + signal.SIGINT    # 130
EXIT_SIGTERM = 128 + signal.SIGTERM  # 143


class CliError(Exception):
    """An expected failure with a message for the user (printed as ``error: <message>``)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so the same clean-up runs."""


def exit_status(exc: KeyboardInterrupt) -> int:
    """130 for Ctrl-C, 143 for SIGTERM."""
    return EXIT_SIGTERM if isinstance(exc, Terminated) else EXIT_SIGINT


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``) in the main
    thread, so ``kill <pid>`` stops a tool as cleanly as Ctrl-C. Outside the main thread it does
    nothing (signal handlers can only be set there)."""
    try:
        old = signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ignore Ctrl-C while inside (clean-up that must finish; it should be short)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


# the interrupt a tool's body received (Ctrl-C or SIGTERM), if any: a library may catch the
# KeyboardInterrupt and raise something else instead (numba does, when Ctrl-C lands inside its
# compiler), and the tool must still stop as an interrupted one, not with a traceback
_received: list[KeyboardInterrupt] = []


def _raise_terminated(signum, frame) -> None:
    _received.append(Terminated())
    raise Terminated()


_lost: list[KeyboardInterrupt] = []  # raised where Python could not propagate them (see below)


def _raise_interrupt(signum, frame) -> None:
    _received.append(KeyboardInterrupt())
    signal.default_int_handler(signum, frame)


def is_python_sigint(handler) -> bool:
    """Whether ``handler`` is Python's own Ctrl-C behaviour (raise ``KeyboardInterrupt``):
    ``signal.default_int_handler`` or the recording one :func:`run` installs over it."""
    return handler is signal.default_int_handler or handler is _raise_interrupt


@contextmanager
def interrupts_recorded() -> Iterator[None]:
    """While inside, a Ctrl-C is recorded before it raises ``KeyboardInterrupt`` as usual (only
    where Python's own handler is in place: an ignored SIGINT stays ignored), and one raised
    where Python cannot propagate it (a ctypes callback: numba's compiler) is not printed as
    an "Exception ignored" traceback but raised again, so it lands once the callback has
    returned (it was lost: a compile that went on succeeded, and the tool ran to its end)."""
    _received.clear()
    try:
        if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
            yield
            return
        signal.signal(signal.SIGINT, _raise_interrupt)
    except ValueError:  # not the main thread
        yield
        return
    hook = sys.unraisablehook

    timers: list[threading.Timer] = []

    def quiet(unraisable) -> None:
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            hook(unraisable)
        elif signal.getsignal(signal.SIGINT) is _raise_interrupt:
            # again, from a thread: raised here, it would be this hook's and lost the same way;
            # the main thread takes it at its next chance (past the callback, or here again)
            _lost.append(unraisable.exc_value)
            timer = threading.Timer(0.001, _thread.interrupt_main)
            timer.daemon = True
            timers.append(timer)
            timer.start()

    _lost.clear()
    sys.unraisablehook = quiet
    try:
        yield
    finally:
        for timer in timers:  # a body that ended first: run() reports the lost one
            timer.cancel()
        sys.unraisablehook = hook
        signal.signal(signal.SIGINT, signal.default_int_handler)


_OS_REASONS = {
    errno.ENOENT: "no such file or folder",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "not a folder (a file is in the way)",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EEXIST: "already exists",
    errno.ENAMETOOLONG: "file name too long",
}


def os_error_message(exc: OSError) -> str:
    """``<path>: <reason>`` for an OS error (the path is the one the OS call was given)."""
    reason = (_OS_REASONS.get(exc.errno) if exc.errno is not None else None) or exc.strerror \
        or str(exc)
    name = exc.filename if exc.filename is not None else None
    if name is None:
        return reason
    extra = f" -> {exc.filename2}" if getattr(exc, "filename2", None) else ""
    return f"{os.fsdecode(name)}{extra}: {reason}"


def error_message(exc: BaseException) -> str | None:
    """The one-line message of an expected failure, or ``None`` for a bug (keep the traceback).
    Expected: :class:`CliError`, ``ValueError`` (bad values, ``MapFormatError``, ``QTableError``
    are ``ValueError`` s) and ``OSError``."""
    if isinstance(exc, OSError):
        return os_error_message(exc)
    if isinstance(exc, (CliError, ValueError)):
        return " ".join(str(exc).split()) or type(exc).__name__
    return None


def run(body: Callable[[], int], on_interrupt: Callable[[], str] | None = None) -> int:
    """Run a tool's body with the one error path: returns the body's status, 2 with one line
    for an expected failure, 130 / 143 on Ctrl-C / SIGTERM (after printing ``on_interrupt()``,
    which says what was kept and how to resume)."""
    def interrupted(exc: KeyboardInterrupt) -> int:
        with sigint_ignored():  # a second Ctrl-C must not cut the report short
            close_progress_bars()
            note = on_interrupt() if on_interrupt is not None else "interrupted"
            print(f"\n{note}", file=sys.stderr)
        return exit_status(exc)

    try:
        with sigterm_as_interrupt(), interrupts_recorded():
            status = body()
        if _lost:  # a Ctrl-C that a ctypes callback swallowed, and the body ended before it landed
            return interrupted(_lost[-1])
        return status
    except KeyboardInterrupt as exc:
        return interrupted(exc)
    except BrokenPipeError:  # `tool | head`: the reader left; not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        except OSError:  # pragma: no cover
            pass
        return 0
    except Exception as exc:  # noqa: BLE001 - sorted into expected (one line) and bugs below
        if _received:  # the interrupt was turned into another error on its way out
            return interrupted(_received[-1])
        msg = error_message(exc)
        if msg is None:
            raise
        close_progress_bars()
        print(f"error: {msg}", file=sys.stderr)
        return EXIT_ERROR


def close_progress_bars() -> None:
    """Close every open tqdm bar now, so the error line or interruption note is the last
    thing printed (an abandoned bar was redrawn after it when garbage-collected)."""
    std = sys.modules.get("tqdm.std")  # only if a tool drew one
    if std is None:
        return
    for bar in list(getattr(std.tqdm, "_instances", ())):
        try:
            bar.close()
        except Exception:  # noqa: BLE001 - a bar that cannot draw is no reason to fail  # pragma: no cover
            pass


_saved_hooks: list = []


def quiet_interrupts_while_importing() -> None:
    """Until :func:`restore_excepthook`: a Ctrl-C that stops the program during its imports
    (numpy, numba, ... take seconds) prints ``interrupted`` instead of a traceback. The
    packages call this first and restore at their end, so an import that finishes leaves
    ``sys.excepthook`` as it was."""
    previous = sys.excepthook

    def hook(tp, value, tb):
        if issubclass(tp, KeyboardInterrupt):
            print("\ninterrupted", file=sys.stderr)
        else:
            previous(tp, value, tb)

    _saved_hooks.append(previous)
    sys.excepthook = hook


def restore_excepthook() -> None:
    if _saved_hooks:
        sys.excepthook = _saved_hooks.pop()


def check_output_folder(path, option: str) -> None:
    """Refuse, before any work, an output folder that is a file or lies under a file."""
    from pathlib import Path
    path = Path(path)
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise CliError(f"{option} {path}: {p} is a file, not a folder")
            if not os.access(p, os.W_OK | os.X_OK):
                raise CliError(f"{option} {path}: {p} is not writable (permission denied)")
            return


def check_output_file(path, option: str) -> None:
    """Refuse, before any work, an output file that is a folder or whose folder cannot be
    made or written."""
    from pathlib import Path
    path = Path(path)
    if path.is_dir():
        raise CliError(f"{option} {path}: is a folder; give a file name")
    check_output_folder(path.parent, option)


def main(parser: argparse.ArgumentParser, argv: list[str] | None,
         body: Callable[[argparse.Namespace], int],
         on_interrupt: Callable[[argparse.Namespace], str] | None = None) -> int:
    """A tool's ``main``: parse ``argv`` (a bad argument is argparse's one line, returned as 2;
    ``--help`` returns 0), then :func:`run` ``body(args)``. Always returns the exit status."""
    restore_excepthook()  # the imports are done (see quiet_interrupts_while_importing)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_ERROR)
    args.explicit = explicit_options(parser, argv)
    return run(lambda: body(args), None if on_interrupt is None else lambda: on_interrupt(args))


def explicit_options(parser: argparse.ArgumentParser, argv: list[str] | None) -> frozenset:
    """The ``dest`` names of the options ``argv`` gives explicitly (not left at a default), for
    tools whose defaults depend on other options (per-cell settings yield to the user's)."""
    saved = [(a, a.default) for a in parser._actions]
    saved_defaults = dict(parser._defaults)
    try:
        for a, _ in saved:
            a.default = argparse.SUPPRESS
        parser._defaults.clear()
        ns, _ = parser.parse_known_args(argv)
    except SystemExit:  # pragma: no cover - argv already parsed once without error
        return frozenset()
    finally:
        for a, d in saved:
            a.default = d
        parser._defaults.update(saved_defaults)
    return frozenset(vars(ns))


# --- argparse type= validators (argparse prefixes "argument --name: ") -------------------------
def _describe_range(what: str, low, high) -> str:
    if low is not None and high is not None:
        return f"{what} in [{low}, {high}]"
    if low is not None:
        return f"{what} >= {low}"
    if high is not None:
        return f"{what} <= {high}"
    return what


def int_range(low: int | None = None, high: int | None = None, note: str = "") -> Callable:
    """An argparse ``type=`` that accepts an integer in ``[low, high]`` (either end open with
    ``None``); otherwise argparse prints ``error: argument --x: expected an integer ..., got 'v'``
    and exits 2. ``note`` is appended to the message (e.g. what 0 means)."""
    want = _describe_range("an integer", low, high) + (f" ({note})" if note else "")

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return value

    parse.__name__ = "int"
    return parse


def float_range(low: float | None = None, high: float | None = None,
                low_open: bool = False) -> Callable:
    """An argparse ``type=`` for a finite number in ``[low, high]`` (``(low, high]`` with
    ``low_open``)."""
    want = _describe_range("a finite number", low, high)
    if low_open and low is not None:
        want = want.replace(f">= {low}", f"> {low}").replace(f"[{low},", f"({low},")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        bad_low = low is not None and (value <= low if low_open else value < low)
        if not math.isfinite(value) or bad_low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return value

    parse.__name__ = "float"
    return parse


def out_path(text: str):
    """An argparse ``type=`` for an output folder or file: a ``Path``, refusing an empty name
    (``--out ""`` would write into, and clean stale temporaries of, the current folder)."""
    from pathlib import Path
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder name, got {text!r} (to use the "
                                         f"current folder, say '.')")
    return Path(text)


out_path.__name__ = "path"
