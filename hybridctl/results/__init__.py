"""What a run leaves: its logged result, the files of its output folder, its reports.

:mod:`~hybridctl.results.result` (the logged signals, self-checks, save and load),
:mod:`~hybridctl.results.outputs` (a run's folder: result files, metrics, figures, replay,
summary), :mod:`~hybridctl.results.report` (figures, the claims table, ``metrics.json``),
:mod:`~hybridctl.results.comparison` (every controller on one case),
:mod:`~hybridctl.results.advice` (what to change after failing claims) and
:mod:`~hybridctl.results.atomic_files` (files written whole or not at all). Modules are imported
where they are used, not here.
"""
