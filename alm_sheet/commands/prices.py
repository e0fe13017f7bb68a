"""``alm-sheet fetch`` and ``alm-sheet locations``: market prices into a workbook or a CSV."""

import datetime as dt
import sys
from pathlib import Path

from ..atomic import check_output
from ..errors import InputError
from ..prices import PriceSourceError, get_prices, locations, read_prices
from ..prices._time import UTC
from ..prices.fetch import check_location, normalize_markets, source_module
from ..prices.local import select_days


def register(subparsers):
    p = subparsers.add_parser(
        "fetch", help="download market prices (or read a local price file) into a workbook or CSV",
        description="Download DA/RT prices from an ISO (or read a tidy CSV / two-column paste) "
                    "and fill the workbook's hourly table (--into) or write the tidy CSV (-o). "
                    "Without --into/-o the tidy CSV goes to standard output.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--iso", help="ercot, isone, nyiso or caiso")
    src.add_argument("--file", help="a local tidy CSV or two-column (hour, price) paste")
    p.add_argument("--location", help="hub/zone/node, e.g. HB_HOUSTON (see 'alm-sheet locations')")
    p.add_argument("--any-location", action="store_true",
                   help="with --iso: accept a node 'alm-sheet locations' does not list (checked "
                        "against the downloaded file instead)")
    p.add_argument("--date", help="first local day, YYYY-MM-DD (with --iso; with --file: the days "
                                  "to take from it; for a paste of hour numbers: their day)")
    p.add_argument("--days", type=int, default=1, help="number of days (default 1)")
    p.add_argument("--market", default="da,rt", help="da, rt or da,rt (default da,rt)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--into", metavar="WORKBOOK",
                     help="replace this workbook's hourly table by the fetched hours (other columns "
                          "realigned, an old plan marked stale)")
    out.add_argument("-o", "--output", metavar="CSV", help="write the tidy CSV here")
    p.add_argument("--native", action="store_true",
                   help="-o/stdout: keep 5/15-minute intervals instead of hourly means")
    p.add_argument("--offline", action="store_true", help="use the cache only")
    p.add_argument("--refresh", action="store_true", help="ignore the cache and download again")
    p.add_argument("--tz", help="two-column file: time zone of times without UTC offset "
                                 "(default with --into: the workbook's Inputs timezone)")
    p.add_argument("--reuse-by-hour", action="store_true",
                   help="--into: for fetched hours not in the table, copy the outdoor temperature "
                        "and comfort limits of the same clock hour instead of clearing them")
    p.set_defaults(func=fetch_command)

    q = subparsers.add_parser("locations", help="list the hubs and zones a price source knows")
    q.add_argument("--iso", required=True, help="ercot, isone, nyiso or caiso")
    q.set_defaults(func=locations_command)


def locations_command(args):
    for name, description in locations(args.iso):
        print(f"{name}\t{description}")
    return 0


