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


class WarmingRoom:
    """A room that warms 1 °F per board minute unless the compressor runs (then cools 2 °F/min)."""

    def __init__(self, temp_f=80.0):
        self.temp_f = temp_f
        self.fractions = []

    def advance(self, seconds, power_fraction):
        self.fractions.append(power_fraction)
        self.temp_f += seconds / 60.0 * (1.0 - 3.0 * (power_fraction or 0.0))

    def read_f(self):
        return self.temp_f


def test_room_sensor_reported_and_hand_back_when_too_warm(run_cli):
    """The virtual board reads its room through the hook; STATUS reports room_temp_f; past the
    hand-back limit for a minute the AC goes back to its thermostat."""
    from alm_sheet.board import BoardClient
    from alm_sheet.board.sim import VirtualBoard

    with VirtualBoard(code=4321) as vb:  # no room: no sensor
        with BoardClient(vb.port) as board:
            assert board.status().room_temp_f is None
    room = WarmingRoom(80.0)
    with VirtualBoard(code=4321, speed=60, room=room) as vb:  # one board minute per second
        code, out, err = run_cli("board", "actuation", "relay", "--hand-back-f", "84",
                                 "--port", vb.port, "--code", 4321)
        assert code == 0, err
        code, out, err = run_cli("push", "--levels", "0,0", "--port", vb.port, "--code", 4321)
        assert code == 0, err
        with BoardClient(vb.port) as board:
            st = board.status()
            assert st.room_temp_f is not None and 79 <= st.room_temp_f <= 100  # it warms 1 °F a board minute
            assert "room: " in "\n".join(st.lines()) and "°F" in "\n".join(st.lines())
        line = vb.wait_for("reason=room-too-warm", 60)
        assert line is not None and "mode=default" in line
        with BoardClient(vb.port) as board:
            st = board.status()
        assert st.default_reason == "room-too-warm" and st.room_temp_f > 84
    assert 0.0 in room.fractions  # level 0: the board held the compressor off


def test_status_reports_the_minimum_times_and_hand_back_limit_set_and_keeps_them_over_a_reset(tmp_path, run_cli):
    """`board actuation relay --min-on 7 --min-off 9` then `board status` shows 7/9 (STATUS bytes
    30..33 since firmware 2.1), and so does the board after a power cycle with the same EEPROM."""
    from alm_sheet.board import BoardClient
    from alm_sheet.board.protocol import adc_to_f, f_to_adc
    from alm_sheet.board.sim import VirtualBoard

    eeprom = tmp_path / "board.eeprom"
    with VirtualBoard(code=4321, eeprom=eeprom) as vb:
        code, out, err = run_cli("board", "status", "--port", vb.port)
        assert code == 0, err
        assert "actuation: relay, compressor minimum on 3 min, off 5 min; room hand-back off" in out
        code, out, err = run_cli("board", "actuation", "relay", "--min-on", "7", "--min-off", "9",
                                 "--hand-back-f", "84", "--port", vb.port, "--code", 4321)
        assert code == 0, err
        limit_f = adc_to_f(f_to_adc(84))  # one ADC count is 0.88 °F: the board keeps the nearest count
        assert f"board on {vb.port}: output relay, compressor minimum on 7 min, off 9 min, room hand-back above " \
               f"{limit_f:.1f} °F" in out
        code, out, err = run_cli("board", "status", "--port", vb.port)
        assert code == 0, err
        assert (f"actuation: relay, compressor minimum on 7 min, off 9 min; room hand-back above {limit_f:.1f} °F"
                in out)
    with VirtualBoard(eeprom=eeprom) as vb:  # power cycle: the settings come from the EEPROM
        with BoardClient(vb.port) as board:
            st = board.status()
        assert (st.firmware, st.output_mode, st.min_on_min, st.min_off_min) == ("2.1", "relay", 7, 9)
        assert st.hand_back_adc == f_to_adc(84) and st.hand_back_f == pytest.approx(limit_f, abs=0.05)
        code, out, err = run_cli("board", "status", "--port", vb.port)
        assert "compressor minimum on 7 min, off 9 min" in out


def test_a_30_byte_status_of_firmware_2_0_parses_without_the_settings():
    """Firmware 2.0 answered 30 bytes: the client still reads it; the minimum times are unknown."""
    from alm_sheet.board.protocol import Status

    old = bytes([2, 2, 0]) + bytes(27)
    st = Status.from_payload(old)
    assert st.min_on_min is None and st.min_off_min is None and st.hand_back_adc is None
    assert "actuation: relay (minimum times not reported by firmware 2.0)" in st.lines()
    with pytest.raises(ValueError, match="29 bytes"):
        Status.from_payload(old[:29])


def test_the_minimum_times_differ_only_where_they_act():
    """A pwm board runs no on/off cycles: its minimum times never make a difference with a pwm
    workbook; a firmware 2.0 board (no minimum times reported) differs only in its output mode;
    the command keeps the board's hand-back limit."""
    from alm_sheet.board.actuation import mismatch, runs
    from alm_sheet.board.protocol import Status, adc_to_f, f_to_adc
    from alm_sheet.settings import Settings

    def status(mode, on, off, limit=0, firmware_2_0=False):
        p = bytearray([2, 2, 1]) + bytes(31)
        p[23] = 4 if mode == "pwm" else 0
        p[30:34] = bytes([on, off, limit >> 8, limit & 0xFF])
        return Status.from_payload(bytes(p[:30]) if firmware_2_0 else bytes(p))

    pwm_book = Settings(board_output="pwm", min_on_min=3, min_off_min=5)
    relay_book = Settings(board_output="relay", min_on_min=3, min_off_min=5)
    assert mismatch(status("pwm", 7, 9), pwm_book) is None
    assert mismatch(status("relay", 7, 9, firmware_2_0=True), relay_book) is None
    assert mismatch(status("relay", 3, 5), relay_book) is None
    old = mismatch(status("pwm", 7, 9, firmware_2_0=True), relay_book)
    assert (old.board, old.inputs) == ("pwm", "board_output pwm")
    limit = f_to_adc(90.0)
    d = mismatch(status("relay", 7, 9, limit), pwm_book, port="/dev/ttyUSB0")
    assert d.board == "relay, minimum on 7 / off 9 min" and d.settings == "pwm"
    assert d.inputs == "board_output relay, min_on_min 7, min_off_min 9"
    assert d.command == "alm-sheet board actuation pwm --min-on 3 --min-off 5 --hand-back-f 89.8 --port /dev/ttyUSB0 --code CODE"
    assert f_to_adc(89.8) == limit  # the nearest count to 90 °F reads 89.8 °F and sets the same count
    # every count survives the 0.1 °F the command prints (one count is 0.88 °F)
    assert all(f_to_adc(round(adc_to_f(c), 1)) == c for c in range(1, 1024))
    # accounting: the board's, the settings' for what the board does not report (or no status)
    assert runs(status("relay", 7, 9), relay_book.board) == {"mode": "relay", "min_on_min": 7, "min_off_min": 9}
    assert runs(status("pwm", 7, 9, firmware_2_0=True), relay_book.board) == {"mode": "pwm", "min_on_min": 3,
                                                                                "min_off_min": 5}
    assert runs(None, relay_book.board) == relay_book.board
