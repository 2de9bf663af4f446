"""The container tests' order: the image tests last in the session, so that the image build which ``.ci/run``
starts in the background (``.ci/podman.sh``) overlaps the rest of the suite instead of holding it up."""

from __future__ import annotations

from pathlib import Path

IMAGE_TESTS = Path(__file__).with_name("test_container_image.py")


def pytest_collection_modifyitems(session, config, items) -> None:
    items.sort(key=lambda item: item.path == IMAGE_TESTS)  # stable: each group keeps its order
