"""Native MuJoCo C against MJX on this machine, in one run: env and training-wrapper throughput, and Brax PPO
training throughput with the ``cpu_tcp_1s`` recipe.

    python scripts/backend_speed.py --out experiments/bench/backends_cpu_2core

1. ``python -m crane_mjx.bench --backends mjx native --no-physics-only`` at batch 64 and 256 (env control steps/s, the
   training wrapper's, compile times), into ``<out>/bench.json``;
2. ``python -m crane_mjx.train --preset cpu_tcp_1s --backend B`` for ``--train-steps`` env steps with three
   evaluations, once per back-end, each in its own process with an empty compilation cache, into
   ``<out>/train_<B>/``; from its second training epoch (compiled by then) Brax's ``training/sps`` (env steps/s
   of the training epoch alone) and the wall-clock rate including its evaluation;
3. ``<out>/summary.json``: all of it with the native/MJX ratios, the command, commit and machine.

The two back-ends run one after the other on the same idle machine, so the ratios compare like with like.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
BACKENDS = ("mjx", "native")


def run(cmd: list[str], env: dict) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, env=env, check=True)


def training_rates(logdir: pathlib.Path) -> dict:
    """Rates of the run's last training epoch (the first one compiles): Brax's training/sps, and env steps per
    wall-clock second between the last two evaluations without XLA compile time (training + one evaluation)."""
    summary = json.loads((logdir / "train_summary.json").read_text())
    prev, last = summary["history"][-2], summary["history"][-1]
    meta = json.loads((logdir / "checkpoints" / str(last["step"]) / "meta.json").read_text())
    busy = (last["wall_time_s"] - prev["wall_time_s"]) - (last["compile_s_total"] - prev["compile_s_total"])
    return {
        "env_steps": last["step"],
        "epoch_steps": last["step"] - prev["step"],
        "brax_training_sps": meta["metrics"]["training/sps"],
        "epoch_with_eval_sps": (last["step"] - prev["step"]) / busy,
        "wall_time_s": summary["wall_time_s_this_run"],
        "compile_s_total": last["compile_s_total"],
        "eval_success_last": last["success"],
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument(
        "--train-steps",
        type=int,
        default=327_680,
        help="env steps per training run (default 327,680: two epochs of 5 PPO updates)",
    )
    p.add_argument("--batch-sizes", type=int, nargs="+", default=[64, 256])
    args = p.parse_args(argv)
    out = args.out if args.out.is_absolute() else ROOT / args.out
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    py = sys.executable
    cache = pathlib.Path(tempfile.mkdtemp(prefix="crane_mjx_cache_"))
    try:
        env["CRANE_MJX_CACHE"] = str(cache)  # cold: both back-ends compile everything they run
        run(
            [
                py,
                "-m",
                "crane_mjx.bench",
                "--batch-sizes",
                *map(str, args.batch_sizes),
                "--backends",
                *BACKENDS,
                "--no-physics-only",
                "--json",
                str(out / "bench.json"),
            ],
            env,
        )
        trains = {}
        for backend in BACKENDS:
            logdir = out / f"train_{backend}"
            if logdir.exists():
                shutil.rmtree(logdir)
            run(
                [
                    py,
                    "-m",
                    "crane_mjx.train",
                    "--preset",
                    "cpu_tcp_1s",
                    "--backend",
                    backend,
                    "--logdir",
                    str(logdir),
                    "--num-timesteps",
                    str(args.train_steps),
                    "--num-evals",
                    "3",
                    "--no-progress",
                ],
                env,
            )
            trains[backend] = training_rates(logdir)
            shutil.rmtree(logdir / "checkpoints")  # parameters of a 2-epoch run: nothing to keep
            shutil.rmtree(logdir / "tb", ignore_errors=True)
    finally:
        shutil.rmtree(cache, ignore_errors=True)

    from crane_mjx.provenance import environment_info, git_commit

    bench = json.loads((out / "bench.json").read_text())
    env_rows = {(r["backend"], r["batch"]): r for r in bench["env"]}
    train_rows = {(r["backend"], r["batch"]): r for r in bench["train"]}
    batches = sorted({b for _, b in env_rows})
    summary = {
        "command": "python scripts/backend_speed.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "git_commit": git_commit(),
        "environment": environment_info(),
        "env": [
            {
                "batch": b,
                **{f"{k}_control_steps_per_s": env_rows[(k, b)]["control_steps_per_s"] for k in BACKENDS},
                "ratio": env_rows[("native", b)]["control_steps_per_s"] / env_rows[("mjx", b)]["control_steps_per_s"],
                **{f"{k}_compile_s": env_rows[(k, b)]["compile_s"] for k in BACKENDS},
            }
            for b in batches
        ],
        "training_wrapper": [
            {
                "batch": b,
                **{f"{k}_control_steps_per_s": train_rows[(k, b)]["control_steps_per_s"] for k in BACKENDS},
                "ratio": train_rows[("native", b)]["control_steps_per_s"]
                / train_rows[("mjx", b)]["control_steps_per_s"],
            }
            for b in batches
        ],
        "ppo_cpu_tcp_1s": {
            **trains,
            "ratio_brax_training_sps": trains["native"]["brax_training_sps"] / trains["mjx"]["brax_training_sps"],
            "ratio_epoch_with_eval_sps": trains["native"]["epoch_with_eval_sps"] / trains["mjx"]["epoch_with_eval_sps"],
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    for row in summary["env"]:
        print(
            f"env batch {row['batch']:>4d}: mjx {row['mjx_control_steps_per_s']:8,.0f}  native "
            f"{row['native_control_steps_per_s']:8,.0f} control steps/s  ratio {row['ratio']:.1f}"
        )
    t = summary["ppo_cpu_tcp_1s"]
    print(
        f"PPO cpu_tcp_1s: brax training/sps mjx {t['mjx']['brax_training_sps']:,.0f}  native "
        f"{t['native']['brax_training_sps']:,.0f}  ratio {t['ratio_brax_training_sps']:.1f}; with evaluation "
        f"ratio {t['ratio_epoch_with_eval_sps']:.1f}"
    )
    print(f"wrote {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
