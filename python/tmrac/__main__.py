"""``python -m tmrac``: the ``tmrac`` command (:func:`tmrac.cli.main`)."""

from .cli import main

raise SystemExit(main())
