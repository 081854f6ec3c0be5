"""The soak tier: thousands of frames, minutes; every test here is marked ``soak`` and ``gpu``
(``pytest -m "gpu and not soak"`` leaves them out)."""

from pathlib import Path

import pytest
from support import mark_folder


def pytest_collection_modifyitems(items):
    mark_folder(items, Path(__file__).parent, pytest.mark.soak, pytest.mark.gpu)
