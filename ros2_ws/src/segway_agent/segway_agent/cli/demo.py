"""``segway_agent demo``: the main job. The whole graph on the default scenario, shown as it runs.

    ros2 run segway_agent demo                                  # under ROS
    python -m segway_agent.cli.demo --fail-at 12                # with the project venv and overlay
    python -m segway_agent.cli.demo --flood-type E --flood-speed 0.5 --record out/episode.mcap

Starts the world (lockstep by default), the observation station and the agent in this process
on one executor; they talk over real topics. The sensors fail at ``--fail-at`` (and come back at
``--restore-at``, if given). Prints an ASCII view of map, flood and robot (the report's symbols;
``R`` robot, ``S`` safe zone) with the phase, then the phase timeline and the outcome, and
writes a GIF of the run; ``--record`` also writes every topic as an MCAP bag (``ros2 bag info``,
``ros2 bag play``, Foxglove). The scenario options are the scenario settings of every tool
(``hazard_sim.scenario``), the parameters of the same names on the nodes. ROS arguments go
after ``--ros-args``. Exit code 0 when the episode ran to its end (whatever the outcome) or on
Ctrl-C, 1 if it did not end within ``--timeout``, 2 on a bad option.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any
from pathlib import Path

from hazard_sim import render, runs, scenario
from hazard_sim.nodes.common.declarations import WORLD

CLEAR = "\x1b[H\x1b[2J"
GROUPS = ("map", "flood", "sensors", "episode")  # rewards do not matter to a played episode
STATION_SETTINGS = ("regions", "forecast")
WORLD_SETTINGS = {s.name: s for s in WORLD}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    scenario.add_arguments(ap, GROUPS)
    g = ap.add_argument_group("episode draw and operator")
    # the world node's own declarations (range, help; a demo default says why it differs)
    runs.add_argument(g, WORLD_SETTINGS["seed"], "demo")
    runs.add_argument(g, WORLD_SETTINGS["pair_index"], "demo", dest="pair_index")
    g.add_argument("--fail-at", type=int, default=12, help="tick at which the sensors fail (default 12)")
    g.add_argument("--restore-at", type=int, help="tick at which they come back (default: never)")
    g.add_argument("--qtable", default="", help="Q-table for Insurance (default: the shipped one)")
    g = ap.add_argument_group("running and output")
    g.add_argument("--realtime", action="store_true", help="real-time world instead of lockstep")
    runs.add_argument(g, WORLD_SETTINGS["tick_rate"], "demo", dest="tick_rate")
    g.add_argument("--show-every", type=int, default=0,
                   help="print the view every N ticks (default: every tick on a terminal, else 6)")
    g.add_argument("--fps", type=float, default=8.0,
                   help="on a terminal, views per second to pace the run at (0 = as fast as it "
                        "runs; output to a pipe or file is never paced)")
    g.add_argument("--gif", type=Path, default=Path("out/demo.gif"), help="GIF of the run (default out/demo.gif)")
    g.add_argument("--record", type=Path, metavar="BAG.mcap",
                   help="also record every topic of the graph to this MCAP bag")
    g.add_argument("--timeout", type=float, default=300.0, help="wall-clock limit [s] (default 300)")
    return ap


def node_parameters(args: argparse.Namespace) -> tuple[dict, dict, dict]:
    """(world, station, agent) parameters from the parsed options."""
    sc = scenario.from_args(args)  # validated: a bad value names the option
    chosen = {n: getattr(sc, n) for n in scenario.SETTINGS if scenario.SETTINGS[n].group in GROUPS}
    world = {n: v for n, v in chosen.items() if n not in STATION_SETTINGS}
    world.update(seed=args.seed, pair_index=args.pair_index, lockstep=not args.realtime,
                 tick_rate=args.tick_rate)
    station = {n: chosen[n] for n in STATION_SETTINGS}
    return world, station, {"qtable": args.qtable}


def main(argv: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    full = list(sys.argv if argv is None else ["demo", *argv])
    ap = build_parser()
    args = ap.parse_args(remove_ros_args(full)[1:])
    try:
        world, station, agent = node_parameters(args)
    except ValueError as exc:
        ap.error(str(exc))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy

    from ..nodes.graph import run_graph

    tty = sys.stdout.isatty()
    every = args.show_every or (1 if tty else 6)
    state: dict[str, Any] = {"phase": "PERCEPTION", "last": None}

    def show(driver, tick: int, final: bool = False) -> None:
        state["driver"] = driver
        phases = driver.record.phases
        phase = phases[-1][2] if phases else "PERCEPTION"
        changed = phase != state["phase"]
        state["phase"] = phase
        if tick % every and not changed and not final:
            return
        state["shown"] = tick
        codes = driver.codes()
        if codes is None:
            return
        view = render.ansi(codes, driver.safe, driver.agent_cell)
        head = f"tick {tick:4d}  phase {phase:<10}  robot {driver.agent_cell}"
        if phase == "INSURANCE":
            head += "  (sensors failed: Double-Q on proximity, sonar, station)"
        sys.stdout.write((CLEAR if tty else "\n") + head + "\n" + view)
        sys.stdout.flush()
        if tty and args.fps > 0 and not final:
            time.sleep(1.0 / args.fps)  # the operator's pause: a lockstep graph simply waits

    from hazard_sim.nodes.common.runner import StopFlag, quiet_exit

    flag = StopFlag().install()  # Ctrl-C ends the run (and prints what ran); more change nothing
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)  # the flag stops it
    try:
        rec = run_graph(world=world, station=station, agent=agent, fail_at=args.fail_at,
                        restore_at=args.restore_at, timeout=args.timeout, record_frames=True,
                        on_tick=show, record=str(args.record) if args.record else None,
                        stop=lambda: flag.stopping)
    except KeyboardInterrupt:  # before the graph was up
        print("\ninterrupted", file=sys.stderr)
        return 0
    finally:
        rclpy.try_shutdown()
        quiet_exit()  # see hazard_sim.nodes.common.runner

    drv = state.get("driver")
    if drv is not None and state.get("shown") != rec.ticks and not rec.interrupted:
        show(drv, rec.ticks, final=True)
    print("\nphase timeline:")
    for tick, frm, to, reason in rec.phases:
        arrow = to if frm == to else f"{frm} -> {to}"
        print(f"  tick {tick:4d}  {arrow:<26} {reason}")
    if rec.interrupted:
        print(f"interrupted at tick {rec.ticks} (outcome so far: {rec.outcome})")
    else:
        print(f"outcome: {rec.outcome} after {rec.ticks} ticks ({rec.outcome_reason})")
    if rec.frames:
        path = render.save_gif(rec.frames, args.gif, fps=8)
        print(f"wrote {path} ({len(rec.frames)} frames)")
    if rec.bag is not None:
        n = sum(rec.bag["messages"].values())
        print(f"wrote {rec.bag['path']} ({n} messages on {len(rec.bag['messages'])} topics; "
              f"ros2 bag info {rec.bag['path']})")
    if rec.outcome == "RUNNING" and not rec.interrupted:
        print(f"error: the episode did not end within {args.timeout:.0f} s", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
