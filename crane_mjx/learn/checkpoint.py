"""Orbax checkpoints of PPO runs and the config beside them.

Layout of a run directory::

    <logdir>/config.json                  the full TrainConfig (env + PPO), written at the start
    <logdir>/checkpoints/<step>/params/   Orbax PyTree: normalizer, policy and value parameters
    <logdir>/checkpoints/<step>/meta.json step, eval metrics, wall time -- written *after* Orbax has
                                          finished, so its presence marks a complete checkpoint
    <logdir>/checkpoints/best.json        the step with the best eval success so far (and its metrics)

``latest_step`` / ``best_step`` only ever return complete checkpoints; ``restore`` raises
``CheckpointError`` with one message for anything missing, partial or corrupt.  Every JSON file here is
written atomically (``crane_mjx.files``): a kill leaves the old file or the new one, and ``meta.json``
appears only once it is whole.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
from typing import Any

import numpy as np

from crane_mjx import files
from crane_mjx.errors import FileContentError, OutputError, UserError

CONFIG_FILE = "config.json"
META_FILE = "meta.json"
BEST_FILE = "best.json"
INIT_FROM_FILE = "init_from.json"  # run and step a run started from (train --init-from)


class CheckpointError(UserError, RuntimeError):
    """A checkpoint is missing, incomplete or unreadable; the message says which and where."""


def _to_jsonable(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [_to_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def config_to_dict(cfg) -> dict:
    return _to_jsonable(cfg)


def config_from_dict(cls, data: dict):
    """Rebuild a (nested, frozen) dataclass from ``config_to_dict`` output; lists become tuples."""
    from crane_mjx.fields import tuplify

    defaults = cls()
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, default = data[f.name], getattr(defaults, f.name)
        if dataclasses.is_dataclass(default):
            value = config_from_dict(type(default), value)
        else:
            value = tuplify(value)
        kwargs[f.name] = value
    return cls(**kwargs)


def write_config(logdir: pathlib.Path, cfg) -> None:
    """The MJCF is stored relative to the checkout when it is one of the checkout's files (normally
    ``models/loader_crane.xml``), so a run directory copied to another machine or clone names that
    clone's model, not the trainer's absolute path."""
    from crane_mjx.sim.config import REPO_ROOT

    data = config_to_dict(cfg)
    model = pathlib.Path(data["env"]["model_path"]).resolve()
    if model.is_relative_to(REPO_ROOT):
        data["env"]["model_path"] = model.relative_to(REPO_ROOT).as_posix()
    logdir.mkdir(parents=True, exist_ok=True)
    files.write_json(logdir / CONFIG_FILE, data)


# Options that runs of earlier versions may carry in their config.json, with the value that meant "off", and
# the last commit that had them: a run with one of them off reads as today's config, a run with one of them
# on only at that commit (docs/research_log.md names the runs that used each).
RETIRED_OPTIONS = {
    "ppo.critic_warmup_steps": 0,
    "ppo.network.mean_clip_scale": None,
    "ppo.network.noise_hold_steps": 1,
    "ppo.network.normalize_values": False,
}
RETIRED_AFTER = "da44537"


def read_config_dict(logdir: pathlib.Path) -> dict:
    """A run's ``config.json`` as a dict, without the retired options it has at their "off" value (those it
    has on stay: ``read_config`` refuses them, a report such as ``crane_mjx.diagnose`` may show them)."""
    path = logdir / CONFIG_FILE
    if not path.is_file():
        raise CheckpointError(f"no {CONFIG_FILE} in {logdir}: not a crane_mjx training run directory")
    try:
        data = files.read_json_dict(path, "run config")
    except FileContentError as err:
        raise CheckpointError(str(err)) from err
    for dotted, off in RETIRED_OPTIONS.items():
        section, name = _section(data, dotted)
        if name in section and section[name] == off:
            del section[name]
    return data


def _section(data: dict, dotted: str) -> tuple[dict, str]:
    """The dict that holds a dotted key's last part in a nested config dict ({} where there is none), and
    that part."""
    *parents, name = dotted.split(".")
    for key in parents:
        data = data.get(key) if isinstance(data, dict) else None
    return (data if isinstance(data, dict) else {}), name


def retired_in(data: dict) -> list[str]:
    """The retired options a config dict (``read_config_dict``) has on, as ``key = value``."""
    found = []
    for dotted in RETIRED_OPTIONS:
        section, name = _section(data, dotted)
        if name in section:
            found.append(f"{dotted} = {json.dumps(section[name])}")
    return found


def config_dict_with_retired(logdir: pathlib.Path) -> dict:
    """For reports on old runs (``crane_mjx.diagnose``): a run's whole config as ``config_to_dict`` gives it
    (today's fields, defaults where the run's file has none) plus the retired options the run had on."""
    from crane_mjx.learn.ppo_config import TrainConfig

    data = read_config_dict(logdir)
    retired = {}
    for dotted in RETIRED_OPTIONS:
        section, name = _section(data, dotted)
        if name in section:
            retired[dotted] = section.pop(name)
    full = config_to_dict(config_from_dict(TrainConfig, data))
    for dotted, value in retired.items():
        section, name = _section(full, dotted)  # today's config has every section a retired option sat in
        section[name] = value
    return full


def read_config(logdir: pathlib.Path):
    from crane_mjx.learn.ppo_config import TrainConfig

    path = logdir / CONFIG_FILE
    data = read_config_dict(logdir)
    if retired := retired_in(data):
        raise CheckpointError(
            f"{path}: the run was trained with {', '.join(retired)}, an option this version no longer has; "
            f"load or resume it at commit {RETIRED_AFTER} (git checkout {RETIRED_AFTER})"
        )
    try:
        cfg = config_from_dict(TrainConfig, data)
    except (TypeError, ValueError, AttributeError) as err:
        raise CheckpointError(f"{path} is corrupt or from an incompatible version: {err}") from err
    return _localise_model_path(cfg)


def _localise_model_path(cfg):
    """A relative MJCF path (what ``write_config`` stores) is relative to this checkout.  Runs written
    before that, or elsewhere (the GPU machine), name the MJCF by the trainer's absolute path: when
    that file is missing here and the run used the packaged model, point at this checkout's copy."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import DEFAULT_MODEL, REPO_ROOT

    stored = pathlib.Path(cfg.env.model_path)
    if not stored.is_absolute():
        return dataclasses.replace(cfg, env=replace(cfg.env, model_path=str(REPO_ROOT / stored)))
    if not stored.is_file() and stored.name == DEFAULT_MODEL.name:
        return dataclasses.replace(cfg, env=replace(cfg.env, model_path=str(DEFAULT_MODEL)))
    return cfg


