"""``python -m epg``: the same command line as the ``epg`` script."""

import sys

from epg.cli import main

sys.exit(main())
