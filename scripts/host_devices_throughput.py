"""Training throughput with 1 and with 2 XLA host devices on this CPU: the same recipe, one run after the other.

    python scripts/host_devices_throughput.py [--devices 1 2] [--out experiments/bench/host_devices]
        [--device-flag max-devices-per-host]   (GPUs: train on 1, 2, ... of the host's GPUs instead)
        [-- <crane_mjx.train flags>]        (default: --preset cpu_tcp_1s --num-timesteps 2048000 --num-evals 5)
    python scripts/host_devices_throughput.py --table-only    (rewrite throughput.md from the committed json)

Each count runs ``python -m crane_mjx.train ... --host-devices N --logdir <out>/devices_<N>`` in its own process
(``--max-devices-per-host N`` with ``--device-flag max-devices-per-host``, for the GPUs of one host)
(the device count is fixed when JAX starts), same seed, same flags. From each run's ``train_summary.json``:
env steps/s over the whole process (compilation included) and in steady state (from the second evaluation on,
after the first training epoch has compiled), the eval success curve, and the ratio against the first count.
Writes ``<out>/throughput.json`` and ``throughput.md``; the run folders keep their metrics (config, summary,
TensorBoard events, curve), their checkpoints are deleted (a benchmark's parameters are not kept). Run it on an
idle machine: the ratio is what it measures.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import platform
import shlex
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_TRAIN = ["--preset", "cpu_tcp_1s", "--num-timesteps", "2048000", "--num-evals", "5"]


def steady_sps(history: list[dict]) -> float | None:
    """Env steps per second between the second and the last evaluation (the first epoch's compile excluded)."""
    if len(history) < 3:
        return None
    a, b = history[1], history[-1]
    return (b["step"] - a["step"]) / (b["wall_time_s"] - a["wall_time_s"])


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    own, sep, train = (
        (argv[: argv.index("--")], True, argv[argv.index("--") + 1 :]) if "--" in argv else (argv, False, [])
    )
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--devices", type=int, nargs="+", default=[1, 2])
    p.add_argument(
        "--device-flag",
        choices=["host-devices", "max-devices-per-host"],
        default="host-devices",
        help="how each count is set: CPU host devices (default) or at most N of the host's GPUs",
    )
    p.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments" / "bench" / "host_devices")
    p.add_argument(
        "--table-only",
        action="store_true",
        help="rewrite <out>/throughput.md from <out>/throughput.json and the run folders; train nothing",
    )
    args = p.parse_args(own)
    if any(n < 1 for n in args.devices):
        print("error: --devices must be >= 1", file=sys.stderr)
        return 2
    from crane_mjx import files

    if args.table_only:
        out = json.loads((args.out / "throughput.json").read_text())
        files.write_text(args.out / "throughput.md", table(out))
        print(table(out))
        return 0
    train = train if sep else DEFAULT_TRAIN
    args.out.mkdir(parents=True, exist_ok=True)
    from crane_mjx.provenance import environment_info, git_commit

    commit = git_commit()
    runs = []
    for n in args.devices:
        logdir = args.out / f"devices_{n}"
        cmd = [
            sys.executable,
            "-m",
            "crane_mjx.train",
            *train,
            f"--{args.device_flag}",
            str(n),
            "--logdir",
            str(logdir),
            "--no-progress",
        ]
        print("$", shlex.join(cmd[1:]), flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(f"error: the run with {n} device(s) exited with {proc.returncode}", file=sys.stderr)
            return 1
        summary = json.loads((logdir / "train_summary.json").read_text())
        shutil.rmtree(logdir / "checkpoints", ignore_errors=True)
        history = summary["history"]
        runs.append(
            {
                "devices": n,
                "recorded_devices": summary.get("devices"),
                "logdir": str(logdir.relative_to(ROOT)) if logdir.resolve().is_relative_to(ROOT) else str(logdir),
                "process_wall_s": wall,
                "env_steps": summary["env_steps"],
                "sps_whole_run": summary["steps_per_s_this_run"],
                "sps_steady": steady_sps(history),
                "success": [(h["step"], h["success"]) for h in history],
                "compile_s_total": history[-1].get("compile_s_total"),
            }
        )
    base = runs[0]
    for r in runs:
        r["ratio_whole_run"] = r["sps_whole_run"] / base["sps_whole_run"]
        r["ratio_steady"] = (
            None if r["sps_steady"] is None or base["sps_steady"] is None else r["sps_steady"] / base["sps_steady"]
        )
    out = {
        "command": shlex.join(["python", "scripts/host_devices_throughput.py", *argv]),
        "git_commit": commit,
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "environment": environment_info(),
        "machine": platform.processor() or platform.machine(),
        "train_flags": train,
        "device_flag": args.device_flag,
        "runs": runs,
    }
    files.write_json(args.out / "throughput.json", out)
    files.write_text(args.out / "throughput.md", table(out))
    print(table(out))
    return 0


def table(out: dict) -> str:
    env = out["environment"]
    lines = [
        f"`{out['command']}` at commit `{str(out['git_commit'])[:7]}`, {out['date']}, {env.get('cpu', '')} "
        f"({env.get('cpu_count', '')} cores), JAX device {env.get('device', '')}; "
        f"training flags `{shlex.join(out['train_flags'])}`.",
        "",
        f"| {'host devices' if out.get('device_flag', 'host-devices') == 'host-devices' else 'devices'} | "
        "env steps/s, whole run (ratio) | steady (2nd to last evaluation) | ratio (steady) | "
        "XLA compile s | eval success by step (%) |",
        "|---|---|---|---|---|---|",
    ]
    for r in out["runs"]:
        curve = ", ".join(f"{s / 1e6:.2f}M {100 * (v or 0):.1f}" for s, v in r["success"])
        steady = "n/a" if r["sps_steady"] is None else f"{r['sps_steady']:,.0f}"
        ratio = "n/a" if r["ratio_steady"] is None else f"{r['ratio_steady']:.2f}x"
        compile_s = "n/a" if r["compile_s_total"] is None else f"{r['compile_s_total']:.0f}"
        lines.append(
            f"| {r['devices']} | {r['sps_whole_run']:,.0f} ({r['ratio_whole_run']:.2f}x) | {steady} | {ratio} | "
            f"{compile_s} | {curve} |"
        )
    base = out["runs"][0]
    for r in out["runs"][1:]:
        lines += ["", curve_difference(base, r)]
    return "\n".join(lines) + "\n"


def eval_episodes(run: dict) -> int:
    """Episodes per evaluation of a run (Brax evaluates one episode per eval env), from its config.json."""
    logdir = pathlib.Path(run["logdir"])
    logdir = logdir if logdir.is_absolute() else ROOT / logdir
    return int(json.loads((logdir / "config.json").read_text())["ppo"]["num_eval_envs"])


def curve_difference(base: dict, run: dict) -> str:
    """Eval success of ``run`` minus ``base`` at each evaluation after step 0, against the 95 % half-width of a
    difference of two independent success rates of that many episodes (normal approximation): whether the
    two curves differ by more than evaluation noise."""
    n_base, n_run = eval_episodes(base), eval_episodes(run)
    cells, inside = [], 0
    for (step, p), (step_r, q) in zip(base["success"][1:], run["success"][1:]):
        assert step == step_r, "the runs evaluate at different steps"
        half = 1.96 * math.sqrt(p * (1 - p) / n_base + q * (1 - q) / n_run)
        inside += abs(q - p) <= half
        cells.append(f"{step / 1e6:.2f}M {100 * (q - p):+.1f} (±{100 * half:.1f})")
    return (
        f"Eval success, {run['devices']} minus {base['devices']} device(s), points (±95 % half-width for "
        f"{n_run} and {n_base} episodes): {', '.join(cells)}; {inside} of {len(cells)} evaluations within it."
    )


if __name__ == "__main__":
    sys.exit(main())
