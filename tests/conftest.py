"""Shared pytest configuration: deterministic hypothesis profiles.

* ``ci`` (selected when the environment variable ``CI`` is set): 40 examples,
  derandomized, no deadline, failing examples printed as reproduction blobs.
* ``dev`` (otherwise): 25 examples, also derandomized so local runs are
  reproducible.

Select another profile explicitly with ``--hypothesis-profile NAME``.
"""

import os

from hypothesis import HealthCheck, settings

_COMMON = dict(
    derandomize=True,
    deadline=None,
    print_blob=True,
    database=None,  # no .hypothesis/ example database: runs depend only on the code
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)

settings.register_profile("ci", max_examples=40, **_COMMON)
settings.register_profile("dev", max_examples=25, **_COMMON)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


def pytest_configure(config):
    # hypothesis' failure report imports mypy_extensions, whose DeprecationWarning would turn
    # every falsified property into an INTERNALERROR under ``filterwarnings = error``.
    config.addinivalue_line(
        "filterwarnings", "ignore:mypy_extensions.TypedDict is deprecated:DeprecationWarning"
    )
