"""Page set-up of the sheets alm-sheet writes: a print area, landscape or portrait, fit to one page
wide (as many pages down as the rows need), the header rows repeated on every page.

LibreOffice and Excel read these settings from the file, so a 24-h workbook prints as one page
per sheet, charts whole, instead of a dozen slices.
"""

from __future__ import annotations


def fit_to_page_width(ws, last_column: str, last_row: int, landscape: bool = True, title_rows: str | None = None,
                      first_cell: str = "A1"):
    """Print ``first_cell``:``last_column````last_row`` of ``ws`` one page wide."""
    ws.print_area = f"{first_cell}:{last_column}{max(1, last_row)}"
    ws.page_setup.orientation = "landscape" if landscape else "portrait"
    ws.page_setup.fitToWidth = 1
    ws.page_setup.fitToHeight = 0  # as many pages down as needed
    from openpyxl.worksheet.properties import PageSetupProperties

    if ws.sheet_properties.pageSetUpPr is None:
        ws.sheet_properties.pageSetUpPr = PageSetupProperties()
    ws.sheet_properties.pageSetUpPr.fitToPage = True
    ws.print_options.gridLines = False
    ws.page_margins.left = ws.page_margins.right = 0.4
    ws.page_margins.top = ws.page_margins.bottom = 0.5
    if title_rows:
        ws.print_title_rows = title_rows
