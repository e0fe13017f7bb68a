"""The service's configuration and the records a step returns (:class:`StepOutcome`,
:class:`StepFailure`, :class:`RunSummary`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import AlmSheetError
from ..settings import Settings
from .inputs import Outdoor


@dataclass
class RunConfig:
    settings: Settings
    prices: object  # IsoPrices | FilePrices
    outdoor: Outdoor
    port: str
    log_path: Path
    code: int = 1234
    horizon_h: int = 24
    solver: str = "auto"  # auto: HiGHS for LPs, CBC for part-load MILPs
    board_timeout_s: float = 0.3
    board_retries: int = 4
    backoff_s: tuple = (10.0, 30.0, 90.0)  # waits between push attempts within one hour (clock seconds)
    board_client: Callable = None  # BoardClient-like factory (port) -> context manager
    say: Callable[[str], None] = print
    # The model's heat gain g by local hour of day (24 values, °F); None: settings.heat_gain_f.
    heat_gain_profile_f: Optional[tuple] = None
    # State feedback (alm_sheet.service.feedback): a FileRoomTemp/CommandRoomTemp, else the
    # board's sensor when it reports one; readings older than room_max_age_s are not used.
    room_temp: object = None
    room_from_board: bool = True
    room_max_age_s: float = 1800.0
    # Online adaptation of the model (recursive least squares, alm_sheet.identification.online).
    adapt: bool = False
    adapt_forgetting: float = 0.99
    adapt_min_hours: int = 48
    adapt_window_h: int = 48

    def heat_gain_f(self, hours) -> Optional[np.ndarray]:
        """g (°F) of each hour starting at ``hours`` (aware), or None: the settings' constant."""
        if self.heat_gain_profile_f is None:
            return None
        return np.array([self.heat_gain_profile_f[h.astimezone(self.tz).hour] for h in hours], dtype=float)

    @property
    def tz(self):
        return self.prices.tz

    @property
    def backend(self):
        if self.solver != "auto":
            return self.solver
        return "cbc" if self.settings.min_part_load > 0 else "highs"


@dataclass(frozen=True)
class StepFailure:
    """Why a step pushed no plan: the exit code of a one-shot run (5 price source or board
    link, 6 wrong activation code, 4 solver) and a one-line message."""

    exit_code: int
    message: str


@dataclass
class StepOutcome:
    row: dict
    events: list = field(default_factory=list)
    failure: Optional[StepFailure] = None  # None: the board acknowledged this hour's plan


class StepFailedError(AlmSheetError):
    """The (last) step of ``run --once`` / ``--steps`` pushed no plan, or the first step met a
    wrong activation code; ``exit_code`` is the failure's."""

    def __init__(self, message, exit_code):
        self.exit_code = exit_code
        super().__init__(message)


@dataclass
class RunSummary:
    """What :func:`run` did: hours logged (steps and missed rows), steps run, the last step's
    failure (None: its plan was acknowledged) and whether a wrong activation code stopped it."""

    hours: int = 0
    steps: int = 0
    last_failure: Optional[StepFailure] = None
    wrong_code: bool = False
    reason: str = "done"  # "done", "stop requested" (hours were left) or "wrong activation code"
    hours_left: Optional[int] = None  # of a bounded run (``until``) when it stopped

    @property
    def interrupted(self) -> bool:
        """Stopped (SIGTERM/Ctrl-C) with hours of the run left to do."""
        return self.reason == "stop requested"
