"""The Calc template's buttons sit below Table I and above the status cells as LibreOffice shows
and prints the sheet (rows with wrapped help text grow to fit it, which moved page-anchored
buttons onto Table I)."""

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
    for caption in ("Optimize", "Fetch"):
        top, bottom = next((y0, y1) for w, y0, y1 in words if w == caption)
        assert top > table_last, f"the {caption} button covers Table I ({top:.0f} pt vs {table_last:.0f} pt)"
        assert bottom < status_top, f"the {caption} button covers the Button status cell"
