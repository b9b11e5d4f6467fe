import warnings

import pytest
import torch

warnings.filterwarnings("ignore", category=DeprecationWarning)


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    torch.manual_seed(0)


def pytest_collection_modifyitems(items):
    """Slow tests first, so that under ``--dist loadgroup`` (which hands each worker one
    test at a time, the book's group first) the runs of minutes start at once on both
    workers instead of trailing the quick ones. A stable sort: files keep their order."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
