"""The paper's whole evaluation study (sections 4-5) in one command: robustness, ablations, figures, tables.

    python -m crane_mjx.sweep          # the paper preset's policies, three seeds each (2 CPU cores: 7-10 min)
    python -m crane_mjx.sweep --episodes 20 --curve-episodes 10 --out runs/quick   # a quick look
    python -m crane_mjx.sweep --backend native --out experiments/results_paper_native   # renew the committed study
    python -m crane_mjx.sweep --policies experiments/policies --backend mjx   # the older cpu_tcp_1s recipe's

Runs (each ``--episodes`` episodes, first half left, second half right, all from the same ``--seed``, so
every configuration sees the same episodes and RRL-vs-nominal differences are paired):

* robustness -- the full system (tracking + anti-swing + RRL) in scale_0.1_0.49, scale_0.5_1.5,
  scale_1.51_2.0, and (beyond the paper, skip with ``--paper-only``) the nominal tracking + anti-swing
  controller in the same three groups;
* ablations in scale_0.5_1.5 -- tracking; tracking + RRL; tracking + anti-swing; tracking + anti-swing
  + RRL (the last is the robustness run of that group, run once);
* robustness curve (beyond the paper) -- full system and nominal tracking + anti-swing in ``--curve-bins``
  equal scale bins from 0.1 to 2.0, ``--curve-episodes`` each.

RRL runs use ``<policies>/<variant>`` (``tracking_rrl``, ``tracking_antiswing_rrl``), each the best
checkpoint of its own training. Further trained runs of a variant beside it, ``<policies>/<variant>__<tag>``
(other training seeds, say ``tracking_antiswing_rrl__seed1``), each get that variant's RRL runs in the three
scale groups (``tracking_rrl``: the training group), named ``<variant>__<group>__<tag>``; ``tables.md`` then
lists every policy of a configuration and the mean and spread of their success. The main tables stay those
of ``<policies>/<variant>``; Figs. 4-6 show its seeds' mean with their range as a band. Writes into ``--out``:
one JSON per run (+ a traces ``.npz`` for each scale_0.5_1.5 run, the further seeds' included),
``results.csv``, ``tables.md`` (the paper's Tables 3 and 4), ``fig4_trajectory.png``,
``fig5_error_delta.png``, ``fig6_swing.png``, ``robustness_curve.{json,png}`` and ``sweep.json`` (command,
commit, hardware, time). A run whose JSON already exists with the same settings is reused (``--force``
reruns), so a stopped sweep continues where it was.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (sets XLA flags before JAX initialises)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import ConfigError, FileContentError, UserError
from crane_mjx.provenance import command_line, git_commit
from crane_mjx.study.conditions import check_episodes, eval_env_config, load_policy
from crane_mjx.study.plan import ABLATIONS, NOMINAL, NOMINAL_OF, TRAINING_GROUP, Run, plan


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.sweep", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--policies",
        type=pathlib.Path,
        default=pathlib.Path("experiments/policies_paper"),
        help="folder with one trained run per RRL variant, and further seeds as <variant>__seedK (default "
        "experiments/policies_paper, the paper preset's; experiments/policies holds the older cpu_tcp_1s recipe's)",
    )
    p.add_argument(
        "--out",
        type=pathlib.Path,
        default=None,
        help="output folder (default runs/study under MJX, runs/study_native under MuJoCo C; the "
        "committed studies are experiments/results and experiments/results_native)",
    )
    p.add_argument("--backend", choices=cli.BACKEND_CHOICES, default="auto", help=cli.BACKEND_HELP)
    p.add_argument("--episodes", type=int, default=300, help="episodes per run (default 300)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--batch-size",
        type=int,
        default=None,
        help="envs at once (default: the episodes in the fewest batches of at most 150)",
    )
    p.add_argument("--curve-bins", type=int, default=10, help="scale bins of the robustness curve (0 = none)")
    p.add_argument("--curve-episodes", type=int, default=40, help="episodes per curve bin and configuration")
    p.add_argument(
        "--episode-steps",
        type=int,
        default=None,
        help="time limit in control steps (default: the paper's 1300; smaller only for quick checks)",
    )
    p.add_argument("--paper-only", action="store_true", help="only the paper's runs (no nominal robustness runs)")
    p.add_argument(
        "--skip-missing-policies",
        action="store_true",
        help="leave out RRL runs whose policy is missing instead of stopping",
    )
    p.add_argument("--force", action="store_true", help="rerun runs whose JSON already exists")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def validate_args(args) -> None:
    check_episodes(args.episodes, args.batch_size)
    if args.curve_bins < 0:
        raise ConfigError(f"--curve-bins must be >= 0, got {args.curve_bins}")
    if args.curve_bins:
        check_episodes(args.curve_episodes, args.batch_size, flag="--curve-episodes")
        if args.curve_episodes % 2:
            raise ConfigError(f"--curve-episodes must be even (half left, half right), got {args.curve_episodes}")
    if args.episode_steps is not None and args.episode_steps < 1:
        raise ConfigError(f"--episode-steps must be >= 1, got {args.episode_steps}")
    if args.episodes % 2:
        raise ConfigError(f"--episodes must be even (half left, half right), got {args.episodes}")


def policy_tags(folder: pathlib.Path, variant: str) -> list[str]:
    """Tags of the further trained runs of ``variant`` in ``folder`` (``<variant>__<tag>`` directories)."""
    prefix = f"{variant}__"
    return sorted(p.name[len(prefix) :] for p in folder.glob(f"{prefix}*") if p.is_dir())


def default_out(backend: str) -> pathlib.Path:
    """runs/study, or runs/study_native: the two back-ends' studies never write over each other."""
    return pathlib.Path("runs/study" if backend == "mjx" else f"runs/study_{backend}")


