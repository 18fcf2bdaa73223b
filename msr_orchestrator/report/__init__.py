"""``msr-report``: figures and a markdown summary of a recorded run (its bag) or of a campaign folder."""


class ReportError(ValueError):
    """An input that cannot be reported on; the message names the file and what is wrong with it."""
