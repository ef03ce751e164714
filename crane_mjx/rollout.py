"""``python -m crane_mjx.rollout``: command-line entry point; the code is :mod:`crane_mjx.study.rollout`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.study.rollout import main

if __name__ == "__main__":
    sys.exit(run_main(main))
