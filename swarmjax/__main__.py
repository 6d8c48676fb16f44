"""``python -m swarmjax``: the ``swarmjax`` command line."""

from swarmjax.cli import main

raise SystemExit(main())
