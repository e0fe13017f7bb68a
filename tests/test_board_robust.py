"""Board link robustness on the PC side and in the host build: a plan that starts later,
the clock sync taken when the TIME frame is sent, and a reply deadline that covers the
wire time of a long reply behind a USB adapter (real pty, real host build, real client)."""

import datetime as dt
import time

from alm_sheet.board import BoardClient
from alm_sheet.board import protocol as P
from alm_sheet.board.sim import VirtualBoard
from alm_sheet.cli import main

CODE = 4321
BYTE_S = 10 / 9600  # one 8N1 byte on the wire


def test_plan_starting_next_hour_waits_and_then_plays_its_first_level():
    """At 14:30 `push --start-hour 15` with a 24-h plan: the board used to play levels[23]
    now and drop the plan at 15:00. It must keep the AC on its thermostat until 15:00."""
    levels = [1 + k % 20 for k in range(24)]
    with VirtualBoard(code=CODE, speed=600) as vb:  # one board minute per 0.1 s
        with BoardClient(vb.port) as board:
            board.login(CODE)
            board.set_link_timeout(255)
            st = board.push_schedule(levels, start_hour=15, code=CODE, now=dt.datetime(2024, 7, 1, 14, 30, 0))
            assert st.mode == "optimized" and st.output_level == 0
            assert st.start_hour == 15 and st.hours_left == 24 and st.waiting
            assert board.read_schedule() == (15, levels)
            assert "waiting: the schedule starts at 15:00" in "\n".join(st.lines())
        line = vb.wait_for("hour=15", 10)
        assert line is not None and "index=0 left=24 level=1 " in line and "relay=on" in line


def _board_seconds_behind(st):
    now = dt.datetime.now()
    board = st.hour * 3600 + st.minute * 60 + st.second
    wall = now.hour * 3600 + now.minute * 60 + now.second
    return (wall - board) % 86400


def test_push_syncs_the_clock_when_it_sends_not_when_it_started(monkeypatch, capsys):
    """Reading a big workbook takes seconds; the TIME frame must carry the time it is sent."""
    import alm_sheet.commands.board as cb

    real_window = cb._window

    def slow_window(*args, **kwargs):
        time.sleep(2.5)  # as if the workbook took 2.5 s to read
        return real_window(*args, **kwargs)

    monkeypatch.setattr(cb, "_window", slow_window)
    with VirtualBoard(code=CODE) as vb:
        assert main(["push", "--levels", "5,6", "--port", vb.port, "--code", str(CODE)]) == 0, capsys.readouterr()
        with BoardClient(vb.port) as board:
            behind = _board_seconds_behind(board.status())
    assert behind <= 1 or behind >= 86399


class PacedPort:
    """A board on a 9600-baud line behind a USB adapter (16 ms latency each way): the reply
    to READ (57 bytes for 48 hours) arrives byte by byte, 59 ms of wire time."""

    name = "paced"

    def __init__(self, levels, latency_s=0.016):
        self.levels, self.latency_s = levels, latency_s
        self.decoder = P.FrameDecoder()
        self.reply, self.t0 = b"", 0.0
        self.pos = 0

    in_waiting = 0

    def reset_input_buffer(self):
        self.reply, self.pos = b"", 0

    def flush(self):
        pass

    def close(self):
        pass

    def write(self, data):
        for f in self.decoder.feed(bytes(data)):
            if f.kind == P.CMD_READ:
                self.reply = P.encode_frame(f.seq, P.CMD_READ | P.REPLY_ACK,
                                            bytes([7, len(self.levels)]) + bytes(self.levels))
                self.pos = 0
                self.t0 = time.monotonic() + len(data) * BYTE_S + 2 * self.latency_s
        return len(data)

    def read(self, n=1):
        arrived = int((time.monotonic() - self.t0) / BYTE_S) if self.reply else 0
        arrived = max(0, min(len(self.reply), arrived))
        if arrived <= self.pos:
            time.sleep(0.002)
            return b""
        out, self.pos = self.reply[self.pos:min(arrived, self.pos + n)], min(arrived, self.pos + n)
        return out


def test_a_48_hour_read_is_not_cut_off_by_a_short_timeout():
    """--timeout 0.08 used to be the whole deadline: a 48-h READ reply (59 ms on the wire)
    plus USB latency came too late and every try timed out."""
    levels = [k % 21 for k in range(48)]
    board = BoardClient(PacedPort(levels), timeout=0.08, retries=0)
    assert board.read_schedule() == (7, levels)
    assert board.stats["timeouts"] == 0


def test_pair_an_erased_board_once_then_only_its_code_and_key_work(run_cli):
    """An erased board has no factory code: it takes PAIR once; afterwards a wrong key is refused."""
    with VirtualBoard() as vb:  # erased EEPROM
        code, out, err = run_cli("push", "--levels", "5", "--port", vb.port, "--code", 1234)
        assert code == 5 and "not paired" in err
        code, out, err = run_cli("board", "pair", 5555, "--port", vb.port)
        assert code == 0, err
        key = out.strip().splitlines()[-1]
        assert len(key) == 32 and key != "00112233445566778899aabbccddeeff"
        code, out, err = run_cli("push", "--levels", "5,6", "--port", vb.port, "--code", 5555, "--key", key)
        assert code == 0, err
        code, out, err = run_cli("board", "mode", "default", "--port", vb.port, "--code", 5555)  # env key: wrong
        assert code == 6 and "wrong activation code or pairing key" in err
        code, out, err = run_cli("board", "pair", 1111, "--port", vb.port)
        assert code == 5 and "already paired" in err
        with BoardClient(vb.port) as board:
            st = board.status()
        assert st.mode == "optimized" and st.auth_fails == 1 and st.paired