def checkpoint_dir(logdir: pathlib.Path) -> pathlib.Path:
    return logdir / "checkpoints"


def complete_steps(logdir: pathlib.Path) -> list[int]:
    root = checkpoint_dir(logdir)
    if not root.is_dir():
        return []
    steps = []
    for child in root.iterdir():
        if child.is_dir() and child.name.isdigit() and (child / META_FILE).is_file() and (child / "params").is_dir():
            steps.append(int(child.name))
    return sorted(steps)


def remove_incomplete(logdir: pathlib.Path) -> list[pathlib.Path]:
    """Remove the step folders of ``checkpoints/`` that are not complete (no meta.json or params/: a save that a
    kill or a full disk stopped; never read, ``complete_steps``), and return them."""
    import shutil

    root = checkpoint_dir(logdir)
    complete = set(complete_steps(logdir))
    removed = []
    for child in sorted(root.iterdir()) if root.is_dir() else []:
        if child.is_dir() and child.name.isdigit() and int(child.name) not in complete:
            shutil.rmtree(child, ignore_errors=True)
            removed.append(child)
    return removed


def last_complete(logdir: pathlib.Path) -> str:
    """'the last complete checkpoint is step N' (or 'no checkpoint is complete'), for the line a failed write
    ends with."""
    last = latest_step(logdir)
    return f"the last complete checkpoint is step {last:,d}" if last is not None else "no checkpoint is complete"


def latest_step(logdir: pathlib.Path) -> int | None:
    steps = complete_steps(logdir)
    return steps[-1] if steps else None


