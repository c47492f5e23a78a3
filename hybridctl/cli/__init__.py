"""The ``hybridctl`` command line.

:mod:`~hybridctl.cli.commands` holds the parser and the commands (``run``, ``paper``,
``compare``, ``replay``, the listings), :mod:`~hybridctl.cli.studies` the study commands
(``study``, ``studies``, ``tune``), and :mod:`~hybridctl.cli.startup` the guard that makes a
Ctrl-C during the imports one line. Nothing is imported here, so that the guard is installed
before the library's heavy imports.
"""
