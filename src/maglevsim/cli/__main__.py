"""``python -m maglevsim.cli``: the command line."""

from . import main

raise SystemExit(main())
