"""``python -m crane_mjx.bench``: command-line entry point; the code is :mod:`crane_mjx.study.bench`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.study.bench import main

if __name__ == "__main__":
    sys.exit(run_main(main))
