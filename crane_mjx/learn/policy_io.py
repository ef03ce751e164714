"""What goes into a trained residual policy and what comes out, element by element: the description a
controller engineer implements the observation builder and the residual's use from (``policy_io.json`` /
``policy_io.md`` beside an exported policy).

    from crane_mjx.learn import policy_io
    desc = policy_io.describe(train_config)          # dict: observation (78 entries), action, timing, ...
    policy_io.write(dest, desc)                      # dest/policy_io.json and dest/policy_io.md

The order is the env's (``crane_mjx.sim.observations``); units are SI, angles in radians, positions in the
world frame of the crane base (z up).  The policy normalises its raw observation itself (the running mean and
std of its training are part of its parameters), so the entries below are raw sensor and planner values.
"""

from __future__ import annotations

import pathlib

from crane_mjx import files
from crane_mjx.sim.config import action_size
from crane_mjx.sim.model import CRANE_JOINTS, SWING_JOINTS
from crane_mjx.sim.observations import HISTORY, LAYOUT, OBS_SIZE

SLIDE_JOINTS = ("ext1", "ext2", "ext3", "ext4")  # telescopic extensions (m); the other crane joints turn (rad)
SEGMENT_NAMES = ("A (approach)", "B (insertion)", "C (lift)")


def _joint_unit(name: str, rate: bool) -> str:
    base = "m" if name in SLIDE_JOINTS else "rad"
    return f"{base}/s" if rate else base


def _history_entries(group: str, names, unit_of, quantity: str, frame: str, source: str) -> list[dict]:
    """Entries of a history block: newest sample first (t, t-1, t-2), each sample all of ``names``."""
    out = []
    for lag in range(HISTORY):
        for n in names:
            out.append(
                {
                    "name": f"{group}[{n}]@t-{lag}",
                    "quantity": quantity,
                    "unit": unit_of(n),
                    "frame": frame,
                    "history": lag,
                    "source": source,
                }
            )
    return out


def observation_entries(residual_space: str = "joint") -> list[dict]:
    """The 78 observation entries in order, each with index, name, quantity, unit, frame, history lag (control
    steps back; None for single values) and source."""
    joint, world = "joint space", "world frame, relative to the TCP"
    entries = []
    entries += _history_entries(
        "crane_q", CRANE_JOINTS, lambda n: _joint_unit(n, False), "crane joint position", joint, "joint sensor"
    )
    entries += _history_entries(
        "crane_qd", CRANE_JOINTS, lambda n: _joint_unit(n, True), "crane joint velocity", joint, "joint sensor"
    )
    entries += _history_entries(
        "unit_q", SWING_JOINTS, lambda n: "rad", "discharge-unit cardan angle (passive)", joint, "angle sensor"
    )
    entries += _history_entries(
        "unit_qd", SWING_JOINTS, lambda n: "rad/s", "discharge-unit cardan rate (passive)", joint, "angle sensor"
    )
    entries += _history_entries(
        "ref_rel",
        ("x", "y", "z"),
        lambda n: "m",
        "active reference point minus the TCP, p_ref - p_tcp",
        world,
        "reference planner and forward kinematics",
    )
    entries.append(
        {
            "name": "tube_delta",
            "quantity": "tube margin: max(-r/2, r - distance of the TCP to the active segment's line), > 0 inside",
            "unit": "m",
            "frame": None,
            "history": None,
            "source": "reference planner (tube radius r of the training config)",
        }
    )
    for n in CRANE_JOINTS:
        entries.append(
            {
                "name": f"prev_u_nor[{n}]",
                "quantity": "the nominal controller's joint velocity command of the previous control step",
                "unit": _joint_unit(n, True),
                "frame": joint,
                "history": 1,
                "source": "nominal controller",
            }
        )
    names = ("vx", "vy", "vz") if residual_space == "tcp" else CRANE_JOINTS
    for i in range(7):
        used = i < len(names)
        entries.append(
            {
                "name": f"prev_action[{names[i]}]" if used else f"prev_action[{i}] (unused, 0)",
                "quantity": (
                    "the policy's previous output clipped to [-1, 1], in every segment (also where the residual "
                    "is not applied)"
                    if used
                    else "always 0 (a 3-d TCP residual fills the first 3 entries)"
                ),
                "unit": "1 (action units)",
                "frame": None,
                "history": 1,
                "source": "previous policy output",
            }
        )
    for i, e in enumerate(entries):
        e["index"] = i
    assert len(entries) == OBS_SIZE
    return entries


