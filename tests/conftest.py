"""Settings for the whole suite."""

import os
import tempfile
from pathlib import Path

from hypothesis.configuration import set_hypothesis_home_dir

# Hypothesis' caches and example database go to /tmp, never to .hypothesis/ in the work tree.
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / f"msr-hypothesis-{os.getuid()}")
