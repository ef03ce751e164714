"""A grid file: training runs (the product of its axes) and the evaluations of each run's policy.

    [grid]
    out = "runs/grid_example"          # run folders in <out>/runs, evaluations in <out>/studies
    max_retries = 2                    # Ray retries of a task whose worker died or whose process failed
    train_cpus = 1                     # Ray resources of one training task (train_gpus: a fraction shares a GPU)

    [train]                            # every run: crane_mjx.train flags
    preset = "quick"
    backend = "native"
    num_timesteps = 1024000
    flags = ["--num-evals", "3"]       # any further crane_mjx.train flags
    set = ["termination.episode_steps=1300"]

    [axes]                             # one run per combination
    variant = ["tracking_rrl", "tracking_antiswing_rrl"]
    seed = [0, 1]
    [axes.set]                         # env overrides as an axis: --set residual.scale=<value>
    "residual.scale" = [0.5, 1.0]

    [study]                            # optional: each run's best policy on the study's paired episodes
    episodes = 300
    backend = "native"                 # default: the run's --backend, else auto
    scale_range = [0.5, 1.5]
    nominal = true                     # the nominal controller on the same episodes (McNemar in the summary)
    [study.conditions]                 # name -> crane_mjx.evaluate --set items (default: ideal = [])
    ideal = []
    hydraulic = ["actuator.model=hydraulic"]

Everything is checked before Ray starts: an unknown key or a value of the wrong type is one line naming the
key, and each run's command line goes through ``crane_mjx.train``'s own parser and config checks (a bad value
there names the run and the flag).  Nothing here imports Ray or compiles.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import itertools
import pathlib
import re
import tomllib
from typing import Any

from crane_mjx.errors import ConfigError, UserError

SECTIONS = ("grid", "train", "axes", "study")
GRID_KEYS = {
    "out": str,
    "max_retries": int,
    "train_cpus": (int, float),
    "train_gpus": (int, float),
    "study_cpus": (int, float),
    "study_gpus": (int, float),
}
# the run-defining flags a grid sets per run; anything else goes into train.flags
RUN_KEYS = {"preset": str, "variant": str, "backend": str, "seed": int, "num_timesteps": int}
TRAIN_KEYS = {**RUN_KEYS, "flags": list, "set": list}
STUDY_KEYS = {
    "episodes": int,
    "backend": str,
    "scale_range": list,
    "seed": int,
    "checkpoint": str,
    "nominal": bool,
    "conditions": dict,
}
# flags the grid itself gives every training process (a grid file that sets them would fight it)
OWN_FLAGS = ("--logdir", "--resume", "--no-progress", "--dry-run", "--init-from")
CONDITION_KEYS = ("actuator", "perception", "model_path")
NAME_CHARS = re.compile(r"[^A-Za-z0-9._=-]+")


@dataclasses.dataclass(frozen=True)
class TrainJob:
    """One training run of the grid: its name, folder and the ``crane_mjx.train`` arguments of a fresh start."""

    name: str
    logdir: pathlib.Path
    args: tuple[str, ...]  # without --logdir / --no-progress, which the task adds
    num_timesteps: int  # the run's budget as its config holds it (a resumed attempt passes it again)
    axes: dict  # the axis values that made this run, for the summary
    backend: str  # the run's --backend (its config's env.backend), or auto where it gives none
    antiswing: bool  # the run's variant has the anti-swing term (its nominal controller's)
    overrides: tuple[str, ...]  # the run's --set items
    config: Any = None  # the run's TrainConfig as crane_mjx.train builds it from ``args``

    @property
    def conditions(self) -> tuple[str, ...]:
        """The run's --set items that its policy's evaluation keeps (``study.conditions.eval_env_config``:
        actuators, perception, model; the task is the paper's): its nominal controller runs under them too."""
        return tuple(s for s in self.overrides if s.split("=", 1)[0].split(".", 1)[0] in CONDITION_KEYS)


@dataclasses.dataclass(frozen=True)
class StudyJob:
    """One evaluation: a run's best policy (``run`` set) or the nominal controller (``run`` None) under a
    condition, on the study's episodes."""

    name: str
    json: pathlib.Path
    args: tuple[str, ...]  # crane_mjx.evaluate arguments, without --json / --no-progress
    run: str | None
    condition: str


@dataclasses.dataclass(frozen=True)
class Grid:
    path: pathlib.Path
    out: pathlib.Path
    max_retries: int
    train_resources: dict
    study_resources: dict
    trains: tuple[TrainJob, ...]
    studies: tuple[StudyJob, ...]  # the policies' evaluations, then the nominal ones

    def study_of(self, run: str, condition: str) -> StudyJob | None:
        return next((s for s in self.studies if s.run == run and s.condition == condition), None)

    def nominal_of(self, job: TrainJob, condition: str) -> StudyJob | None:
        return next((s for s in self.studies if s.run is None and s.name == _nominal_name(job, condition)), None)


def _fail(path: pathlib.Path, message: str, key: str | None = None) -> ConfigError:
    return ConfigError(f"grid file {path}: {message}", key=key)


def _check_table(path, table: Any, known: dict, where: str) -> dict:
    if not isinstance(table, dict):
        raise _fail(path, f"[{where}] must be a table, got {type(table).__name__}", where)
    for key, value in table.items():
        if key not in known:
            raise _fail(path, f"unknown key {where}.{key} (known: {', '.join(known)})", f"{where}.{key}")
        kind = known[key]
        # a bool is an int in Python; a key that takes a number refuses true/false
        if isinstance(value, bool) and kind is not bool or not isinstance(value, kind):
            names = " or ".join(k.__name__ for k in kind) if isinstance(kind, tuple) else kind.__name__
            raise _fail(path, f"{where}.{key} must be {names}, got {type(value).__name__} {value!r}", f"{where}.{key}")
    return table


def _strings(path, value: list, key: str) -> tuple[str, ...]:
    if not all(isinstance(v, str) for v in value):
        raise _fail(path, f"{key} must be a list of strings, got {value!r}", key)
    return tuple(value)


def _axis_values(path, axes: dict) -> list[tuple[str, list]]:
    """[(axis, values)]: the run keys, then ``set:<key>`` for each ``[axes.set]`` entry."""
    out = []
    for key, values in axes.items():
        if key == "set":
            if not isinstance(values, dict):
                raise _fail(path, "axes.set must be a table of env key -> list of values", "axes.set")
            for env_key, env_values in values.items():
                if not isinstance(env_values, list) or not env_values:
                    raise _fail(path, f"axes.set.{env_key} must be a non-empty list", f"axes.set.{env_key}")
                out.append((f"set:{env_key}", env_values))
            continue
        if key not in RUN_KEYS:
            raise _fail(path, f"unknown key axes.{key} (known: {', '.join([*RUN_KEYS, 'set'])})", f"axes.{key}")
        if not isinstance(values, list) or not values:
            raise _fail(path, f"axes.{key} must be a non-empty list", f"axes.{key}")
        kind = RUN_KEYS[key]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, kind):
                raise _fail(path, f"axes.{key} values must be {kind.__name__}, got {v!r}", f"axes.{key}")
        out.append((key, values))
    return out