def fetch_command(args):
    markets = normalize_markets(args.market)
    if args.output == "-":
        args.output = None  # "-o -" is standard output, as without -o
    if args.days < 1:
        raise InputError(f"must be at least 1, not {args.days}", where="--days")
    if args.into:
        check_output(args.into, inputs=[args.file] if args.file else (), suffixes=(".xlsx", ".xlsm"),
                     what="workbook (--into)")
        if not Path(args.into).is_file():
            raise InputError("no such workbook (create it with 'alm-sheet new')", where=args.into)
        if "DA" not in markets:
            raise InputError("the workbook plans on day-ahead prices: use --market da or da,rt with "
                             "--into (real-time prices alone cannot fill its table)", where="--market")
    elif args.output:
        check_output(args.output, inputs=[args.file] if args.file else (), suffixes=(".csv",),
                     what="CSV (-o)")
    start = None
    if args.date:
        try:
            start = dt.date.fromisoformat(args.date)
        except ValueError:
            raise InputError(f"{args.date!r} is not YYYY-MM-DD", where="--date") from None
    if args.iso:
        mod = source_module(args.iso)
        if not args.location:
            raise InputError(f"is required with --iso (see 'alm-sheet locations --iso {mod.NAME}')",
                             where="--location")
        location = check_location(mod.NAME, args.location, any_location=args.any_location)
        if start is None:
            raise InputError("is required with --iso", where="--date")
        table = get_prices(mod.NAME, location, start, days=args.days, markets=markets,
                           offline=args.offline, refresh=args.refresh)
        tz, timezone, origin = mod.TIMEZONE, mod.TIMEZONE.key, f"for {location} ({mod.LABEL})"
    else:
        market = markets[0] if len(markets) == 1 else "DA"
        # Hours without a UTC offset are the workbook's hours: read them in its time zone.
        tz_name = args.tz if args.tz or not args.into else workbook_timezone(args.into)
        table = read_prices(args.file, location=args.location, market=market, tz=tz_name,
                            date=args.date)
        locs = table.locations()
        if len(locs) > 1:
            raise InputError(f"the file has several locations ({', '.join(locs)}); pick one with "
                             "--location", where=args.file)
        if start is not None:
            table = select_days(table, start, args.days, args.file)
        # A two-column paste has no location of its own: only --location names it.
        pasted = locs == ["local"] and not args.location
        location = "" if pasted else (locs[0] if locs else args.location or "")
        markets = tuple(m for m in markets if m in table.markets()) or tuple(table.markets())
        tz = table.interval_start[0].tzinfo if len(table) else UTC
        timezone = None
        origin = f"for {location} from {args.file}" if location else f"from {args.file}"
    hourly = table.to_hourly()
    if args.into:
        try:
            columns = hourly_columns(hourly, markets, location or "local", tz)
        except PriceSourceError as exc:
            if args.iso:
                raise
            # A local file is the user's input: exit 2, and say how to take fewer days.
            hint = "" if start else " (pick the days with --date/--days)"
            raise InputError(f"{exc}{hint}", where=args.file) from None
        if not args.iso and not start and len(columns["hour_start"]) > 48:
            say(f"note: no --date given: taking all {len(columns['hour_start'])} h of {args.file}")
        report = fill_workbook(args.into, columns, location, timezone, args.reuse_by_hour)
        hours = columns["hour_start"]
        say(f"wrote {len(hours)} h ({hours[0]:%Y-%m-%d %H:%M} to {hours[-1]:%Y-%m-%d %H:%M}) of "
            f"{'/'.join(markets)} prices {origin} into {args.into}")
        for note in report.notes:
            say(f"note: {note}")
        return 0
    result = table if args.native else hourly
    if args.output:
        result.write_csv(args.output)
        say(f"wrote {len(result)} rows to {args.output}")
    else:
        sys.stdout.write(result.to_csv_text())
    return 0


def say(text):
    print(f"alm-sheet: {text}", file=sys.stderr)


def workbook_timezone(path):
    """The Inputs ``timezone`` of the workbook ``path`` (an IANA name), or None when it has
    none; an unknown name is refused naming its cell."""
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    from ..sheetio import read_output_column
    from ..workbook import _store

    store = _store(path)
    ref = store.name_ref("timezone")
    if ref is None:
        return None
    value = read_output_column(store, "timezone")[0]
    if value is None or not str(value).strip():
        return None
    try:
        ZoneInfo(str(value).strip())
    except (ZoneInfoNotFoundError, ValueError):
        raise InputError(f"time zone {value!r} is not known (use an IANA name like America/Chicago, or give --tz)",
                         where=f"{path}: {ref.replace('$', '')} (timezone)") from None
    return str(value).strip()


def fill_workbook(path, columns, location, timezone, reuse_by_hour):
    """Open, fill (see :mod:`alm_sheet.prices.into`) and save atomically; nothing on failure."""
    from ..workbook import _store, save_workbook
    from ..prices.into import fill_store

    store = _store(path)
    report = fill_store(store, columns, location, timezone=timezone, reuse_by_hour=reuse_by_hour)
    save_workbook(store.wb, path)
    return report


def hourly_columns(hourly, markets, location, tz):
    """Workbook columns for consecutive hours; every market must cover every hour."""
    series = {m: dict(zip((t.astimezone(UTC) for t in hourly.series(m, location)[0]),
                          hourly.series(m, location)[1].tolist())) for m in markets}
    hours = sorted(set().union(*[set(s) for s in series.values()]))
    if not hours:
        raise PriceSourceError(f"no hourly prices for {location}")
    problems = []
    expected = []
    t = hours[0]
    while t <= hours[-1]:
        expected.append(t)
        t += dt.timedelta(hours=1)
    for m in markets:
        gaps = [h for h in expected if h not in series[m]]
        if gaps:
            shown = ", ".join(f"{h.astimezone(tz):%Y-%m-%d %H:%M%z}" for h in gaps[:8])
            problems.append(f"{m} has no price for {len(gaps)} hour(s) at {location}: {shown}"
                            + (" ..." if len(gaps) > 8 else ""))
    for m, loc, start, n, n_expected in hourly.incomplete_hours:
        problems.append(f"{m} {loc} hour {start:%Y-%m-%d %H:%M%z} has {n} of {n_expected} intervals")
    if problems:
        raise PriceSourceError("the workbook was not changed: " + "; ".join(problems))
    columns = {"hour_start": [h.astimezone(tz).replace(tzinfo=None) for h in expected]}
    names = {"DA": "price_da_per_mwh", "RT": "price_rt_per_mwh"}
    for m in markets:
        columns[names[m]] = [series[m][h] for h in expected]
    return columns
