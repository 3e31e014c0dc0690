"""``python -m aobench.report RUN_DIR [RUN_DIR_B] [--allow-mixed-devices] [--out DIR]``."""

import sys

from aobench.report.cli import main

sys.exit(main())
