"""What every command-line tool of the package shares: one-line errors.

argparse answers a bad flag with its whole usage text (thirty lines for ``crane_mjx.train``) before the
error; here the error is one line, exit code 2, like every other bad input (``crane_mjx.errors``).
"""

from __future__ import annotations

import argparse


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line: ``error: argument --num-envs: invalid int value: 'x'``."""

    def error(self, message: str):
        self.exit(2, f"error: {' '.join(message.split())} (--help lists the flags of {self.prog})\n")
