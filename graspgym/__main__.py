"""``python -m graspgym``: the ``graspgym`` command."""

import sys

from .cli import main

sys.exit(main())
