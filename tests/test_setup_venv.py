"""The README's set-up: a project venv on the distribution's Python, and everything that starts
Python for the user (the Calc buttons, systemd, Excel) finds that venv."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SYSTEM_PYTHON = Path("/usr/bin/python3")


def test_suite_runs_in_the_project_venv():
    # README: '.venv/bin/python -m pytest -q'. A run outside a venv would not see PEP 668 breaks.
    assert sys.prefix != sys.base_prefix, "run the tests with the project venv: .venv/bin/python -m pytest -q"
    assert (Path(sys.prefix) / "bin" / "alm-sheet").exists()


def test_setup_never_pip_installs_into_the_system_python():
    text = (ROOT / ".ci" / "setup").read_text()
    pip_lines = [line for line in text.splitlines() if "pip install" in line and not line.lstrip().startswith("#")]
    assert pip_lines and all(line.lstrip().startswith('"$VENV/bin/python" -m pip') for line in pip_lines), pip_lines
    assert "--break-system-packages" not in text
    # sudo only in front of apt-get
    assert all("apt-get" in line for line in text.splitlines() if '"${SUDO[@]}"' in line)
    run = (ROOT / ".ci" / "run").read_text()
    assert "bash .ci/setup" in run and ".venv/bin/python -m pytest -q" in run
    readme = (ROOT / "README.md").read_text().splitlines()[:12]
    assert any(line.strip().startswith("bash .ci/setup && .venv/bin/alm-sheet optimize samples/") for line in readme)
    assert any(line.strip() == ".venv/bin/python -m pytest -q" for line in readme)


@pytest.mark.libreoffice
@pytest.mark.skipif(not SYSTEM_PYTHON.exists(), reason="needs the distribution's /usr/bin/python3 (LibreOffice's)")
def test_calc_script_gives_libreoffice_python_the_venv(tmp_path, run_cli):
    """LibreOffice runs the button script with /usr/bin/python3, which has none of our
    dependencies: the script must bring in the venv's site-packages (and this checkout)."""
    code, out, err = run_cli("lo-install", "--profile", tmp_path / "user")
    assert code == 0, err
    script = tmp_path / "user" / "Scripts" / "python" / "alm_sheet_calc.py"
    text = script.read_text()
    setup = text[:text.index("def _press")]
    probe = setup + (
        "\nimport numpy, openpyxl, highspy, pulp, alm_sheet\n"
        "print(numpy.__file__); print(alm_sheet.__file__)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    proc = subprocess.run([str(SYSTEM_PYTHON), "-c", probe], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    numpy_file, package_file = proc.stdout.splitlines()
    assert Path(numpy_file).resolve().is_relative_to(Path(sys.prefix).resolve())
    import alm_sheet
    assert Path(package_file).resolve() == Path(alm_sheet.__file__).resolve()


@pytest.mark.libreoffice
def test_calc_optimize_button_works_from_the_venv_install(tmp_path):
    """Press the Optimize button in the real LibreOffice; its Python imports only from the venv
    (the system Python has no numpy), so this fails whenever the venv is not found."""
    import shutil

    source = tmp_path / "hot.xlsx"
    shutil.copyfile(ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx", source)
    out = tmp_path / "pressed.xlsx"
    env = dict(os.environ, PATH="/usr/bin:/bin")  # a stock user's PATH: no venv activated
    proc = subprocess.run([str(Path(sys.prefix) / "bin" / "alm-sheet"), "lo-press", str(source), "-o", str(out),
                           "--profile", str(tmp_path / "profile" / "user")],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    from openpyxl import load_workbook

    wb = load_workbook(out, data_only=True)
    dest = wb.defined_names["solver_status"].destinations
    sheet, cell = next(iter(dest))
    assert str(wb[sheet][cell.replace("$", "")].value).lower().startswith("optimal")


def test_docs_point_services_and_excel_at_the_venv():
    run_md = (ROOT / "docs" / "run.md").read_text()
    exec_lines = [line for line in run_md.splitlines() if line.startswith("ExecStart=")]
    assert exec_lines and all(re.match(r"ExecStart=\S*/\.venv/bin/alm-sheet ", line) for line in exec_lines), exec_lines
    sheet_md = (ROOT / "docs" / "spreadsheet.md").read_text()
    assert re.search(r"INTERPRETER_MAC\S*\s*\|?\s*\S*\.venv/bin/python", sheet_md), "xlwings Interpreter must name the venv"
