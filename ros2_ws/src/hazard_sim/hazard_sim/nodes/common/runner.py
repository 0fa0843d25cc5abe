"""The one ``main()`` every node uses (the ros2/demos pattern, hardened for ``ros2 launch``).

* ``--help`` / ``-h`` (before ``--ros-args``) prints the node's help and parameters and exits 0
  without starting anything; another non-ROS argument exits 2 naming it.
* Ctrl-C exits 0 with no traceback, also under ``ros2 launch``: a terminal's Ctrl-C sends
  SIGINT to the whole process group and launch forwards a second one while the node is already
  cleaning up. The first SIGINT stops spinning; later ones (and SIGTERM) are ignored during the
  clean-up. An external shutdown (SIGTERM through rclpy) exits 0 too.
* A bad parameter, input file or ``--ros-args`` exits 2 with one line naming it.
"""

from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args


class _Stop:
    """SIGINT handler: the first one raises KeyboardInterrupt, later ones are ignored."""

    def __init__(self) -> None:
        self.stopping = False

    def __call__(self, signum, frame) -> None:
        if self.stopping:
            return
        self.stopping = True
        raise KeyboardInterrupt


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def spin_node(make_node: Callable[[], Node], name: str, args=None,
              errors: tuple[type[BaseException], ...] = (ParameterException, ValueError),
              help: str = "") -> int:
    """Run one node until Ctrl-C or shutdown. ``name`` prefixes error lines; ``help`` is what
    ``--help`` prints. Returns the exit code."""
    argv = list(sys.argv if args is None else args)
    rest = remove_ros_args(argv)[1:]
    if any(a in ("-h", "--help") for a in rest):
        print(help or f"{name}: a node of the hazard-relocation graph")
        return 0
    if rest:
        print(f"{name}: unknown argument(s) {' '.join(rest)!r} (parameters go after --ros-args: "
              f"--ros-args -p name:=value; see --help)", file=sys.stderr)
        return 2
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)  # rclpy's handler chains to this one
    node = None
    code = 0
    try:
        try:
            rclpy.init(args=argv)
        except rclpy._rclpy_pybind11.RCLError as exc:  # e.g. -p frame_id:= (no value)
            print(f"{name}: bad ROS arguments: {_first_line(exc)}", file=sys.stderr)
            return 2
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f"{name}: {_first_line(exc)}", file=sys.stderr)
        code = 2
    finally:
        stop.stopping = True  # from here on a SIGINT changes nothing
        old_term = signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        except KeyboardInterrupt:  # pragma: no cover - the handler no longer raises
            pass
        finally:
            signal.signal(signal.SIGTERM, old_term)
            # SIGINT stays ignored: a late one from launch must not raise during interpreter exit
    return code
