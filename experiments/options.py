"""Options shared by every experiment (the ``htmpc experiments`` command line maps onto them)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.plant import PlantOptions, plants_named
from htmpc.config import HTMPCConfig
from htmpc.errors import ConfigError
from htmpc.paramsets import DEFAULT_PARAMS, ParamSet, load_params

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
    params: the controller's parameter set, a name or a file (:func:`htmpc.paramsets.load_params`).
    solve_delay_s: the authors' loop's fixed solve time [s]; None: each step's measured one.
    second_seed: the square-wave tests again with this seed (HTMPC, HTIDKC, HTMPC_EEW10, on the first plant
        option) for the fairness check; None: not run.
    """

    seed: int = 0
    tests: int = PAPER_TESTS
    out: Path = Path("results")
    plant: str = "both"
    duration: float = 16.0
    jobs: int = 2
    params: str = DEFAULT_PARAMS
    solve_delay_s: float | None = None
    second_seed: int | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise ConfigError(f"jobs must be an integer >= 1, got {self.jobs!r}")
        if self.tests < 1:
            raise ConfigError(f"tests must be >= 1, got {self.tests}")
        if not self.duration > 0:
            raise ConfigError(f"duration must be > 0 s, got {self.duration}")
        plants_named(self.plant, self.solve_delay_s)  # validates the name
        object.__setattr__(self, "_param_set", load_params(self.params))

    @property
    def plants(self) -> list[PlantOptions]:
        return plants_named(self.plant, self.solve_delay_s)

    @property
    def param_set(self) -> ParamSet:
        """The parameter set every controller of the experiment is built from."""
        return self._param_set  # type: ignore[attr-defined, no-any-return]

    def config(self, **overrides: Any) -> HTMPCConfig:
        """The parameter set's controller configuration with ``overrides`` (e.g. ``lex_form``)."""
        return self.param_set.config(**overrides)

    def folder(self, name: str) -> Path:
        """The experiment's output folder (created)."""
        path = Path(self.out) / name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def noise_seed(self, test: int) -> int:
        """Seed of the measurement noise of test number ``test`` (0-based)."""
        return 1000 * self.seed + test
