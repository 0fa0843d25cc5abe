"""The one ``main()`` every node uses (the ros2/demos pattern, hardened for ``ros2 launch``).

* ``--help`` / ``-h`` (before ``--ros-args``) prints the node's help and parameters and exits 0
  without starting anything; another non-ROS argument exits 2 naming it.
* Ctrl-C exits 0 with no traceback, promptly (the process skips Python's finalization once
  the node is shut down), also under ``ros2 launch``: a terminal's Ctrl-C sends
  SIGINT to the whole process group and launch forwards a second one while the node is already
  cleaning up. SIGINT and SIGTERM only set a flag, checked between callbacks: no KeyboardInterrupt
  in the middle of rclpy's C++ calls (where it turns into a RuntimeError), and no context shut
  down under a running callback (rclpy's own handlers, turned off, would do that). Later
  signals are ignored during the clean-up and while the interpreter
  exits (SIG_IGN, which Python's finalization keeps; a Python handler would be reset to the
  default, and the second SIGINT would kill the process with -2).
* Stopping is bounded (:func:`exit_after`): a node process that has not exited
  ``CLEANUP_LIMIT`` seconds after the first signal (seen once, under load, with six nodes
  stopping at the same moment) prints where each thread stands and exits anyway.
* A bad parameter, input file or ``--ros-args`` exits 2 with one line naming it.
"""

from __future__ import annotations

import ctypes
import faulthandler
import os
import re
import signal
import sys
import threading
import time
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args


CLEANUP_LIMIT = 5.0  # [s] a stopping node's clean-up may take before the process exits anyway


def _arm_native_exit(seconds: float, code: int) -> bool:
    """Arm a POSIX timer whose expiry calls libc's ``_exit(code)`` on a thread of its own,
    outside Python (``timer_create`` with ``SIGEV_THREAD``, Linux / glibc): it fires even while
    the main thread holds the GIL in a C call that never returns. False where it cannot be
    armed."""
    try:
        proc = ctypes.CDLL(None, use_errno=True)  # the process's own symbols: libc's
        timers = proc if hasattr(proc, "timer_create") else ctypes.CDLL("librt.so.1")  # < 2.34

        class Sigevent(ctypes.Structure):  # glibc's struct sigevent, 64 bytes
            _fields_ = [("value", ctypes.c_void_p), ("signo", ctypes.c_int),
                        ("notify", ctypes.c_int), ("function", ctypes.c_void_p),
                        ("attributes", ctypes.c_void_p), ("pad", ctypes.c_byte * 32)]

        class Timespec(ctypes.Structure):
            _fields_ = [("sec", ctypes.c_long), ("nsec", ctypes.c_long)]

        class Itimerspec(ctypes.Structure):
            _fields_ = [("interval", Timespec), ("value", Timespec)]

        exit_fn = ctypes.cast(proc._exit, ctypes.c_void_p).value
        # SIGEV_THREAD (2): the timer calls function(value) on a new thread; value -> _exit's int
        event = Sigevent(value=code, notify=2, function=exit_fn)
        timer = ctypes.c_void_p()
        if timers.timer_create(1, ctypes.byref(event), ctypes.byref(timer)) != 0:  # MONOTONIC
            return False
        whole = int(seconds)
        spec = Itimerspec(value=Timespec(whole, int((seconds - whole) * 1e9)))
        return timers.timer_settime(timer, 0, ctypes.byref(spec), None) == 0
    except (OSError, AttributeError, ValueError, TypeError):
        return False


def exit_after(seconds: float, code: int) -> None:
    """Bound what is left of the process: after ``seconds`` print a warning and every thread's
    stack to stderr and ``os._exit(code)``. A daemon thread does it. Should the main thread
    hold the GIL in a call that never returns (a DDS participant's tear-down inside rclpy's
    ``destroy_node`` did, in CI), that thread never runs: then faulthandler (which needs no
    GIL) prints every stack half a second later and a native timer (:func:`_arm_native_exit`)
    exits with ``code`` half a second after that. Where no native timer can be armed,
    faulthandler exits with 1 after twice the time."""
    if _arm_native_exit(seconds + 1.0, code):
        faulthandler.dump_traceback_later(seconds + 0.5, exit=False)
    else:  # pragma: no cover - Linux with glibc arms the timer
        faulthandler.dump_traceback_later(2 * seconds, exit=True)

    def watchdog() -> None:
        time.sleep(seconds)
        sys.stderr.write(f"clean-up did not finish in {seconds:g} s; exiting anyway. "
                         f"Where it stood:\n")
        sys.stderr.flush()
        faulthandler.dump_traceback(all_threads=True)
        os._exit(code)

    threading.Thread(target=watchdog, name="exit_after", daemon=True).start()


