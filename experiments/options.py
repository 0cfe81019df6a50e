"""Options shared by every experiment (the ``htmpc experiments`` command line maps onto them)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from experiments.plant import PlantOptions, plants_named
from htmpc.errors import ConfigError

Progress = Callable[[int, int], None]
"""progress(done, total): called after each unit of work (a closed-loop run)."""

PAPER_TESTS = 25
"""Random square-wave tests in the paper."""


@dataclass(frozen=True)
class ExperimentOptions:
    """Attributes:
    seed: seed of the random square-wave generator and of the measurement noise.
    tests: number of random square-wave tests.
    out: output folder; each experiment writes into ``out / <name>``.
    plant: ``"ideal"``, ``"realistic"`` or ``"both"`` (see :mod:`experiments.plant`).
    duration: square-wave test length [s] (the paper: 16; shorter only for smoke tests).
    jobs: worker processes of the experiments made of many independent closed-loop runs (the square-wave
        tests); 1 runs them in this process. The results do not depend on it.
    """

    seed: int = 0
    tests: int = PAPER_TESTS
    out: Path = Path("results")
    plant: str = "both"
    duration: float = 16.0
    jobs: int = 2

    def __post_init__(self) -> None:
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise ConfigError(f"jobs must be an integer >= 1, got {self.jobs!r}")
        if self.tests < 1:
            raise ConfigError(f"tests must be >= 1, got {self.tests}")
        if not self.duration > 0:
            raise ConfigError(f"duration must be > 0 s, got {self.duration}")
        plants_named(self.plant)  # validates the name

    @property
    def plants(self) -> list[PlantOptions]:
        return plants_named(self.plant)

    def folder(self, name: str) -> Path:
        """The experiment's output folder (created)."""
        path = Path(self.out) / name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def noise_seed(self, test: int) -> int:
        """Seed of the measurement noise of test number ``test`` (0-based)."""
        return 1000 * self.seed + test
