"""``python -m msr_orchestrator.studies.campaign SPEC --out DIR``: the ``msr-campaign`` command."""

from msr_orchestrator.studies.campaign.runner import cli

cli()
