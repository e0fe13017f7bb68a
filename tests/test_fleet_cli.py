"""`alm-sheet fleet` as a user meets it: option errors named as options before any file is read,
FLEET.csv rows checked as the workbook's inputs are, the locations a price file has, an
unreachable scheduler, Ctrl-C / SIGTERM (one line, 130/143, nothing written), and the docs'
bad-row line being the program's."""

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fleet_data import SAMPLE, cut_data

ROOT = Path(__file__).resolve().parents[1]
HEADER = SAMPLE.read_text().splitlines()[0]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The sample price and weather files cut to 2023-08-14..26 (rows unchanged)."""
    return cut_data(tmp_path_factory.mktemp("data"), "2023-08-14", "2023-08-26")


def fleet_file(path, rows=(), n=3):
    """The first ``n`` sample homes plus ``rows`` (dicts of columns to change on a copy of home 1)."""
    lines = SAMPLE.read_text().splitlines()
    header = HEADER.split(",")
    out = lines[: n + 1]
    for i, change in enumerate(rows):
        cells = lines[1].split(",")
        cells[0] = f"X{i + 1:05d}"
        for column, value in change.items():
            cells[header.index(column)] = str(value)
        out.append(",".join(cells))
    path.write_text("\n".join(out) + "\n")
    return path


def args(data, fleet, out, *more):
    prices, weather = data
    return ("fleet", fleet, "--prices", prices, "--weather", weather, "--start", "2023-08-15", "--days", "1",
            "--workers", "0", "--no-progress", "-o", out, *more)


def replace(argv, option, value):
    argv = list(argv)
    argv[argv.index(option) + 1] = value
    return argv


@pytest.mark.parametrize("option, value, message", [
    ("--days", "0", "--days: days must be 1..366, got 0"),
    ("--start", "2023-13-01", "--start: start date '2023-13-01' is not YYYY-MM-DD"),
])
def test_an_option_error_is_the_options_not_a_homes(tmp_path, data, run_cli, option, value, message):
    """QA 3 #12: `--days 0` was blamed on line 2. Checked before FLEET.csv is read: a fleet file
    that does not exist does not hide it."""
    for fleet in (fleet_file(tmp_path / "f.csv"), tmp_path / "missing.csv"):
        code, out, err = run_cli(*replace(args(data, fleet, tmp_path / "o.xlsx"), option, value))
        assert code == 2 and err.strip() == f"alm-sheet: error: {message}", err
    assert not (tmp_path / "o.xlsx").exists()


def test_a_start_outside_the_price_file_names_the_file_not_a_home(tmp_path, data, run_cli):
    code, out, err = run_cli(*replace(args(data, fleet_file(tmp_path / "f.csv"), tmp_path / "o.xlsx"), "--start",
                                      "2030-08-15"))
    assert code == 2
    assert err.startswith(f"alm-sheet: error: no home can run: {data[0]}: no day-ahead prices for ")
    assert "line 2" not in err and "home H00001" not in err


def test_an_unknown_location_names_the_files_locations(tmp_path, data, run_cli):
    """QA 3 #15: HB_NOWHERE / hb_north."""
    fleet = fleet_file(tmp_path / "f.csv", [{"location": "HB_NOWHERE"}, {"location": "hb_north"}])
    code, out, err = run_cli(*args(data, fleet, tmp_path / "o.xlsx"))
    assert code == 2
    lines = err.splitlines()
    nowhere = next(ln for ln in lines if "X00001" in ln)
    assert "no prices for location 'HB_NOWHERE' (the files have HB_HOUSTON, HB_NORTH" in nowhere
    lower = next(ln for ln in lines if "X00002" in ln)
    assert "locations are case-sensitive; did you mean 'HB_NORTH'?" in lower
    assert "3 homes" in out  # the others ran


def test_room_temperatures_get_the_workbooks_plausibility_checks(tmp_path, data, run_cli):
    """QA 3 #16: t_initial_f 200 ran with status ok. °C-looking values name °C."""
    fleet = fleet_file(tmp_path / "f.csv", [{"t_initial_f": 200}, {"comfort_min_f": 21, "comfort_max_f": 24,
                                                                    "t_set_f": 22}])
    code, out, err = run_cli(*args(data, fleet, tmp_path / "o.xlsx"))
    assert code == 2
    assert f"{fleet}, line 5: t_initial_f 200 is not a plausible room temperature (40 to 130 °F)" in err
    assert (f"{fleet}, line 6: comfort_min_f 21 is not a plausible room temperature (40 to 130 °F): °C? The model "
            f"works in °F (21 °C = 69.8 °F)") in err
    assert "3 homes" in out


