"""Test configuration: hypothesis profiles and the quick/slow tiers.

Hypothesis profiles (``HYPOTHESIS_PROFILE`` selects one):

* ``ci`` (the default, used by ``.ci/run`` and the README's test command): derandomized, no
  example database — every machine draws the same examples on every run, so a run that
  passes once passes again (a flaky property cannot reject a submission at random);
* ``random``: fresh random examples on every run, with the local example database, for
  exploring beyond the fixed draw (``HYPOTHESIS_PROFILE=random python -m pytest``); a
  failure it finds is replayed from the database and should become an explicit example.

Tiers: tests marked ``slow`` (long closed-loop runs, IPOPT cross-checks, full reports) are
skipped by ``python -m pytest -m "not slow"`` (the quick tier).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", derandomize=True, database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("random", deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