def _json_text(value) -> str:
    import json

    return value if isinstance(value, str) else json.dumps(value)


def _run_name(point: dict) -> str:
    parts = []
    for key, value in point.items():
        if key.startswith("set:"):
            parts.append(f"{key[4:]}={_json_text(value)}")
        elif key == "seed":
            parts.append(f"seed{value}")
        elif key == "num_timesteps":
            parts.append(f"steps{value}")
        else:
            parts.append(str(value))
    return NAME_CHARS.sub("_", "__".join(parts)) or "run"


def _nominal_name(job: TrainJob, condition: str) -> str:
    controller = "tracking_antiswing" if job.antiswing else "tracking"
    sets = "__".join(job.conditions)
    return NAME_CHARS.sub("_", "__".join(p for p in ("nominal", controller, sets, condition) if p))


def _parse_with(parse_args, argv: list[str], what: str, path) -> Any:
    """``parse_args(argv)`` with argparse's exit turned into one ConfigError line naming ``what``."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return parse_args(argv)
    except SystemExit as exit_:
        text = " ".join(err.getvalue().split()).removeprefix("error: ") or f"exit {exit_.code}"
        raise _fail(path, f"{what}: {text}") from None


def _check_train_args(path, name: str, args: list[str]):
    """The run's ``crane_mjx.train`` command line through its parser and config checks: its TrainConfig."""
    from crane_mjx.learn import flags, train
    from crane_mjx.learn.ppo_config import validate_train

    parsed = _parse_with(train.parse_args, [*args, "--logdir", "unused"], f"run {name}", path)
    try:
        # one device: a run's batch against several devices is checked by the training process itself
        cfg = validate_train(flags.build_config(parsed))
    except UserError as err:
        raise _fail(path, f"run {name}: {flags.error_line(err).removeprefix('error: ')}") from None
    return cfg


