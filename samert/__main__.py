"""``python -m samert`` = the ``samert`` command."""

import sys

from .cli import main

sys.exit(main())
