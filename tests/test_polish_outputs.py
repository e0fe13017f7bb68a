"""An output named as (or resolving to) the input is refused, as the README says; in place is the default."""

import os
import shutil
from pathlib import Path

import pytest

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"


@pytest.mark.parametrize("argv", [
    ("optimize", "{a}", "-o", "{a}"),
    ("optimize", "{a}", "-o", "./{name}"),
    ("optimize", "{a}", "--out-dir", "."),
    ("optimize", "{a}", "--out-dir", "{dir}"),
    ("mpc", "{a}", "-o", "{a}"),
])
def test_an_output_that_is_the_input_is_refused(tmp_path, run_cli, monkeypatch, argv):
    a = tmp_path / "day.xlsx"
    shutil.copy(HOT, a)
    a.chmod(0o644)
    before = a.read_bytes()
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(*[p.format(a=a, name=a.name, dir=tmp_path) for p in argv])
    assert code == 2 and err.count("\n") == 1, err
    assert "would overwrite the input" in err and "in place" in err
    assert a.read_bytes() == before


def test_in_place_stays_the_default(tmp_path, run_cli):
    a = tmp_path / "day.xlsx"
    shutil.copy(HOT, a)
    a.chmod(0o644)
    code, out, err = run_cli("optimize", a)
    assert code == 0, err
    assert os.path.getsize(a) != HOT.stat().st_size
