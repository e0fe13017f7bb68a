"""The Calc template's buttons sit below Table I and above the status cells, side by side, as
LibreOffice shows and prints the sheet (rows with wrapped help text grow to fit it, which moved
page-anchored buttons onto Table I). The Inputs print area takes in the buttons and the Button
status / Board serial port cells (the port is an input the user types)."""

import re
import subprocess

import pytest

from lo_helpers import convert
from test_setup_venv import ROOT


def _words(pdf):
    """(word, yMin, yMax) on page 1, from pdftotext's bounding boxes (points, y downwards)."""
    xml = subprocess.run(["pdftotext", "-bbox", "-f", "1", "-l", "1", str(pdf), "-"], capture_output=True,
                         text=True, check=True).stdout
    return [(w, float(y0), float(y1)) for y0, y1, w in
            re.findall(r'<word xMin="[^"]+" yMin="([^"]+)" xMax="[^"]+" yMax="([^"]+)">([^<]*)</word>', xml)]


@pytest.mark.libreoffice
def test_calc_template_buttons_do_not_cover_table_one_or_status_cells(tmp_path):
    pdf = convert(ROOT / "templates" / "alm_sheet.ods", "pdf", tmp_path)
    words = _words(pdf)
    # Table I's last row: "Outdoor coupling β, heat gain g" (lower-case "heat"; the Inputs row says "Heat gain g").
    table_last = max(y1 for w, _y0, y1 in words if w == "heat")
    status_top = min(y0 for w, y0, _y1 in words if w == "Button")
    for caption in ("Optimize", "Fetch", "Push", "Run"):
        top, bottom = next((y0, y1) for w, y0, y1 in words if w == caption)
        assert top > table_last, f"the {caption} button covers Table I ({top:.0f} pt vs {table_last:.0f} pt)"
        assert bottom < status_top, f"the {caption} button covers the Button status cell"
    # Four grey buttons side by side, none covering the next (a 42-mm button in column C's
    # 3-cm width hid the left of "Run MPC" under "Push to board"): four separate grey runs
    # across the buttons' middle line, as printed.
    top, bottom = next((y0, y1) for w, y0, y1 in words if w == "Optimize")
    assert _grey_runs(pdf, tmp_path, (top + bottom) / 2) == 4


def _grey_runs(pdf, tmp, y_pt, dpi=100):
    """Number of horizontal runs (> 0.2 inch) of button-grey pixels on page 1 at height ``y_pt``."""
    import numpy as np
    from PIL import Image

    subprocess.run(["pdftoppm", "-r", str(dpi), "-png", "-f", "1", "-l", "1", str(pdf), str(tmp / "page")], check=True)
    image = np.asarray(Image.open(next(tmp.glob("page*.png"))).convert("RGB")).astype(int)
    line = image[round(y_pt * dpi / 72)]
    grey = (line.max(axis=1) - line.min(axis=1) < 12) & (line.min(axis=1) > 150) & (line.max(axis=1) < 225)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], grey.astype(int), [0]])))
    return sum(1 for start, end in zip(edges[::2], edges[1::2]) if end - start > dpi // 5)
