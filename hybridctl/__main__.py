"""``python -m hybridctl``: the command line, as the ``hybridctl`` script."""

from hybridctl.cli import main

raise SystemExit(main())