def _matches(path: pathlib.Path, run: Run, seed: int, policy, episode_steps: int, backend: str) -> bool:
    """The JSON at path is this run with these settings (the code version is not compared: --force)."""
    try:
        old = files.read_json_dict(path, "evaluation result")
    except (OSError, FileContentError):  # damaged: evaluated again
        return False
    old_policy = old.get("policy") or {}
    same_policy = (
        (not old_policy)
        if policy is None
        else (old_policy.get("step") == policy.step and old_policy.get("path") == str(policy.path))
    )
    return (
        old.get("episodes") == run.episodes
        and old.get("seed") == seed
        and same_policy
        and [round(x, 4) for x in old.get("scale_range", [])] == [round(x, 4) for x in run.scale_range]
        and old.get("episode_steps") == episode_steps
        and old.get("backend", "mjx") == backend
    )


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        validate_args(args)
        _xla.enable_compilation_cache()  # before anything compiles (JAX decides once whether to use it)
        args.backend = cli.resolve_backend(args.backend)  # the engine used, as every result records it
        if args.out is None:
            args.out = default_out(args.backend)
        variants = [c for c in ABLATIONS if c in NOMINAL_OF]
        tags = {v: policy_tags(args.policies, v) for v in variants} if args.policies.is_dir() else {}
        runs = plan(args.episodes, args.curve_bins, args.curve_episodes, args.paper_only, tags)
        policies = {}
        for variant, tag in sorted({(r.configuration, r.policy_tag) for r in runs if r.uses_policy}):
            path = args.policies / (f"{variant}__{tag}" if tag else variant)
            if not path.exists():
                if args.skip_missing_policies:
                    print(f"note: no policy at {path}: its runs are left out")
                    continue
                raise ConfigError(
                    f"no trained policy at {path} (train one: python -m crane_mjx.train --variant "
                    f"{variant}; or pass --skip-missing-policies)"
                )
            policies[(variant, tag)] = load_policy(path)
            if policies[(variant, tag)].train_config.variant != variant:
                raise ConfigError(
                    f"{path} holds a {policies[(variant, tag)].train_config.variant} policy, not {variant}"
                )
            trained = policies[(variant, tag)].env_config
            if trained.actuator.model != "pid" or trained.perception.enabled:
                # the sweep is the paper's study (ideal joints, exact pose) and pairs every policy with a nominal
                # controller under those conditions
                raise ConfigError(
                    f"{path} was trained with actuator.model={trained.actuator.model} and perception "
                    f"{'on' if trained.perception.enabled else 'off'}; the sweep runs the paper's "
                    "conditions only (compare it under its own: crane_mjx.beyond_paper --policy)"
                )
        runs = [r for r in runs if not r.uses_policy or (r.configuration, r.policy_tag) in policies]
        lock = files.FolderLock(args.out, "study").acquire()  # one writer per study folder, held to the end  # noqa: F841
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cli.note_engine(args.backend)

    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.study.evaluate import evaluate, format_result, save_traces

    envs = {}  # one env per configuration and residual: its compiled reset/step serve every scale range
    t0 = time.perf_counter()
    results = {}
    command = command_line("crane_mjx.sweep", argv)
    for k, run in enumerate(runs, 1):
        policy = policies.get((run.configuration, run.policy_tag))
        path = args.out / f"{run.name}.json"
        # every policy's training-group run keeps its representative episodes (Figs. 4-6, a band over seeds)
        traces = args.out / f"{run.name}_traces.npz" if run.group == TRAINING_GROUP else None
        cfg = eval_env_config(
            policy,
            antiswing=None if policy else run.configuration == NOMINAL,
            scale_range=run.scale_range,
            episode_steps=args.episode_steps,
            backend=args.backend,
        )
        if (
            not args.force
            and path.is_file()
            and (traces is None or traces.is_file())
            and _matches(path, run, args.seed, policy, cfg.termination.episode_steps, args.backend)
        ):
            results[run.name] = files.read_json_dict(path, "evaluation result")
            print(f"[{k}/{len(runs)}] {run.name}: reusing {path}")
            continue
        batch_size = None if args.batch_size is None else min(args.batch_size, run.episodes)
        env_key = (run.configuration, cfg.residual)
        if env_key not in envs:
            envs[env_key] = CraneLiftEnv(cfg)
        result, batch = evaluate(
            cfg,
            policy,
            run.episodes,
            args.seed,
            "both",
            batch_size,
            progress=not args.no_progress,
            desc=f"[{k}/{len(runs)}] {run.name}",
            command=command,
            env=envs[env_key],
        )
        result["group"] = run.group
        result["policy_tag"] = run.policy_tag
        if traces is not None:
            save_traces(batch, traces)  # before the JSON: a run counts as finished once its JSON exists
        files.write_json(path, result)
        results[run.name] = result
        print(f"[{k}/{len(runs)}] " + format_result(result), flush=True)
    wall = time.perf_counter() - t0
    write_outputs(args, runs, results, command, wall)
    return 0


def write_outputs(args, runs: list[Run], results: dict, command: str, wall: float) -> None:
    from crane_mjx.study import figures, tables

    main_runs = [results[r.name] for r in runs if not r.group.startswith("curve")]
    curve = [results[r.name] for r in runs if r.group.startswith("curve")]
    env = next(iter(results.values()))["environment"] if results else {}
    header = {
        "command": command,
        "git_commit": git_commit(),
        "backend": args.backend,
        "seed": args.seed,
        "episodes": args.episodes,
        "environment": env,
        "sweep_wall_time_s": wall,
    }
    tables.write_csv(main_runs + curve, args.out / "results.csv")
    files.write_text(args.out / "tables.md", tables.markdown(main_runs, header))
    if curve:
        files.write_json(
            args.out / "robustness_curve.json",
            [
                {k: r.get(k, "") for k in ("configuration", "policy_tag", "scale_range", "episodes", "seed", "metrics")}
                for r in curve
            ],
        )
    figures.draw_study_figures(args.out, curve)
    files.write_json(args.out / "sweep.json", dict(header, runs=[r.name for r in runs]))
    print(f"wrote {args.out}/tables.md, results.csv, figures; sweep took {wall / 60:.1f} min")


if __name__ == "__main__":
    sys.exit(main())
