"""The board's actuation mirror, where the board code looks for it: the pure functions live in
the core module :mod:`alm_sheet.actuation` (the planner uses them without pyserial).

Also how the board's own actuation settings (its STATUS, firmware 2.1: output mode, minimum on and
off minutes, room hand-back limit) compare with a workbook's Inputs ``board_output``,
``min_on_min``, ``min_off_min`` (B22..B24): :func:`runs` gives what to account, :func:`mismatch`
what `push` and `run` say when they differ.
"""

from typing import NamedTuple, Optional

from ..actuation import (  # noqa: F401
    DEFAULT_MIN_OFF_MIN, DEFAULT_MIN_ON_MIN, DEFAULT_MODE, N_LEVELS, ON_S_PER_LEVEL, SECONDS_PER_HOUR,
    board_delivery, board_settings, compressor_seconds, compressor_seconds_by_second, delivered_power_kw, describe,
)

__all__ = ["DEFAULT_MIN_OFF_MIN", "DEFAULT_MIN_ON_MIN", "DEFAULT_MODE", "N_LEVELS", "ON_S_PER_LEVEL",
           "SECONDS_PER_HOUR", "Mismatch", "board_delivery", "board_settings", "compressor_seconds",
           "compressor_seconds_by_second", "delivered_power_kw", "describe", "mismatch", "runs", "settings_text"]


def runs(status, fallback: dict) -> dict:
    """The actuation keywords (mode, min_on_min, min_off_min) of what the board runs: each one its
    STATUS reports, else ``fallback``'s (a workbook's ``Settings.board``: no status, the board
    unreachable, or firmware 2.0, which reports the output mode but not the minimum times)."""
    board = dict(fallback)
    mode = getattr(status, "output_mode", None)
    if mode in ("relay", "pwm"):
        board["mode"] = mode
    for key in ("min_on_min", "min_off_min"):
        value = getattr(status, key, None)
        if isinstance(value, int) and 1 <= value <= 15:  # the firmware's range; anything else is not a setting
            board[key] = value
    return board


def settings_text(mode: str, min_on_min=None, min_off_min=None) -> str:
    """'relay, minimum on 7 / off 9 min', or 'pwm' (its minimum times do not act), or 'relay'
    when the minimum times are unknown."""
    if mode == "pwm" or min_on_min is None or min_off_min is None:
        return mode
    return f"{mode}, minimum on {int(min_on_min)} / off {int(min_off_min)} min"


class Mismatch(NamedTuple):
    board: str     # what the board runs, e.g. "relay, minimum on 7 / off 9 min"
    settings: str  # what the workbook's Inputs say, the same way
    command: str   # the `alm-sheet board actuation` command that sets the board to the workbook's
    inputs: str    # the Inputs (and the board's values) that would make the workbook agree instead


def mismatch(status, settings, port: Optional[str] = None) -> Optional[Mismatch]:
    """How the board's actuation (``status``: its STATUS) differs from ``settings``' board_output,
    min_on_min, min_off_min; None when they agree, or when there is no status. The minimum times
    count only where they act: a relay board, and only when its firmware reports them. The
    command keeps the board's hand-back limit (SET_ACTUATION sets it too; leaving it out would
    switch it off) and names ``port`` when given."""
    mode = getattr(status, "output_mode", None)
    if mode not in ("relay", "pwm"):
        return None
    on, off = getattr(status, "min_on_min", None), getattr(status, "min_off_min", None)
    want_mode, want_on, want_off = settings.board_output, int(settings.min_on_min), int(settings.min_off_min)
    times_differ = mode == "relay" and on is not None and (on, off) != (want_on, want_off)
    if mode == want_mode and not times_differ:
        return None
    inputs = [] if mode == want_mode else [f"board_output {mode}"]
    if mode == "relay" and on is not None and (on, off) != (want_on, want_off):
        inputs += [f"min_on_min {on}", f"min_off_min {off}"]
    command = f"alm-sheet board actuation {want_mode} --min-on {want_on} --min-off {want_off}"
    if getattr(status, "hand_back_adc", None):
        command += f" --hand-back-f {status.hand_back_f:.1f}"
    if port:
        command += f" --port {port}"
    command += " --code CODE"  # the activation code (not echoed: warnings and run logs are no place for it)
    return Mismatch(settings_text(mode, on, off), settings_text(want_mode, want_on, want_off), command,
                    ", ".join(inputs))
