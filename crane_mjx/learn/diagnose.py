"""What a training run's learning did, evaluation by evaluation, read from its TensorBoard events.

    python -m crane_mjx.diagnose RUN [RUN ...] [--markdown OUT.md] [--json OUT.json]

First a summary, one row per run: what it changed against the ``paper_plain`` preset (and its trainer), eval success
at step 0 and near 2/4/6/10M, the last evaluation's vz, value RMSE and KL, and a verdict by a stated rule
(``verdict``).  Then each run's table:

one row per evaluation: eval success on the fixed episodes; the residual's mean upward TCP velocity where it
acts (``vz``: the residual's joint velocities through the TCP Jacobian, mm/s, over the steps where the env
applied it), for the deterministic evaluation policy and for the exploring training policy; the training
episodes' return (exploring policy, reward units); the value loss as an RMSE in reward units
(``sqrt(2 v_loss / vf_loss_coefficient) / reward_scaling``, so runs at different reward scalings compare);
the mean KL per minibatch update, the policy's mean std and mean location.  Training values are Brax's means
over the updates of the epoch before the evaluation; training episodes are the last ones logged before it.
A run whose residual walks the TCP down in segment B shows it here first as a falling ``vz``.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import struct
import sys

from crane_mjx import cli, files

SUCCESS = "eval/episode_success_at_done"
COLUMNS = (  # (key, header, format)
    ("step", "step", "{:,d}"),
    ("success", "eval success %", "{:.1f}"),
    ("eval_vz_mm_s", "eval vz mm/s", "{:+.1f}"),
    ("train_vz_mm_s", "train vz mm/s", "{:+.1f}"),
    ("train_return", "train return", "{:.0f}"),
    ("value_rmse", "value RMSE", "{:.1f}"),
    ("kl_mean", "KL", "{:.1e}"),
    ("policy_std", "std", "{:.3f}"),
    ("policy_mean", "mean", "{:+.3f}"),
)


def read_events(path: pathlib.Path):
    """The ``Event`` records of one TensorBoard events file (TFRecord framing: length, its CRC, data, CRC)."""
    from tensorboardX.proto import event_pb2

    data, i = path.read_bytes(), 0
    while i + 12 <= len(data):
        (n,) = struct.unpack_from("<Q", data, i)
        if i + 12 + n + 4 > len(data):  # a record being written when the file was read
            return
        event = event_pb2.Event()
        event.ParseFromString(data[i + 12 : i + 12 + n])
        yield event
        i += 12 + n + 4


def read_scalars(tb_dir: pathlib.Path) -> dict[str, dict[int, float]]:
    """tag -> {step: value} over a run's events files in the order they were written (a resumed run's repeated
    step keeps its last value)."""
    scalars: dict[str, dict[int, float]] = {}
    for path in sorted(tb_dir.glob("events.out.tfevents.*"), key=lambda p: (int(p.name.split(".")[3]), p.name)):
        for event in read_events(path):
            for value in event.summary.value:
                scalars.setdefault(value.tag, {})[int(event.step)] = float(value.simple_value)
    return scalars


def _at_or_before(series: dict[int, float], step: int) -> float | None:
    steps = [s for s in series if s <= step]
    return series[max(steps)] if steps else None


def _ratio_mm_s(vz_sum: float | None, applied: float | None) -> float | None:
    return None if vz_sum is None or not applied else 1000.0 * vz_sum / applied


def learning_rows(run: pathlib.Path) -> list[dict]:
    """The table's rows of one run directory (its ``tb/`` and ``config.json``)."""
    from crane_mjx.learn import checkpoint

    p = checkpoint.config_dict_with_retired(run)["ppo"]  # a run may have used a retired option
    s = read_scalars(run / "tb")
    if SUCCESS not in s:
        raise ValueError(f"{run}/tb holds no evaluation ({SUCCESS})")
    rows = []
    for step in sorted(s[SUCCESS]):

        def at(tag, step=step):
            return s.get(tag, {}).get(step)

        def before(tag, step=step):
            return _at_or_before(s.get(tag, {}), step)

        v_loss = at("training/v_loss")
        rows.append(
            {
                "step": step,
                "success": 100.0 * at(SUCCESS),
                "eval_vz_mm_s": _ratio_mm_s(at("eval/episode_residual_tcp_vz"), at("eval/episode_residual_applied")),
                "train_vz_mm_s": _ratio_mm_s(
                    before("train_episode/residual_tcp_vz"), before("train_episode/residual_applied")
                )
                if step
                else None,
                "train_return": before("train_episode/sum_reward") if step else None,
                "value_rmse": None
                if v_loss is None
                else math.sqrt(2.0 * v_loss / p["vf_loss_coefficient"]) / p["reward_scaling"],
                "kl_mean": at("training/kl_mean"),
                "policy_std": at("training/policy_dist_mean_std"),
                "policy_mean": at("training/policy_dist_mean_loc"),
            }
        )
    return rows


SUMMARY_STEPS = (2_000_000, 4_000_000, 6_000_000, 10_000_000, 20_000_000)  # the evaluations a summary row reports


