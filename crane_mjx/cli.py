"""What every command-line tool of the package shares: one-line errors.

argparse answers a bad flag with its whole usage text (thirty lines for ``crane_mjx.train``) before the
error; here the error is one line, exit code 2, like every other bad input (``crane_mjx.errors``).
"""

from __future__ import annotations

import argparse
import pathlib
import sys


def run_main(main, argv=None) -> int:
    """A command's ``main`` with a result that could not be written (``errors.OutputError``: a full disk, a
    read-only folder) as one error line and exit 2 instead of a traceback; what was complete stays, and a
    command that reuses its finished parts (train --resume, sweep) continues where it stopped."""
    from crane_mjx.errors import OutputError

    try:
        return main(argv)
    except OutputError as err:
        print(f"error: {err}; free space (or choose another output) and run the command again", file=sys.stderr)
        return 2


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line: ``error: argument --num-envs: invalid int value: 'x'``."""

    def error(self, message: str):
        self.exit(2, f"error: {' '.join(message.split())} (--help lists the flags of {self.prog})\n")


# --backend of every command: "auto" (the default) picks the physics engine that suits JAX's default device
BACKEND_CHOICES = ("auto", "mjx", "native")
BACKEND_HELP = (
    "physics engine: auto (default: MuJoCo C on the host where JAX's default device is a CPU, MJX where it is a "
    "GPU or TPU), mjx (MuJoCo XLA) or native (MuJoCo C through a host callback); docs/task.md"
)


def resolve_backend(backend: str | None) -> str:
    """The engine ``--backend`` names; ``auto`` (or None) asks JAX for its default device (which starts JAX's
    backends: call it after the host-device count is set): MuJoCo's C engine on a CPU, where it runs the same
    episodes several times faster than MJX, and MJX on a GPU or TPU, where the native engine's callback would
    leave the accelerator idle."""
    if backend not in (None, "auto"):
        return backend
    import jax

    return "native" if jax.default_backend() == "cpu" else "mjx"


def add_episode_flags(p: argparse.ArgumentParser, *, episodes_help: str, antiswing_help: str) -> None:
    """The flags that say which of the study's episodes run and under which controller and conditions, shared
    by ``crane_mjx.evaluate`` and ``crane_mjx.render`` (so that episode i of the one is episode i of the other)."""
    p.add_argument(
        "--policy",
        type=pathlib.Path,
        default=None,
        help="trained run directory or checkpoint (default: none, the nominal controller alone)",
    )
    p.add_argument("--checkpoint", default="best", help="'best' (default), 'latest' or a step number")
    p.add_argument("--antiswing", choices=("on", "off"), default=None, help=antiswing_help)
    p.add_argument(
        "--scale-range",
        type=float,
        nargs=2,
        default=(0.5, 1.5),
        metavar=("LO", "HI"),
        help="domain-randomisation scale range (default 0.5 1.5, the training range)",
    )
    p.add_argument("--episodes", type=int, default=300, help=episodes_help)
    p.add_argument("--side", choices=("left", "right", "both"), default="both")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episode-steps", type=int, default=None, help="time limit (default: the paper's 1300)")
    p.add_argument("--backend", choices=BACKEND_CHOICES, default="auto", help=BACKEND_HELP)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change the env beyond the paper's task, e.g. --set perception.enabled=true or --set "
        "actuator.model=hydraulic (dotted EnvConfig names, JSON values; a policy runs under the "
        "conditions it was trained under unless set; recorded as env_overrides)",
    )


def note_engine(backend: str, flag: str = "--backend") -> None:
    """One line on stderr when MJX physics runs on a CPU, where MuJoCo's C engine runs the same episodes several
    times faster (docs/task.md, physics back-ends): the user chose MJX."""
    if backend != "mjx":
        return
    import jax

    if jax.default_backend() == "cpu":
        print(
            f"note: MJX physics on a CPU (compiles for minutes); {flag} native runs the same episodes several "
            "times faster here",
            file=sys.stderr,
            flush=True,
        )
