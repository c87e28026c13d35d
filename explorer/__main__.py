"""``python -m explorer``: the ``swg`` command line (explorer.entry, as the console script)."""
import sys

from .entry import main

sys.exit(main())
