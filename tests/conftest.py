"""Suite-wide settings: hypothesis derandomised (the same examples on every run and
machine, so CI results repeat); `HYPOTHESIS_PROFILE=explore` draws fresh examples."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
