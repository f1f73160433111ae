"""``python -m washfit`` runs the command line."""

import sys

from washfit.cli import main

sys.exit(main())
