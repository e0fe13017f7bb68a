"""Exceptions that the command line turns into a one-line message and an exit code."""


class AlmSheetError(Exception):
    """Base class: a problem the user can act on (never shown as a traceback)."""

    exit_code = 1


class InputError(AlmSheetError):
    """Malformed or inconsistent input. ``where`` names the sheet and cell, defined name,
    or file and line, so the user can find it."""

    exit_code = 2

    def __init__(self, message, where=None):
        self.where = where
        self.message = message
        super().__init__(f"{where}: {message}" if where else message)


class InfeasibleError(AlmSheetError):
    """A hard constraint (comfort zone in hard mode) cannot be met by the unit."""

    exit_code = 3


class SolverError(AlmSheetError):
    """The solver failed for a reason other than infeasibility."""

    exit_code = 4
