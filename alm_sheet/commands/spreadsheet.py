"""Sub-commands for the spreadsheet buttons: ``build-xlsm``, ``lo-install``, ``lo-buttons``, ``build-ods``,
``lo-press``."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from ..atomic import check_output
from ..errors import AlmSheetError, InputError

DEFAULT_XLSM = Path(__file__).resolve().parent.parent.parent / "templates" / "alm_sheet.xlsm"
DEFAULT_ODS = DEFAULT_XLSM.with_suffix(".ods")
WORKBOOK_SUFFIXES = (".xlsx", ".xlsm", ".ods")
ODS_MIMETYPE = b"application/vnd.oasis.opendocument.spreadsheet"


class ButtonError(AlmSheetError):
    """A button pressed in LibreOffice reported an error; carries the exit code the command
    line gives for the same error (2 bad input, 5 price source or board link, ...)."""

    def __init__(self, message, exit_code):
        super().__init__(message)
        self.exit_code = exit_code


def register(subparsers):
    p = subparsers.add_parser("build-xlsm", help="build the macro-enabled template (buttons + VBA) from templates/vba")
    p.add_argument("-o", "--output", default=str(DEFAULT_XLSM), help="target .xlsm (default templates/alm_sheet.xlsm)")
    p.add_argument("--check", action="store_true", help="only check that the file is up to date (exit 1 if not)")
    p.set_defaults(func=cmd_build_xlsm)

    p = subparsers.add_parser("lo-install", help="install the LibreOffice Calc button script into a user profile")
    p.add_argument("--profile", help="LibreOffice user profile folder (default: this user's, .../LibreOffice/4/user)")
    p.set_defaults(func=cmd_lo_install)

    p = subparsers.add_parser("lo-buttons", help="save a workbook as a Calc .ods with the buttons on its Inputs sheet")
    p.add_argument("path", help="alm-sheet workbook (.xlsx/.xlsm)")
    p.add_argument("-o", "--output", help="target .ods (default: the input's name with .ods)")
    p.add_argument("--force", action="store_true", help="overwrite the target")
    _headless_options(p)
    p.set_defaults(func=cmd_lo_buttons)

    p = subparsers.add_parser("build-ods", help="build the Calc template with buttons (templates/alm_sheet.ods)")
    p.add_argument("-o", "--output", default=str(DEFAULT_ODS), help="target .ods (default templates/alm_sheet.ods)")
    p.add_argument("--check", action="store_true", help="only check that the file is up to date (exit 1 if not)")
    _headless_options(p)
    p.set_defaults(func=cmd_build_ods)

    p = subparsers.add_parser("lo-press", help="press a Calc button headless: open, run the script, save")
    p.add_argument("path", help="workbook (.xlsx/.xlsm/.ods)")
    p.add_argument("-o", "--output", help="save here (default: into the input)")
    p.add_argument("--button", action="append", choices=("optimize", "fetch_prices", "push_to_board", "run_mpc"),
                   help="button(s) to press, in order (default optimize); a button in the document is pressed "
                        "through the script it is bound to")
    p.add_argument("--pdf", help="also print the workbook to this PDF")
    _headless_options(p)
    p.set_defaults(func=cmd_lo_press)


def _headless_options(p):
    p.add_argument("--profile", help="private LibreOffice profile folder ('user'), created if needed "
                                     "(default: a temporary one)")
    p.add_argument("--soffice", default="soffice")
    p.add_argument("--lo-python", default="/usr/bin/python3", help="LibreOffice's Python (with uno)")


def cmd_build_xlsm(args):
    from ..atomic import write_bytes_atomic
    from ..xlsm import xlsm_bytes

    target = check_output(args.output, suffixes=(".xlsm",), what="macro-enabled workbook")
    data = xlsm_bytes()
    if args.check:
        if not target.exists() or target.read_bytes() != data:
            print(f"alm-sheet: {target} is out of date; run 'alm-sheet build-xlsm'", file=sys.stderr)
            return 1
        print(f"{target} is up to date")
        return 0
    write_bytes_atomic(target, data)
    print(f"wrote {target}")
    return 0


def cmd_lo_install(args):
    from ..lo.install import install

    path = install(args.profile)
    print(f"wrote {path}")
    return 0


def _lo_env():
    """Environment for LibreOffice: without this interpreter's folders on PATH (with a pyenv
    Python first on PATH, LibreOffice's embedded Python fails inside the script with bad_alloc)."""
    # The venv's and a separately installed interpreter's folders go; the system's own (/usr/bin:
    # where soffice lives, and the base of a venv made from the distribution's Python) stay.
    system = {"/", "/usr", "/usr/local"}
    prefixes = {str(Path(p).resolve()) for p in (sys.prefix, sys.base_prefix)} - system
    keep = [d for d in os.environ.get("PATH", "").split(os.pathsep)
            if d and not any(str(Path(d).resolve()).startswith(p + os.sep) for p in prefixes) and "pyenv" not in d]
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYENV")}
    env["PATH"] = os.pathsep.join(keep)
    return env


