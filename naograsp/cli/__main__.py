"""``python -m naograsp.cli``: the `naograsp` command."""

import sys

from naograsp.cli import main

sys.exit(main())
