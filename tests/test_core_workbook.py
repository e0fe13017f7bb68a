"""The workbook contract end to end: template, optimize, names, round trips, batch, bad input."""

import io
import os
import shutil
import zipfile
from pathlib import Path

import openpyxl
import pytest

from alm_sheet import contract as C
from alm_sheet.workbook import read_levels, read_workbook, template_bytes

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
HOT = SAMPLES / "ercot_houston_2023-08-15_hot.xlsx"


def test_committed_template_is_what_the_code_builds_and_new_writes(tmp_path, run_cli):
    built = template_bytes()
    assert built == template_bytes()  # reproducible
    assert (ROOT / "templates" / "alm_sheet.xlsx").read_bytes() == built, \
        "templates/alm_sheet.xlsx is stale: run 'alm-sheet new templates/alm_sheet.xlsx --force'"
    code, out, _ = run_cli("new", tmp_path / "my.xlsx")
    assert code == 0 and (tmp_path / "my.xlsx").read_bytes() == built
    code, _, err = run_cli("new", tmp_path / "my.xlsx")
    assert code == 2 and "already exists" in err


def test_new_then_optimize_writes_every_named_output(tmp_path, run_cli):
    wb_path = tmp_path / "my.xlsx"
    run_cli("new", wb_path)
    code, out, err = run_cli("optimize", wb_path)
    assert code == 0, err
    assert "elastic $" in out
    wb = openpyxl.load_workbook(wb_path)
    names = set(wb.defined_names)
    required = {"epsilon", "gamma_f_per_kw", "p_min_kw", "p_max_kw", "ramp_kw_per_h", "min_part_load",
                "p_initial_kw", "t_initial_f", "t_set_f", "price_unit", "comfort_min_f", "comfort_max_f",
                "discomfort_penalty_per_f_h", "hour_start", "price_da_per_mwh", "price_rt_per_mwh", "t_out_f",
                "power_elastic_kw", "temp_elastic_f", "power_inelastic_kw", "temp_inelastic_f", "level_elastic",
                "cost_elastic", "cost_inelastic", "energy_elastic_kwh", "energy_inelastic_kwh", "savings_pct",
                "discomfort_f_h", "solver_status"}
    assert required <= names, required - names
    assert wb.defined_names["power_elastic_kw"].attr_text == "Results!$C$19:$C$42"
    ws = wb["Results"]
    assert ws[f"B{C.SUMMARY_ROW['solver_status']}"].value == "Optimal"
    assert ws[f"B{C.SUMMARY_ROW['cost_elastic']}"].value == "=SUM(F19:F42)"
    assert len(ws._charts) == 3
    levels = read_levels(wb_path)
    assert len(levels) == 24 and all(0 <= v <= 20 for v in levels)


def test_output_option_leaves_the_input_untouched_and_rerun_is_stable(tmp_path, run_cli):
    src = tmp_path / "hot.xlsx"
    shutil.copy(HOT, src)
    before = src.read_bytes()
    code, out1, _ = run_cli("optimize", src, "-o", tmp_path / "out.xlsx")
    assert code == 0 and src.read_bytes() == before
    code, out2, _ = run_cli("optimize", tmp_path / "out.xlsx", "-o", tmp_path / "out2.xlsx")
    assert code == 0
    # The same inputs give the same plan when optimize runs on its own output.
    assert out1.split("->")[0].split(":", 1)[1] == out2.split("->")[0].split(":", 1)[1]
    a = openpyxl.load_workbook(tmp_path / "out.xlsx")["Results"]
    b = openpyxl.load_workbook(tmp_path / "out2.xlsx")["Results"]
    for row in range(C.RESULTS_FIRST_ROW, C.RESULTS_FIRST_ROW + 24):
        assert a[f"C{row}"].value == pytest.approx(b[f"C{row}"].value, abs=1e-9)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hot.xlsx", "out.xlsx", "out2.xlsx"]


