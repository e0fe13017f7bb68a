"""Put the Calc button script where LibreOffice finds it (``alm-sheet lo-install``).

The script is generated: it records where this ``alm_sheet`` package and the Python
packages it needs (numpy, highspy, ...) are installed — the project venv's site-packages when
alm-sheet lives in one, as ``.ci/setup`` makes it — so that LibreOffice's own Python
(``/usr/bin/python3`` on Debian) can import them. That works when both interpreters have the
same major.minor version (the script checks and says so otherwise): make the venv from the
distribution's Python (``.ci/setup`` does) and run ``alm-sheet lo-install`` with it.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

from ..atomic import write_text_atomic
from . import BUTTONS, NO_DIALOG_ENV, SCRIPT_NAME

# The buttons, and one macro that puts them on the open document (Tools > Macros > Run Macro).
SCRIPTS = tuple((name, f"Button {caption}.") for name, caption in BUTTONS) + (
    ("add_buttons", "Put the alm-sheet buttons on the Inputs sheet of this document (then save it as .ods)."),)

SCRIPT_TEMPLATE = '''\
# alm-sheet buttons for LibreOffice Calc. Written by `alm-sheet lo-install`; run it again after
# moving or upgrading alm-sheet. Each function is a button: it calls alm_sheet.lo.press, which
# reads and writes the calling document through its defined names.
import os
import site
import sys

PATHS = {paths!r}
PYTHON = {version!r}

# The package and its site-packages (a project venv's, typically) go first, their .pth files
# processed as at a normal start, so LibreOffice's Python imports the venv's numpy, openpyxl, ...
_before = list(sys.path)
for _p in PATHS:
    site.addsitedir(_p)
_added = [_p for _p in sys.path if _p not in _before]
sys.path[:] = _added + [_p for _p in sys.path if _p not in _added]


def _press(action):
    if tuple(sys.version_info[:2]) != tuple(PYTHON):
        message = ("alm-sheet was installed for Python %d.%d but LibreOffice runs Python %d.%d; make the "
                   "venv from LibreOffice's Python (bash .ci/setup uses /usr/bin/python3) and run "
                   "'alm-sheet lo-install' from it" %
                   (PYTHON[0], PYTHON[1], sys.version_info[0], sys.version_info[1]))
        if not os.environ.get({no_dialog!r}):
            raise RuntimeError(message)
        return "error: " + message
    from alm_sheet.lo import run_script
    return run_script(action, XSCRIPTCONTEXT)  # noqa: F821 - provided by LibreOffice


{functions}
g_exportedScripts = ({exported},)
'''


def script_text() -> str:
    package_parent = str(Path(__file__).resolve().parent.parent.parent)
    paths = [package_parent]
    for key in ("purelib", "platlib"):
        p = sysconfig.get_paths()[key]
        if p not in paths:
            paths.append(p)
    functions = "\n".join(f"def {name}(*_event):\n    \"\"\"{doc}\"\"\"\n    return _press({name!r})\n\n"
                          for name, doc in SCRIPTS)
    return SCRIPT_TEMPLATE.format(paths=paths, version=tuple(sys.version_info[:2]), functions=functions,
                                  exported=", ".join(name for name, _ in SCRIPTS), no_dialog=NO_DIALOG_ENV)


def default_profile() -> Path:
    """The LibreOffice user profile folder (``.../LibreOffice/4/user``) of this user."""
    home = Path.home()
    if sys.platform == "darwin":
        return home / "Library" / "Application Support" / "LibreOffice" / "4" / "user"
    if sys.platform.startswith("win"):
        import os

        return Path(os.environ.get("APPDATA", home / "AppData" / "Roaming")) / "LibreOffice" / "4" / "user"
    return home / ".config" / "libreoffice" / "4" / "user"


def install(profile=None) -> Path:
    """Write the script into ``profile``/Scripts/python; returns its path."""
    target = Path(profile or default_profile()) / "Scripts" / "python" / SCRIPT_NAME
    write_text_atomic(target, script_text())
    return target
