"""``msr-campaign``: many fault scenarios on the in-process fast path, in four modules.

- :mod:`~msr_orchestrator.studies.campaign.spec`: the spec's schema, :func:`load_spec` and
  :func:`enumerate_runs` (each run a :class:`RunSpec` with a stable id);
- :mod:`~msr_orchestrator.studies.campaign.engines`: one run (:func:`execute`, a results.csv row) and
  the engines that run many (a local fork pool, a dask.distributed cluster);
- :mod:`~msr_orchestrator.studies.campaign.aggregates`: detection, false-alarm and isolation statistics
  and the threshold sweep (ROC) from the rows;
- :mod:`~msr_orchestrator.studies.campaign.runner`: the resumable campaign folder (``results.csv``,
  ``spec.yaml``, ``version.txt``, ``aggregates.md``), its progress and the command line
  (``python -m msr_orchestrator.studies.campaign`` runs it).
"""
