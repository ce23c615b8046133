"""``python -m mfdopt`` runs the command line."""

import sys

from mfdopt.cli import main

sys.exit(main())
