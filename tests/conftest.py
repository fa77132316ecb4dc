import os
import shutil

import pytest

REQUIRE_ALL = os.environ.get("REQUIRE_ALL") == "1"
"""Set by `make test` (which installs YADE and Chromium first): then a missing one fails the run
instead of skipping tests."""


def pytest_collection_modifyitems(config, items):
    """YADE tests need the Debian yade binary.  Outside `make test` they are skipped without it; under
    `make test` (REQUIRE_ALL=1) a missing binary is an error, so a broken install cannot pass green."""
    if shutil.which("yade"):
        return
    if REQUIRE_ALL and any("yade" in item.keywords for item in items):
        raise pytest.UsageError(
            "yade is not installed but `make test` requires it (REQUIRE_ALL=1): its system-deps step failed"
        )
    for item in items:
        if "yade" in item.keywords:
            item.add_marker(pytest.mark.skip(reason="yade not installed (run `make test`, which installs it)"))


@pytest.fixture
def cmdline():
    """``cmdline(proc)``: a psutil process's command line as one string, or "" for a process that ended (or
    became a zombie) since it was listed: children are listed and then read, and a child may go in between."""

    def read(proc) -> str:
        import psutil

        try:
            return " ".join(proc.cmdline())
        except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
            return ""

    return read
