"""``python scripts/beyond_paper_study.py``: the command the committed studies under experiments/beyond_paper
record; the study is :mod:`crane_mjx.study.beyond_paper` (``python -m crane_mjx.beyond_paper``)."""

import sys

from crane_mjx.study.beyond_paper import main

if __name__ == "__main__":
    sys.exit(main())
