"""Where a result came from: the command line that made it, the git commit of the code and the machine."""

from __future__ import annotations

import os
import pathlib
import platform
import shlex
import subprocess
import sys


def command_line(module: str, argv=None) -> str:
    """The command as a user retypes it: ``python -m <module>`` and the arguments, shell-quoted (a value with
    spaces such as ``--hardware "one NVIDIA H100"`` stays one argument when pasted back into a shell)."""
    args = sys.argv[1:] if argv is None else list(argv)
    return f"python -m {module}" + ("" if not args else " " + shlex.join(str(a) for a in args))


# outputs and prose: a sweep rewriting experiments/results*/ while it runs does not make its own code "dirty"
_NOT_CODE = (
    ":(exclude)experiments/results*",
    ":(exclude)experiments/training_cpu",
    ":(exclude)experiments/training_gpu",
    ":(exclude)*.md",
)


def git_commit() -> str | None:
    """HEAD of the checkout this package runs from, with ``-dirty`` when a tracked file that can change a
    result (code, model, configs, committed policies) differs from it."""
    root = pathlib.Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", *_NOT_CODE],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def environment_info() -> dict:
    """The machine and the versions a result was obtained with (JAX device, CPU model and count, jax, mujoco,
    Python): imports JAX."""
    import jax
    import mujoco

    dev = jax.devices()[0]
    return {
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}",
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        # None: JAX's default (TF32 products on Ampere and later GPUs); crane_mjx sets "highest" (crane_mjx._xla)
        "matmul_precision": jax.config.jax_default_matmul_precision,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
    }


def machine_name(environment: dict) -> str:
    """The machine of an ``environment_info`` record in words: the GPU's name, or the CPU's model and cores."""
    device = str(environment.get("device") or "?")
    if device.startswith("cpu") and environment.get("cpu"):
        return f"{environment['cpu']}, {environment.get('cpu_count', '?')} cores"
    return device.removeprefix("gpu:")


def cpu_model() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()
