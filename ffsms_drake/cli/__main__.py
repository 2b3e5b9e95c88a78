"""``python -m ffsms_drake.cli``: the same entry point as the console script."""

import sys

from ffsms_drake.cli.main import main

sys.exit(main())