def load(path: str | pathlib.Path, out: pathlib.Path | None = None) -> Grid:
    """The grid in ``path`` (TOML), expanded and checked; ``ConfigError`` (one line naming the key) otherwise.
    ``out`` replaces the file's grid.out; relative paths are relative to the current directory."""
    path = pathlib.Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"grid file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"grid file {path}: cannot read it ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise _fail(path, f"not TOML: {err}") from None
    for key in raw:
        if key not in SECTIONS:
            raise _fail(path, f"unknown section [{key}] (known: {', '.join(SECTIONS)})", key)
    grid = _check_table(path, raw.get("grid", {}), GRID_KEYS, "grid")
    train = _check_table(path, raw.get("train", {}), TRAIN_KEYS, "train")
    study = _check_table(path, raw["study"], STUDY_KEYS, "study") if "study" in raw else None
    if not isinstance(raw.get("axes", {}), dict):
        raise _fail(path, "[axes] must be a table", "axes")
    axes = _axis_values(path, raw.get("axes", {}))

    # absolute: the tasks run in other processes, on a cluster on other machines (a shared file system)
    out = pathlib.Path(out if out is not None else grid.get("out", f"runs/grid_{path.stem}")).absolute()
    max_retries = grid.get("max_retries", 2)
    if max_retries < 0:
        raise _fail(path, f"grid.max_retries must be >= 0, got {max_retries}", "grid.max_retries")
    resources = {}
    for kind in ("train", "study"):
        cpus, gpus = grid.get(f"{kind}_cpus", 1), grid.get(f"{kind}_gpus", 0)
        if not cpus > 0 or gpus < 0:
            raise _fail(path, f"grid.{kind}_cpus must be > 0 and grid.{kind}_gpus >= 0", f"grid.{kind}_cpus")
        if gpus > 1 and gpus != int(gpus):
            raise _fail(path, f"grid.{kind}_gpus above 1 must be whole, got {gpus}", f"grid.{kind}_gpus")
        resources[kind] = {"num_cpus": cpus, "num_gpus": gpus}

    base_flags = list(_strings(path, train.get("flags", []), "train.flags"))
    for own in OWN_FLAGS:
        if any(f == own or f.startswith(own + "=") for f in base_flags):
            raise _fail(path, f"train.flags: {own} is the grid's to set (each run's folder is <out>/runs/<name>)")
    base_sets = list(_strings(path, train.get("set", []), "train.set"))

    trains = []
    keys = [k for k, _ in axes]
    for values in itertools.product(*(v for _, v in axes)) if axes else [()]:
        point = dict(zip(keys, values))
        run = {k: train[k] for k in RUN_KEYS if k in train}
        run.update({k: v for k, v in point.items() if not k.startswith("set:")})
        sets = base_sets + [f"{k[4:]}={_json_text(v)}" for k, v in point.items() if k.startswith("set:")]
        name = _run_name(point)
        args = []
        for key, value in run.items():
            args += [f"--{key.replace('_', '-')}", str(value)]
        args += base_flags
        for item in sets:
            args += ["--set", item]
        cfg = _check_train_args(path, name, args)
        trains.append(
            TrainJob(
                name=name,
                logdir=out / "runs" / name,
                args=tuple(args),
                num_timesteps=cfg.ppo.num_timesteps,
                axes=point,
                backend=cfg.env.backend if "--backend" in args else "auto",  # as the run's process resolves it
                antiswing=bool(cfg.env.antiswing.enabled),
                overrides=tuple(sets),
                config=cfg,
            )
        )
    names = [t.name for t in trains]
    if len(set(names)) != len(names):
        raise _fail(path, "two runs of the axes get the same folder name; give the axes distinct values", "axes")
    studies = _studies(path, study, trains, out) if study is not None else []
    return Grid(
        path=path,
        out=out,
        max_retries=max_retries,
        train_resources=resources["train"],
        study_resources=resources["study"],
        trains=tuple(trains),
        studies=tuple(studies),
    )


