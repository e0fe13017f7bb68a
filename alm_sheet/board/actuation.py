"""The board's actuation mirror, where the board code looks for it: the pure functions live in
the core module :mod:`alm_sheet.actuation` (the planner uses them without pyserial)."""

from ..actuation import (  # noqa: F401
    DEFAULT_MIN_OFF_MIN, DEFAULT_MIN_ON_MIN, DEFAULT_MODE, N_LEVELS, ON_S_PER_LEVEL, SECONDS_PER_HOUR,
    board_delivery, board_settings, compressor_seconds, compressor_seconds_by_second, delivered_power_kw, describe,
)

__all__ = ["DEFAULT_MIN_OFF_MIN", "DEFAULT_MIN_ON_MIN", "DEFAULT_MODE", "N_LEVELS", "ON_S_PER_LEVEL",
           "SECONDS_PER_HOUR", "board_delivery", "board_settings", "compressor_seconds",
           "compressor_seconds_by_second", "delivered_power_kw", "describe"]
