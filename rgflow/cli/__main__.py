"""``python -m rgflow.cli``: the ``rgflow`` command."""

import sys

from rgflow.cli import main

sys.exit(main())