def _studies(path, study: dict, trains: list[TrainJob], out: pathlib.Path) -> list[StudyJob]:
    from crane_mjx.study import evaluate
    from crane_mjx.study.conditions import check_episodes

    episodes = study.get("episodes", 300)
    try:
        check_episodes(episodes, None, flag="study.episodes")
    except ConfigError as err:
        raise _fail(path, str(err), "study.episodes") from None
    scale = study.get("scale_range", [0.5, 1.5])
    if len(scale) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in scale):
        raise _fail(path, f"study.scale_range must be [lo, hi], got {scale!r}", "study.scale_range")
    conditions = study.get("conditions", {"ideal": []})
    if not conditions:
        raise _fail(path, "study.conditions must name at least one condition", "study.conditions")
    for name, sets in conditions.items():
        if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
            raise _fail(
                path, f"study.conditions.{name} must be a list of KEY=VALUE strings", f"study.conditions.{name}"
            )
        if NAME_CHARS.search(name):
            raise _fail(path, f"study.conditions: {name!r} is not a file name", f"study.conditions.{name}")
    common = ["--episodes", str(episodes), "--scale-range", str(scale[0]), str(scale[1])]
    common += ["--seed", str(study.get("seed", 0))]
    jobs, nominal = [], {}
    for job in trains:
        backend = study.get("backend") or job.backend
        for condition, sets in conditions.items():
            set_args = [a for s in sets for a in ("--set", s)]
            args = ["--policy", str(job.logdir), "--checkpoint", study.get("checkpoint", "best"), *common]
            args += ["--backend", backend, *set_args]
            _parse_with(evaluate.parse_args, args, f"study of run {job.name}", path)
            jobs.append(
                StudyJob(
                    f"{job.name}__{condition}",
                    out / "studies" / f"{job.name}__{condition}.json",
                    tuple(args),
                    job.name,
                    condition,
                )
            )
            if study.get("nominal", True):
                name = _nominal_name(job, condition)
                run_sets = [a for s in job.conditions for a in ("--set", s)]
                nominal_args = ["--antiswing", "on" if job.antiswing else "off", *common, "--backend", backend]
                nominal_args += [*run_sets, *set_args]
                nominal.setdefault(
                    name, StudyJob(name, out / "studies" / f"{name}.json", tuple(nominal_args), None, condition)
                )
    for item in nominal.values():
        _parse_with(evaluate.parse_args, list(item.args), f"study {item.name}", path)
    return jobs + list(nominal.values())


def check_started_runs(grid: Grid) -> None:
    """A run folder that a resume would continue must hold this grid's run: the same config but for the
    budget (a resume may extend it).  ConfigError naming the run otherwise: its flags changed in the grid file
    since, and a resume would silently go on with the folder's own."""
    from crane_mjx.learn import checkpoint

    def comparable(cfg):
        ppo = dataclasses.replace(cfg.ppo, num_timesteps=0, num_evals=0)
        return dataclasses.replace(cfg, ppo=ppo)

    for job in grid.trains:
        if not (job.logdir / checkpoint.CONFIG_FILE).is_file():
            continue
        try:
            held = checkpoint.read_config(job.logdir)
        except UserError as err:
            raise _fail(grid.path, f"run {job.name}: {err}") from None
        if comparable(held) != comparable(job.config):
            raise _fail(
                grid.path,
                f"run {job.name}: {job.logdir} holds a run of another config than the grid file gives it now "
                "(move the folder away, or give the grid another out)",
            )
