"""PC side of the board link, on pyserial (any ``serial.serial_for_url`` URL).

Strictly one request in flight: send a frame, wait for the reply with the same
sequence number; on silence or a corrupt reply resend the *same* frame (same
sequence number, so the board answers a retry without applying it twice).
"""

import datetime as _dt
import errno
import os
import random
import time

import serial

from ..errors import AlmSheetError, InputError
from . import protocol as P
from .clock import board_time

try:
    import termios

    _TTY_ERRORS = (termios.error, OSError)
except ImportError:  # Windows
    _TTY_ERRORS = (OSError,)

BAUDRATE = 9600
# Reply deadline per try = the wire time of the request and of the longest reply to it
# + USB_LATENCY_S + the timeout. The board's frame-gap timer is 50 ms, so a timeout above
# that guarantees the board's parser is idle again before a retry; the wire time keeps a
# 57-byte READ reply (59 ms) from timing out on a short --timeout.
DEFAULT_TIMEOUT_S = 0.3
USB_LATENCY_S = 0.032  # USB serial adapters hold bytes up to 16 ms (FTDI latency timer), both ways
DEFAULT_RETRIES = 4
KEY_ENV = "ALM_SHEET_BOARD_KEY"  # the pairing key, 32 hex digits
# An authenticated command may write EEPROM before it answers (4 ms a byte typical, 8 ms worst;
# LOAD up to 62 bytes).
EEPROM_S = {P.CMD_LOAD: 0.5, P.CMD_SET_CODE: 0.2, P.CMD_SET_LEVEL: 0.5, P.CMD_PAIR: 0.2, P.CMD_SET_ACTUATION: 0.1}
EEPROM_AUTH_S = 0.07  # the failure counter (4 bytes) is written and cleared around every MAC check


class BoardError(AlmSheetError):
    """A problem talking to the board."""

    exit_code = 5


class PortError(BoardError):
    """The serial port cannot be opened (missing, busy, no permission)."""


class NoReplyError(BoardError):
    """The board did not answer (after all retries)."""


class NakError(BoardError):
    """The board refused a command; ``reason`` is its reason code."""

    def __init__(self, command, reason, port):
        self.command = command
        self.reason = reason
        super().__init__(
            f"board on {port} refused {P.COMMAND_NAMES.get(command, hex(command))}: "
            f"{P.REASONS.get(reason, f'reason 0x{reason:02x}')}"
        )


class WrongCodeError(NakError):
    """The board refused the MAC: wrong activation code or pairing key."""

    exit_code = 6
    locked_out = False


class VerifyError(BoardError):
    """The schedule read back differs from the one sent."""


def _open_port(url, timeout):
    try:
        return serial.serial_for_url(
            url, baudrate=BAUDRATE, bytesize=8, parity="N", stopbits=1, timeout=timeout, exclusive=True
        )
    except serial.SerialException as exc:
        text = str(exc)
        code = getattr(exc, "errno", None)
        if code == errno.ENOENT or "No such file" in text:
            raise PortError(f"no such port: {url} (see 'alm-sheet ports')") from None
        if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "lock" in text.lower() or "busy" in text.lower():
            raise PortError(f"port {url} is busy (used by another program)") from None
        if code == errno.EACCES or "Permission" in text:
            raise PortError(f"no permission to open {url} (add yourself to the 'dialout' group)") from None
        raise PortError(f"cannot open {url}: {text}") from None
    except ValueError as exc:
        raise PortError(f"cannot open {url}: {exc}") from None


