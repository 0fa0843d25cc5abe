"""Command-line tools of the engine: ``python -m hazard_sim <command>`` (or ``hazard_tool``).

Commands:
  generate   write a generated (or benchmark) map in the text format
  show       print a map, optionally with a flood at a given tick
  replay     run one episode with an engine policy, print it, write a GIF / PNG frames
  figure     draw a map with each flood type side by side (the README picture)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from . import build, render, runs, scenario
from .clierrors import check_output_file, check_output_folder, float_range, int_range
from .clierrors import main as cli_main
from .floods import FLOOD_TYPES, FloodConfig
from .generator import benchmark_map, generate_map
from .grid import GridMap, check_playable
from .replay import flee_west, random_policy, run_episode, save_episode
from .world import HazardWorld


def _add_map_args(p: argparse.ArgumentParser) -> None:
    scenario.add_arguments(p, groups=("map",))


def _add_flood_args(p: argparse.ArgumentParser) -> None:
    scenario.add_arguments(p, groups=("flood",))


def _load_map(args) -> GridMap:
    m = build.load_map(scenario.from_args(args))
    return check_playable(m, args.map_file) if isinstance(m, GridMap) else m.map


def _flood(args) -> FloodConfig:
    return build.flood_config(scenario.from_args(args))


def cmd_generate(args) -> int:
    if args.output:
        check_output_file(args.output, "-o")
    if args.benchmark:
        gmap = benchmark_map(args.size, args.density, args.map_index).map
    else:
        gmap = generate_map(args.size, args.height, args.density, seed=args.seed)
    if args.output:
        gmap.save(args.output)
        print(f"wrote {args.output} ({gmap.width}x{gmap.height}, "
              f"{gmap.obstacle_fraction():.0%} obstacles)")
    else:
        sys.stdout.write(gmap.to_text())
    return 0


def cmd_show(args) -> int:
    gmap = _load_map(args)
    world = HazardWorld(gmap, _flood(args), max_steps=max(1, args.tick))
    world.reset(args.seed)
    for _ in range(args.tick):
        world.advance()
    sys.stdout.write(render.world_ansi(world))
    return 0


def cmd_replay(args) -> int:
    if args.gif:
        check_output_file(args.gif, "--gif")
    if args.frames:
        check_output_folder(args.frames, "--frames")
    gmap = _load_map(args)
    world = HazardWorld(gmap, _flood(args), max_steps=args.max_steps or None)
    rng = np.random.default_rng(args.seed)
    world.reset(rng)
    policy = {"random": random_policy, "flee": flee_west}[args.policy](rng)
    record = bool(args.gif or args.frames)
    ep = run_episode(world, policy, record=record, cell=args.cell)
    if not args.quiet:
        sys.stdout.write(render.world_ansi(world))
    print(f"{args.policy} policy, flood {world.flood.kind}: {ep.status.name} after {ep.ticks} ticks "
          f"(start {ep.path[0]}, end {ep.path[-1]})")
    if record:
        for path in save_episode(ep, gif=args.gif, frames_dir=args.frames, fps=args.fps)[-1:]:
            print(f"wrote {path}" + (f" and {len(ep.frames)} frames in {args.frames}" if args.frames else ""))
    return 0


def cmd_figure(args) -> int:
    from PIL import Image, ImageDraw

    check_output_file(args.output, "-o")
    gmap = _load_map(args)
    cell = max(2, 256 // max(gmap.width, gmap.height))
    rows = []
    for spread in ("euclidean", "geodesic"):
        panels = []
        for kind in FLOOD_TYPES:
            world = HazardWorld(gmap, FloodConfig(kind, spread=spread), max_steps=args.tick + 1)
            world.reset(args.seed)
            for _ in range(args.tick):
                world.advance()
            img = render.rgb(world.codes(), gmap.safe, cell=cell)
            pad = np.full((img.shape[0] + 24, img.shape[1] + 8, 3), 255, np.uint8)
            pad[20:20 + img.shape[0], 4:4 + img.shape[1]] = img
            panel = Image.fromarray(pad)
            ImageDraw.Draw(panel).text((6, 4), f"{kind}: {FLOOD_TYPES[kind]}, {spread}",
                                       fill=(0, 0, 0))
            panels.append(np.asarray(panel))
        rows.append(np.concatenate(panels, axis=1))
    render.save_png(np.concatenate(rows, axis=0), args.output)
    print(f"wrote {args.output} (tick {args.tick})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m hazard_sim", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("generate", help="write a generated or benchmark map")
    scenario.add_arguments(p, groups=("map",), skip=("map_file",))
    p.add_argument("--height", type=scenario.arg_type("size"),
                   help="height [cells] (default: the --size)")
    runs.add_argument(p, runs.SEED)
    p.add_argument("--benchmark", action="store_true", help="the benchmark map --map-index instead")
    p.add_argument("-o", "--output", type=Path, help="file to write (default: standard output)")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("show", help="print a map (with a flood at --tick)")
    _add_map_args(p)
    _add_flood_args(p)
    p.add_argument("--tick", type=int_range(0, 100_000), default=0)
    runs.add_argument(p, runs.SEED)
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("replay", help="run one episode and write a GIF")
    _add_map_args(p)
    _add_flood_args(p)
    scenario.add_arguments(p, groups=("episode",))
    p.add_argument("--policy", choices=("flee", "random"), default="flee")
    runs.add_argument(p, runs.SEED)
    p.add_argument("--gif", type=Path)
    p.add_argument("--frames", type=Path, help="folder for one PNG per tick")
    p.add_argument("--fps", type=float_range(0, 1000, low_open=True), default=8.0)
    p.add_argument("--cell", type=int_range(1, 64), help="pixels per cell")
    p.add_argument("--quiet", action="store_true", help="do not print the final grid")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("figure", help="a map with each flood type, as one PNG")
    _add_map_args(p)
    p.add_argument("--tick", type=int_range(0, 100_000), default=24)
    runs.add_argument(p, runs.SEED, "figure")
    p.add_argument("-o", "--output", type=Path, default=Path("floods.png"))
    p.set_defaults(func=cmd_figure)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 a bad argument or file or an OS error (one line naming it), 130
    on Ctrl-C (143 on SIGTERM); nothing is half-written (every file is written atomically)."""
    return cli_main(build_parser(), argv, lambda args: args.func(args),
                    lambda args: "interrupted (no file was half-written)")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
