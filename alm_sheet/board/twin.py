"""The closed-loop digital twin: the virtual board with a simulated room as its sensor.

:class:`RoomTwin` sits between the PC and the virtual board (the host firmware build): it offers
its own pseudo-terminal, forwards every byte the PC sends to the board unchanged, and forwards
the board's replies back — appending the room-temperature extension
(:func:`alm_sheet.board.protocol.room_payload`) to each STATUS reply, with the reading of a
:class:`alm_sheet.board.room.RoomModel`. The room is driven by what the board actually runs:
every state line the board prints and every STATUS reply carry its clock, output level and
relay, and the room advances from the last such observation to this one at the level that was
running. The board clock (hh:mm:ss, local time) is mapped onto the room's date by the shortest
step (within 12 h). A clock the PC sets (a TIME frame the board acknowledges) moves the room's
time with it: forward, the room runs the level until then (``--clock sim`` steps this way);
back, the room's time follows and its temperature stays (it is not rewound, and it is not left
frozen until the board's clock catches up with it). A room without a start time starts at the
first clock the PC sets. Any other step back of the board clock is ignored.

This keeps the room out of the C firmware and out of the frame format: a board with a real
sensor reports the same field, and a protocol rewrite only has to keep the STATUS extension.
"""

from __future__ import annotations

import datetime as dt
import os
import re
import select
import threading
import tty
from typing import Callable, Optional

from . import protocol as P
from .room import RoomModel

STATE_LINE = re.compile(r"^(\d\d):(\d\d):(\d\d) mode=(\w+) .*\blevel=(\d+) .*\brelay=(on|off)")


class RoomTwin:
    """``RoomTwin(board_port, room, tz).start()``; ``port`` is the pty the PC opens."""

    def __init__(self, board_port: str, room: RoomModel, tz, sensor_age_min: int = 0,
                 say: Optional[Callable[[str], None]] = None):
        self.board_port = board_port
        self.room = room
        self.tz = tz
        self.sensor_age_min = int(sensor_age_min)
        self.say = say
        self.level: Optional[int] = None
        self.relay_on = False
        self.port = None
        self._lock = threading.Lock()
        self._pending_time = None  # (h, m, s) of the PC's last TIME frame, applied on the board's ACK
        self._stop = threading.Event()
        self._threads = []
        self._fds = []

    # -- the room's clock ---------------------------------------------------------------
    def board_time(self, h: int, m: int, s: int) -> dt.datetime:
        """The instant (UTC) of board clock h:m:s nearest the room's time (within 12 h; the
        wall clock's when the room has no time yet)."""
        now = self.room.now if self.room.now is not None else dt.datetime.now(dt.timezone.utc)
        local = now.astimezone(self.tz)
        candidate = local.replace(hour=h, minute=m, second=s, microsecond=0)
        delta = candidate - local
        if delta < -dt.timedelta(hours=12):
            candidate += dt.timedelta(days=1)
        elif delta > dt.timedelta(hours=12):
            candidate -= dt.timedelta(days=1)
        return candidate.replace(tzinfo=None).replace(tzinfo=self.tz).astimezone(dt.timezone.utc)

    def observe(self, h: int, m: int, s: int, level: int, relay_on: bool):
        """The board runs ``level`` (relay on) from its clock h:m:s on: advance the room to then
        at what ran before, and remember what runs now."""
        with self._lock:
            when = self.board_time(h, m, s)
            before = self.room.now
            temp = self.room.advance_to(when, self.level, self.relay_on)
            self.level, self.relay_on = int(level), bool(relay_on)
        if self.say and before is not None and when > before:
            local = when.astimezone(self.tz)
            self.say(f"room {local:%Y-%m-%d %H:%M:%S} {temp:.2f} °F; board level {level} "
                     f"relay {'on' if relay_on else 'off'}")

    def clock_set(self, h: int, m: int, s: int):
        """The PC set the board's clock to h:m:s: forward, time passed (advance the room at the
        level running); back, or the room's first time, the room's time follows (temperature kept)."""
        with self._lock:
            when = self.board_time(h, m, s)
            before = self.room.now
            if before is not None and when >= before:
                temp = self.room.advance_to(when, self.level, self.relay_on)
            else:
                self.room.set_clock(when)
                temp = self.room.read_f()
        if self.say:
            local = when.astimezone(self.tz)
            if before is None:
                what = "starts"
            elif when < before:
                what = (f"clock set back from {before.astimezone(self.tz):%Y-%m-%d %H:%M:%S}: the room's time "
                        f"follows, temperature kept,")
            elif when == before:
                return
            else:  # time passed, as with a state line: the same line
                self.say(f"room {local:%Y-%m-%d %H:%M:%S} {temp:.2f} °F; board level {self.level} "
                         f"relay {'on' if self.relay_on else 'off'}")
                return
            self.say(f"room {what} {local:%Y-%m-%d %H:%M:%S} {temp:.2f} °F")

    def on_line(self, line: str):
        """A state line of the board (``sim.VirtualBoard`` passes each one)."""
        match = STATE_LINE.match(line)
        if match:
            h, m, s, _mode, level, relay = match.groups()
            self.observe(int(h), int(m), int(s), int(level), relay == "on")

    # -- the pty in between -------------------------------------------------------------
    def start(self) -> "RoomTwin":
        self._board_fd = os.open(self.board_port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self._board_fd)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # raw like the board's own pty: no echo, no CR/LF mangling
        self._fds = [self._board_fd, self._master, self._slave]
        self.port = os.ttyname(self._slave)
        for target in (self._to_board, self._to_pc):
            t = threading.Thread(target=target, daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def _to_board(self):
        decoder = P.FrameDecoder()
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.1)
            if ready:
                try:
                    data = os.read(self._master, 256)
                except OSError:
                    return
                # Watch for the PC setting the board's clock -- before forwarding, so the board's
                # ACK can never be seen ahead of the time it acknowledges.
                for frame in decoder.feed(data):
                    if frame.kind == P.CMD_TIME and len(frame.payload) == 3:
                        self._pending_time = tuple(frame.payload)
                    elif frame.kind != P.CMD_TIME:
                        self._pending_time = None  # an unacknowledged TIME is not applied later
                try:
                    os.write(self._board_fd, data)
                except OSError:
                    return

    def _to_pc(self):
        decoder = P.FrameDecoder()
        while not self._stop.is_set():
            ready, _, _ = select.select([self._board_fd], [], [], 0.1)
            if not ready:
                continue
            try:
                data = os.read(self._board_fd, 256)
            except OSError:
                return
            for frame in decoder.feed(data):
                payload = frame.payload
                if frame.kind == P.CMD_TIME | P.REPLY_ACK and self._pending_time is not None:
                    pending, self._pending_time = self._pending_time, None
                    self.clock_set(*pending)
                if frame.kind == P.CMD_STATUS | P.REPLY_ACK and len(payload) >= P.STATUS_LEN:
                    st = P.Status.from_payload(payload)
                    self.observe(st.hour, st.minute, st.second, st.output_level, st.mode == "optimized")
                    payload = payload[:P.STATUS_LEN] + P.room_payload(self.room.read_f(), self.sensor_age_min)
                try:
                    os.write(self._master, P.encode_frame(frame.seq, frame.kind, payload))
                except OSError:
                    return

    def stop(self):
        self._stop.set()
        for t in self._threads:
            t.join(1.0)
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self._fds = []
