"""``python -m zeroplay``: the same as the ``zeroplay`` command."""

import sys

from zeroplay.cli.main import main

sys.exit(main())
