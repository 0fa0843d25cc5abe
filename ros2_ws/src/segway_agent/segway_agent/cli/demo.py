"""``segway_agent demo``: the main job. The whole graph on the default scenario, shown as it runs.

    ros2 run segway_agent demo                      # under ROS
    python -m segway_agent.cli.demo --fail-at 12        # with the project venv and overlay

Starts the world (lockstep by default), the observation station and the agent in this process
on one executor; they talk over real topics. The sensors fail at ``--fail-at`` (and come back at
``--restore-at``, if given). Prints an ASCII view of map, flood and robot (the report's symbols;
``R`` robot, ``S`` safe zone) with the phase, then the phase timeline and the outcome, and
writes a GIF of the run. Exit code 0 when the episode ran to its end (whatever the outcome).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from hazard_sim import render
from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.generator import DENSITIES

CLEAR = "\x1b[H\x1b[2J"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--density", choices=sorted(DENSITIES), default="sparse")
    ap.add_argument("--map-index", type=int, default=0)
    ap.add_argument("--flood", choices=list(FLOOD_TYPES), default="A")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--pair", type=int, default=0, help="standard pair index 0-99 (default 0)")
    ap.add_argument("--fail-at", type=int, default=12, help="tick at which the sensors fail (default 12)")
    ap.add_argument("--restore-at", type=int, help="tick at which they come back (default: never)")
    ap.add_argument("--qtable", default="", help="Q-table for Insurance (default: the shipped one)")
    ap.add_argument("--realtime", action="store_true", help="real-time world instead of lockstep")
    ap.add_argument("--tick-rate", type=float, default=10.0, help="real-time ticks per second")
    ap.add_argument("--show-every", type=int, default=0,
                    help="print the view every N ticks (default: every tick on a terminal, else 6)")
    ap.add_argument("--fps", type=float, default=8.0,
                    help="on a terminal, views per second to pace the run at (0 = as fast as it "
                         "runs; output to a pipe or file is never paced)")
    ap.add_argument("--gif", type=Path, default=Path("out/demo.gif"))
    ap.add_argument("--timeout", type=float, default=300.0, help="wall-clock limit [s]")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy

    from ..nodes.graph import run_graph

    tty = sys.stdout.isatty()
    every = args.show_every or (1 if tty else 6)
    state = {"phase": "PERCEPTION", "last": None}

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

    rclpy.init()
    try:
        rec = run_graph(
            world={"size": args.size, "density": args.density, "map_index": args.map_index,
                   "flood_type": args.flood, "seed": args.seed, "pair_index": args.pair,
                   "lockstep": not args.realtime, "tick_rate": args.tick_rate},
            agent={"qtable": args.qtable}, fail_at=args.fail_at, restore_at=args.restore_at,
            timeout=args.timeout, record_frames=True, on_tick=show)
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    finally:
        rclpy.try_shutdown()

    drv = state.get("driver")
    if drv is not None and state.get("shown") != rec.ticks:
        show(drv, rec.ticks, final=True)
    print("\nphase timeline:")
    for tick, frm, to, reason in rec.phases:
        arrow = to if frm == to else f"{frm} -> {to}"
        print(f"  tick {tick:4d}  {arrow:<26} {reason}")
    print(f"outcome: {rec.outcome} after {rec.ticks} ticks ({rec.outcome_reason})")
    if rec.frames:
        path = render.save_gif(rec.frames, args.gif, fps=8)
        print(f"wrote {path} ({len(rec.frames)} frames)")
    if rec.outcome == "RUNNING":
        print(f"error: the episode did not end within {args.timeout:.0f} s", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
