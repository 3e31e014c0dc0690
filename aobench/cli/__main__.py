"""``python -m aobench.cli``: the same as ``aobench`` (and ``python -m aobench``)."""

import sys

from aobench.cli import main

sys.exit(main())