def test_the_docs_bad_row_line_is_what_the_program_prints(tmp_path, data, run_cli):
    """QA 3 #14: docs/fleet.md quotes the line printed for a bad row; it must be the real one."""
    doc = (ROOT / "docs" / "fleet.md").read_text()
    quoted = re.search(r"^    (alm-sheet: home H00006 not run: FLEET\.csv, line 7: .*)$", doc, re.M)
    assert quoted, "docs/fleet.md no longer quotes the bad-row line"
    lines = SAMPLE.read_text().splitlines()[:7]
    header = HEADER.split(",")
    cells = lines[6].split(",")
    cells[header.index("epsilon")] = "1.3"  # the docs' example: line 7, home H00006, ε = 1.3
    lines[6] = ",".join(cells)
    (tmp_path / "FLEET.csv").write_text("\n".join(lines) + "\n")
    os.chdir(tmp_path)
    code, out, err = run_cli(*args(data, "FLEET.csv", "o.xlsx"))
    assert code == 2
    assert quoted.group(1) in err.splitlines(), err


def test_an_unreachable_scheduler_fails_at_once_with_exit_5(tmp_path, data, run_cli):
    """QA 3 #13: a refused connection waited Dask's 30 s and exited 2."""
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = [a for a in args(data, fleet_file(tmp_path / "f.csv"), tmp_path / "o.xlsx") if a not in ("--workers", "0")]
    code, out, err = run_cli(*argv, "--scheduler", f"tcp://127.0.0.1:{port}")
    assert code == 5
    assert err.strip() == (f"alm-sheet: error: cannot reach the Dask scheduler tcp://127.0.0.1:{port}: connection "
                           f"refused (is `dask scheduler` running there, on that port?)")
    code, out, err = run_cli(*argv, "--scheduler", "tcp://127.0.0.1:http")
    assert code == 2 and "--scheduler: 'tcp://127.0.0.1:http' is not tcp://HOST:PORT" in err


def _start(tmp_path, data, days):
    import alm_sheet

    code_root = Path(alm_sheet.__file__).resolve().parents[1]
    (tmp_path / "tmp").mkdir()
    (tmp_path / "out").mkdir()
    prices, weather = data
    env = {**os.environ, "PYTHONPATH": str(code_root), "TMPDIR": str(tmp_path / "tmp")}
    return subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "fleet", str(SAMPLE), "--prices", str(prices),
                             "--weather", str(weather), "--start", "2023-08-14", "--days", str(days), "--workers", "1",
                             "--no-progress", "-o", str(tmp_path / "out" / "f.xlsx")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)


def _wait_for(predicate, proc, timeout_s=120):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)


INTERRUPTED = "alm-sheet: interrupted (Ctrl-C) before the fleet was done; no output written"


@pytest.mark.parametrize("sig, when, code, line", [
    (signal.SIGINT, "cluster", 130, INTERRUPTED),
    (signal.SIGINT, "group", 130, INTERRUPTED),
    (signal.SIGTERM, "cluster", 143, "alm-sheet: terminated (SIGTERM) before the fleet was done; no output written"),
    (signal.SIGTERM, "chunks", 143, "alm-sheet: terminated (SIGTERM) before the fleet was done; no output written"),
])
def test_ctrl_c_and_sigterm_print_one_line_and_write_nothing(tmp_path, data, sig, when, code, line):
    """QA 3 #11: Ctrl-C while the local cluster starts printed Dask's 25-line atexit traceback;
    SIGTERM exited 143 without a word. ``cluster``: signalled as soon as the LocalCluster spawns
    its worker process (it is starting); ``chunks``: once the first chunk result is spooled;
    ``group``: then, to the whole process group, workers included, as a terminal's Ctrl-C is."""
    import psutil  # a dependency of Dask distributed

    proc = _start(tmp_path, data, days=12)
    spools = lambda: list((tmp_path / "tmp").glob("alm-sheet-fleet-*"))  # noqa: E731
    if when == "cluster":  # the LocalCluster's first worker process is being spawned
        _wait_for(lambda: spools() and psutil.Process(proc.pid).children(), proc)
    else:
        _wait_for(lambda: spools() and list(spools()[0].glob("chunk_*.pkl")), proc)
    if when == "group":
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert err.strip().splitlines() == [line]
    assert os.listdir(tmp_path / "out") == []
    assert spools() == []  # the spool removed too


def test_ctrl_c_while_the_commands_are_imported_is_one_line_and_130(monkeypatch, capsys):
    """Ctrl-C in the first moments of any command (the sub-commands' modules still importing)
    gives the same one line and exit code as later, not Python's traceback."""
    from alm_sheet import cli

    def slow_start():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", slow_start)
    assert cli.main(["fleet", "--help"]) == 130
    assert capsys.readouterr().err == "alm-sheet: interrupted\n"
