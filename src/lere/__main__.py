"""``python -m lere``: the ``lere`` command."""

import sys

from lere.cli import main

sys.exit(main())
