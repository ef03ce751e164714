"""The flags of ``python -m crane_mjx.train``: generated from the config fields, read into a ``TrainConfig``.

Every ``PPOConfig`` field and every ``NetworkConfig`` field declared with a ``help`` (``fields.spec``) is a
flag of the same name with dashes (``num_envs`` -> ``--num-envs``); its default is the chosen preset's value,
so the flags start at ``None`` ("not given").  Nothing here imports JAX: a bad value is refused before any
backend starts.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import types
import typing

from crane_mjx import cli, fields
from crane_mjx.fields import parse_set, replace
from crane_mjx.learn.ppo_config import RRL_VARIANTS, TRAIN_PRESETS, NetworkConfig, PPOConfig, TrainConfig

PPO_FIELDS = tuple(f for f in dataclasses.fields(PPOConfig) if f.name != "network")
NETWORK_FIELDS = tuple(f for f in dataclasses.fields(NetworkConfig) if fields.help_of(f) is not None)


def flag(name: str) -> str:
    """The flag of a config field: ``num_envs`` -> ``--num-envs``."""
    return "--" + name.replace("_", "-")


def parse_bool(text: str) -> bool:
    value = text.lower()
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _preset_defaults(get) -> str:
    """A field's value in every training preset ('default: cpu 128, paper 2048, ...'), or the one value all of
    them share."""

    def text(v):
        return " ".join(map(str, v)) if isinstance(v, tuple) else str(v).lower() if isinstance(v, bool) else str(v)

    values = {preset: text(get(factory())) for preset, factory in sorted(TRAIN_PRESETS.items())}
    if len(set(values.values())) == 1:
        return f"default: {next(iter(values.values()))} in every preset"
    return "default: " + ", ".join(f"{preset} {v}" for preset, v in values.items())


def _add_field_flag(group, f: dataclasses.Field, hint, dest: str, defaults: str) -> None:
    """One flag for the config field ``f`` of type ``hint``; the config check (fields.check) does the ranges."""
    help_text = f"{fields.help_of(f)} ({defaults})"
    if typing.get_origin(hint) in (typing.Union, types.UnionType):  # int | None: the flag takes the int
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    base = hint
    if base is bool:
        group.add_argument(
            flag(f.name), type=parse_bool, default=None, dest=dest, metavar="{true,false}", help=help_text
        )
    elif typing.get_origin(base) is typing.Literal:  # fields.check names the admissible values
        choices = ",".join(map(str, typing.get_args(base)))
        group.add_argument(flag(f.name), type=str, default=None, dest=dest, metavar=f"{{{choices}}}", help=help_text)
    elif typing.get_origin(base) is tuple:
        elem = typing.get_args(base)[0]
        group.add_argument(flag(f.name), type=elem, nargs="+", default=None, dest=dest, metavar="WIDTH", help=help_text)
    else:
        group.add_argument(
            flag(f.name), type=base, default=None, dest=dest, metavar=base.__name__.upper(), help=help_text
        )


def parser(description: str) -> argparse.ArgumentParser:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.train", description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--preset",
        choices=sorted(TRAIN_PRESETS),
        default="quick",
        help="quick (the default: learns in about 10 min on 2 CPU cores), smoke (seconds-long runs for tests), "
        "paper (the paper's formulation, the settings under which it learns), paper_two_phase (paper, its learning "
        "rate 1e-3 to 8.192M steps), paper_plain, cpu, cpu_tcp_1s, "
        "cpu_tcp_1s_hydraulic, cpu_tcp_1s_perception; crane_mjx.learn.ppo_config",
    )
    p.add_argument(
        "--variant",
        choices=RRL_VARIANTS,
        default="tracking_antiswing_rrl",
        help="tracking_rrl (no anti-swing) or tracking_antiswing_rrl (full system, default)",
    )
    p.add_argument(
        "--logdir",
        type=pathlib.Path,
        default=None,
        help="default: runs/<preset>_<variant>, with --backend native runs/<preset>_<variant>_native",
    )
    p.add_argument("--backend", choices=cli.BACKEND_CHOICES, default=None, help=cli.BACKEND_HELP)
    p.add_argument("--resume", action="store_true", help="continue from the last complete checkpoint in --logdir")
    p.add_argument(
        "--init-from",
        type=pathlib.Path,
        default=None,
        metavar="RUN",
        help="start from another run's parameters (normaliser, policy, value; its best checkpoint, or "
        "RUN/checkpoints/<step>) instead of the zero residual; the networks must match (ours)",
    )
    p.add_argument(
        "--scale-range",
        type=float,
        nargs=2,
        default=None,
        metavar=("LO", "HI"),
        help="domain-randomisation scale range (default: the preset's, 0.5 1.5)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an env config value, e.g. --set termination.episode_steps=600 (JSON value)",
    )
    p.add_argument(
        "--time-budget-min",
        type=float,
        default=None,
        metavar="MIN",
        help="stop cleanly at the first evaluation after this many minutes (resume later; default: none)",
    )
    p.add_argument(
        "--host-devices",
        type=int,
        default=None,
        metavar="N",
        help="CPU: split this machine into N XLA devices and train data-parallel over them (default: "
        "$CRANE_MJX_HOST_DEVICES, else 1); a process setting, not part of the run's config",
    )
    g_hosts = p.add_argument_group("several hosts (jax.distributed; docs/devices.md)")
    g_hosts.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="address of process 0: this process joins a training of --num-processes processes",
    )
    g_hosts.add_argument(
        "--num-processes", type=int, default=None, metavar="N", help="processes in all (with --coordinator)"
    )
    g_hosts.add_argument("--process-id", type=int, default=None, metavar="I", help="this process's index, 0..N-1")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no status lines between evaluations (compiling, training); the line per evaluation stays",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check the flags and the run's config (and, with --resume, its files), print what would "
        "run, and stop before JAX compiles anything",
    )
    g = p.add_argument_group(
        "PPO hyper-parameters",
        "default: the chosen preset's value, listed per preset for "
        "--variant tracking_antiswing_rrl (cpu_tcp_1s with tracking_rrl: reward-scaling 0.003, "
        "8M steps, 17 evaluations); true/false flags take true or false",
    )
    ppo_hints, net_hints = typing.get_type_hints(PPOConfig), typing.get_type_hints(NetworkConfig)
    for f in PPO_FIELDS:
        _add_field_flag(
            g, f, ppo_hints[f.name], f"ppo_{f.name}", _preset_defaults(lambda c, n=f.name: getattr(c.ppo, n))
        )
    for f in NETWORK_FIELDS:
        _add_field_flag(
            g,
            f,
            net_hints[f.name],
            f"network_{f.name}",
            _preset_defaults(lambda c, n=f.name: getattr(c.ppo.network, n)),
        )
    return p


def ppo_changes(args) -> dict:
    """PPO values given on the command line, by field name."""
    return {f.name: getattr(args, f"ppo_{f.name}") for f in PPO_FIELDS if getattr(args, f"ppo_{f.name}") is not None}


def network_changes(args) -> dict:
    """Network values given on the command line, by field name."""
    return {
        f.name: getattr(args, f"network_{f.name}")
        for f in NETWORK_FIELDS
        if getattr(args, f"network_{f.name}") is not None
    }


def config_overrides(args) -> list[str]:
    """The command-line flags that change the run's config (as opposed to how this process runs it)."""
    given = [flag(n) for n in ppo_changes(args)]
    if args.scale_range is not None:
        given.append("--scale-range")
    if args.backend is not None:
        given.append("--backend")
    given += [flag(n) for n in network_changes(args)]
    if args.set:
        given.append("--set")
    return given


