"""Open a user's CSV file as text: one place for the one-line errors every reader gives
(missing file, unreadable, not text) and for the header as the readers compare it."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .errors import InputError


def csv_rows(path):
    """(csv reader positioned after the header, header cells stripped) of ``path`` (UTF-8, a BOM
    allowed). Raises :class:`InputError` naming the file when it cannot be read as text."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError("no such file", where=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot be read as a text CSV: {exc}", where=str(path)) from None
    reader = csv.reader(io.StringIO(text))
    return reader, [h.strip() for h in next(reader, [])]
