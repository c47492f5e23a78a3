"""``python -m hybridctl``: the command line, as the ``hybridctl`` script."""

from hybridctl.cli import run

run()
