"""``python -m ropearm.web RESULT.npz``: the same as ``ropearm view RESULT.npz``."""

import sys

from .cli import main

sys.exit(main())