def engine_left_to_the_machine(args) -> bool:
    """Whether the command line leaves the physics engine to ``--backend auto`` (neither ``--backend mjx|native``
    nor ``--set backend=...``): ``train.prepare`` then picks the machine's engine."""
    return args.backend in (None, "auto") and not any(parse_set(item)[0] == "backend" for item in args.set)


def build_config(args) -> TrainConfig:
    """The preset's config with the command line's changes (not yet checked: ``validate_train`` does that)."""
    cfg = TRAIN_PRESETS[args.preset](args.variant)
    env_changes = {}
    if args.scale_range is not None:
        env_changes["randomization.scale_range"] = tuple(args.scale_range)
    if args.backend not in (None, "auto"):  # auto (the default): train.prepare picks the machine's engine
        env_changes["backend"] = args.backend
    for item in args.set:
        key, value = parse_set(item)
        env_changes[key] = value
    env = replace(cfg.env, **env_changes) if env_changes else cfg.env
    ppo = replace(cfg.ppo, **ppo_changes(args), **{f"network.{k}": v for k, v in network_changes(args).items()})
    return dataclasses.replace(cfg, env=env, ppo=ppo)


def flag_of(key: str | None) -> str | None:
    """The command-line flag that sets the config value ``key`` ('ppo.num_envs' -> '--num-envs'), if one does."""
    if key is None:
        return None
    if key.startswith("ppo.network."):
        name = key.removeprefix("ppo.network.")
        return flag(name) if name in {f.name for f in NETWORK_FIELDS} else None
    if key.startswith("ppo."):
        name = key.removeprefix("ppo.")
        return flag(name) if name in {f.name for f in PPO_FIELDS} else None
    return None


def error_line(err: Exception, name_flag: bool = True) -> str:
    """'error: ...' for a bad value; with ``name_flag``, the PPO flag that sets it ('--num-envs: ...')."""
    named = flag_of(getattr(err, "key", None)) if name_flag else None
    return f"error: {named}: {err}" if named else f"error: {err}"
