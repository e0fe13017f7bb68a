"""The virtual board: the host build of the firmware on a pseudo-terminal.

``VirtualBoard`` starts ``firmware/build/host/alm-board-host`` (building it with
gcc first when missing or older than its sources), reads the pty path from its
first output line, and collects the state lines it prints afterwards.
"""

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..errors import InputError
from .client import BoardError

BINARY = "alm-board-host"


def firmware_dir() -> Path:
    """The firmware source folder (``ALM_SHEET_FIRMWARE`` overrides the repo's ``firmware/``)."""
    env = os.environ.get("ALM_SHEET_FIRMWARE")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "firmware"
    if not (path / "core" / "board.c").is_file():
        raise BoardError(f"firmware sources not found in {path} (set ALM_SHEET_FIRMWARE)")
    return path


def host_binary(build=True) -> Path:
    """Path of the host build; rebuilt when a C source or header is newer."""
    fw = firmware_dir()
    exe = fw / "build" / "host" / BINARY
    sources = [p for sub in ("core", "hal/host") for p in (fw / sub).glob("*.[ch]")]
    stale = not exe.exists() or any(p.stat().st_mtime > exe.stat().st_mtime for p in sources)
    if stale and build:
        if shutil.which(os.environ.get("CC", "gcc")) is None:
            raise BoardError("the virtual board needs a C compiler (gcc) to build firmware/hal/host")
        proc = subprocess.run(["bash", str(fw / "build.sh"), "host"], capture_output=True, text=True)
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            raise BoardError(f"building the virtual board failed: {last}")
    if not exe.exists():
        raise BoardError(f"virtual board binary missing: {exe}")
    return exe


def board_args(code=None, speed=None, eeprom=None, key=None):
    args = [str(host_binary())]
    if code is not None:
        args += ["--code", str(int(code))]
    if key is not None:
        args += ["--key", key.hex() if isinstance(key, (bytes, bytearray)) else str(key)]
    if speed is not None:
        args += ["--speed", repr(float(speed))]
    if eeprom is not None:
        args += ["--eeprom", str(eeprom)]
    return args