def check_workbook(path):
    """Refuse, before LibreOffice starts, a source that is not a workbook (the checks of
    ``alm-sheet optimize``; for ``.ods``: a zip with Calc's mimetype) or an .xlsx/.xlsm that
    is not alm-sheet's (an .ods is checked inside LibreOffice, by the button)."""
    from ..lo import check_contract
    from ..workbook import OpenpyxlStore, open_workbook

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".ods":
        if not path.is_file():
            raise InputError("no such file" if not path.exists() else "is a folder, not a workbook", where=str(path))
        try:
            with zipfile.ZipFile(path) as zf:
                mimetype = zf.read("mimetype").strip()
        except (zipfile.BadZipFile, KeyError, OSError, EOFError):
            mimetype = None
        if mimetype != ODS_MIMETYPE:
            raise InputError("is not a workbook: not a Calc spreadsheet (.ods)", where=path.name)
        return
    if suffix not in WORKBOOK_SUFFIXES:
        raise InputError(f"is not a workbook: give a {', '.join(WORKBOOK_SUFFIXES)} file", where=str(path))
    check_contract(OpenpyxlStore(open_workbook(path), path.name, path))


def run_headless(source, target, *, buttons=(), add_buttons=False, pdf=None, profile=None, soffice="soffice",
                 lo_python="/usr/bin/python3"):
    """Run ``alm_sheet/lo/headless.py`` with LibreOffice's Python: open ``source``, (add the
    buttons,) press ``buttons``, save ``target`` (and ``pdf``), each written atomically, and
    only when every button succeeded.

    ``profile`` is a private LibreOffice profile folder ('user'); the script is (re)installed
    there. Without one a temporary profile is used. Returns the driver's output lines (what was
    pressed, the status messages); raises :class:`ButtonError` with the button's exit code when
    one failed.
    """
    import tempfile

    from ..atomic import atomic_path
    from ..lo.headless import BUTTON_FAILED
    from ..lo.install import install

    source = Path(source)
    if not source.is_file():
        raise InputError("no such file", where=str(source))
    driver = Path(__file__).resolve().parent.parent / "lo" / "headless.py"
    with tempfile.TemporaryDirectory(prefix="alm-sheet-lo-") as scratch, contextlib.ExitStack() as outputs:
        # Claim the outputs first: an unwritable place fails before LibreOffice runs.
        claimed = [outputs.enter_context(atomic_path(t)) for t in (target, pdf) if t]
        temporary = not profile
        profile = Path(profile) if profile else Path(scratch) / "profile" / "user"
        install(profile)  # the profile must have this installation's script
        if shutil.which(soffice) is None:
            raise AlmSheetError(f"LibreOffice ({soffice}) not found; install libreoffice-calc")
        # LibreOffice picks the format from the suffix and writes in place: let it write here,
        # then copy each file atomically to where it belongs.
        out, out_pdf = Path(scratch) / f"out{Path(target).suffix}", Path(scratch) / "out.pdf"
        cmd = [lo_python, str(driver), str(source.resolve()), str(out), "--profile", str(profile), "--soffice", soffice]
        for b in buttons:
            cmd += ["--button", b]
        if add_buttons:
            cmd.append("--add-buttons")
        if pdf:
            cmd += ["--also", str(out_pdf)]
        if temporary:
            cmd.append("--remove-profile")
        returncode, stdout, stderr = _drive(cmd)
        messages = stdout.splitlines()
        if BUTTON_FAILED < returncode < 128 and messages:
            raise ButtonError(messages[-1].removeprefix("error: "), returncode - BUTTON_FAILED)
        if returncode != 0 or not out.exists() or (pdf and not out_pdf.exists()):
            tail = (stderr.strip().splitlines() or ["no message"])[-1]
            raise AlmSheetError(f"LibreOffice run failed: {tail}")
        for tmp, made in zip(claimed, (out, out_pdf)):
            shutil.copyfile(made, tmp)
    lines = [line for line in stderr.splitlines() if line.startswith(("pressed button ", "ran "))]
    return lines + messages


