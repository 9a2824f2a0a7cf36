"""``python -m zeroplay``: the same as the ``zeroplay`` command."""

import sys

from zeroplay.cli import main

sys.exit(main())
