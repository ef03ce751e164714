"""What every command-line tool of the package shares: one-line errors.

argparse answers a bad flag with its whole usage text (thirty lines for ``crane_mjx.train``) before the
error; here the error is one line, exit code 2, like every other bad input (``crane_mjx.errors``).
"""

from __future__ import annotations

import argparse
import pathlib
import sys


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line: ``error: argument --num-envs: invalid int value: 'x'``."""

    def error(self, message: str):
        self.exit(2, f"error: {' '.join(message.split())} (--help lists the flags of {self.prog})\n")


def add_episode_flags(
    p: argparse.ArgumentParser, *, episodes_help: str, antiswing_help: str, backend_help: str
) -> None:
    """The flags that say which of the study's episodes run and under which controller and conditions, shared
    by ``crane_mjx.evaluate`` and ``crane_mjx.render`` (so that episode i of the one is episode i of the other)."""
    from crane_mjx.sim.config import BACKENDS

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
    p.add_argument("--backend", choices=BACKENDS, default="mjx", help=backend_help)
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
    times faster (docs/task.md, physics back-ends): the user chose MJX or left the default."""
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
