"""Native line charts for openpyxl workbooks (the Results and MPC sheets).

One place for what every chart here needs: straight lines (LibreOffice smooths series unless
``smooth`` is off), visible axes (openpyxl ≥ 3.1 writes them as deleted unless told), and a
price series on a secondary axis.
"""

from __future__ import annotations

import datetime as dt


def line_chart(ws, title, y_title, columns, header_row, last_row, categories, x_title="Hour", x_format=None,
               y_min=None, size=(7.5, 16)):
    """A line chart of ``columns`` (1-based column numbers; the header row gives the series names)
    against ``categories`` (an openpyxl Reference)."""
    from openpyxl.chart import LineChart, Reference

    chart = LineChart()
    chart.title = title
    chart.y_axis.title = y_title
    if x_title:
        chart.x_axis.title = x_title
    chart.height, chart.width = size
    for col in columns:
        chart.add_data(Reference(ws, min_col=col, min_row=header_row, max_row=last_row), titles_from_data=True)
    chart.set_categories(categories)
    if x_format:
        chart.x_axis.number_format = x_format
    if y_min is not None:
        chart.y_axis.scaling.min = y_min
    chart.legend.position = "b"  # below the plot: a legend at the right squeezes the plot and cuts names
    _straight_and_visible(chart)
    _compact_text(chart)
    return chart


def _text_size(size_pt):
    from openpyxl.chart.text import RichText
    from openpyxl.drawing.text import CharacterProperties, Paragraph, ParagraphProperties

    props = CharacterProperties(sz=int(size_pt * 100))
    return RichText(p=[Paragraph(pPr=ParagraphProperties(defRPr=props), endParaRPr=props)])


def _compact_text(chart):
    """Titles at 10 pt and axis labels at 7 pt: a day or a week of labels fits a 10-cm chart."""
    for paragraph in chart.title.tx.rich.p if chart.title is not None and chart.title.tx is not None else []:
        from openpyxl.drawing.text import CharacterProperties, ParagraphProperties

        paragraph.pPr = ParagraphProperties(defRPr=CharacterProperties(sz=1000, b=True))
        for run in paragraph.r or []:
            run.rPr = CharacterProperties(sz=1000, b=True)
    chart.x_axis.txPr = _text_size(7)
    chart.y_axis.txPr = _text_size(7)


def add_secondary_axis(chart, ws, columns, header_row, last_row, y_title):
    """Overlay ``columns`` on a second y axis at the right of ``chart`` (prices next to power)."""
    from openpyxl.chart import LineChart, Reference

    second = LineChart()
    for col in columns:
        second.add_data(Reference(ws, min_col=col, min_row=header_row, max_row=last_row), titles_from_data=True)
    second.y_axis.axId = 200
    second.y_axis.title = y_title
    second.y_axis.crosses = "max"
    _straight_and_visible(second)
    second.x_axis.delete = True  # shares the first chart's hours; a second, titled x axis would sit on top
    second.y_axis.txPr = _text_size(7)
    chart += second
    return chart


def _straight_and_visible(chart):
    chart.x_axis.delete = False
    chart.y_axis.delete = False
    for series in chart.series:
        series.smooth = False


def hour_axis(start, end, n_hours):
    """(number format, label skip) of an hour axis from its first and last hour start.

    One day of date-times: hh:mm, a label every 1-3 hours; several days: the date, one label a
    day (a week or a month for long tables), so labels never run together; hour numbers: plain
    numbers (a date format shows them as 1899-12-30 ...), spaced the same way."""
    if isinstance(start, dt.datetime):
        if not isinstance(end, dt.datetime) or end - start < dt.timedelta(hours=36):
            return "hh:mm", 1 if n_hours <= 12 else 3 if n_hours <= 36 else 6
        fmt = "mm-dd" if start.hour == 0 else "mm-dd hh:mm"  # short: seven labels fit a 10-cm chart
    elif isinstance(start, (int, float)) and not isinstance(start, bool):
        fmt = "General"
        if n_hours <= 36:
            return fmt, 1 if n_hours <= 12 else 3
    else:
        return "hh:mm", 1
    return fmt, 24 if n_hours <= 24 * 16 else 24 * 7 if n_hours <= 24 * 100 else 24 * 30


def skip_labels(chart, skip):
    """Show every ``skip``-th category label and tick mark."""
    if skip > 1:
        chart.x_axis.tickLblSkip = chart.x_axis.tickMarkSkip = skip
