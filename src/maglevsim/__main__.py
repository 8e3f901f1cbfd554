"""``python -m maglevsim``: the command line (:func:`maglevsim.cli.main`)."""

from .cli import main

raise SystemExit(main())
