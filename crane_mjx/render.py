"""``python -m crane_mjx.render``: command-line entry point; the code is :mod:`crane_mjx.viz.render`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.viz.render import main

if __name__ == "__main__":
    sys.exit(run_main(main))
