"""pytest hooks and shared fixtures; helper functions are in helpers.py."""
import pytest
import warp as wp

from dem_warp.specimen.build import small_cube


def cuda_available() -> bool:
    return wp.get_cuda_device_count() > 0


def pytest_collection_modifyitems(config, items):
    if cuda_available():
        return
    skip = pytest.mark.skip(reason="no CUDA device")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="module")
def cube():
    """Jerier packing of a 6 mm cube (379 spheres), faces tangent to the walls."""
    return small_cube()


# the Python API's device 'auto' is Warp's default device: the CPU tests run on the CPU wherever
# they run (the GPU tests name their device)
wp.set_device("cpu")
