"""LibreOffice Calc, for real: headless soffice opens a workbook, the Optimize button's script
runs through its script URL, the saved results equal what 'alm-sheet optimize' writes, and the
Results sheet prints with its charts drawn."""

import datetime as dt
import math
import os
import re
import shutil
import signal
import sys
import subprocess
import time
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

from alm_sheet import contract as C
from alm_sheet.cli import main
from alm_sheet.lo import BUTTONS, script_url
from alm_sheet.lo.install import script_text
from alm_sheet.lo.ods import ods_summary
from alm_sheet.sheetio import read_output_column
from alm_sheet.workbook import OpenpyxlStore, open_workbook, read_workbook, write_hourly_inputs

pytestmark = pytest.mark.libreoffice
ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
LO_PYTHON = "/usr/bin/python3"

if shutil.which("soffice") is None or subprocess.run([LO_PYTHON, "-c", "import uno"], capture_output=True).returncode:
    pytest.skip("needs soffice and python3-uno (installed by .ci/run)", allow_module_level=True)


def _values(path, name, data_only):
    store = OpenpyxlStore(open_workbook(path, data_only=data_only), Path(path).name, path)
    return read_output_column(store, name)


def _close(a, b):
    if isinstance(a, float) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-9)
    return a == b


@pytest.fixture(scope="module")
def pressed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lo")
    profile = tmp / "profile" / "user"
    assert main(["lo-install", "--profile", str(profile)]) == 0
    source = tmp / "hot.xlsx"
    shutil.copy(SAMPLE, source)
    cli = tmp / "cli.xlsx"
    assert main(["optimize", str(source), "-o", str(cli)]) == 0
    out = tmp / "calc.xlsx"
    pdf = tmp / "calc.pdf"
    proc = subprocess.run([sys.executable, "-m", "alm_sheet.cli", "lo-press", str(source), "-o", str(out), "--pdf",
                           str(pdf), "--profile", str(profile)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return {"tmp": tmp, "profile": profile, "source": source, "cli": cli, "out": out, "pdf": pdf,
            "lines": proc.stdout.splitlines()}


def _assert_named_results_equal(cli_path, calc_path, n_hours):
    """Every output name Calc saved holds what 'alm-sheet optimize' wrote (formula cells: their values)."""
    for name in C.OUTPUT_NAMES:
        if name in C.summary_formulas(n_hours) or name in ("cost_elastic_hour", "cost_inelastic_hour", "solved_at"):
            continue
        cli, calc = _values(cli_path, name, False), _values(calc_path, name, True)
        assert len(cli) == len(calc), name
        assert all(_close(a, b) for a, b in zip(cli, calc)), (name, cli[:3], calc[:3])
    assert _values(calc_path, "n_hours", True) == [n_hours]


def test_named_results_equal_the_cli(pressed):
    _assert_named_results_equal(pressed["cli"], pressed["out"], 24)


def test_formulas_are_the_same_and_calc_computes_them(pressed):
    from alm_sheet.workbook import read_workbook
    from alm_sheet.plan import make_plan

    calc, cli = open_workbook(pressed["out"])["Results"], open_workbook(pressed["cli"])["Results"]
    for ref in ("B3", "B4", "B5", "F19", "I42"):  # cost_elastic, cost_inelastic, savings_pct, hour costs
        assert calc[ref].value.replace(" ", "").upper() == cli[ref].value.replace(" ", "").upper(), ref
    settings, hourly, _ = read_workbook(pressed["source"])
    plan = make_plan(settings, hourly, "cbc")
    assert math.isclose(_values(pressed["out"], "cost_elastic", True)[0], plan.cost_elastic, rel_tol=1e-9)
    assert math.isclose(_values(pressed["out"], "savings_pct", True)[0], plan.savings_pct, rel_tol=1e-9)


def _polylines(pdf):
    """Vertex counts of the stroked polylines drawn in ``pdf`` (a line series is one polyline)."""
    data = Path(pdf).read_bytes()
    counts = []
    for raw in re.findall(rb"stream\r?\n(.*?)\r?\nendstream", data, re.S):
        try:
            text = zlib.decompress(raw)
        except zlib.error:
            continue
        for path in re.finditer(rb"[\d.\-]+ [\d.\-]+ m\s+((?:[\d.\-]+ [\d.\-]+ l\s+)+)S", text):
            counts.append(path.group(1).count(b" l") + 1)
    return counts


def _chart_page(pdf, tmp, title="AC power: elastic vs inelastic"):
    """(text, RGB array) of the first page that shows the chart titled ``title``."""
    from PIL import Image

    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    pages = int(re.search(r"^Pages:\s+(\d+)", info, re.M).group(1))
    for p in range(1, pages + 1):
        text = subprocess.run(["pdftotext", "-f", str(p), "-l", str(p), str(pdf), "-"], capture_output=True,
                              text=True, check=True).stdout
        if title in text:
            prefix = tmp / f"{Path(pdf).stem}-page"
            # 150 dpi: the three charts share the top of a landscape page with the table (about
            # 10 x 8 cm each, fit to one page wide), so a coarser image has few pixels of each line.
            subprocess.run(["pdftoppm", "-r", "150", "-png", "-f", str(p), "-l", str(p), str(pdf), str(prefix)],
                           check=True)
            image = next(tmp.glob(f"{prefix.name}*.png"))
            return text, np.asarray(Image.open(image).convert("RGB")).astype(int)
    raise AssertionError(f"no page of {pdf} shows the chart '{title}'")


SERIES_NAMES = ("Elastic power (kW)", "Inelastic power (kW)", "Elastic temp. (°F)", "Inelastic temp. (°F)",
                "Comfort lowest (°F)", "Comfort highest (°F)", "Price (planned)")


def _assert_line_charts_drawn(pdf, tmp, n_hours):
    text, image = _chart_page(pdf, tmp)
    for name in SERIES_NAMES:
        assert name in text, name
    # 8 series (2 + 4 + 2), each one polyline through every hour; a column chart has none.
    assert _polylines(pdf).count(n_hours) >= 8, sorted(set(_polylines(pdf)))
    coloured = (image.max(axis=2) - image.min(axis=2)) > 60  # series are drawn in colour, text is grey
    # About 4,000-5,000 pixels of lines (the legend keys alone are about 330): the series are
    # drawn inside the plots, not just named.
    assert coloured.sum() > 2000


def test_results_sheet_prints_with_charts(pressed):
    _assert_line_charts_drawn(pressed["pdf"], pressed["tmp"], 24)


def _chart_bottom_rows(path):
    """1-based row in which each chart of the Results sheet ends, as LibreOffice laid it out and saved it."""
    rows = []
    with zipfile.ZipFile(path) as z:
        for part in (n for n in z.namelist() if re.fullmatch(r"xl/drawings/drawing\d+\.xml", n)):
            for anchor in re.findall(r"<xdr:twoCellAnchor.*?</xdr:twoCellAnchor>", z.read(part).decode(), re.S):
                if "drawingml/2006/chart" in anchor:  # a chart, not a button or other shape
                    rows.append(int(re.search(r"<xdr:to>.*?<xdr:row>(\d+)</xdr:row>", anchor, re.S).group(1)) + 1)
    return rows


def test_calc_keeps_the_charts_above_the_table_header(pressed):
    """Calc shrinks the rows it writes to; the charts (row 2 down) must still end above the header row."""
    rows = _chart_bottom_rows(pressed["out"])
    assert len(rows) == 3 and max(rows) < C.RESULTS_HEADER_ROW, rows


def _lo_press(*args, env=None):
    return subprocess.run([sys.executable, "-m", "alm_sheet.cli", "lo-press", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, env=env)


@pytest.mark.parametrize("sheet, cell, text, message", [
    ("Inputs", "B7", "twenty", "bad.xlsx: Inputs!B7 (p_max_kw): holds text 'twenty', a number is needed"),
    ("Hourly", "B10", "abc", "bad.xlsx: Hourly!B10 (price_da_per_mwh): holds text 'abc', a number is needed"),
])
def test_bad_input_in_calc_is_one_line_exit_2_and_nothing_written(pressed, tmp_path, sheet, cell, text, message):
    from alm_sheet.workbook import save_workbook

    bad = tmp_path / "bad.xlsx"
    wb = open_workbook(pressed["source"])
    wb[sheet][cell] = text
    save_workbook(wb, bad)
    before = bad.read_bytes()
    proc = _lo_press(bad, "-o", tmp_path / "o.xlsx", "--pdf", tmp_path / "o.pdf", "--profile", pressed["profile"])
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"alm-sheet: error: {message}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.xlsx"]  # no o.xlsx, o.pdf or temp file
    assert bad.read_bytes() == before


def test_bad_input_pressed_in_place_leaves_the_file_as_it_was(pressed, tmp_path):
    from alm_sheet.workbook import save_workbook

    bad = tmp_path / "bad.xlsx"
    wb = open_workbook(pressed["source"])
    wb["Hourly"]["B10"] = "abc"
    save_workbook(wb, bad)
    before = bad.read_bytes()
    proc = _lo_press(bad, "--profile", pressed["profile"])
    assert proc.returncode == 2 and "Hourly!B10 (price_da_per_mwh)" in proc.stderr
    assert bad.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["bad.xlsx"]


def test_fetch_prices_failure_in_calc_exits_5_like_the_cli(pressed, tmp_path):
    """No price source to be had (a real HTTP server on 127.0.0.1 that knows no ERCOT report):
    the button's PriceSourceError comes out of LibreOffice as exit 5, nothing is written."""
    import os

    from fixtures.prices.server import FixtureServer

    env = dict(os.environ, ALM_SHEET_CACHE_DIR=str(tmp_path / "cache"), ALM_SHEET_CONFIG=str(tmp_path / "none.ini"),
               ALM_SHEET_HTTP_BACKOFF="0", NO_PROXY="127.0.0.1")
    with FixtureServer() as server:
        env["ALM_SHEET_ERCOT_URL"] = f"{server.url}/ercot"
        proc = _lo_press(pressed["source"], "--button", "fetch_prices", "--button", "optimize", "-o",
                         tmp_path / "o.xlsx", "--profile", pressed["profile"], env=env)
        assert server.count("/ercot/") >= 1  # the button, inside LibreOffice, asked the server
    assert proc.returncode == 5, proc.stderr
    assert proc.stderr.startswith("alm-sheet: error: ERCOT ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "HTTP 404" in proc.stderr
    assert not (tmp_path / "o.xlsx").exists()


def _foreign_ods(path):
    """A Calc spreadsheet that is not alm-sheet's: one sheet 'Sheet1' with one number."""
    ns = ('xmlns:office="urn:oasis:names:tc:opendocument:xmlns:office:1.0" '
          'xmlns:table="urn:oasis:names:tc:opendocument:xmlns:table:1.0" '
          'xmlns:text="urn:oasis:names:tc:opendocument:xmlns:text:1.0"')
    content = (f'<?xml version="1.0" encoding="UTF-8"?><office:document-content {ns} office:version="1.2">'
               '<office:body><office:spreadsheet><table:table table:name="Sheet1"><table:table-row>'
               '<table:table-cell office:value-type="float" office:value="42"><text:p>42</text:p></table:table-cell>'
               '</table:table-row></table:table></office:spreadsheet></office:body></office:document-content>')
    manifest = ('<?xml version="1.0" encoding="UTF-8"?><manifest:manifest '
                'xmlns:manifest="urn:oasis:names:tc:opendocument:xmlns:manifest:1.0" manifest:version="1.2">'
                '<manifest:file-entry manifest:full-path="/" '
                'manifest:media-type="application/vnd.oasis.opendocument.spreadsheet"/>'
                '<manifest:file-entry manifest:full-path="content.xml" manifest:media-type="text/xml"/>'
                '</manifest:manifest>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("mimetype", "application/vnd.oasis.opendocument.spreadsheet", compress_type=zipfile.ZIP_STORED)
        z.writestr("content.xml", content, compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("META-INF/manifest.xml", manifest, compress_type=zipfile.ZIP_DEFLATED)


def test_foreign_calc_workbook_gets_no_buttons(pressed, tmp_path, run_cli):
    """Checked inside LibreOffice (an .ods is not read by openpyxl): exit 2, one line, no fo.ods."""
    foreign = tmp_path / "foreign.ods"
    _foreign_ods(foreign)
    code, out, err = run_cli("lo-buttons", foreign, "-o", tmp_path / "fo.ods", "--profile", pressed["profile"])
    assert code == 2, err
    assert err == ("alm-sheet: error: could not add the buttons: foreign.ods: has no sheet 'Inputs': "
                   "not an alm-sheet workbook ('alm-sheet new' writes one)\n")
    assert "wrote" not in out
    assert [p.name for p in tmp_path.iterdir()] == ["foreign.ods"]


def test_installed_script_exports_the_buttons(pressed):
    text = (pressed["profile"] / "Scripts" / "python" / "alm_sheet_calc.py").read_text()
    assert text == script_text()
    assert "g_exportedScripts = (optimize, fetch_prices, push_to_board, run_mpc, add_buttons,)" in text


def test_xlsx_without_buttons_runs_the_installed_script(pressed):
    assert pressed["lines"][0] == f"ran optimize: {script_url('optimize')}"
    assert pressed["lines"][1].startswith("optimized 24 h: elastic $")


# --------------------------------------------------------------------------- Calc workbook with buttons

def _chart_refs(path):
    """[(chart kind, [series value ranges], [category ranges])] of the Results sheet, as saved."""
    with zipfile.ZipFile(path) as z:
        parts = sorted(n for n in z.namelist() if re.fullmatch(r"xl/charts/chart\d+\.xml", n))
        out = []
        for part in parts:
            xml = z.read(part).decode()
            xml = re.sub(r"<(/?)c:", r"<\1", xml)  # openpyxl writes no prefix, LibreOffice writes c:
            kinds = sorted(set(re.findall(r"<(\w+Chart)>", xml)))
            values = re.findall(r"<val><numRef><f>([^<]+)</f>", xml)
            cats = sorted(set(re.findall(r"<cat><(?:num|str)Ref><f>([^<]+)</f>", xml)))
            out.append((kinds, values, cats))
    return out


@pytest.fixture(scope="module")
def calc(tmp_path_factory, pressed):
    """A 36-hour day in a workbook whose charts still cover the template's 24 rows, turned into a
    Calc workbook with buttons, pressed, saved, reopened and pressed again."""
    tmp = tmp_path_factory.mktemp("calc")
    settings, hourly, _ = read_workbook(SAMPLE)
    n = 36
    columns = {"hour_start": [hourly.hour_start[0] + dt.timedelta(hours=k) for k in range(n)],
               "price_da_per_mwh": [float(hourly.price_da[k % 24]) for k in range(n)],
               "t_out_f": [float(hourly.t_out_f[k % 24]) for k in range(n)]}
    source = tmp / "two_days.xlsx"
    write_hourly_inputs(SAMPLE, columns, source)
    cli = tmp / "cli.xlsx"
    assert main(["optimize", str(source), "-o", str(cli)]) == 0
    ods = tmp / "two_days.ods"
    profile = pressed["profile"]
    assert main(["lo-buttons", str(source), "--profile", str(profile)]) == 0
    assert main(["lo-press", str(ods), "--profile", str(profile)]) == 0  # saved in place, as .ods
    out, pdf = tmp / "calc.xlsx", tmp / "calc.pdf"
    proc = subprocess.run([sys.executable, "-m", "alm_sheet.cli", "lo-press", str(ods), "-o", str(out), "--pdf", str(pdf),
                           "--profile", str(profile)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return {"tmp": tmp, "source": source, "cli": cli, "ods": ods, "out": out, "pdf": pdf,
            "lines": proc.stdout.splitlines()}


# Figs. 3 and 5 against the hour starts; Fig. 4's temperatures (T at the end of each hour) against
# the next row's hour start: its categories start a row later, as many as its values.
def test_source_charts_cover_only_the_template_rows(calc):
    assert [refs[2] for refs in _chart_refs(calc["source"])] == [["'Results'!$A$19:$A$42"], ["'Results'!$A$20:$A$43"],
                                                                  ["'Results'!$A$19:$A$42"]]
    assert all(v.endswith("$42") for refs in _chart_refs(calc["source"]) for v in refs[1])


def test_buttons_survive_saving_and_run_the_script_they_are_bound_to(calc):
    buttons = {name: (label, urls) for name, label, urls in ods_summary(calc["ods"])["buttons"]}
    assert buttons["alm_button_optimize"] == ("Optimize", (script_url("optimize"),))
    assert [label for label, _ in buttons.values()] == ["Fetch prices", "Optimize", "Push to board", "Run MPC"]
    bound = buttons["alm_button_optimize"][1][0]  # read from the saved document itself
    assert calc["lines"][0] == f"pressed button optimize: {bound}"
    assert calc["lines"][1].startswith("optimized 36 h: elastic $")
    cells = ods_summary(calc["ods"])["cells"]["Inputs"]
    status = ods_summary(calc["ods"])["names"]["alm_status"]  # e.g. $Inputs.$B$32
    row = int(status.rsplit("$", 1)[1])
    assert "optimized 36 h" in cells[(row, 2)][1]


def test_pressed_in_calc_equals_the_cli(calc):
    _assert_named_results_equal(calc["cli"], calc["out"], 36)


def test_calc_keeps_the_line_charts_and_moves_their_ranges(calc):
    charts = _chart_refs(calc["out"])
    assert len(charts) == 3
    assert [cats for _kinds, _values, cats in charts] == [["Results!$A$19:$A$54"], ["Results!$A$20:$A$55"],
                                                          ["Results!$A$19:$A$54"]]
    for kinds, values, cats in charts:
        assert kinds == ["lineChart"]
        assert values and all(v.endswith("$19:$" + v.split("$")[-2] + "$54") for v in values), values
    summary = ods_summary(calc["ods"])["charts"]
    assert [c[1] for c in summary] == ["chart:line"] * 3
    assert all(s[1].endswith("54") for c in summary for s in c[3])


def test_results_sheet_prints_all_hours_as_lines(calc):
    _assert_line_charts_drawn(calc["pdf"], calc["tmp"], 36)
    rows = _chart_bottom_rows(calc["out"])
    assert len(rows) == 3 and max(rows) < C.RESULTS_HEADER_ROW, rows


def test_calc_template_is_current_and_has_the_buttons(capsys):
    template = ROOT / "templates" / "alm_sheet.ods"
    buttons = ods_summary(template)["buttons"]
    assert [(name, urls) for name, _label, urls in buttons] == sorted(
        (f"alm_button_{f}", (script_url(f),)) for f, _caption in BUTTONS)
    assert main(["build-ods", "--check"]) == 0, "templates/alm_sheet.ods is stale: run alm-sheet build-ods"
    assert "is up to date" in capsys.readouterr().out


def test_lo_buttons_refuses_other_suffixes(tmp_path, capsys):
    assert main(["lo-buttons", str(SAMPLE), "-o", str(tmp_path / "x.xlsx")]) == 2
    assert "x.xlsx: Calc keeps the buttons in .ods files only" in capsys.readouterr().err


def test_run_mpc_in_calc_writes_what_alm_sheet_mpc_writes(pressed, tmp_path):
    """Calc's Run MPC plans as `alm-sheet mpc` does with its defaults (persistence outdoor forecast)."""
    import openpyxl

    from alm_sheet.mpc_sheet import OUTPUT_NAMES, SUMMARY

    week = ROOT / "samples" / "ercot_houston_2023-08-10_week_da_rt.xlsx"
    assert main(["mpc", str(week), "-o", str(tmp_path / "cli.xlsx")]) == 0
    out = tmp_path / "calc.xlsx"
    proc = subprocess.run([sys.executable, "-m", "alm_sheet.cli", "lo-press", str(week), "--button", "run_mpc", "-o",
                           str(out), "--profile", str(pressed["profile"])], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    calc = openpyxl.load_workbook(out, data_only=True)
    cli = openpyxl.load_workbook(tmp_path / "cli.xlsx", data_only=True)
    numeric = {n for n, _, u in SUMMARY if u in ("$", "kWh", "kW", "°F·h", "h")}
    for name in OUTPUT_NAMES:
        if name == "mpc_solved_at":
            continue
        (sheet, ref), = cli.defined_names[name].destinations
        (calc_sheet, calc_ref), = calc.defined_names[name].destinations
        assert (sheet, ref) == (calc_sheet, calc_ref), name
        a = [c.value for row in cli[sheet][ref.replace("$", "")] for c in row] if ":" in ref \
            else [cli[sheet][ref.replace("$", "")].value]
        b = [c.value for row in calc[sheet][ref.replace("$", "")] for c in row] if ":" in ref \
            else [calc[sheet][ref.replace("$", "")].value]
        assert len(a) == len(b), name
        assert all(_close(x, y) or (x in (None, "") and y in (None, "")) for x, y in zip(a, b)), (name, a[:3], b[:3])
        if name in numeric:
            assert isinstance(b[0], (int, float)), name
    assert cli["MPC"]["B4"].value == pytest.approx(calc["MPC"]["B4"].value, rel=1e-12)


def test_new_ods_is_the_calc_template_with_its_buttons(tmp_path, run_cli):
    code, out, err = run_cli("new", tmp_path / "day.ods")
    assert code == 0, err
    assert (tmp_path / "day.ods").read_bytes() == (ROOT / "templates" / "alm_sheet.ods").read_bytes()
    code, _, err = run_cli("new", tmp_path / "day.ods")
    assert code == 2 and "already exists" in err


def _processes_naming(text):
    """{pid: command line} of the processes whose command line contains ``text``."""
    found = {}
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode() if entry.name.isdigit() else ""
        except OSError:
            continue
        if text in cmdline:
            found[int(entry.name)] = cmdline
    return found


def _unix_sockets_of(pids):
    """Paths of the unix sockets these processes hold (from /proc/<pid>/fd and /proc/net/unix)."""
    inodes = set()
    for pid in pids:
        try:
            links = [os.readlink(fd) for fd in Path(f"/proc/{pid}/fd").iterdir()]
        except OSError:
            continue
        inodes.update(link[8:-1] for link in links if link.startswith("socket:["))
    rows = [line.split() for line in Path("/proc/net/unix").read_text().splitlines()[1:]]
    return {Path(r[7]) for r in rows if len(r) >= 8 and r[6] in inodes}


def test_ctrl_c_during_a_press_ends_libreoffice_and_leaves_nothing(tmp_path):
    """Ctrl-C (SIGINT to the terminal's process group) while the button runs: exit 130, no
    soffice of that run left, no temporary profile, no LibreOffice pipe, lock or temp folder."""
    scratch = tmp_path / "tmp"  # where tempfile (and LibreOffice) put their temporary files
    scratch.mkdir()
    book = tmp_path / "hot.xlsx"
    shutil.copy(SAMPLE, book)
    before = book.read_bytes()
    lock = tmp_path / f".~lock.{book.name}#"
    proc = subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "lo-press", str(book), "-o", str(tmp_path / "o.xlsx")],
                            cwd=ROOT, env=dict(os.environ, TMPDIR=str(scratch)), start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sockets = set()
    while not lock.exists():  # LibreOffice has opened the workbook: the press is under way
        assert proc.poll() is None, proc.communicate()
        sockets |= _unix_sockets_of(_processes_naming(f"UserInstallation={scratch.as_uri()}"))
        time.sleep(0.02)
    running = _processes_naming(f"UserInstallation={scratch.as_uri()}")
    sockets |= _unix_sockets_of(running)
    assert any("soffice.bin" in c for c in running.values()) and any(s.name.startswith("OSL_PIPE_") for s in sockets)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and err == "alm-sheet: interrupted\n", err
    assert _processes_naming(str(scratch)) == {}
    assert list(scratch.iterdir()) == []  # no alm-sheet-lo-* profile, no LibreOffice lu*.tmp
    assert [s for s in sockets if s.exists()] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hot.xlsx", "tmp"]  # no lock file, no o.xlsx
    assert book.read_bytes() == before
