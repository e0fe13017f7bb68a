"""Frame format of the board link, protocol 2 (mirror of firmware/core/board.h, see
firmware/PROTOCOL.md).

A frame is ``A5 5A LEN ~LEN SEQ TYPE PAYLOAD[LEN] CRC_HI CRC_LO``; the CRC is
CRC-16/CCITT-FALSE over LEN..PAYLOAD, i.e. ``binascii.crc_hqx(body, 0xFFFF)``.
Replies echo SEQ; TYPE is ``cmd | 0x80`` (ACK) or ``cmd | 0xC0`` (NAK, payload = reason).
State-changing commands end with a 4-byte XTEA-CBC-MAC over the board's nonce, the
activation code and the frame (:func:`mac`), keyed by the 128-bit pairing key.
"""

import binascii
import datetime as _dt
from dataclasses import dataclass
from typing import NamedTuple, Optional

SYNC = b"\xa5\x5a"
MAX_HOURS = 48
MAC_LEN = 4
KEY_LEN = 16
MAX_PAYLOAD = 1 + MAX_HOURS + MAC_LEN
PROTOCOL_VERSION = 2
MAX_LEVEL = 20
CRC_INIT = 0xFFFF

CMD_STATUS = 0x01
CMD_CHALLENGE = 0x02
CMD_LOGIN = 0x03
CMD_SET_CODE = 0x04
CMD_LOAD = 0x05
CMD_READ = 0x06
CMD_SET_LEVEL = 0x07
CMD_SET_MODE = 0x08
CMD_TIME = 0x09
CMD_SET_TIMEOUT = 0x0A
CMD_PAIR = 0x0B
CMD_SET_ACTUATION = 0x0C
REPLY_ACK = 0x80
REPLY_NAK = 0xC0

COMMAND_NAMES = {
    CMD_STATUS: "status",
    CMD_CHALLENGE: "challenge",
    CMD_LOGIN: "login",
    CMD_SET_CODE: "set-code",
    CMD_LOAD: "load schedule",
    CMD_READ: "read schedule",
    CMD_SET_LEVEL: "set level",
    CMD_SET_MODE: "set mode",
    CMD_TIME: "time sync",
    CMD_SET_TIMEOUT: "set link timeout",
    CMD_PAIR: "pair",
    CMD_SET_ACTUATION: "set actuation",
}

ERR_NONE = 0x00
ERR_UNKNOWN_COMMAND = 0x01
ERR_BAD_LENGTH = 0x02
ERR_BAD_VALUE = 0x03
ERR_NO_CHALLENGE = 0x04
ERR_AUTH = 0x05
ERR_NO_SCHEDULE = 0x06
ERR_LOCKED_OUT = 0x07
ERR_STALE_SEQ = 0x08
ERR_NOT_PAIRED = 0x09
ERR_PAIRED = 0x0A
ERR_NO_CLOCK = 0x0B
ERR_CRC = 0x10
ERR_FRAME_TIMEOUT = 0x11
ERR_TOO_LONG = 0x12
ERR_OVERRUN = 0x13
ERR_FRAMING = 0x14
ERR_LEN_CHECK = 0x15

REASONS = {
    ERR_NONE: "none",
    ERR_UNKNOWN_COMMAND: "unknown command",
    ERR_BAD_LENGTH: "bad payload length",
    ERR_BAD_VALUE: "value out of range",
    ERR_NO_CHALLENGE: "no challenge issued (board reset?)",
    ERR_AUTH: "wrong activation code or pairing key",
    ERR_NO_SCHEDULE: "no schedule for the current hour",
    ERR_LOCKED_OUT: "locked out after repeated failed authentications",
    ERR_STALE_SEQ: "stale sequence number (replayed frame)",
    ERR_NOT_PAIRED: "the board is not paired (alm-sheet board pair)",
    ERR_PAIRED: "the board is already paired (erase its EEPROM with a programmer to pair again)",
    ERR_NO_CLOCK: "the board clock is not set (reset?)",
    ERR_CRC: "CRC error",
    ERR_FRAME_TIMEOUT: "truncated frame",
    ERR_TOO_LONG: "frame too long",
    ERR_OVERRUN: "receiver overrun",
    ERR_FRAMING: "framing error (noise or break on the line)",
    ERR_LEN_CHECK: "length check byte wrong (slipped byte)",
}

MODE_DEFAULT = 0
MODE_OPTIMIZED = 1
MODES = {MODE_DEFAULT: "default", MODE_OPTIMIZED: "optimized"}