def test_hot_day_numbers(tmp_path, run_cli):
    code, out, _ = run_cli("optimize", HOT, "-o", tmp_path / "out.xlsx")
    assert code == 0
    settings, hourly, info = read_workbook(tmp_path / "out.xlsx")
    assert info["location"] == "HB_HOUSTON" and hourly.price_da.max() == pytest.approx(3279.51)
    ws = openpyxl.load_workbook(tmp_path / "out.xlsx")["Results"]
    power = [ws[f"C{r}"].value for r in range(C.RESULTS_FIRST_ROW, C.RESULTS_FIRST_ROW + 24)]
    # At the $3279.51/MWh peak hour (19:00) the plan coasts on pre-cooling.
    assert power[19] < power[12]
    assert "savings" in out


def test_shorter_table_clears_stale_rows(tmp_path):
    from alm_sheet.workbook import optimize_workbook, write_hourly_inputs

    wb_path = tmp_path / "w.xlsx"
    optimize_workbook(HOT, wb_path)
    settings, hourly, _ = read_workbook(wb_path)
    write_hourly_inputs(wb_path, {"hour_start": hourly.hour_start[:6], "price_da_per_mwh": list(hourly.price_da[:6]),
                                  "t_out_f": list(hourly.t_out_f[:6]), "price_rt_per_mwh": [None] * 6})
    optimize_workbook(wb_path)
    wb = openpyxl.load_workbook(wb_path)
    assert wb.defined_names["level_elastic"].attr_text == "Results!$E$19:$E$24"
    assert wb["Results"]["C25"].value is None and wb["Results"]["C24"].value is not None
    assert len(read_levels(wb_path)) == 6


def test_text_is_never_written_back_as_a_formula(tmp_path):
    from alm_sheet.workbook import optimize_workbook

    src = tmp_path / "w.xlsx"
    wb = openpyxl.load_workbook(HOT)
    cell = wb["Inputs"]["B" + str(C.INPUTS_FIRST_ROW + [s.name for s in C.SCALARS].index("location"))]
    cell.value = '=HYPERLINK("http://example.invalid","x")'
    cell.data_type = "s"
    wb.save(src)
    optimize_workbook(src)
    with zipfile.ZipFile(src) as zf:
        xml = b"".join(zf.read(n) for n in zf.namelist() if n.startswith("xl/worksheets/"))
    assert b"<f>HYPERLINK" not in xml
    assert openpyxl.load_workbook(src)["Inputs"][cell.coordinate].value.startswith("=HYPERLINK")


def test_per_hour_comfort_limits(tmp_path):
    from alm_sheet.workbook import optimize_workbook

    wb = openpyxl.load_workbook(HOT)
    hs = wb["Hourly"]
    for row in range(C.HOURLY_FIRST_ROW + 14, C.HOURLY_FIRST_ROW + 20):
        hs[f"F{row}"] = 78.0  # allow warmer afternoons
    wb.save(tmp_path / "w.xlsx")
    plan = optimize_workbook(tmp_path / "w.xlsx")
    base = optimize_workbook(HOT, tmp_path / "base.xlsx")
    assert plan.comfort_max_f[14:20].tolist() == [78.0] * 6 and plan.comfort_max_f[0] == 75.0
    assert plan.cost_elastic < base.cost_elastic
    assert plan.temp_elastic_f[14:20].max() > 75.5


def test_comfort_name_may_point_at_one_cell_per_hour(tmp_path):
    from openpyxl.workbook.defined_name import DefinedName

    from alm_sheet.workbook import optimize_workbook

    wb = openpyxl.load_workbook(HOT)
    hs = wb["Hourly"]
    for k in range(24):
        hs[f"H{C.HOURLY_FIRST_ROW + k}"] = 71.0 if k < 12 else 70.0
    del wb.defined_names["comfort_min_f"]
    wb.defined_names["comfort_min_f"] = DefinedName("comfort_min_f", attr_text="Hourly!$H$4:$H$27")
    wb.save(tmp_path / "w.xlsx")
    plan = optimize_workbook(tmp_path / "w.xlsx")
    assert plan.comfort_min_f[:12].tolist() == [71.0] * 12 and plan.comfort_min_f[12:].tolist() == [70.0] * 12


