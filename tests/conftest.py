import csv
import datetime as dt
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"


def _read_days(prices_file, location, market, weather_file, station):
    prices, temps = {}, {}
    with open(SAMPLES / "prices" / prices_file, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["location"] == location and r["market"] == market:
                prices[r["timestamp"]] = float(r["price_per_mwh"])
    with open(SAMPLES / "weather" / weather_file, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["station"] == station:
                temps[r["timestamp"]] = float(r["temp_F"])
    days = {}
    for ts, price in prices.items():
        if ts in temps:
            days.setdefault(ts[:10], []).append((dt.datetime.fromisoformat(ts), price, temps[ts]))
    return {d: sorted(v) for d, v in days.items() if len(v) == 24}


@pytest.fixture(scope="session")
def ercot_days():
    """{date: [(hour start, DA $/MWh, KIAH °F)] * 24} for HB_HOUSTON, summers 2020-2024 (real data)."""
    return _read_days("ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv", "HB_HOUSTON", "DA",
                      "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv", "KIAH")


@pytest.fixture(scope="session")
def boston_days():
    """ISO-NE .Z.NEMASSBOST DA prices with Boston temperatures, Aug-Sep 2020 (cool nights)."""
    return _read_days("isone_DA_NEMASSBOST_RT_INTERNAL_HUB_hourly_2020-08-01_2020-09-30.csv", ".Z.NEMASSBOST", "DA",
                      "boston_temperature_hourly_2020-08-01_2020-09-16.csv", "KBOS")


# Pairing key of the virtual boards in tests (VirtualBoard(code=...) and the client read it).
TEST_BOARD_KEY = "00112233445566778899aabbccddeeff"


@pytest.fixture(autouse=True)
def _board_key(monkeypatch):
    monkeypatch.setenv("ALM_SHEET_BOARD_KEY", TEST_BOARD_KEY)


# The activation code of the virtual boards in tests.
BOARD_CODE = 4321


@pytest.fixture
def vboard():
    """A virtual board (the firmware's host build on a real pty) paired with BOARD_CODE."""
    from alm_sheet.board.sim import VirtualBoard

    with VirtualBoard(code=BOARD_CODE) as vb:
        yield vb


@pytest.fixture(scope="module")
def chicago_book(tmp_path_factory):
    """The template (timezone America/Chicago) optimized."""
    from alm_sheet.cli import main

    book = tmp_path_factory.mktemp("books") / "day.xlsx"
    assert main(["new", str(book)]) == 0
    assert main(["optimize", str(book)]) == 0
    return book


@pytest.fixture
def utc_machine(monkeypatch):
    """The PC's local zone is UTC (as on a server), whatever the machine running the tests says."""
    import time

    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


@pytest.fixture
def run_cli(capsys):
    """Run the alm-sheet CLI in-process; returns (exit code, stdout, stderr)."""
    from alm_sheet.cli import main

    def run(*args):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture
def price_server(monkeypatch, tmp_path):
    """A real HTTP server on 127.0.0.1 serving every ISO's files, with the sources pointed at it."""
    from fixtures.prices.server import FixtureServer, all_routes

    monkeypatch.setenv("ALM_SHEET_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("ALM_SHEET_CONFIG", str(tmp_path / "none.ini"))
    monkeypatch.setenv("ALM_SHEET_HTTP_BACKOFF", "0")
    monkeypatch.setenv("NO_PROXY", "127.0.0.1")
    with FixtureServer() as s:
        all_routes(s)
        for iso in ("ercot", "isone", "nyiso", "caiso"):
            monkeypatch.setenv(f"ALM_SHEET_{iso.upper()}_URL", f"{s.url}/{iso}")
        monkeypatch.setenv("ALM_SHEET_NYISO_OASIS_URL", f"{s.url}/nyiso-oasis")
        monkeypatch.setenv("ALM_SHEET_HTTP_CAISO_PACE", "0.01")  # the real 5 s would slow the tests
        yield s
