"""``python -m pmplan``: the ``pmplan`` command line."""

import sys

from pmplan.cli import main

sys.exit(main())