WHY = {0: "none", 1: "power-on", 2: "schedule-end", 3: "link-timeout", 4: "command", 5: "watchdog",
       6: "room-too-warm"}

STATUS_LEN = 34      # firmware 2.1: bytes 30..33 carry the actuation settings the board runs
STATUS_LEN_2_0 = 30  # firmware 2.0 ended at the room reading (no settings: they read as None)
AUTHENTICATED = {CMD_LOGIN, CMD_SET_CODE, CMD_LOAD, CMD_SET_LEVEL, CMD_SET_MODE, CMD_TIME, CMD_SET_TIMEOUT,
                 CMD_SET_ACTUATION}
OUT_RELAY, OUT_PWM = 0, 1


def adc_to_f(adc: int) -> float:
    """MCP9700 on AN0 (0.5 V at 0 °C, 10 mV/°C), 10-bit ADC of 5 V: °F = 32 + 1.8 · (V − 0.5) / 0.01."""
    volts = adc * 5.0 / 1023.0
    return 32.0 + 1.8 * (volts - 0.5) / 0.01


def f_to_adc(temp_f: float) -> int:
    """The ADC reading of an MCP9700 at ``temp_f`` °F (inverse of :func:`adc_to_f`)."""
    volts = 0.5 + (float(temp_f) - 32.0) / 1.8 * 0.01
    return max(0, min(1023, int(round(volts * 1023.0 / 5.0))))
SEQUENCED = AUTHENTICATED | {CMD_PAIR}
EPOCH = _dt.date(2000, 1, 1)  # TIME carries days since this date


# Reply lengths on the wire (frame overhead 7 bytes), for the PC's reply deadline.
FRAME_OVERHEAD = 8
MAX_REPLY = {CMD_STATUS: FRAME_OVERHEAD + STATUS_LEN, CMD_READ: FRAME_OVERHEAD + 2 + MAX_HOURS}
SHORT_REPLY = FRAME_OVERHEAD + 1


