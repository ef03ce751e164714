"""Run a grid of training runs and of evaluations of their policies as Ray tasks.

    python -m crane_mjx.grid experiments/grid/example.toml              # a local Ray on this machine
    python -m crane_mjx.grid GRID.toml --address auto                     # join the cluster of this node
    python -m crane_mjx.grid GRID.toml --address 10.0.0.5:6379 --out /shared/grids/x
    python -m crane_mjx.grid GRID.toml --dry-run                          # the runs and their commands

The grid file (TOML; ``crane_mjx.cluster.spec`` documents its keys) names the training flags every run
shares, the axes whose product gives the runs (variant, seed, preset, backend, budget, env overrides), and
the evaluations of each run's best policy (the study's paired episodes, per condition, with the nominal
controller beside it).  Each run writes the folder ``crane_mjx.train`` writes, into ``<out>/runs/<name>``;
each evaluation ``crane_mjx.evaluate``'s JSON into ``<out>/studies``; ``<out>/summary.{md,json}`` (one row per
run) is rewritten as results come in.  The same command continues a stopped grid: finished runs and current
evaluations are skipped, started runs resume from their last checkpoint.  Needs ``pip install -e '.[grid]'``.
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import sys

from crane_mjx import cli, files
from crane_mjx.errors import UserError


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.grid", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("grid", type=pathlib.Path, help="the grid file (TOML)")
    p.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster: 'auto' (the cluster of this node) or HOST:PORT (default: start a local "
        "Ray on this machine for the grid)",
    )
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all of them)")
    p.add_argument("--out", type=pathlib.Path, default=None, help="the grid's folder (default: the file's grid.out)")
    p.add_argument("--status-every", type=float, default=30.0, help="seconds between status lines (default 30)")
    p.add_argument("--dry-run", action="store_true", help="print the runs and evaluations and their commands")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.num_cpus is not None and args.num_cpus < 1:
            raise UserError(f"--num-cpus must be >= 1, got {args.num_cpus}")
        if args.num_cpus is not None and args.address is not None:
            raise UserError("--num-cpus sizes a local Ray; a cluster given by --address has its own CPUs")
        if not args.status_every > 0:
            raise UserError(f"--status-every must be > 0, got {args.status_every}")
        from crane_mjx.cluster import spec, tasks

        grid = spec.load(args.grid, args.out)
        lock = files.FolderLock(grid.out, "grid")  # one grid process per grid folder
        lock.check()
        spec.check_started_runs(grid)
        if args.dry_run:
            for job in grid.trains:
                print(f"{job.name} [{tasks.train_state(job)}]: {shlex.join(tasks.train_command(job)[1:])}")
            for job in grid.studies:
                state = "current" if tasks.study_current(job) else "to run"
                print(f"{job.name} [{state}]: {shlex.join(tasks.study_command(job, job.json)[1:])}")
            return 0
        from crane_mjx.cluster import runner

        runner.import_ray()
        lock.acquire()  # after the checks: a refused grid writes nothing
        return runner.run(grid, args.address, args.num_cpus, args.status_every)
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
