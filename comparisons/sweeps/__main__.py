"""``python -m comparisons.sweeps``: the command line of :mod:`comparisons.sweeps.cli`.

Only this file runs as ``__main__``; the work it submits to a cluster lives in importable modules,
so it pickles by reference.
"""

import sys

from comparisons.sweeps.cli import main

sys.exit(main())
