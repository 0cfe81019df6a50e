"""The viewer refuses to start without a display (tests never open one)."""

import pytest

from simplant import Plant, PlantConfig, PlantError, launch_viewer


def test_viewer_needs_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(PlantError, match="display"):
        launch_viewer(Plant(PlantConfig(scene=False)))
