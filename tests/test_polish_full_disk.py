"""A disk that fills up during the save: one line, exit 2, no temp file, no 'Exception ignored'."""

import subprocess
import sys
from pathlib import Path

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"

LIMITED = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # over the limit: write() fails with EFBIG, as on a full disk
resource.setrlimit(resource.RLIMIT_FSIZE, (8000, 8000))
from alm_sheet.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_save_that_runs_out_of_room_is_one_line(tmp_path):
    out = tmp_path / "out.xlsx"
    proc = subprocess.run([sys.executable, "-c", LIMITED, "optimize", str(HOT), "-o", str(out), "--solver", "highs"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Exception ignored" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"alm-sheet: error: {out}: cannot write here")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_is_one_line(tmp_path):
    import os

    import pytest

    tiny = tmp_path / "tiny"
    tiny.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=12k", "tmpfs", str(tiny)],
                                           capture_output=True).returncode:
        pytest.skip("needs root to mount a small tmpfs")
    try:
        proc = subprocess.run([sys.executable, "-m", "alm_sheet.cli", "optimize", str(HOT), "-o", str(tiny / "o.xlsx")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
        assert "No space left on device" in proc.stderr and "Exception ignored" not in proc.stderr
        assert list(tiny.iterdir()) == []
    finally:
        subprocess.run(["umount", str(tiny)])


def test_cbc_without_room_for_its_files_is_a_solver_error(tmp_path):
    proc = subprocess.run([sys.executable, "-c", LIMITED, "optimize", str(HOT), "-o", str(tmp_path / "o.xlsx")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 4 and proc.stderr.count("\n") == 1, proc.stderr
    assert "--solver highs" in proc.stderr


def test_a_pdf_report_without_room_is_one_line(tmp_path):
    out = tmp_path / "r.pdf"
    proc = subprocess.run([sys.executable, "-c", LIMITED, "report", str(HOT), "-o", str(out), "--solver", "highs"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.strip().splitlines()[-1].startswith(
        f"alm-sheet: error: {out}: cannot write here")
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == []
