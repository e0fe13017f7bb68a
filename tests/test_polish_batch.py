"""Ctrl-C in a parallel batch cancels every workbook that has not started: none waits in a queue."""

import datetime as dt
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path


def _children(pid):
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def test_ctrl_c_with_two_jobs_runs_only_the_two_started(tmp_path):
    from alm_sheet.data import template_day
    from alm_sheet.workbook import write_template

    hours, prices, t_out = template_day()
    n = 2928  # four months: each takes seconds, so both are still running at Ctrl-C
    write_template(tmp_path / "w0.xlsx", hours=[hours[0] + dt.timedelta(hours=k) for k in range(n)],
                   prices=[float(prices[k % 24]) + k % 7 for k in range(n)],
                   t_out=[float(t_out[k % 24]) for k in range(n)], settings_overrides={"timezone": ""})
    for k in range(1, 5):
        shutil.copy(tmp_path / "w0.xlsx", tmp_path / f"w{k}.xlsx")
    out_dir = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "optimize",
                             *[str(tmp_path / f"w{k}.xlsx") for k in range(5)], "--out-dir", str(out_dir),
                             "--jobs", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # the workers have their first workbooks
    assert not out_dir.exists() or not list(out_dir.glob("w*.xlsx")), "finished before Ctrl-C: machine too fast?"
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err
    written = sorted(p.name for p in out_dir.glob("w*.xlsx"))
    assert written == ["w0.xlsx", "w1.xlsx"], out
    assert "2 of 5 workbooks optimized, 3 not started" in out
