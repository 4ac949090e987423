import sys

from lere.cli import main

sys.exit(main())
