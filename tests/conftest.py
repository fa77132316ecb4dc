import shutil

import pytest


def pytest_collection_modifyitems(config, items):
    """YADE tests need the Debian yade binary; `make test` installs it, so a missing one is an error there."""
    if shutil.which("yade"):
        return
    for item in items:
        if "yade" in item.keywords:
            item.add_marker(pytest.mark.skip(reason="yade not installed (run `make test`, which installs it)"))
