"""``python -m hybridctl``: the command line, as the ``hybridctl`` script."""

from hybridctl.cli.commands import run

run()