def read_best(logdir: pathlib.Path) -> dict | None:
    """checkpoints/best.json (step, metric, score, metrics), None if the run has none yet."""
    path = checkpoint_dir(logdir) / BEST_FILE
    if not path.is_file():
        return None
    try:
        best = files.read_json_dict(path, "best-checkpoint marker", required=("step", "score"))
        int(best["step"]), float(best["score"])
    except FileContentError as err:
        raise CheckpointError(str(err)) from err
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"{path} (best-checkpoint marker) holds a step or score that is not a number") from err
    return best


def marked_best_step(logdir: pathlib.Path) -> int | None:
    """The step best.json marks, complete or not (None without best.json)."""
    best = read_best(logdir)
    return None if best is None else int(best["step"])


def best_step(logdir: pathlib.Path) -> int | None:
    """The best checkpoint's step if that checkpoint is complete, else None."""
    step = marked_best_step(logdir)
    return step if step is not None and step in complete_steps(logdir) else None


def params_to_tree(params) -> dict:
    """(normalizer, policy, value) -> plain nested dict of numpy arrays."""
    import jax
    from flax import serialization

    normalizer, policy, value = params
    tree = {"normalizer": serialization.to_state_dict(normalizer), "policy": policy, "value": value}
    return jax.tree.map(np.asarray, serialization.to_state_dict(tree))


def _checkpointer():
    """An orbax StandardCheckpointer of this process alone. In a multi-host training only process 0 saves (Brax
    calls the progress function, which saves, there only) and every process restores for itself; orbax's
    default waits for all processes at a barrier, which the others never reach (a deadlock)."""
    import jax
    import orbax.checkpoint as ocp

    if jax.process_count() == 1:
        return ocp.StandardCheckpointer()
    me = jax.process_index()
    return ocp.StandardCheckpointer(
        multiprocessing_options=ocp.options.MultiprocessingOptions(primary_host=me, active_processes={me})
    )


def save(
    logdir: pathlib.Path,
    step: int,
    params,
    metrics: dict[str, float],
    wall_time: float,
    selection_metric: str = "eval/episode_success_at_done",
) -> pathlib.Path:
    """Write checkpoint ``step``; update best.json if ``selection_metric`` improved.  A checkpoint that cannot be
    written (a full disk) is removed and an ``OutputError`` names it, the cause and the last complete one."""
    import shutil

    target = checkpoint_dir(logdir) / str(step)
    tree = params_to_tree(params)
    try:
        target.mkdir(parents=True, exist_ok=True)
        # Orbax writes from background threads, which log every failed write as a traceback: refuse a write
        # that cannot fit before it starts (the arrays' bytes and 64 KiB for Orbax's metadata: a paper-preset
        # checkpoint holds 540 KB of files for 564 KB of arrays)
        import jax

        needed = sum(int(leaf.nbytes) for leaf in jax.tree.leaves(tree)) + (64 << 10)
        free = shutil.disk_usage(target).free
        if free < needed:
            raise OutputError(
                f"cannot write {target}: No space left on device ({free:,d} bytes free, ~{needed:,d} needed)"
            )
        with _checkpointer() as ckptr:
            ckptr.save((target / "params").absolute(), tree, force=True)
            ckptr.wait_until_finished()
        meta = {
            "step": int(step),
            "wall_time_s": float(wall_time),
            "metrics": {k: float(v) for k, v in metrics.items()},
        }
        files.write_json(target / META_FILE, meta)  # last, and atomically: its presence marks a complete checkpoint
    except Exception as err:
        shutil.rmtree(target, ignore_errors=True)  # a partial checkpoint is never left to be read
        cause = (
            err if isinstance(err, OutputError) else f"cannot write {target}: {getattr(err, 'strerror', None) or err}"
        )
        raise OutputError(f"{cause}; {last_complete(logdir)}") from err
    score = meta["metrics"].get(selection_metric)
    if score is not None:
        try:
            previous = read_best(logdir)
        except CheckpointError as err:  # a damaged marker is replaced by this checkpoint's (and said so)
            print(f"warning: {err}; replacing it", file=sys.stderr)
            previous = None
        if previous is None or score > previous["score"]:
            files.write_json(
                checkpoint_dir(logdir) / BEST_FILE,
                {"step": int(step), "metric": selection_metric, "score": score, "metrics": meta["metrics"]},
            )
    return target


