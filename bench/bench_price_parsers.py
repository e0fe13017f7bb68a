"""alm-sheet's price parsers against gridstatus's parsing of the same fixture bytes, side by side.

    python bench/bench_price_parsers.py [--repeat 7] [--quick]

Both sides start from bytes in memory (no HTTP): alm-sheet's ``read_*`` functions, and the
pandas calls gridstatus 0.37 makes on a downloaded file (``pd.read_csv`` of the zip or CSV plus
its own time and name handling: ``Ercot.parse_doc`` + ``_handle_settlement_point_name_and_type``,
``NYISO._handle_time``, ``CAISO``'s per-member ``read_csv`` and GMT conversion). gridstatus's
import time (pandas, once per process) is printed separately. Runs are interleaved; min and
median in ms, ratio = gridstatus / alm-sheet (median). This is the measurement behind keeping
alm-sheet's own parsers (see docs/prices.md).
"""

import argparse
import io
import statistics
import sys
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from alm_sheet.prices.caiso import read_caiso_oasis_zip  # noqa: E402
from alm_sheet.prices.ercot import read_ercot_rtm_csv  # noqa: E402
from alm_sheet.prices.nyiso import read_nyiso_lbmp_csv  # noqa: E402

FIX = ROOT / "tests" / "fixtures" / "prices"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="3 repeats")
    args = parser.parse_args(argv)
    repeat = 3 if args.quick else args.repeat

    t0 = time.perf_counter()
    import gridstatus
    import pandas as pd
    import_ms = (time.perf_counter() - t0) * 1000
    gridstatus.Ercot._get_settlement_point_mapping = lambda self, verbose=False: pd.DataFrame(
        {"RESOURCE_NODE": []})
    ercot, nyiso = gridstatus.Ercot(), gridstatus.NYISO()

    ercot_zips = [p.read_bytes() for p in sorted((FIX / "ercot" / "docs").glob("9294*.zip"))]
    ercot_csvs = [zipfile.ZipFile(io.BytesIO(b)).read(zipfile.ZipFile(io.BytesIO(b)).namelist()[0])
                  for b in ercot_zips]
    ny_rt = (FIX / "nyiso" / "20200815realtime_zone.csv").read_bytes()
    caiso_rt = (FIX / "caiso" / "rtm_TH_NP15_20230815.zip").read_bytes()

    def ours_ercot():
        for body in ercot_csvs:
            read_ercot_rtm_csv(body)

    def theirs_ercot():
        frames = [ercot.parse_doc(pd.read_csv(io.BytesIO(b), compression="zip")) for b in ercot_zips]
        ercot._handle_settlement_point_name_and_type(pd.concat(frames))

    def ours_nyiso():
        read_nyiso_lbmp_csv(ny_rt, "RT")

    def theirs_nyiso():
        nyiso._handle_time(pd.read_csv(io.BytesIO(ny_rt)), "realtime")

    def ours_caiso():
        read_caiso_oasis_zip(caiso_rt, "RT")

    def theirs_caiso():
        z = zipfile.ZipFile(io.BytesIO(caiso_rt))
        df = pd.concat([pd.read_csv(z.open(n)) for n in z.namelist()])
        for col in ("INTERVALSTARTTIME_GMT", "INTERVALENDTIME_GMT"):
            df[col] = pd.to_datetime(df[col], utc=True).dt.tz_convert("US/Pacific")

    cases = [("ERCOT RT day (96 NP6-905 files)", ours_ercot, theirs_ercot),
             ("NYISO RT day (5-min zonal CSV)", ours_nyiso, theirs_nyiso),
             ("CAISO RT day (PRC_INTVL_LMP zip)", ours_caiso, theirs_caiso)]
    print(f"gridstatus + pandas import: {import_ms:.0f} ms (once per process; alm-sheet imports "
          "neither)")
    print(f"{'file':36s} {'alm-sheet min/med ms':>22s} {'gridstatus min/med ms':>23s} {'ratio':>6s}")
    for name, ours, theirs in cases:
        a, b = [], []
        for _ in range(repeat):
            for fn, acc in ((ours, a), (theirs, b)):
                t = time.perf_counter()
                fn()
                acc.append((time.perf_counter() - t) * 1000)
        ratio = statistics.median(b) / statistics.median(a)
        print(f"{name:36s} {min(a):9.1f} / {statistics.median(a):9.1f} "
              f"{min(b):10.1f} / {statistics.median(b):9.1f} {ratio:6.2f}")


if __name__ == "__main__":
    main()