class VirtualBoard:
    """Run the virtual board in the background::

        with VirtualBoard(code=4321, speed=600) as vb:
            with BoardClient(vb.port) as board: ...
            vb.lines  # state lines printed so far
    """

    def __init__(self, code=None, speed=None, eeprom=None, key=None, room=None):
        """``code`` (+ ``key``, default $ALM_SHEET_BOARD_KEY) pairs the board as a programmer would.

        ``room``: the room the AC cools, read by the board's sensor (None: no sensor). Any
        object with ``advance(seconds, power_fraction)`` and ``read_f()``: every 50 ms of wall
        time it is advanced by that many *board* seconds (× ``speed``) with the power the
        board runs — 1.0/0.0 for the compressor called or not (relay output), level/20 (PWM
        output), or None while the AC is on its own thermostat (relay released) — and
        ``read_f()`` (°F, or None = no sensor) becomes the board's AN0 reading.
        """
        self.args = board_args(code, speed, eeprom, key)
        self.room = room
        self.speed = float(speed or 1.0)
        self._feeder = None
        self._stop = threading.Event()
        self._fed = threading.Event()
        self.proc = None
        self.port = None
        self.lines = []
        self._reader = None
        self._changed = threading.Condition()

    def start(self):
        self.proc = subprocess.Popen(self.args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        first = self.proc.stdout.readline().strip()
        if not first.startswith("/dev/"):
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                pass
            said = (self.proc.stderr.read().strip().splitlines() or [f"printed {first!r}"])[-1] \
                if self.proc.poll() is not None else f"printed {first!r}"
            self.stop()
            said = said.removeprefix("alm-sheet: error: ")
            # Exit 2 is a refused argument (e.g. a bad --eeprom file): the user's to fix.
            raise (InputError if self.proc.returncode == 2 else BoardError)(f"virtual board did not start: {said}")
        self.port = first
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if self.room is not None:
            self._feeder = threading.Thread(target=self._feed_room, daemon=True)
            self._feeder.start()
            self._fed.wait(5)  # the sensor has a reading before any client asks
        return self

    def power_fraction(self):
        """What the board runs now, from its last state line (see ``room`` above)."""
        line = self.lines[-1] if self.lines else ""
        fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
        if fields.get("relay") != "on":
            return None
        if fields.get("output") == "pwm":
            return int(fields.get("level", 0)) / 20.0
        return 1.0 if fields.get("compressor") == "on" else 0.0

    def _feed_room(self):
        last = time.monotonic()
        self.feed_error = None
        first = True
        while first or not self._stop.wait(0.05):
            now = time.monotonic()
            if not first:
                self.room.advance((now - last) * self.speed, self.power_fraction())
            last = now
            temp_f = self.room.read_f()
            try:
                self.proc.stdin.write("room none\n" if temp_f is None else f"room_f {float(temp_f):.2f}\n")
                self.proc.stdin.flush()
                if first:
                    time.sleep(0.05)  # a board second (or more) to read it
                    self._fed.set()
                    first = False
            except (BrokenPipeError, ValueError, OSError) as exc:
                self.feed_error = exc
                return

    def _read(self):
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()

    def wait_for(self, text, timeout=10.0, also=()):
        """Wait until a printed line contains ``text`` (and every string in ``also``); return it
        (None on timeout)."""
        deadline = time.monotonic() + timeout
        with self._changed:
            seen = 0
            while True:
                for line in self.lines[seen:]:
                    if text in line and all(t in line for t in also):
                        return line
                seen = len(self.lines)
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    return None
                self._changed.wait(left)

    def reset(self):
        """Pulse the reset pin: RAM (schedule, login, mode) lost, EEPROM kept."""
        self.proc.send_signal(signal.SIGUSR1)

    def stop(self):
        self._stop.set()
        if self._feeder:
            self._feeder.join(2)
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._reader:
            self._reader.join(2)
        if self.proc and self.proc.stderr:
            self.proc.stderr.close()
        if self.proc and self.proc.stdin:
            try:
                self.proc.stdin.close()
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def run_foreground(code=None, speed=None, eeprom=None, key=None) -> int:
    """``alm-sheet board-sim``: run the virtual board, its output on our stdout, until Ctrl-C.

    The board and this process live and die together: SIGTERM or Ctrl-C here stops the board,
    the board dies with us (SIGKILL included, :func:`_die_with_parent`), and a board killed by a
    signal ends this command with a one-line error (exit 5)."""
    args = board_args(code, speed, eeprom, key)
    sys.stdout.flush()
    proc = subprocess.Popen(args, preexec_fn=_die_with_parent())
    asked = []

    def stop(*_):
        asked.append(True)
        proc.terminate()

    # Stopping us must stop the board too, or an orphan keeps the pty alive.
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        rc = proc.wait()
    except KeyboardInterrupt:
        proc.send_signal(signal.SIGINT)
        proc.wait()
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if rc < 0 and not asked:
        raise BoardError(f"the virtual board (pid {proc.pid}) was killed by {signal.Signals(-rc).name}; "
                         "its port is gone")
    return rc


def _die_with_parent():
    """A ``preexec_fn`` (Linux): the child gets SIGTERM when its parent dies, even by SIGKILL, so
    an orphaned board never keeps its pty alive. Elsewhere: None (no such call). Only for a
    process without other threads (``board-sim``): preexec_fn is not safe beside threads."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up before the fork
    parent = os.getpid()
    pr_set_pdeathsig = 1

    def preexec():
        prctl(pr_set_pdeathsig, int(signal.SIGTERM))
        if os.getppid() != parent:  # the parent died before the call above
            os._exit(1)
    return preexec


def run_room_foreground(code=None, speed=None, eeprom=None, key=None, room=None, room_tz=None) -> int:
    """``alm-sheet board-sim --room``: the virtual board with ``room`` (a
    :class:`alm_sheet.board.room.RoomModel`) on its room hook; prints the pty, then the board's
    state lines and the room's hourly lines, until Ctrl-C / SIGTERM."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    if room is not None and room_tz is not None:
        room.tz = room_tz
    try:
        with VirtualBoard(code, speed, eeprom, key, room=room) as vb:
            print(vb.port, flush=True)  # the first line, as board-sim without a room
            if room is not None:
                room.on_hour = lambda text: print(text, flush=True)
            shown = 0
            while not stop.is_set() and vb.proc.poll() is None:
                with vb._changed:
                    vb._changed.wait(0.2)
                    new, shown = vb.lines[shown:], len(vb.lines)
                for line in new:
                    print(line, flush=True)
            if vb.proc.poll() not in (None, 0):
                print(f"alm-sheet: error: board-sim: the board process ended ({vb.proc.returncode})", file=sys.stderr)
                return 1
        return 0
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