def resolve(path: str | pathlib.Path, which: str = "best") -> tuple[pathlib.Path, int]:
    """(run directory, step) for a run directory, its checkpoints/ folder or one checkpoint folder.

    ``which``: 'best' (the latest if no best is marked; if the marked one is incomplete, the latest complete
    one, said on stderr), 'latest', or a step number.
    """
    which = str(which)
    if which not in ("best", "latest") and not which.isdigit():
        raise CheckpointError(f"checkpoint must be 'best', 'latest' or a step number, got {which!r}")
    path = pathlib.Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint path does not exist: {path}")
    if path.name.isdigit() and path.parent.name == "checkpoints":
        logdir, step = path.parent.parent, int(path.name)
        if step not in complete_steps(logdir):
            raise CheckpointError(
                f"checkpoint {path} is incomplete (no {META_FILE} or params/): the run was "
                "probably killed while saving; use an earlier step"
            )
        return logdir, step
    logdir = path.parent if path.name == "checkpoints" else path
    if not (logdir / CONFIG_FILE).is_file():
        raise CheckpointError(f"no {CONFIG_FILE} in {logdir}: not a crane_mjx training run directory")
    complete = complete_steps(logdir)
    latest = complete[-1] if complete else None
    if which == "latest":
        step = latest
    elif which == "best":
        marked = marked_best_step(logdir)
        step = marked if marked in complete else latest
        if marked is not None and marked not in complete and latest is not None:
            print(
                f"warning: {checkpoint_dir(logdir) / BEST_FILE} marks step {marked:,d}, whose checkpoint is "
                f"incomplete (no {META_FILE} or params/); using the latest complete one, step {latest:,d}",
                file=sys.stderr,
            )
    else:
        step = int(which)
        if step not in complete:
            raise CheckpointError(f"no complete checkpoint for step {step} in {checkpoint_dir(logdir)}")
    if step is None:
        raise CheckpointError(f"no complete checkpoint in {checkpoint_dir(logdir)}")
    return logdir, step


def _quiet_closed_event_loop() -> None:
    """After a damaged checkpoint's first read error, Orbax closes its event loop while TensorStore still has
    reads of the other arrays in flight; each one, finishing, reports 'RuntimeError: Event loop is closed'
    through ``sys.unraisablehook`` (dozens of tracebacks after the one-line error, measured with orbax
    0.12.13).  They say nothing the error does not: drop those, pass every other one on."""
    previous = sys.unraisablehook
    if getattr(previous, "crane_mjx_quiet", False):
        return

    def hook(unraisable):
        exc = unraisable.exc_value
        if isinstance(exc, RuntimeError) and str(exc) == "Event loop is closed":
            return
        previous(unraisable)

    hook.crane_mjx_quiet = True
    sys.unraisablehook = hook


def restore(logdir: pathlib.Path, step: int, template) -> tuple[Any, dict]:
    """Restore (normalizer, policy, value) into the structure of ``template``; returns (params, meta)."""
    import jax
    from flax import serialization

    target = checkpoint_dir(logdir) / str(step)
    try:
        meta = files.read_json_dict(target / META_FILE, "checkpoint metadata")
        with _checkpointer() as ckptr:
            tree = ckptr.restore((target / "params").absolute())
    except Exception as err:  # orbax raises many types for damaged files
        _quiet_closed_event_loop()
        raise CheckpointError(f"checkpoint {target} could not be read ({type(err).__name__}: {err})") from err
    normalizer_t, policy_t, value_t = template
    try:
        restored = serialization.from_state_dict(
            {"normalizer": serialization.to_state_dict(normalizer_t), "policy": policy_t, "value": value_t}, tree
        )
        normalizer = serialization.from_state_dict(normalizer_t, restored["normalizer"])
        params = (normalizer, restored["policy"], restored["value"])
        for got, want in zip(jax.tree.leaves(params), jax.tree.leaves(template), strict=True):
            if np.shape(got) != np.shape(want):
                raise ValueError(f"shape {np.shape(got)} != expected {np.shape(want)}")
    except Exception as err:
        raise CheckpointError(f"checkpoint {target} does not match the network of its config.json: {err}") from err
    params = jax.tree.map(lambda x: jax.numpy.asarray(x), params)
    return params, meta