def test_xlsm_keeps_its_vba_project(tmp_path):
    import xlsxwriter

    # A real VBA project: the one xlwings ships (BSD) in its standalone quickstart workbook.
    import xlwings

    from alm_sheet.workbook import optimize_workbook

    quick = Path(xlwings.__file__).parent / "quickstart_standalone.xlsm"
    assert quick.exists()
    with zipfile.ZipFile(quick) as zf:
        vba = zf.read("xl/vbaProject.bin")
    # Build an .xlsm with that project, then copy the template's sheets into it via openpyxl.
    tmp_xlsm = tmp_path / "vba_only.xlsm"
    (tmp_path / "vbaProject.bin").write_bytes(vba)
    book = xlsxwriter.Workbook(tmp_xlsm)
    book.add_worksheet("Scratch")
    book.add_vba_project(str(tmp_path / "vbaProject.bin"))
    book.close()
    wb = openpyxl.load_workbook(tmp_xlsm, keep_vba=True)
    src = openpyxl.load_workbook(HOT)
    for ws_src in src.worksheets:
        ws = wb.create_sheet(ws_src.title)
        for row in ws_src.iter_rows():
            for c in row:
                ws[c.coordinate] = c.value
    for name, defn in src.defined_names.items():
        wb.defined_names[name] = defn
    target = tmp_path / "book.xlsm"
    wb.save(target)
    optimize_workbook(target)
    with zipfile.ZipFile(target) as zf:
        assert zf.read("xl/vbaProject.bin") == vba
    assert len(read_levels(target)) == 24


def test_batch_with_a_broken_file_in_the_middle(tmp_path, run_cli):
    a, bad, b = tmp_path / "a.xlsx", tmp_path / "b_broken.xlsx", tmp_path / "c.xlsx"
    shutil.copy(HOT, a)
    bad.write_bytes(b"this is not a workbook")
    shutil.copy(SAMPLES / "isone_boston_2020-08-20.xlsx", b)
    out_dir = tmp_path / "results"
    code, out, err = run_cli("optimize", a, bad, b, "--out-dir", out_dir, "--jobs", "2",
                             "--summary-csv", tmp_path / "summary.csv")
    assert code == 2
    assert sorted(p.name for p in out_dir.iterdir()) == ["a.xlsx", "c.xlsx"]
    lines = out.splitlines()
    assert lines[0].split()[:2] == ["file", "status"]
    assert lines[1].startswith("a.xlsx") and " ok " in lines[1]
    assert lines[2].startswith("b_broken.xlsx") and "FAILED" in lines[2]
    assert lines[3].startswith("c.xlsx") and " ok " in lines[3]
    assert "2 of 3 workbooks optimized" in out
    assert f"b_broken.xlsx: error: {bad}: is not a workbook" in out  # the path as the user gave it
    csv_text = (tmp_path / "summary.csv").read_text()
    assert csv_text.count("\n") == 4 and "ok" in csv_text