def _drive(cmd, timeout_s=600, stop_s=60):
    """Run the driver; (exit code, stdout, stderr). Interrupted (Ctrl-C) or out of time, the
    driver gets SIGTERM and is waited for: it ends LibreOffice (its own session, which Ctrl-C
    does not reach) and removes the temporary profile; a killed driver could do neither."""
    import signal

    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_lo_env())
    except FileNotFoundError:
        raise AlmSheetError(f"LibreOffice's Python {cmd[0]} not found (Debian: python3-uno)") from None
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except BaseException as exc:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=stop_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if isinstance(exc, subprocess.TimeoutExpired):
            raise AlmSheetError(f"LibreOffice run failed: no answer within {timeout_s // 60} minutes") from None
        raise
    return proc.returncode, stdout, stderr


def cmd_lo_press(args):
    source = Path(args.path)
    check_workbook(source)
    if args.output:
        target = check_output(args.output, inputs=(source,), suffixes=WORKBOOK_SUFFIXES, what="workbook")
    else:
        target = source  # pressed in place, like a click followed by Save
    if args.pdf:
        check_output(args.pdf, inputs=(source, target), suffixes=(".pdf",), what="PDF")
    lines = run_headless(source, target, buttons=tuple(args.button or ("optimize",)), pdf=args.pdf,
                         profile=args.profile, soffice=args.soffice, lo_python=args.lo_python)
    for line in lines:
        print(line)
    return 0


def cmd_lo_buttons(args):
    source = Path(args.path)
    target = Path(args.output) if args.output else source.with_suffix(".ods")
    if target.suffix.lower() != ".ods":
        raise InputError("Calc keeps the buttons in .ods files only; give a name ending in .ods", where=str(target))
    check_output(target, inputs=(source,), suffixes=(".ods",), what="Calc workbook")
    if target.exists() and not args.force:
        raise InputError("already exists; use --force to overwrite it", where=str(target))
    check_workbook(source)
    lines = run_headless(source, target, add_buttons=True, profile=args.profile, soffice=args.soffice,
                         lo_python=args.lo_python)
    for line in lines:
        print(line)
    print(f"wrote {target}; run 'alm-sheet lo-install' once, then open it in Calc and press Optimize")
    return 0


def build_ods(target, soffice="soffice", lo_python="/usr/bin/python3", profile=None):
    """Write the Calc template to ``target``: the core template with the buttons, saved by LibreOffice."""
    import tempfile

    from ..workbook import template_bytes

    with tempfile.TemporaryDirectory(prefix="alm-sheet-ods-") as scratch:
        source = Path(scratch) / "alm_sheet.xlsx"
        source.write_bytes(template_bytes())
        run_headless(source, target, add_buttons=True, profile=profile, soffice=soffice, lo_python=lo_python)


def cmd_build_ods(args):
    import tempfile

    from ..lo.ods import ods_summary

    target = check_output(args.output, suffixes=(".ods",), what="Calc template")
    if not args.check:
        build_ods(target, args.soffice, args.lo_python, args.profile)
        print(f"wrote {target}")
        return 0
    with tempfile.TemporaryDirectory(prefix="alm-sheet-ods-") as scratch:
        fresh = Path(scratch) / "fresh.ods"
        build_ods(fresh, args.soffice, args.lo_python, args.profile)
        # LibreOffice never writes the same bytes twice: compare what the file holds.
        if not target.exists() or ods_summary(target) != ods_summary(fresh):
            print(f"alm-sheet: {target} is out of date; run 'alm-sheet build-ods'", file=sys.stderr)
            return 1
    print(f"{target} is up to date")
    return 0
