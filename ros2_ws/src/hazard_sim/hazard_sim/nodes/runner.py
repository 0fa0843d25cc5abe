"""The one ``main()`` every node uses (the ros2/demos pattern): spin until Ctrl-C or an external
shutdown and exit 0 with no traceback; a bad parameter or input file exits 2 with one line
naming it."""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def spin_node(make_node: Callable[[], Node], name: str, args=None,
              errors: tuple[type[BaseException], ...] = (ParameterException, ValueError)) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