def wire_seconds(n_bytes: int, baudrate: int = 9600) -> float:
    """Time ``n_bytes`` take on an 8N1 line: 10 bits each, s."""
    return 10.0 * n_bytes / baudrate


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (the board computes the same bit by bit)."""
    return binascii.crc_hqx(data, CRC_INIT)


def encode_frame(seq: int, kind: int, payload: bytes = b"") -> bytes:
    """Bytes of one frame: sync, length, sequence number, type, payload, CRC."""
    payload = bytes(payload)
    if len(payload) > 255:
        raise ValueError("payload longer than 255 bytes")
    body = bytes([len(payload), len(payload) ^ 0xFF, seq & 0xFF, kind & 0xFF]) + payload
    crc = crc16(body)
    return SYNC + body + bytes([crc >> 8, crc & 0xFF])


def xtea_encrypt(block: bytes, key: bytes) -> bytes:
    """XTEA, 32 cycles (64 Feistel rounds), big-endian words, as the board computes it."""
    v0, v1 = int.from_bytes(block[:4], "big"), int.from_bytes(block[4:8], "big")
    k = [int.from_bytes(key[4 * i:4 * i + 4], "big") for i in range(4)]
    total, mask = 0, 0xFFFFFFFF
    for _ in range(32):
        v0 = (v0 + ((((v1 << 4) ^ (v1 >> 5)) + v1) ^ (total + k[total & 3]))) & mask
        total = (total + 0x9E3779B9) & mask
        v1 = (v1 + ((((v0 << 4) ^ (v0 >> 5)) + v0) ^ (total + k[(total >> 11) & 3]))) & mask
    return v0.to_bytes(4, "big") + v1.to_bytes(4, "big")


def mac(key: bytes, nonce: bytes, code: int, kind: int, seq: int, args: bytes) -> bytes:
    """4-byte XTEA-CBC-MAC of ``nonce[4] code[2] TYPE len(args) SEQ args``, zero padded to
    8-byte blocks. The length is in the first block, so the messages are prefix-free."""
    msg = bytes(nonce) + bytes([code >> 8, code & 0xFF, kind, len(args), seq & 0xFF]) + bytes(args)
    msg += bytes(-len(msg) % 8)
    state = bytes(8)
    for i in range(0, len(msg), 8):
        state = xtea_encrypt(bytes(a ^ b for a, b in zip(state, msg[i:i + 8])), key)
    return state[:MAC_LEN]


def code_pad(key: bytes, nonce: bytes) -> bytes:
    """The 2 bytes SET_CODE XORs the new code with: E_K(nonce | "CODE")."""
    return xtea_encrypt(bytes(nonce) + b"CODE", key)[:2]


def eeprom_image(code: int, key: bytes) -> bytes:
    """The 256-byte EEPROM of a board paired with ``code`` and ``key`` by a programmer
    (pairing record in slot A: seq 0, code, key, CRC-16, commit byte 0xA5; rest erased)."""
    image = bytearray(b"\xff" * 256)
    rec = bytes([0, code >> 8, code & 0xFF]) + bytes(key)
    crc = crc16(rec)
    image[0:len(rec) + 3] = rec + bytes([crc >> 8, crc & 0xFF, 0xA5])
    return bytes(image)


class Frame(NamedTuple):
    seq: int
    kind: int
    payload: bytes


class FrameDecoder:
    """Incremental decoder: ``feed(data)`` returns the complete, CRC-valid frames.

    Frames with a bad CRC are dropped and counted in ``crc_errors``; the
    decoder then hunts for the next sync pair, so garbage between frames is skipped.
    """

    def __init__(self, max_payload: int = 255):
        self.max_payload = max_payload
        self.buf = bytearray()
        self.crc_errors = 0

    def reset(self):
        self.buf.clear()

    def feed(self, data: bytes) -> list:
        self.buf += data
        frames = []
        while True:
            start = self.buf.find(SYNC)
            if start < 0:
                # keep a trailing A5: it may be the first half of a sync pair
                del self.buf[: max(0, len(self.buf) - 1)]
                return frames
            del self.buf[:start]
            if len(self.buf) < 3:
                return frames
            length = self.buf[2]
            if length > self.max_payload:
                del self.buf[:1]
                continue
            if len(self.buf) < 4:
                return frames
            if self.buf[3] != length ^ 0xFF:
                del self.buf[:1]
                continue
            total = 2 + 4 + length + 2
            if len(self.buf) < total:
                return frames
            body = bytes(self.buf[2 : 6 + length])
            crc = (self.buf[6 + length] << 8) | self.buf[7 + length]
            if crc16(body) == crc:
                frames.append(Frame(body[2], body[3], body[4:]))
                del self.buf[:total]
            else:
                self.crc_errors += 1
                del self.buf[:1]  # resync on the next sync pair, which may lie inside


@dataclass(frozen=True)
class Status:
    """The board's STATUS reply, decoded."""

    protocol: int
    firmware: str
    mode: str
    default_reason: str
    paired: bool
    has_schedule: bool
    locked_out: bool
    seq_valid: bool
    waiting: bool
    clock_set: bool
    hour: int
    minute: int
    second: int
    index: int
    hours_left: int
    level: int
    output_level: int
    last_error: str
    timeout_min: int
    start_hour: int
    count: int
    last_seq: int
    link_errors: int
    auth_fails: int
    lockout_s: int
    compressor_on: bool   # the board calls the compressor (relay mode)
    relay_engaged: bool   # the hand-over relay holds the AC (optimized, or handing back)
    output_mode: str      # "relay" (single-stage on/off) or "pwm" (0-10 V)
    on_s_this_hour: int   # compressor seconds so far this hour (full-power seconds in PWM mode)
    on_s_last_hour: int   # ... in the last full hour: what the board delivered
    room_temp_f: object   # room sensor (°F, averaged), None without a sensor
    # The actuation settings the board runs (SET_ACTUATION, kept in EEPROM); None from firmware 2.0,
    # whose 30-byte STATUS does not report them.
    min_on_min: Optional[int] = None    # compressor minimum on time, minutes 1..15
    min_off_min: Optional[int] = None   # compressor minimum off time, minutes 1..15
    hand_back_adc: Optional[int] = None  # room hand-back limit, ADC counts like the room reading; 0 = off

    @classmethod
    def from_payload(cls, p: bytes) -> "Status":
        if len(p) < STATUS_LEN_2_0:
            raise ValueError(f"status reply has {len(p)} bytes, expected {STATUS_LEN}")
        flags = p[5]
        settings = len(p) >= STATUS_LEN
        return cls(
            protocol=p[0],
            firmware=f"{p[1]}.{p[2]}",
            mode=MODES.get(p[3], f"unknown({p[3]})"),
            default_reason=WHY.get(p[4], f"unknown({p[4]})"),
            paired=bool(flags & 1),
            has_schedule=bool(flags & 2),
            locked_out=bool(flags & 4),
            seq_valid=bool(flags & 8),
            waiting=bool(flags & 16),
            clock_set=bool(flags & 32),
            hour=p[6],
            minute=p[7],
            second=p[8],
            index=p[9],
            hours_left=p[10],
            level=p[11],
            output_level=p[12],
            last_error=REASONS.get(p[13], f"error 0x{p[13]:02x}"),
            timeout_min=p[14],
            start_hour=p[15],
            count=p[16],
            last_seq=p[17],
            link_errors=(p[18] << 8) | p[19],
            auth_fails=p[20],
            lockout_s=(p[21] << 8) | p[22],
            compressor_on=bool(p[23] & 1),
            relay_engaged=bool(p[23] & 2),
            output_mode="pwm" if p[23] & 4 else "relay",
            on_s_this_hour=(p[24] << 8) | p[25],
            on_s_last_hour=(p[26] << 8) | p[27],
            room_temp_f=(round(adc_to_f((p[28] << 8) | p[29]), 1) if (p[28] << 8) | p[29] else None),
            min_on_min=p[30] if settings else None,
            min_off_min=p[31] if settings else None,
            hand_back_adc=((p[32] << 8) | p[33]) if settings else None,
        )

    @property
    def hand_back_f(self) -> Optional[float]:
        """The room hand-back limit in °F (the nearest 0.1 °F of its ADC count), None when it is off
        or not reported."""
        return round(adc_to_f(self.hand_back_adc), 1) if self.hand_back_adc else None

    def actuation_line(self) -> str:
        """'actuation: relay, compressor minimum on 3 min, off 5 min; room hand-back off'."""
        if self.min_on_min is None:
            return f"actuation: {self.output_mode} (minimum times not reported by firmware {self.firmware})"
        limit = "off" if not self.hand_back_adc else f"above {self.hand_back_f:.1f} °F"
        return (f"actuation: {self.output_mode}, compressor minimum on {self.min_on_min} min, off "
                f"{self.min_off_min} min; room hand-back {limit}")

    def leds(self) -> str:
        """The 20-LED bar as text, ``#`` = lit."""
        return "#" * self.output_level + "." * (MAX_LEVEL - self.output_level)

    def schedule_text(self) -> str:
        """Where the board is in its schedule, without an index past its end: none, kept but
        not playing (clock not set), waiting to start, playing, or over."""
        if not self.count:
            return "0 h (none loaded)"
        plan = f"{self.count} h from {self.start_hour:02d}:00"
        if not self.clock_set:
            return f"{plan}, kept in EEPROM; it plays once the clock is set (the next push)"
        if self.waiting:
            return f"{plan}, waiting to start"
        if self.hours_left:
            return f"{plan}, index {self.index}, {self.hours_left} h left"
        # (The index is one byte that wraps after 255 h, so how long ago is not said.)
        return f"{plan}, over (ended at {(self.start_hour + self.count) % 24:02d}:00)"

    def lines(self) -> list:
        reason = "" if self.mode == "optimized" else f" (why: {self.default_reason})"
        if self.mode == "optimized" and self.waiting:
            # The firmware hands back a waiting board only after the compressor's minimum on/off time.
            until = ("handing the AC back to its thermostat until then" if self.relay_engaged
                     else "AC on its thermostat until then")
            reason = f" (waiting: the schedule starts at {self.start_hour:02d}:00, {until})"
        return [
            f"firmware: {self.firmware} (protocol {self.protocol})",
            f"mode: {self.mode}{reason}",
            f"clock: {self.hour:02d}:{self.minute:02d}:{self.second:02d}"
            + ("" if self.clock_set else " (not set: the board plays nothing until the next push)"),
            f"schedule: {self.schedule_text()}",
            f"level: {self.level} scheduled, {self.output_level} output  [{self.leds()}]",
            f"relay: {'on (board holds the AC)' if self.relay_engaged else 'off (AC on its own thermostat)'}"
            + (" -- handing back after the compressor's minimum time" if self.relay_engaged and
               (self.mode != "optimized" or self.waiting) else ""),
            f"output: {self.output_mode}; compressor {'on' if self.compressor_on else 'off'}; "
            f"{self.on_s_this_hour} s on this hour, {self.on_s_last_hour} s last hour "
            f"({100 * self.on_s_last_hour / 3600:.0f} % of full power)",
            self.actuation_line(),
            f"room: {'no sensor' if self.room_temp_f is None else f'{self.room_temp_f:.1f} °F'}",
            f"paired: {'yes' if self.paired else 'no'}; failed authentications: {self.auth_fails}"
            + (f", locked out for {self.lockout_s} s" if self.lockout_s else ""),
            f"link timeout: {self.timeout_min} min; link errors: {self.link_errors}; last error: {self.last_error}",
        ]