def describe(train_cfg, step: int | None = None, commit: str | None = None) -> dict:
    """The whole interface of a policy trained with ``train_cfg`` (a ``TrainConfig``)."""
    from crane_mjx.learn import checkpoint

    env = train_cfg.env
    r = env.residual
    n = action_size(r)
    if r.space == "tcp":
        action = [
            {
                "index": i,
                "name": f"v_{axis}",
                "meaning": f"TCP velocity along world {axis}",
                "scale": r.tcp_scale[i],
                "unit_after_scaling": "m/s",
            }
            for i, axis in enumerate("xyz")
        ]
        use = (
            "a = clip(output, -1, 1); v = tcp_scale * a (m/s, world frame); u_res = J_lambda^+(q) v with the nominal "
            f"IK's damped pseudo-inverse (damping {env.ik.damping}); u = u_nor + u_res"
        )
    else:
        action = [
            {
                "index": i,
                "name": name,
                "meaning": f"{name} joint velocity added to the nominal command",
                "scale": r.scale[i],
                "unit_after_scaling": _joint_unit(name, True),
            }
            for i, name in enumerate(CRANE_JOINTS)
        ]
        use = (
            "a = clip(output, -1, 1); u = u_nor + scale * a"
            if r.mode == "add"
            else (
                f"a = clip(output, -1, 1); lam = {r.blend_lambda_max} * tanh(|p_ref - p_tcp| / {r.blend_error_ref}); "
                "u = (1 - lam) u_nor + lam * blend_scale * a"
            )
        )
    return {
        "format": "crane_mjx policy interface 1",
        "observation_size": OBS_SIZE,
        "observation_layout": {k: list(v) for k, v in LAYOUT.items()},
        "observation": observation_entries(r.space),
        "observation_note": (
            "raw values, newest sample first in each history block; the policy normalises them itself. At an "
            "episode start every history slot holds the first sample, and the previous nominal command and the "
            "previous actions are 0."
        ),
        "action_size": n,
        "action": action,
        "action_use": use + " (the joint velocity limits of the controller apply to u afterwards)",
        "residual_space": r.space,
        "residual_mode": r.mode,
        "residual_segments": [SEGMENT_NAMES[s] for s in r.segments],
        "residual_segment_note": "outside these segments the controller ignores the output (u = u_nor)",
        "control_period_s": env.control_dt,
        "decision_every_control_steps": r.hold_steps,
        "hold_note": (
            "a new output is used only on control steps 0, k, 2k, ... of an episode and held in between"
            if r.hold_steps > 1
            else "a new output at every control step"
        ),
        "variant": train_cfg.variant,
        "antiswing": env.antiswing.enabled,
        "step": step,
        "commit": commit,
        "training_config": checkpoint.config_to_dict(train_cfg),
    }


def to_markdown(desc: dict) -> str:
    lines = [
        f"# Policy interface ({desc['variant']}, residual in {desc['residual_space']} space)",
        "",
        f"Control period {desc['control_period_s'] * 1e3:.0f} ms; {desc['hold_note']} "
        f"(k = {desc['decision_every_control_steps']}). Residual applied in segment(s) "
        f"{', '.join(desc['residual_segments'])}; {desc['residual_segment_note']}.",
        f"Checkpoint step {desc['step']}; layout as defined by crane_mjx at commit {desc['commit'] or 'unknown'}.",
        "",
        "## Output",
        "",
        f"{desc['action_size']} values: {desc['action_use']}.",
        "",
        "| index | name | meaning | scale | unit after scaling |",
        "|---|---|---|---|---|",
    ]
    for a in desc["action"]:
        lines.append(f"| {a['index']} | {a['name']} | {a['meaning']} | {a['scale']} | {a['unit_after_scaling']} |")
    lines += [
        "",
        "## Input",
        "",
        f"{desc['observation_size']} values; {desc['observation_note']}",
        "",
        "| index | name | quantity | unit | frame | steps back | source |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in desc["observation"]:
        back = "" if e["history"] is None else str(e["history"])
        lines.append(
            f"| {e['index']} | {e['name']} | {e['quantity']} | {e['unit']} | {e['frame'] or ''} | {back} | "
            f"{e['source']} |"
        )
    return "\n".join(lines) + "\n"


def write(dest: pathlib.Path, desc: dict) -> None:
    """``dest/policy_io.json`` and ``dest/policy_io.md``, each written atomically."""
    dest = pathlib.Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    files.write_json(dest / "policy_io.json", desc)
    files.write_text(dest / "policy_io.md", to_markdown(desc))
