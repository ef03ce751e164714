"""Copy a trained run's deployable part into a small folder that ``crane_mjx.learn.policy.load`` reads.

    python -m crane_mjx.export runs/gpu/tracking_rrl experiments/policies/tracking_rrl --hardware "one NVIDIA H100"
    python -m crane_mjx.export --format onnx experiments/policies/tracking_rrl --out deploy/tracking_rrl

Copies config.json, the best checkpoint (and the last one, if different), best.json, train_summary.json,
training_curve.png, init_from.json (a run started from another's parameters) and the TensorBoard events,
and writes policy_io.json / policy_io.md (every observation and action element with its unit, frame and
source: ``crane_mjx.learn.policy_io``) and POLICY.md: which checkpoint, its eval success, env steps,
wall-clock, steps/s, hardware, the training command and what the run started from.  The parameters are not
touched: the exported folder loads bit-for-bit what the run saved.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys

from crane_mjx import cli, files
from crane_mjx.errors import UserError
from crane_mjx.learn import checkpoint, policy_io
from crane_mjx.learn.curves import time_to_train
from crane_mjx.provenance import command_line, git_commit

EXTRA_FILES = ("train_summary.json", "training_curve.png", checkpoint.INIT_FROM_FILE)


def _time_to_train_line(history: list[dict]) -> str:
    """One line of POLICY.md: the crane_mjx.curves measures (wall-clock including compilation)."""
    if len(history) < 2:
        return "n/a (fewer than two evaluations)"
    t = time_to_train(history)

    def reach(r):
        return "never" if r["wall_time_s"] is None else f"{r['wall_time_s'] / 60:.1f} min (step {r['step']:,d})"

    few = "" if t["enough_evaluations"] else ", too few for a plateau"
    return (
        f"plateau {100 * t['plateau']:.1f} % (mean of the last {t['plateau_evaluations']} evaluations{few}); "
        f"90 % of it after {reach(t['of_plateau'])}, 90 % of the gain over the initial "
        f"{100 * t['initial_success']:.1f} % after {reach(t['of_gain'])} (`crane_mjx.curves`)"
    )


def export(run: pathlib.Path, dest: pathlib.Path, hardware: str) -> pathlib.Path:
    best, last = checkpoint.best_step(run), checkpoint.latest_step(run)
    if best is None or last is None:
        raise checkpoint.CheckpointError(f"{run} holds no complete checkpoint")
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "checkpoints").mkdir(parents=True)
    shutil.copy2(run / checkpoint.CONFIG_FILE, dest / checkpoint.CONFIG_FILE)
    for step in sorted({best, last}):
        shutil.copytree(checkpoint.checkpoint_dir(run) / str(step), checkpoint.checkpoint_dir(dest) / str(step))
    shutil.copy2(checkpoint.checkpoint_dir(run) / checkpoint.BEST_FILE, checkpoint.checkpoint_dir(dest))
    for name in EXTRA_FILES:
        if (run / name).is_file():
            shutil.copy2(run / name, dest / name)
    if (run / "tb").is_dir():
        shutil.copytree(run / "tb", dest / "tb")
    summary = (
        files.read_json_dict(run / "train_summary.json", "training summary")
        if (run / "train_summary.json").is_file()
        else {}
    )
    history = summary.get("history", [])
    meta = files.read_json_dict(
        checkpoint.checkpoint_dir(run) / str(best) / checkpoint.META_FILE, "checkpoint metadata"
    )
    rows = "\n".join(
        f"| {h['step']:,d} | {100 * (h['success'] or 0):.1f} | {h['return'] or 0:.1f} | "
        f"{h['wall_time_s']:.0f} | {h['sps']:.0f} |"
        for h in history
    )
    success = meta.get("metrics", {}).get("eval/episode_success_at_done")
    init_path = run / checkpoint.INIT_FROM_FILE
    init = files.read_json_dict(init_path, "initialisation marker") if init_path.is_file() else None
    start = (
        "the zero residual"
        if init is None
        else f"the parameters of `{init['run']}` step {init['step']:,d} (`--init-from`)"
    )
    text = f"""# {summary.get("variant", run.name)}

Exported from `{run}` by `{command_line("crane_mjx.export", [run, dest, "--hardware", hardware])}`.

* hardware: {hardware} (JAX device `{summary.get("device", "?")}`, jax {summary.get("jax", "?")})
* checkpoint used by `crane_mjx.learn.policy.load` (best eval success): step {best:,d}
  (eval success {"n/a" if success is None else f"{100 * success:.1f} %"}); last checkpoint: step {last:,d}
* env steps trained: {summary.get("env_steps", last):,d}; wall-clock in total
  {summary.get("wall_time_s_total") or 0:.0f} s (including compilation and evaluations)
* time-to-train: {_time_to_train_line(history)}
* training command (last run): `{summary.get("command", "?")}`
* started from: {start}

Training evaluations (deterministic policy, Brax eval envs of the run's config):

| env steps | eval success (%) | eval return | wall-clock (s) | steps/s (that run) |
|---|---|---|---|---|
{rows}
"""
    files.write_text(dest / "POLICY.md", text)
    policy_io.write(dest, policy_io.describe(checkpoint.read_config(run), step=best, commit=git_commit()))
    return dest


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.export", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("run", type=pathlib.Path, help="run directory (with config.json and checkpoints/)")
    p.add_argument("dest", type=pathlib.Path, nargs="?", default=None, help="destination folder (replaced if there)")
    p.add_argument("--out", type=pathlib.Path, default=None, help="destination folder (the same as DEST)")
    p.add_argument(
        "--format",
        choices=("folder", "onnx"),
        default="folder",
        help="folder: the run's best (and last) checkpoint for crane_mjx.learn.policy.load (default); onnx: "
        "policy.onnx + policy_io.json/.md for crane_mjx.deploy (crane_mjx.learn.onnx_export)",
    )
    p.add_argument("--hardware", default=None, help="what trained it, e.g. 'one NVIDIA H100 80GB' (folder format)")
    args = p.parse_args(argv)
    dest = args.out or args.dest
    if dest is None or (args.out is not None and args.dest is not None and args.out != args.dest):
        p.error("give the destination once, as DEST or --out")
    if args.format == "folder" and args.hardware is None:
        p.error("--hardware is required for --format folder")
    try:
        lock = files.FolderLock(dest.parent, "export folder").acquire()  # one exporter per folder  # noqa: F841
        if args.format == "onnx":  # a run, its checkpoints/ or one <step>/ (crane_mjx.learn.policy.load)
            from crane_mjx.learn.onnx_export import export_onnx

            print(export_onnx(args.run, dest))
        else:
            if not (args.run / checkpoint.CONFIG_FILE).is_file():
                raise checkpoint.CheckpointError(f"{args.run} is not a run directory (no {checkpoint.CONFIG_FILE})")
            print(export(args.run, dest, args.hardware))
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