def test_report_png_and_pdf(tmp_path, run_cli):
    code, out, _ = run_cli("report", HOT, "-o", tmp_path / "r.png")
    assert code == 0 and (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, _ = run_cli("report", HOT, "-o", tmp_path / "r.pdf")
    assert code == 0 and (tmp_path / "r.pdf").read_bytes()[:5] == b"%PDF-"
    from PIL import Image

    img = Image.open(tmp_path / "r.png").convert("L")
    assert img.size[0] > 800 and len(img.getcolors(maxcolors=1 << 16) or []) > 20  # drawn, not blank


# ----------------------------------------------------------------------------- bad input

def _edit(tmp_path, edit, name="bad.xlsx"):
    wb = openpyxl.load_workbook(HOT)
    edit(wb)
    path = tmp_path / name
    wb.save(path)
    return path


def _input_cell(name):
    return "B" + str(C.INPUTS_FIRST_ROW + [s.name for s in C.SCALARS].index(name))


def _set_input(name, value):
    def edit(wb):
        wb["Inputs"][_input_cell(name)] = value
    return edit


def _delete_name(name):
    def edit(wb):
        del wb.defined_names[name]
    return edit


def _blank_hour(wb):
    wb["Hourly"]["A10"] = None


def _skip_hour(wb):
    import datetime as dt
    wb["Hourly"]["A10"] = wb["Hourly"]["A10"].value + dt.timedelta(hours=1)


def _error_value(wb):
    wb["Hourly"]["B8"] = "#NUM!"


def _text_inf(wb):
    wb["Hourly"]["D9"] = "inf"


def _too_many_rows(wb):
    import datetime as dt
    hs = wb["Hourly"]
    start = hs["A4"].value
    for k in range(C.MAX_HOURS + 1):
        row = C.HOURLY_FIRST_ROW + k
        hs.cell(row=row, column=1, value=start + dt.timedelta(hours=k))
        hs.cell(row=row, column=2, value=20.0)
        hs.cell(row=row, column=4, value=80.0)


def _no_inputs_sheet(wb):
    del wb["Inputs"]


def _hourly_comfort_crossed(wb):
    wb["Hourly"]["E5"] = 76.0


BAD_EDITS = [
    (_no_inputs_sheet, "sheet 'Inputs' is missing"),
    (_delete_name("epsilon"), "defined name 'epsilon' is missing"),
    (_set_input("epsilon", "abc"), "Inputs!B4 (epsilon): holds text 'abc', a number is needed"),
    (_set_input("epsilon", 1.2), "Inputs!B4 (epsilon): epsilon must be between 0 and 1"),
    (_set_input("epsilon", None), "Inputs!B4 (epsilon): is empty"),
    (_set_input("gamma_f_per_kw", 1.5), "Inputs!B5 (gamma_f_per_kw): gamma_f_per_kw must be negative"),
    (_set_input("p_min_kw", 25.0), "Inputs!B6 (p_min_kw): p_min_kw (25.0) is greater than p_max_kw (20.0)"),
    (_set_input("comfort_min_f", 80.0), "(comfort_min_f): comfort_min_f (80.0) is greater than comfort_max_f"),
    (_hourly_comfort_crossed, "comfort_min_f (76.0) is greater than comfort_max_f (75.0) in hour 1"),
    (_set_input("comfort_mode", "medium"), "comfort_mode must be 'soft' or 'hard'"),
    (_set_input("price_unit", "EUR"), "price unit 'EUR' is not one of"),
    (_blank_hour, "Hourly!A10 (hour_start): hour start is empty in the middle of the table"),
    (_skip_hour, "Hourly!A10 (hour_start): hour start 2023-08-15 07:00 does not follow 2023-08-15 05:00"),
    (_error_value, "Hourly!B8 (price_da_per_mwh): holds the error value #NUM!"),
    (_text_inf, "Hourly!D9 (t_out_f): holds 'inf', a finite number is needed"),
    (_too_many_rows, "Hourly!A8788 (hour_start): more than 8784 hourly rows"),
]


@pytest.mark.parametrize("edit,message", BAD_EDITS, ids=[m[:40] for _, m in BAD_EDITS])
def test_bad_workbook_input_is_a_one_line_error(tmp_path, run_cli, edit, message):
    path = _edit(tmp_path, edit)
    before = path.read_bytes()
    code, out, err = run_cli("optimize", path, "-o", tmp_path / "out.xlsx")
    assert code == 2, err
    assert message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.xlsx"]


def _xml_bomb(tmp_path):
    path = tmp_path / "bad.xlsx"
    bomb = (b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>'
            b'<worksheet xmlns="http://schemas.openxmlformats.org/spreadsheetml/2006/main"><sheetData>'
            b'<row r="1"><c r="A1" t="inlineStr"><is><t>&lol2;</t></is></c></row></sheetData></worksheet>')
    out = io.BytesIO()
    with zipfile.ZipFile(HOT) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = bomb if info.filename == "xl/worksheets/sheet1.xml" else src.read(info.filename)
            dst.writestr(info, data)
    path.write_bytes(out.getvalue())
    return path


def _encrypted(tmp_path):
    from msoffcrypto.format.ooxml import OOXMLFile

    path = tmp_path / "bad.xlsx"
    with open(HOT, "rb") as fh, open(path, "wb") as out:
        OOXMLFile(fh).encrypt("secret", out)
    return path


def _truncated(tmp_path):
    path = tmp_path / "bad.xlsx"
    data = HOT.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def _not_a_workbook(tmp_path):
    path = tmp_path / "bad.xlsx"
    path.write_text("hour,price\n0,20\n")
    return path


def _zip_without_workbook(tmp_path):
    path = tmp_path / "bad.xlsx"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("hello.txt", "hi")
    return path


BAD_FILES = [
    (_xml_bomb, "XML bomb"),
    (_encrypted, "password-protected"),
    (_truncated, "not a zip file"),
    (_not_a_workbook, "is not a workbook"),
    (_zip_without_workbook, "cannot be read as a workbook"),
]


@pytest.mark.parametrize("make,message", BAD_FILES, ids=[m for _, m in BAD_FILES])
def test_bad_files_are_refused_cleanly(tmp_path, run_cli, make, message):
    path = make(tmp_path)
    before = path.read_bytes()
    code, out, err = run_cli("optimize", path, "-o", tmp_path / "out.xlsx")
    assert code == 2 and message in err and "bad.xlsx" in err, err
    assert err.count("\n") == 1
    assert path.read_bytes() == before and not (tmp_path / "out.xlsx").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.xlsx"]


def test_missing_file_and_hard_mode_infeasible(tmp_path, run_cli):
    code, _, err = run_cli("optimize", tmp_path / "nope.xlsx")
    assert code == 2 and "no such file" in err
    path = _edit(tmp_path, _set_input("comfort_mode", "hard"), name="hard.xlsx")
    wb = openpyxl.load_workbook(path)
    for row in range(C.HOURLY_FIRST_ROW, C.HOURLY_FIRST_ROW + 24):
        wb["Hourly"][f"D{row}"] = 55.0
    wb.save(path)
    code, _, err = run_cli("optimize", path, "-o", tmp_path / "out.xlsx")
    assert code == 3
    assert "the comfort zone cannot be kept (comfort_mode is 'hard'): hours 1 to 23 (2023-08-15 01:00 to 23:00): too cold" in err
    assert not (tmp_path / "out.xlsx").exists()


def _table_workbook(tmp_path, hours, name="t.xlsx", **overrides):
    from alm_sheet.workbook import write_template

    path = tmp_path / name
    n = len(hours)
    write_template(path, hours=hours, prices=[30.0 + (k % 24) for k in range(n)],
                   t_out=[80.0 + 10 * ((k % 24) > 10) for k in range(n)], settings_overrides=overrides)
    return path


def test_one_hour_and_a_full_leap_year_are_both_accepted(tmp_path, run_cli):
    import datetime as dt

    from alm_sheet.workbook import optimize_workbook

    one = _table_workbook(tmp_path, [dt.datetime(2023, 8, 15, 14)], "one.xlsx")
    assert optimize_workbook(one).n_hours == 1
    start = dt.datetime(2024, 1, 1)
    year = _table_workbook(tmp_path, [start + dt.timedelta(hours=k) for k in range(8784)], "year.xlsx",
                           timezone="UTC")
    plan = optimize_workbook(year, solver="highs")
    assert plan.n_hours == 8784
    assert openpyxl.load_workbook(year).defined_names["level_elastic"].attr_text == "Results!$E$19:$E$8802"


def test_dst_days_with_23_and_25_hours(tmp_path):
    import datetime as dt

    from alm_sheet.errors import InputError
    from alm_sheet.workbook import optimize_workbook

    spring = [dt.datetime(2023, 3, 12, h) for h in range(24) if h != 2]  # 02:00 does not exist in Chicago
    assert optimize_workbook(_table_workbook(tmp_path, spring, "spring.xlsx")).n_hours == 23
    fall = [dt.datetime(2023, 11, 5, h) for h in range(24)]
    fall.insert(2, dt.datetime(2023, 11, 5, 1))  # 01:00 twice
    assert optimize_workbook(_table_workbook(tmp_path, fall, "fall.xlsx")).n_hours == 25
    # 02:00 itself on that day is a clock hour that never happened.
    with pytest.raises(InputError, match=r"Hourly!A6 \(hour_start\): hour start 2023-03-12 02:00 does not exist in "
                                         r"America/Chicago"):
        optimize_workbook(_table_workbook(tmp_path, [dt.datetime(2023, 3, 12, h) for h in range(24)], "skip.xlsx"))
    # The same 23 wall-clock hours on an ordinary day are a gap.
    gap = [dt.datetime(2023, 3, 13, h) for h in range(24) if h != 2]
    with pytest.raises(InputError, match=r"Hourly!A6 \(hour_start\): hour start 2023-03-13 03:00 does not follow"):
        optimize_workbook(_table_workbook(tmp_path, gap, "gap.xlsx"))


# ----------------------------------------------------------------------------- outputs and odd input (QA)

@pytest.mark.parametrize("args,message", [
    (["-o", "{tmp}/out.ods"], "the output workbook must end in .xlsx"),
    (["-o", "{tmp}/out.csv"], "the output workbook must end in .xlsx"),
    (["-o", "{tmp}"], "must be a file name, not a folder"),
    (["-o", "/proc/alm-sheet-no/out.xlsx"], "cannot write here"),
    (["--summary-csv", "{tmp}/hot.xlsx"], "the summary CSV must end in .csv"),
    (["--summary-csv", "{tmp}/s.txt"], "the summary CSV must end in .csv"),
    (["--jobs", "0"], "--jobs must be 1 or more"),
    (["{tmp}/hot.xlsx"], "is listed twice"),
])
def test_unusable_outputs_are_refused_before_any_work(tmp_path, run_cli, args, message):
    src = tmp_path / "hot.xlsx"
    shutil.copy(HOT, src)
    before = src.read_bytes()
    code, out, err = run_cli("optimize", src, *[a.format(tmp=tmp_path) for a in args])
    assert code == 2 and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert src.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hot.xlsx"]


def test_xlsm_output_must_stay_xlsm_and_report_never_overwrites_its_input(tmp_path, run_cli):
    xlsm = tmp_path / "day.xlsm"
    shutil.copy(Path(__file__).resolve().parents[1] / "templates" / "alm_sheet.xlsm", xlsm)
    code, _, err = run_cli("optimize", xlsm, "-o", tmp_path / "day.xlsx")
    assert code == 2 and "the output workbook must end in .xlsm" in err
    src = tmp_path / "hot.xlsx"
    shutil.copy(HOT, src)
    code, _, err = run_cli("report", src, "-o", src, "--format", "png")
    assert code == 2 and "the report must end in .png" in err
    code, _, err = run_cli("report", src, "-o", tmp_path / "r.pdf", "--format", "png")
    assert code == 2 and "the report must end in .png" in err
    code, _, err = run_cli("report", src, "-o", tmp_path / "r.xlsx")
    assert code == 2 and "the report is a .png or .pdf" in err
    assert src.read_bytes() == HOT.read_bytes()


def test_ctrl_c_stops_a_batch_and_reports_what_was_done(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    month = SAMPLES / "isone_boston_2020-08_da_rt_study.xlsx"
    for k in range(40):
        shutil.copy(month, tmp_path / f"m{k:02d}.xlsx")
    out_dir = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "optimize",
                             *sorted(str(p) for p in tmp_path.glob("m*.xlsx")), "--out-dir", str(out_dir),
                             "--jobs", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while not (out_dir.exists() and len(list(out_dir.glob("m*.xlsx"))) >= 2) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # the terminal sends Ctrl-C to the whole group
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted; the table lists what was done" in err
    written = sorted(p.name for p in out_dir.iterdir())
    assert 2 <= len(written) < 40
    assert all(not n.startswith(".") for n in written)  # no temp files left behind
    rows = [line.split()[:2] for line in out.splitlines()[1:] if line.startswith("m")]
    assert [name for name, state in rows if state == "ok"] == written  # the finished ones ...
    assert [name for name, state in rows if state != "ok"] == sorted(
        f"m{k:02d}.xlsx" for k in range(40) if f"m{k:02d}.xlsx" not in written)  # ... and the rest, to re-run
    assert {state for name, state in rows if name not in written} == {"NOT"}
    assert f"{len(written)} of 40 workbooks optimized, {40 - len(written)} not started" in out
    for name in written:
        assert len(read_levels(out_dir / name)) == 744


def test_deleted_results_sheet_is_laid_out_again(tmp_path):
    from alm_sheet.workbook import optimize_workbook

    wb = openpyxl.load_workbook(HOT)
    del wb["Results"]
    wb.save(tmp_path / "nores.xlsx")
    optimize_workbook(tmp_path / "nores.xlsx")
    ws = openpyxl.load_workbook(tmp_path / "nores.xlsx")["Results"]
    assert ws[f"A{C.SUMMARY_ROW['cost_elastic']}"].value == "Elastic cost"
    assert len(read_levels(tmp_path / "nores.xlsx")) == 24


def test_hour_numbers_typed_into_the_date_formatted_column(tmp_path):
    import datetime as dt

    from alm_sheet.workbook import optimize_workbook

    wb = openpyxl.load_workbook(HOT)
    hs = wb["Hourly"]
    for k in range(24):  # what a user gets typing 0..23 over the template's date-formatted cells
        hs[f"A{C.HOURLY_FIRST_ROW + k}"] = dt.time(0, 0) if k == 0 else dt.datetime(1899, 12, 31) + dt.timedelta(k)
    wb.save(tmp_path / "numbers.xlsx")
    plan = optimize_workbook(tmp_path / "numbers.xlsx")
    _, hourly, _ = read_workbook(tmp_path / "numbers.xlsx")
    assert hourly.hour_start == [float(k) for k in range(24)]
    assert plan.cost_elastic == pytest.approx(optimize_workbook(HOT, tmp_path / "ref.xlsx").cost_elastic)


@pytest.mark.parametrize("edit,message", [
    (lambda wb: wb["Hourly"].__setitem__("B10", 1e300), "Hourly!B10 (price_da_per_mwh): price_da_per_mwh 1e+300 in hour 6 is outside"),
    (lambda wb: wb["Hourly"].__setitem__("D10", 1000.0), "Hourly!D10 (t_out_f): t_out_f 1000 in hour 6 is outside the plausible range"),
    (_set_input("timezone", "Mars/Olympus"), "Inputs!B18 (timezone): time zone 'Mars/Olympus' is not known"),
    (_set_input("epsilon", True), "Inputs!B4 (epsilon): holds TRUE (a true/false value)"),
])
def test_odd_values_name_their_cell(tmp_path, run_cli, edit, message):
    path = _edit(tmp_path, edit)
    code, _, err = run_cli("optimize", path, "-o", tmp_path / "out.xlsx")
    assert code == 2 and message in err, err


def test_hard_comfort_error_names_the_workbook(tmp_path, run_cli):
    path = _edit(tmp_path, _set_input("comfort_mode", "hard"), name="hard.xlsx")
    wb = openpyxl.load_workbook(path)
    for row in range(C.HOURLY_FIRST_ROW, C.HOURLY_FIRST_ROW + 24):
        wb["Hourly"][f"D{row}"] = 55.0
    wb.save(path)
    code, _, err = run_cli("optimize", path)
    assert code == 3 and f"alm-sheet: error: {path}: the comfort zone cannot be kept" in err


def test_calc_files_point_to_the_calc_path_and_a_blank_time_zone_means_none(tmp_path, run_cli):
    import datetime as dt

    from alm_sheet.errors import InputError
    from alm_sheet.workbook import optimize_workbook

    ods = tmp_path / "day.ods"
    shutil.copy(Path(__file__).resolve().parents[1] / "templates" / "alm_sheet.ods", ods)
    for command in (["optimize", ods], ["report", ods], ["mpc", ods]):
        code, _, err = run_cli(*command)
        assert code == 2 and "is a LibreOffice Calc file: press its buttons in Calc, run 'alm-sheet lo-press'" in err
    # No time zone: one wall-clock hour per row, and a DST day is a gap to fill the zone in for.
    spring = [dt.datetime(2023, 3, 12, h) for h in range(24) if h != 2]
    with pytest.raises(InputError, match=r"Hourly!A6 \(hour_start\).*with no 'timezone' set"):
        optimize_workbook(_table_workbook(tmp_path, spring, "nozone.xlsx", timezone=""))
    plain = [dt.datetime(2023, 3, 13, h) for h in range(24)]
    assert optimize_workbook(_table_workbook(tmp_path, plain, "plain.xlsx", timezone="")).n_hours == 24
