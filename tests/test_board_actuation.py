"""Level actuation: the Python mirror (alm_sheet.board.actuation) against the firmware's host
build second by second, and what a user sees of it (STATUS, the virtual board's lines)."""

import random
import subprocess
from pathlib import Path

import pytest

from alm_sheet.board.actuation import compressor_seconds, delivered_power_kw

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"


@pytest.fixture(scope="module")
def test_core():
    build = subprocess.run(["bash", str(FIRMWARE / "build.sh"), "host"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return FIRMWARE / "build" / "host" / "test_core"


def firmware_seconds(exe, levels, min_on, min_off, mode=0):
    run = subprocess.run([str(exe), "--actuate", str(min_on), str(min_off), ",".join(map(str, levels)), str(mode)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout
    return [int(v) for v in run.stdout.split()]


@pytest.mark.parametrize("seed", range(6))
def test_mirror_matches_the_firmware_hour_by_hour(test_core, seed):
    rng = random.Random(seed)
    levels = [rng.choice([0, 1, 2, 5, 10, 17, 18, 19, 20, rng.randrange(21)]) for _ in range(rng.randrange(4, 13))]
    min_on, min_off = rng.choice([(3, 5), (2, 7), (5, 3), (1, 1)])
    assert compressor_seconds(levels, min_on, min_off).tolist() == firmware_seconds(test_core, levels, min_on, min_off)


def test_mirror_matches_the_firmware_in_pwm_mode(test_core):
    levels = [3, 7, 20, 0, 11]
    assert compressor_seconds(levels, mode="pwm").tolist() == firmware_seconds(test_core, levels, 3, 5, mode=1)


def test_min_on_off_change_the_delivered_energy():
    """What a plan of levels becomes on a single-stage AC with 3/5-min protection."""
    on = compressor_seconds([19, 19, 1, 0, 20]).tolist()
    # 5 min off after the take-over, so 55 of the 57 min; the next hour's 3-min pause would
    # be shorter than 5, yet the board stops at 57 min (its need is met) and waits 2 min
    # into the next hour before the 3-min run of level 1
    assert on == [3300, 3420, 180, 0, 3600]
    kw = delivered_power_kw([19, 19, 1, 0, 20], 3.6)
    assert kw.tolist() == pytest.approx([3.3, 3.42, 0.18, 0.0, 3.6])
    # without protection it would be n * 3 min exactly (after the first hour's wait)
    assert compressor_seconds([7, 7, 7], 1, 1).tolist() == [1260, 1260, 1260]


def test_actuation_command_and_status_over_the_pty(run_cli):
    from alm_sheet.board import BoardClient
    from alm_sheet.board.sim import VirtualBoard

    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli("board", "actuation", "pwm", "--min-on", "4", "--min-off", "6",
                                 "--port", vb.port, "--code", 4321)
        assert code == 0, err
        assert "output pwm" in out
        code, out, err = run_cli("board", "actuation", "relay", "--min-on", "16", "--port", vb.port, "--code", 4321)
        assert code == 2 and "--min-on: 16 min is outside 1..15" in err
        code, out, err = run_cli("push", "--levels", "12,12", "--port", vb.port, "--code", 4321)
        assert code == 0, err
        with BoardClient(vb.port) as board:
            st = board.status()
        assert st.output_mode == "pwm" and st.relay_engaged and not st.compressor_on
        assert "output: pwm; compressor off" in "\n".join(st.lines())
