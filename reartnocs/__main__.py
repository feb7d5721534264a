"""``python -m reartnocs`` = the ``reartnocs`` command."""

from .cli import main

raise SystemExit(main())
