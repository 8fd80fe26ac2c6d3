"""``python -m ropearm.sweep SPEC.json --out DIR``: see :mod:`ropearm.sweep.cli`."""

import sys

from .cli import main

if __name__ == "__main__":  # the guard matters: Dask's worker processes re-import __main__
    sys.exit(main())