def setting(run: pathlib.Path, preset: str = "paper_plain") -> str:
    """What a run changed against a training preset's config (dotted keys), and its trainer."""
    from crane_mjx.learn import checkpoint
    from crane_mjx.learn.ppo_config import TRAIN_PRESETS

    cfg = checkpoint.config_dict_with_retired(run)  # a retired option a run used shows as a change
    base = checkpoint.config_to_dict(TRAIN_PRESETS[preset](cfg["variant"]))
    ignored = {"num_timesteps", "num_evals", "seed", "model_path"}

    def changes(a, b, prefix=""):
        for key in sorted(set(a) | set(b)):
            if key in ignored:
                continue
            x, y = a.get(key), b.get(key)
            if isinstance(x, dict) and isinstance(y, dict):
                yield from changes(x, y, f"{prefix}{key}.")
            elif x != y:
                yield f"{prefix}{key}={x}"

    trainer = "skrl" if (run / "skrl_config.json").is_file() else "brax"
    changed = [c.removeprefix("ppo.").removeprefix("network.") for c in changes(cfg["ppo"], base["ppo"], "")]
    changed += [f"env.{c}" for c in changes(cfg["env"], base["env"])]
    return f"{trainer}: " + (", ".join(changed) if changed else f"the {preset} preset")


def verdict(rows: list[dict]) -> str:
    """'walks down', 'learns' or 'flat', by a stated rule on the last evaluation against step 0: learns when
    success rose by more than 3 points, walks down when it fell by more than 3 points with the residual's
    eval vz below -2 mm/s (the paper run's failure), flat otherwise."""
    first, last = rows[0], rows[-1]
    gain = last["success"] - first["success"]
    if gain > 3.0:
        return "learns"
    if gain < -3.0 and (last["eval_vz_mm_s"] or 0.0) < -2.0:
        return "walks down"
    return "flat"


def summary_row(run: pathlib.Path, rows: list[dict]) -> dict:
    """One line of the experiments table: success at SUMMARY_STEPS (the nearest evaluation within 10 %), the best
    evaluation and its step, the last evaluation's vz, value RMSE and KL, and the verdict."""
    out = {"run": run.name, "setting": setting(run), "steps": rows[-1]["step"], "step0": rows[0]["success"]}
    for target in SUMMARY_STEPS:
        near = min(rows, key=lambda r: abs(r["step"] - target))
        out[f"success_{target // 1_000_000}M"] = (
            near["success"] if abs(near["step"] - target) <= 0.1 * target + 1e5 else None
        )
    best = max(rows, key=lambda r: r["success"])
    out.update(best=best["success"], best_step=best["step"])
    last = rows[-1]
    out.update(vz=last["eval_vz_mm_s"], value_rmse=last["value_rmse"], kl=last["kl_mean"], verdict=verdict(rows))
    return out


def format_summary(summaries: list[dict]) -> str:
    head = "| run | setting (against the paper_plain preset) | steps | step 0 % | 2M % | 4M % | 6M % | 10M % | 20M % "
    head += "| best % (step) | last vz mm/s | last value RMSE | last KL | verdict |"
    lines = [head, "|" + "---|" * 14]

    def f(x, fmt):
        return "" if x is None else fmt.format(x)

    for r in summaries:
        cells = [r["run"], r["setting"], f"{r['steps']:,d}", f(r["step0"], "{:.1f}")]
        cells += [f(r[f"success_{t // 1_000_000}M"], "{:.1f}") for t in SUMMARY_STEPS]
        cells.append(f"{r['best']:.1f} ({r['best_step'] / 1e6:.1f}M)")
        cells += [f(r["vz"], "{:+.1f}"), f(r["value_rmse"], "{:.0f}"), f(r["kl"], "{:.1e}"), r["verdict"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_table(rows: list[dict]) -> str:
    lines = ["| " + " | ".join(h for _, h, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows:
        cells = ["" if row[k] is None else fmt.format(row[k]) for k, _, fmt in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.diagnose", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("runs", type=pathlib.Path, nargs="+", help="training run directories (with tb/ and config.json)")
    p.add_argument("--markdown", type=pathlib.Path, default=None, help="also write the tables to this file")
    p.add_argument("--json", type=pathlib.Path, default=None, help="also write the rows to this file")
    args = p.parse_args(argv)
    from crane_mjx.errors import UserError

    tables, data, summaries = [], {}, []
    try:
        for run in args.runs:
            rows = learning_rows(run)
            data[str(run)] = rows
            summaries.append(summary_row(run, rows))
            tables.append(f"### {run}\n\n{format_table(rows)}\n")
    except (UserError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    text = "\n".join([f"{format_summary(summaries)}\n", *tables])
    print(text)
    from crane_mjx.provenance import command_line, git_commit

    command = command_line("crane_mjx.diagnose", argv)
    if args.markdown:
        files.write_text(args.markdown, f"<!-- {command} at {git_commit()} -->\n\n{text}")
    if args.json:
        files.write_json(
            args.json, {"command": command, "git_commit": git_commit(), "summary": summaries, "runs": data}
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