class BoardClient:
    """Talk to one board. Use as a context manager::

        with BoardClient("/dev/ttyUSB0") as board:
            board.push_schedule(levels, start_hour=13, code=1234)

    ``port`` may also be an open serial-like object (tests wrap the real port
    to inject faults). ``stats`` counts frames, retries and bad replies.
    """

    def __init__(self, port, timeout=DEFAULT_TIMEOUT_S, retries=DEFAULT_RETRIES, key=None, tz=None):
        """``tz``: the zone of the board's clock (the plans' hours), for TIME frames that carry
        "now" (:func:`alm_sheet.board.clock.board_time`; None: the PC's local zone)."""
        self.tz = tz
        self.key = None if key is None and not os.environ.get(KEY_ENV) else parse_key(
            key if key is not None else os.environ[KEY_ENV], "--key" if key is not None else f"${KEY_ENV}")
        self.code = None
        self.timeout = float(timeout)
        self.retries = int(retries)
        if not (self.timeout > 0 and self.retries >= 0):  # also refuses NaN
            raise InputError(f"reply timeout must be > 0 s and retries >= 0, not {timeout} s and {retries}",
                             where=str(port))
        if isinstance(port, str):
            self.url = port
            self.ser = _open_port(port, timeout=0.01)
        else:
            self.url = getattr(port, "name", None) or getattr(port, "port", None) or "port"
            self.ser = port
        self.decoder = P.FrameDecoder()
        self.seq = random.randrange(256)
        self.stats = {"frames": 0, "retries": 0, "timeouts": 0, "bad_replies": 0, "naks": 0, "resyncs": 0}
        self._synced = False

    # -- plumbing -------------------------------------------------------------

    def close(self):
        try:
            self.ser.close()
        except Exception:  # closing a vanished device must not mask the real error
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _wait_reply(self, seq, command, deadline):
        want = {command | P.REPLY_ACK, command | P.REPLY_NAK}
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                data = self.ser.read(max(1, getattr(self.ser, "in_waiting", 0) or 1))
            except (serial.SerialException, *_TTY_ERRORS):  # in_waiting on a closed pty: OSError (EIO)
                raise PortError(_lost(self.url)) from None
            if not data:
                continue
            before = self.decoder.crc_errors
            frames = self.decoder.feed(data)
            self.stats["bad_replies"] += self.decoder.crc_errors - before
            for frame in frames:
                # Replies to earlier tries or duplicated requests are stale: skip them.
                if frame.seq == seq and frame.kind in want:
                    return frame

    def transact(self, command, payload=b"", _resynced=False, nonce=None):
        """Send one command and return the ACK payload; raise NakError on a NAK.

        Sequenced commands get a new sequence number; retries reuse it. With ``nonce``
        (authenticated commands) ``payload`` is the arguments and the MAC is appended.
        """
        if command in P.SEQUENCED:
            if not self._synced:
                self._sync_seq()
            self.seq = (self.seq + 1) & 0xFF
        args = payload
        if nonce is not None:
            payload = bytes(args) + P.mac(self.key, nonce, self.code, command, self.seq, args)
        frame = P.encode_frame(self.seq, command, payload)
        seq = self.seq
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats["retries"] += 1
            self.decoder.reset()
            try:
                self.ser.reset_input_buffer()
                self.ser.write(frame)
                self.ser.flush()
            except (serial.SerialException, *_TTY_ERRORS):
                # A pty whose other end closed raises termios.error (EIO) on flush.
                raise PortError(_lost(self.url)) from None
            self.stats["frames"] += 1
            wire = P.wire_seconds(len(frame) + P.MAX_REPLY.get(command, P.SHORT_REPLY), BAUDRATE)
            wire += EEPROM_S.get(command, 0.0) + (EEPROM_AUTH_S if nonce is not None else 0.0)
            reply = self._wait_reply(seq, command, time.monotonic() + wire + USB_LATENCY_S + self.timeout)
            if reply is None:
                self.stats["timeouts"] += 1
                continue
            if reply.kind == command | P.REPLY_NAK:
                self.stats["naks"] += 1
                reason = reply.payload[0] if reply.payload else 0xFF
                if reason == P.ERR_STALE_SEQ and command in P.SEQUENCED and not _resynced:
                    # Another PC session used newer numbers: continue after the board's last one.
                    self.stats["resyncs"] += 1
                    self._sync_seq()
                    return self.transact(command, args, _resynced=True, nonce=nonce)
                if reason == P.ERR_AUTH:
                    raise WrongCodeError(command, reason, self.url)
                raise NakError(command, reason, self.url)
            return reply.payload
        raise NoReplyError(
            f"no reply from the board on {self.url} to {P.COMMAND_NAMES.get(command, hex(command))} "
            f"after {self.retries + 1} tries (is it powered and connected at {BAUDRATE} baud?)"
        )

    def _sync_seq(self):
        st = self.status()
        if st.seq_valid:
            self.seq = st.last_seq
        self._synced = True

    # -- commands -------------------------------------------------------------

    def status(self) -> P.Status:
        payload = self.transact(P.CMD_STATUS)
        try:
            return P.Status.from_payload(payload)
        except ValueError as exc:
            raise BoardError(f"board on {self.url}: {exc} (firmware too old?)") from None

    def authed(self, command, args=b"", args_for_nonce=None):
        """One authenticated command: CHALLENGE for the board's nonce, then the command with
        its MAC (code and key never cross the wire). A board reset in between (its nonce is
        gone) gets one fresh challenge."""
        if self.key is None:
            raise BoardError(f"no pairing key for the board on {self.url}: give --key or set ${KEY_ENV} "
                             "(32 hex digits, from 'alm-sheet board pair')")
        if self.code is None:
            raise BoardError("no activation code given (login first)")
        for again in (False, True):
            nonce = self.transact(P.CMD_CHALLENGE)
            if len(nonce) != 4:
                raise BoardError(f"board on {self.url}: malformed challenge ({len(nonce)} bytes; firmware too old?)")
            try:
                return self.transact(command, args_for_nonce(nonce) if args_for_nonce else args, nonce=nonce)
            except WrongCodeError as exc:
                self._say_if_locked(exc)
                raise
            except NakError as exc:
                if exc.reason == P.ERR_LOCKED_OUT:
                    self._say_seconds_left(exc)
                if exc.reason != P.ERR_NO_CHALLENGE or again:
                    raise

    def _say_if_locked(self, exc):
        """The failure that starts a lockout is refused like the others: ask the board, so that
        this message (not only the next attempt's) says that authentication is now locked."""
        try:
            st = self.status()
        except BoardError:
            return
        if st.locked_out or st.lockout_s:
            exc.locked_out = True
            wait = f" (wait {st.lockout_s} s)" if st.lockout_s else ""
            exc.args = (f"{exc.args[0]}; the board is now locked out after repeated failed authentications{wait}",)

    def _say_seconds_left(self, exc):
        """A command refused during a lockout: the message says how long it lasts (from STATUS).
        Exit 5 (a board refusal, retried later), not 6: the board checked no code, so whether
        this one is right is unknown."""
        try:
            st = self.status()
        except BoardError:
            return
        if st.lockout_s:
            exc.args = (f"{exc.args[0]}; try again in {st.lockout_s} s",)

    def login(self, code):
        """Check ``code`` (with the pairing key) on the board: an authenticated no-op."""
        self.code = _check_code(code)
        self.authed(P.CMD_LOGIN)

    def pair(self, code, key):
        """Pair an unpaired (erased) board: code and key, sent once, in clear, at installation."""
        code, key = _check_code(code), parse_key(key, "--key")
        self.transact(P.CMD_PAIR, bytes([code >> 8, code & 0xFF]) + key)
        self.code, self.key = code, key

    def set_code(self, new_code):
        """Change the activation code; it travels XOR-ed with E_K(nonce | "CODE")."""
        new_code = _check_code(new_code)
        self.authed(P.CMD_SET_CODE, args_for_nonce=lambda nonce: bytes(
            a ^ b for a, b in zip([new_code >> 8, new_code & 0xFF], P.code_pad(self.key, nonce))))
        self.code = new_code

    def sync_time(self, when=None):
        """Set the board clock to ``when`` (default: now in ``self.tz``, taken as the frame is
        built). Returns it."""
        when = when or board_time(self.tz)
        day = (when.date() - P.EPOCH).days
        if not 0 <= day <= 0xFFFF:
            raise InputError(f"date {when:%Y-%m-%d} is outside what the board counts (2000..2179)")
        self.authed(P.CMD_TIME, bytes([day >> 8, day & 0xFF, when.hour, when.minute, when.second]))
        self._board_hour = when.hour
        return when

    def ensure_clock(self, force=False, st=None):
        """Set the board clock to now in ``self.tz`` when ``force`` or when the board's clock is
        not set (after a reset); else keep it: the last push set it in its plan's zone, which a
        command without a workbook does not know. ``st``: the board's Status, when just read.
        Returns (Status before, the time set or None)."""
        st = st or self.status()
        if force or not st.clock_set:
            return st, self.sync_time()
        self._board_hour = st.hour
        return st, None

    def load_schedule(self, levels, start_hour, board_hour=None):
        """Load ``levels`` to begin at the next ``start_hour``:00 (now, if it is the board's
        current hour ``board_hour``; default: the hour of the last sync_time, else STATUS)."""
        levels = check_levels(levels)
        start_hour = _check_hour(start_hour)
        if board_hour is None:
            board_hour = getattr(self, "_board_hour", None)
        if board_hour is None:
            board_hour = self.status().hour
        wait = (start_hour - board_hour) % 24
        self.authed(P.CMD_LOAD, bytes([wait]) + bytes(levels))

    def read_schedule(self):
        """Return ``(start_hour, levels)`` as stored on the board."""
        p = self.transact(P.CMD_READ)
        if len(p) < 2 or len(p) != 2 + p[1]:
            raise BoardError(f"board on {self.url}: malformed schedule reply ({len(p)} bytes)")
        return p[0], list(p[2:])

    def set_level(self, level):
        level = int(level)
        if not 0 <= level <= P.MAX_LEVEL:
            raise InputError(f"level {level} is outside 0..{P.MAX_LEVEL}", where="--level")
        if getattr(self, "_board_hour", None) is None:
            self.ensure_clock()  # the level is for "this hour": the board must know the date
        self.authed(P.CMD_SET_LEVEL, bytes([level]))

    def set_mode(self, mode):
        value = {"default": P.MODE_DEFAULT, "optimized": P.MODE_OPTIMIZED}.get(mode)
        if value is None:
            raise InputError(f"unknown mode {mode!r}; use 'default' or 'optimized'", where="mode")
        self.authed(P.CMD_SET_MODE, bytes([value]))

    def set_actuation(self, output_mode="relay", min_on_min=3, min_off_min=5, hand_back_f=None):
        """Output mode ("relay": single-stage compressor call; "pwm": 0-10 V for a variable-speed
        unit), the compressor's minimum on and off times, 1..15 min, and the room temperature
        (°F, None = off) above which the board hands the AC back to its thermostat after a
        minute. Kept in the board's EEPROM."""
        self.authed(P.CMD_SET_ACTUATION, actuation_args(output_mode, min_on_min, min_off_min, hand_back_f))

    def set_link_timeout(self, minutes):
        minutes = int(minutes)
        if not 1 <= minutes <= 255:
            raise InputError(f"link timeout {minutes} min is outside 1..255", where="--timeout-min")
        self.authed(P.CMD_SET_TIMEOUT, bytes([minutes]))

    def push_schedule(self, levels, start_hour=None, code=1234, now=None, activate=True, attempts=3,
                      planned_at=None, keep_clock=False):
        """Log in, sync the clock, load ``levels`` to begin at the next ``start_hour``:00,
        read them back, compare, and (``activate``) switch to optimized mode. Returns the
        final Status.

        ``now`` sets the board clock (default: the wall clock when the TIME frame is sent,
        so reading a workbook first does not leave the board behind). ``planned_at`` is
        when the plan's window was chosen (default: the sync time): should the hour turn
        in between, the hours already past are dropped instead of waiting a day.
        ``keep_clock``: leave a set board clock as it is (no TIME; its own time stands for now),
        setting it only when it is not set.
        A whole attempt is repeated when the board stops answering or was reset
        mid-push; a wrong code or a refused value is not retried.
        """
        levels = check_levels(levels)
        last, loaded = None, False
        for _ in range(attempts):
            try:
                self.login(code)
                kept = self.status() if keep_clock else None
                if kept is not None and kept.clock_set:
                    when = (planned_at or board_time(self.tz)).replace(
                        hour=kept.hour, minute=kept.minute, second=kept.second, microsecond=0)
                    self._board_hour = kept.hour
                else:
                    when = self.sync_time(now)
                plan_t = (planned_at or when).replace(minute=0, second=0, microsecond=0)
                first = plan_t.hour if start_hour is None else _check_hour(start_hour)
                start_dt = plan_t + _dt.timedelta(hours=(first - plan_t.hour) % 24)
                late_h = int((when.replace(minute=0, second=0, microsecond=0) - start_dt).total_seconds() // 3600)
                sent = levels
                if late_h > 0:  # the hour turned since the window was chosen
                    sent, first = check_levels(levels[late_h:]), when.hour
                loaded = True  # from here on the board may hold the new plan
                self.load_schedule(sent, first, board_hour=when.hour)
                got_start, got = self.read_schedule()
                if got_start != first or got != sent:
                    raise VerifyError(
                        f"schedule read back from {self.url} differs from the one sent "
                        f"(sent {len(sent)} h from {first:02d}:00, got {len(got)} h from {got_start:02d}:00)"
                    )
                if activate:
                    self.set_mode("optimized")
                st = self.status()
                if st.count != len(sent) or (activate and st.mode != "optimized"):
                    # The board was reset after the read-back: it has lost the plan.
                    last = BoardError(f"board on {self.url} was reset during the push (no schedule now)")
                    continue
                return st
            except NoReplyError as exc:
                last = exc
            except PortError as exc:
                if loaded:
                    raise PortError(f"{exc}: {MAY_HOLD_PLAN}") from None
                raise
            except NakError as exc:
                if exc.reason not in (P.ERR_NO_CHALLENGE, P.ERR_NO_CLOCK):  # else: a reset mid-push
                    raise
                last = exc
            except VerifyError as exc:
                last = exc
        if loaded and isinstance(last, NoReplyError):
            raise NoReplyError(f"{last}: {MAY_HOLD_PLAN}")
        raise last


MAY_HOLD_PLAN = "the board may already hold the new plan; push again to be sure"


def _lost(url):
    """The port went away under us (unplugged, the virtual board stopped): pyserial's own text
    ("device reports readiness to read but returned no data ...") says nothing more."""
    return f"lost the port {url} (the board or its adapter was disconnected)"


def actuation_args(output_mode="relay", min_on_min=3, min_off_min=5, hand_back_f=None) -> bytes:
    """The SET_ACTUATION arguments (mode, min on, min off, hand-back ADC limit, 0 = off), checked:
    InputError naming the option, so a command can refuse them before it opens the port."""
    mode = {"relay": P.OUT_RELAY, "pwm": P.OUT_PWM}.get(output_mode)
    if mode is None:
        raise InputError(f"unknown output mode {output_mode!r}; use 'relay' or 'pwm'", where="output mode")
    for name, v in (("--min-on", min_on_min), ("--min-off", min_off_min)):
        if not 1 <= int(v) <= 15:
            raise InputError(f"{v} min is outside 1..15", where=name)
    limit = 0
    if hand_back_f is not None:
        if not 50 <= float(hand_back_f) <= 120:  # also refuses NaN
            raise InputError(f"{hand_back_f:g} °F is outside 50..120", where="--hand-back-f")
        limit = P.f_to_adc(hand_back_f)
    return bytes([mode, int(min_on_min), int(min_off_min), limit >> 8, limit & 0xFF])


def check_levels(levels):
    try:
        levels = [int(v) for v in levels]
    except (TypeError, ValueError):
        raise InputError("schedule levels must be whole numbers 0..20") from None
    if not 1 <= len(levels) <= P.MAX_HOURS:
        raise InputError(f"schedule has {len(levels)} hours; the board takes 1..{P.MAX_HOURS}")
    for i, v in enumerate(levels):
        if not 0 <= v <= P.MAX_LEVEL:
            raise InputError(f"level {v} at hour {i} is outside 0..{P.MAX_LEVEL}")
    return levels


def parse_key(text, where="--key"):
    """The 128-bit pairing key from 32 hex digits (or 16 bytes)."""
    if isinstance(text, (bytes, bytearray)) and len(text) == P.KEY_LEN:
        return bytes(text)
    try:
        key = bytes.fromhex(str(text).strip())
    except ValueError:
        key = b""
    if len(key) != P.KEY_LEN:
        raise InputError("the pairing key must be 32 hex digits (128 bits)", where=where)
    return key


def _check_hour(hour):
    hour = int(hour)
    if not 0 <= hour <= 23:
        raise InputError(f"start hour {hour} is outside 0..23", where="--start-hour")
    return hour


def _check_code(code):
    try:
        code = int(code)
    except (TypeError, ValueError):
        raise InputError(f"activation code {code!r} is not a number", where="--code") from None
    if not 0 <= code <= 65535:
        raise InputError(f"activation code {code} is outside 0..65535", where="--code")
    return code
