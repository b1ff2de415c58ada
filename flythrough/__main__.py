"""``python -m flythrough`` runs the command line."""

import sys

from flythrough.cli import main

sys.exit(main())