class StopFlag:
    """SIGINT/SIGTERM handler that only records the request (with rclpy's own handlers off:
    ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``). With ``bound`` [s], the
    first signal also arms :func:`exit_after` (exit code 0): what is left of the process, the
    callback under way and the clean-up, then has that long."""

    def __init__(self, bound: float | None = None) -> None:
        self.stopping = False
        self.bound = bound

    def __call__(self, signum=None, frame=None) -> None:
        first = not self.stopping
        self.stopping = True  # first: the request stands whatever arming the watchdog does
        if first and self.bound is not None:
            try:
                exit_after(self.bound, 0)
            except (OSError, ValueError, AttributeError):  # no usable stderr: no watchdog
                pass

    def install(self) -> "StopFlag":
        signal.signal(signal.SIGINT, self)
        signal.signal(signal.SIGTERM, self)
        return self


def quiet_exit() -> None:
    """Ignore SIGINT/SIGTERM from here on (kept through interpreter finalization)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def plain(text: str) -> str:
    """Help text for a terminal: the docstrings' reStructuredText markup dropped
    (````map```` -> ``map``, ``:mod:`segway_agent.phases``` -> ``segway_agent.phases``,
    ``:class:`~a.B``` -> ``B``), table rules and code-block ``::`` kept readable."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: m.group(1).split(".")[-1]
                  if m.group(0).count("~") else m.group(1), text)
    text = re.sub(r"``([^`]+)``(?=  )", r"\1    ", text)  # a table cell keeps its width
    text = re.sub(r"``([^`]+)``", r"\1", text)
    text = re.sub(r"(\S)::\n", r"\1:\n", text)
    return text


def _first_line(exc: BaseException) -> str:
    """One line for the user: rcl's and rclpy's wrappers around the reason dropped."""
    text = str(exc).strip().splitlines()
    line = text[0] if text else type(exc).__name__
    line = re.sub(r"^Failed to parse ROS arguments: ", "", line)
    line = re.sub(r"\. Error: .*$", "", line)  # rcl's "error not set, at arguments.c:352"
    m = re.match(r"Invalid parameter value \((.*)\) for parameter\. Reason: (.*): (\w+)$", line)
    if m:  # rclpy's InvalidParameterValueException
        line = m.group(2)
    return line


def spin_node(make_node: Callable[[], Node], name: str, args=None,
              errors: tuple[type[BaseException], ...] = (ParameterException, ValueError),
              help: str = "") -> int:
    """Run one node until Ctrl-C or shutdown. ``name`` prefixes error lines; ``help`` is what
    ``--help`` prints. Returns the exit code."""
    argv = list(sys.argv if args is None else args)
    try:
        rest = remove_ros_args(argv)[1:]
    except rclpy._rclpy_pybind11.RCLError as exc:  # e.g. -p frame_id:= (no value)
        print(f"{name}: bad ROS arguments: {_first_line(exc)} (write -p name:=value)",
              file=sys.stderr)
        return 2
    if any(a in ("-h", "--help") for a in rest):
        try:
            print(plain(help) if help else f"{name}: a node of the hazard-relocation graph")
            sys.stdout.flush()
        except BrokenPipeError:  # --help | head
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if rest:
        print(f"{name}: unknown argument(s) {' '.join(rest)!r} (parameters go after --ros-args: "
              f"--ros-args -p name:=value; see --help)", file=sys.stderr)
        return 2
    stop = StopFlag(CLEANUP_LIMIT if args is None else None).install()
    node = None
    executor = None
    code = 0
    try:
        try:
            # rclpy's own handlers would shut the context down under a running callback (its
            # next publish then raises); the flag ends the loop between callbacks instead
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except rclpy._rclpy_pybind11.RCLError as exc:  # e.g. -p frame_id:= (no value)
            print(f"{name}: bad ROS arguments: {_first_line(exc)}", file=sys.stderr)
            return 2
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.stopping and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        what = "bad parameter: " if isinstance(exc, ParameterException) else ""
        print(f"{name}: {what}{_first_line(exc)}", file=sys.stderr)
        code = 2
    finally:
        quiet_exit()  # a forwarded SIGINT during the clean-up or the exit changes nothing
        try:
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        except KeyboardInterrupt:  # pragma: no cover - nothing raises it any more
            pass
        if args is None and stop.stopping:
            # Ctrl-C of a node process: everything is shut down and nothing is left to write,
            # so skip the interpreter's finalization (numpy, rclpy's extension objects), which
            # took most of the time to exit
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    return code
