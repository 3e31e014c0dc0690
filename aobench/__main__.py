import sys

from aobench.cli import main

sys.exit(main())
