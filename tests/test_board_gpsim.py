"""The real PIC16F877A build (firmware.cod) in gpsim: UART bytes injected on RC7
with the usart module, pins read back. Needs firmware/toolchain.sh to have run;
fails (does not skip) without it."""

import os
import re
import subprocess
from pathlib import Path

import pytest

from alm_sheet.board import protocol as P

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
CYCLES_PER_S = 5_000_000  # 20 MHz crystal / 4
CODE = 4321
KEY = bytes.fromhex("00112233445566778899aabbccddeeff")
AUTH_CYCLES = 1_500_000  # 0.3 s: challenge, MAC (XTEA on the PIC), EEPROM writes, reply
DAY = 9000  # TIME's day number (2024-08-22)

pytestmark = pytest.mark.firmware


@pytest.fixture(scope="module")
def cod():
    build = subprocess.run(["bash", str(FIRMWARE / "build.sh"), "pic"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr + build.stdout
    assert re.search(r"program: \d+ of 8192 words", build.stdout)
    ram = int(re.search(r"RAM: (\d+) of 368 bytes", build.stdout).group(1))
    assert ram <= 368
    path = FIRMWARE / "build" / "firmware.cod"
    assert path.is_file() and (FIRMWARE / "build" / "firmware.hex").is_file()
    return path


START_CYCLE = 100_000  # past hal_init/board_init
BIT_CYCLES = CYCLES_PER_S / 9600


def uart_edges(start_cycle, data, stop_bit=1):
    """(cycle, level) edges of ``data`` sent 8N1 at 9600 baud on an idle-high line from
    ``start_cycle``; ``stop_bit=0`` sends every byte with a low stop bit (a framing error)."""
    edges, t = [], float(start_cycle)
    for b in data:
        bits = [0] + [(b >> i) & 1 for i in range(8)] + [stop_bit]
        for bit in bits:
            edges.append((round(t), bit))
            t += BIT_CYCLES
        edges.append((round(t), 1))  # back to idle
        t += BIT_CYCLES
    return edges


class Pc:
    """Builds the frames a PC would send to a board paired with CODE/KEY, predicting the
    board's nonces (boot counter ``boot``, then 1, 2, ... per challenge) since a gpsim run
    is scripted ahead of time. ``auth`` gives two steps: CHALLENGE, then the command + MAC."""

    def __init__(self, boot=1):
        self.boot, self.count, self.seq = boot, 0, 0

    def nonce(self):
        return bytes([self.boot >> 8, self.boot & 0xFF, self.count >> 8, self.count & 0xFF])

    def plain(self, kind, payload=b"", cycles=200_000):
        return (P.encode_frame(self.seq, kind, payload), cycles)

    def auth(self, kind, args=b"", code=CODE, key=KEY, cycles=AUTH_CYCLES):
        self.count += 1
        self.seq += 1
        tag = P.mac(key, self.nonce(), code, kind, self.seq, bytes(args))
        return [self.plain(P.CMD_CHALLENGE), (P.encode_frame(self.seq, kind, bytes(args) + tag), cycles)]


RESET = "reset"  # gpsim's processor reset (a power-on/MCLR reset, not the watchdog)


def run_gpsim(tmp_path, cod, steps, rx_edges=None, watch=(), eeprom=None, extra=()):
    """steps: list of (frame bytes, None, or a gpsim command such as RESET, cycles to run
    after it). Returns
    (port snapshots after each step, bytes the firmware wrote to TXREG).
    ``rx_edges`` [(cycle, level)]: drive RC7 from this bit-banged waveform instead of
    the usart module (to inject framing errors); ``watch``: more registers whose
    writes are logged (returned in ``run_gpsim.writes`` as [(cycle, name, value)])."""
    log = tmp_path / "txreg.log"
    lines = [
        "processor p16f877a",
        f"load {cod.resolve()}",
        "module library libgpsim_modules",
        "module load usart U1",
        "node pic_rx",
        "node pic_tx",
        "attach pic_tx portc6 U1.RXPIN",
        "U1.txbaud = 9600",
        "U1.rxbaud = 9600",
        "p16f877a.BreakOnReset = false",  # a watchdog reset must not stop the run
    ]
    if rx_edges is None:
        lines.append("attach pic_rx portc7 U1.TXPIN")
    else:
        lines += ["stimulus asynchronous_stimulus", "initial_state 1", "start_cycle 0", "{"]
        lines.append(",\n".join(f"{c}, {v}" for c, v in rx_edges))
        lines += ["}", "name rxwave", "end", "attach pic_rx portc7 rxwave"]
    lines += list(extra)
    image = P.eeprom_image(CODE, KEY) if eeprom is None else eeprom
    lines += [f"p16f877a.eeData[{i}] = {b}" for i, b in enumerate(image)]
    lines += [f"log on {log.resolve()}", "log w _TXREG"]
    lines += [f"log w {name}" for name in watch]
    cycle = START_CYCLE
    lines += [f"break c {cycle}", "run"]
    for frame, run_cycles in steps:
        if isinstance(frame, str):
            lines.append(frame)
            frame = None
        for b in frame or b"":
            lines.append(f"U1.tx = {b}")
        cycle += run_cycles
        lines += [f"break c {cycle}", "run", "porta", "portb", "portc", "portd", "porte"]
    lines.append("quit")
    script = tmp_path / "board.stc"
    script.write_text("\n".join(lines) + "\n")
    proc = subprocess.run(["timeout", "120", "gpsim", "-i", "-c", str(script.resolve())],
                          capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-2000:]
    assert "***ERROR" not in out, out[out.index("***ERROR") - 500:][:1500]
    assert "overflow" not in out.lower(), out[-1500:]  # the 8-level call stack
    values = re.findall(r"_PORT([A-E]) = 0x([0-9a-fA-F]+)", out)
    snaps = []
    for i in range(0, len(values), 5):
        snaps.append({port: int(v, 16) for port, v in values[i:i + 5]})
    assert len(snaps) == len(steps), out[-1500:]
    text = log.read_text()
    tx = bytes(int(v, 16) for v in re.findall(r"Wrote: 0x([0-9A-Fa-f]+) to _TXREG", text))
    run_gpsim.writes, cycle_now = [], 0
    for line in text.splitlines():
        m = re.match(r"0x([0-9A-Fa-f]{8,}) ", line)
        if m:
            cycle_now = int(m.group(1), 16)
        m = re.match(r"\s+Wrote: 0x([0-9A-Fa-f]+) to (\w+)\(", line)
        if m:
            run_gpsim.writes.append((cycle_now, m.group(2), int(m.group(1), 16)))
    return snaps, tx


# LED1..LED20 as (port, bit): RB0..RB5, RC4, RC5, RD0..RD7, RA1..RA3, RA5. RB6/RB7 are
# the ICSP clock/data lines (PGC/PGD) and carry no LED.
LED_PINS = ([("B", i) for i in range(6)] + [("C", 4), ("C", 5)] + [("D", i) for i in range(8)]
            + [("A", 1), ("A", 2), ("A", 3), ("A", 5)])


def lit(snap):
    """The LEDs lit in a port snapshot, as a 20-character bar (# = lit), like Status.leds()."""
    return "".join("#" if snap[port] >> bit & 1 else "." for port, bit in LED_PINS)


def bar(level):
    return "#" * level + "." * (20 - level)


def replies(tx):
    return [(f.seq, f.kind, f.payload) for f in P.FrameDecoder().feed(tx)]


def test_pushed_schedule_lights_leds_bad_crc_ignored_and_hour_steps(tmp_path, cod):
    pc = Pc()
    steps = [pc.plain(P.CMD_LOAD, bytes([0, 1]) + bytes(4))]           # 0: refused, no challenge
    steps += pc.auth(P.CMD_LOGIN)                                        # 1, 2
    steps += pc.auth(P.CMD_TIME, bytes([DAY >> 8, DAY & 0xFF, 10, 59, 56]))  # 3, 4
    steps += pc.auth(P.CMD_LOAD, bytes([0, 3, 12, 20]))                  # 5, 6: from this hour
    steps += pc.auth(P.CMD_SET_MODE, bytes([1]))                         # 7, 8: 3 LEDs, relay on
    bad = pc.auth(P.CMD_LOAD, bytes([0, 15, 15, 15]))
    frame = bytearray(bad[1][0])
    frame[-1] ^= 0x01
    steps += [bad[0], (bytes(frame), 200_000)]                           # 9, 10: bad CRC: nothing
    steps += [pc.plain(P.CMD_READ)]                                      # 11
    steps += [(None, int(3.2 * CYCLES_PER_S))]                           # 12: 11:00 -> level 12
    snaps, tx = run_gpsim(tmp_path, cod, steps)
    assert (lit(snaps[0]), snaps[0]["E"]) == (bar(0), 0)
    assert (lit(snaps[8]), snaps[8]["E"]) == (bar(3), 1)
    assert (lit(snaps[10]), snaps[10]["E"]) == (bar(3), 1)  # (gpsim toggles RC2 at each CCP1 match)
    assert (lit(snaps[12]), snaps[12]["E"]) == (bar(12), 1)
    got = replies(tx)
    assert got[0] == (0, P.CMD_LOAD | P.REPLY_NAK, bytes([P.ERR_NO_CHALLENGE]))
    assert got[1][1:] == (P.CMD_CHALLENGE | P.REPLY_ACK, bytes([0, 1, 0, 1]))  # the predicted nonce
    assert [k for _, k, _ in got[2:9:2]] == [
        P.CMD_LOGIN | P.REPLY_ACK, P.CMD_TIME | P.REPLY_ACK, P.CMD_LOAD | P.REPLY_ACK, P.CMD_SET_MODE | P.REPLY_ACK]
    # no reply to the corrupt frame; the read-back still has the last good schedule
    assert got[-1][1:] == (P.CMD_READ | P.REPLY_ACK, bytes([10, 3, 3, 12, 20]))
    assert len(got) == 11


def test_every_level_lights_its_led_and_leaves_the_icsp_pins_free(tmp_path, cod):
    """Levels 1..20 then 0 by SET_LEVEL: each lights exactly LED1..LEDn on its pin (LED7/LED8
    on RC4/RC5). RB6/RB7 are PGC/PGD: a programmer's weak driver (4.7 kOhm to 5 V) on them
    must win at every level, i.e. the firmware keeps them inputs and never drives them; the
    USART (RC6/RC7 inputs in TRISC) keeps answering while PORTC carries LEDs."""
    extra = []
    for pin in ("6", "7"):
        extra += [f"module load pullup PG{pin}", f"PG{pin}.resistance = 4700", f"PG{pin}.voltage = 5.0",
                  f"node pg{pin}", f"attach pg{pin} portb{pin} PG{pin}.pin"]
    pc = Pc()
    steps = pc.auth(P.CMD_TIME, bytes([DAY >> 8, DAY & 0xFF, 12, 0, 0]))
    levels = list(range(1, 21)) + [0]
    for level in levels:
        steps += pc.auth(P.CMD_SET_LEVEL, bytes([level]))
    snaps, tx = run_gpsim(tmp_path, cod, steps, watch=["_TRISB", "_TRISC"], extra=extra)
    shown = snaps[3::2]
    assert [lit(s) for s in shown] == [bar(level) for level in levels]
    assert all(s["B"] & 0xC0 == 0xC0 for s in snaps), [hex(s["B"]) for s in snaps]  # PGC/PGD float to 5 V
    tris = [(name, v) for _, name, v in run_gpsim.writes]
    assert all(v & 0xC0 == 0xC0 for name, v in tris if name == "_TRISB"), tris
    assert [v for name, v in tris if name == "_TRISC"] == [0xC0]  # RC6/RC7 inputs for the USART
    got = replies(tx)
    assert [k for _, k, _ in got[3::2]] == [P.CMD_SET_LEVEL | P.REPLY_ACK] * len(levels)


def test_wrong_code_refused_on_the_chip(tmp_path, cod):
    pc = Pc()
    steps = pc.auth(P.CMD_LOGIN, code=1234)
    steps += pc.auth(P.CMD_SET_LEVEL, bytes([9]), key=bytes(16))
    steps += [pc.plain(P.CMD_STATUS, cycles=300_000)]
    snaps, tx = run_gpsim(tmp_path, cod, steps)
    got = replies(tx)
    assert got[1][1:] == (P.CMD_LOGIN | P.REPLY_NAK, bytes([P.ERR_AUTH]))
    assert got[3][1:] == (P.CMD_SET_LEVEL | P.REPLY_NAK, bytes([P.ERR_AUTH]))
    st = P.Status.from_payload(got[4][2])
    assert st.mode == "default" and st.default_reason == "power-on" and st.firmware == "2.1"
    assert st.auth_fails == 2 and st.paired
    assert (lit(snaps[3]), snaps[3]["E"]) == (bar(0), 0)


def test_erased_eeprom_is_unpaired_not_factory_code(tmp_path, cod):
    """No factory code: an erased board answers STATUS and takes PAIR, nothing else."""
    pc = Pc()
    steps = pc.auth(P.CMD_SET_LEVEL, bytes([9]), code=1234, key=bytes(16))
    steps += [pc.plain(P.CMD_STATUS, cycles=300_000)]
    _, tx = run_gpsim(tmp_path, cod, steps, eeprom=b"\xff" * 256)
    got = replies(tx)
    assert got[1][1:] == (P.CMD_SET_LEVEL | P.REPLY_NAK, bytes([P.ERR_NOT_PAIRED]))
    assert not P.Status.from_payload(got[2][2]).paired


def test_bitbanged_frame_is_answered(tmp_path, cod):
    """The bit-banged waveform (used below for framing errors) is a valid 9600-baud line."""
    edges = uart_edges(START_CYCLE + 1000, P.encode_frame(9, P.CMD_STATUS))
    _, tx = run_gpsim(tmp_path, cod, [(None, 300_000)], rx_edges=edges)
    assert [(s, k) for s, k, _ in replies(tx)] == [(9, P.CMD_STATUS | P.REPLY_ACK)]


def test_framing_error_does_not_stop_the_receiver(tmp_path, cod):
    """A byte with a low stop bit (noise, a break, a USB adapter powering up) sets FERR;
    RCIF clears only when RCREG is read. The next frame must be answered and the
    error counted once (SDCC dropped the RCREG read of the FERR branch)."""
    t = START_CYCLE + 1000
    edges = uart_edges(t, b"\x00", stop_bit=0)  # a framing error
    t = edges[-1][0] + 20_000
    edges += uart_edges(t, P.encode_frame(9, P.CMD_STATUS))
    t = edges[-1][0] + 200_000
    edges += uart_edges(t, P.encode_frame(10, P.CMD_STATUS))
    _, tx = run_gpsim(tmp_path, cod, [(None, 600_000)], rx_edges=edges)
    got = replies(tx)
    assert [(s, k) for s, k, _ in got] == [(9, P.CMD_STATUS | P.REPLY_ACK), (10, P.CMD_STATUS | P.REPLY_ACK)]
    st = P.Status.from_payload(got[1][2])
    assert st.link_errors == 1 and st.last_error == P.REASONS[P.ERR_FRAMING]


def test_framing_error_in_the_middle_of_a_frame_does_not_swallow_the_next_frame(tmp_path, cod):
    """Noise in the middle of a frame: a LOAD's header (sync, LEN = 29, ~LEN, SEQ, TYPE) and
    two levels arrive, then a byte with a low stop bit (FERR), then a STATUS frame at once.
    The broken LOAD is dropped and the STATUS answered; a parser left in the LOAD's payload
    would take the STATUS bytes as levels and answer nothing."""
    load = P.encode_frame(7, P.CMD_LOAD, bytes([0, 24]) + bytes([10] * 23) + bytes(4))
    t = START_CYCLE + 1000
    edges = uart_edges(t, load[:8])
    edges += uart_edges(edges[-1][0] + round(BIT_CYCLES), b"\x00", stop_bit=0)
    edges += uart_edges(edges[-1][0] + round(BIT_CYCLES), P.encode_frame(9, P.CMD_STATUS))
    t = edges[-1][0] + 250_000
    edges += uart_edges(t, P.encode_frame(10, P.CMD_STATUS))
    _, tx = run_gpsim(tmp_path, cod, [(None, 750_000)], rx_edges=edges)
    got = replies(tx)
    assert [(s, k) for s, k, _ in got] == [(9, P.CMD_STATUS | P.REPLY_ACK), (10, P.CMD_STATUS | P.REPLY_ACK)]
    st = P.Status.from_payload(got[1][2])
    assert st.link_errors == 1 and st.last_error == P.REASONS[P.ERR_FRAMING]


def test_overrun_resets_the_parser_and_the_next_frame_is_answered(tmp_path, cod):
    """A second frame sent while the board transmits its 42-byte STATUS reply (34 payload bytes) overflows the
    2-byte FIFO (OERR). The receiver is restarted, the stale FIFO bytes and the half frame
    are dropped, and a frame sent right after the reply is answered."""
    fr = P.encode_frame
    steps = [
        (fr(1, P.CMD_STATUS) + fr(2, P.CMD_STATUS), 300_000),  # 2 arrives during the reply to 1
        (fr(3, P.CMD_STATUS), 300_000),
    ]
    _, tx = run_gpsim(tmp_path, cod, steps)
    got = replies(tx)
    assert [(s, k) for s, k, _ in got] == [(1, P.CMD_STATUS | P.REPLY_ACK), (3, P.CMD_STATUS | P.REPLY_ACK)]
    st = P.Status.from_payload(got[1][2])
    assert st.link_errors == 1 and st.last_error == P.REASONS[P.ERR_OVERRUN]


def test_overrun_in_the_middle_of_a_frame_does_not_swallow_the_next_frame(tmp_path, cod):
    """Frame A's first 4 bytes arrive while the board transmits the STATUS reply to frame 1:
    the FIFO keeps A5 5A, LEN and ~LEN are lost (OERR). A's tail arrives once the board
    listens again and frame B follows it at once: B must be answered, and the overrun is
    the only link error. The protocol-1 firmware fed the FIFO's bytes to its parser after
    the overrun and glued them to A's tail: a bogus header whose payload swallowed B's first
    4 bytes (it answered 1 and 4, not 3, and counted a CRC error). On silicon the FIFO hands
    over A5 5A, so any byte behind the gap becomes LEN; gpsim 0.31's FIFO returns its first
    byte twice (A5 A5), so A's SEQ is 0x5A to complete the stale header the same way."""
    fr = P.encode_frame
    a = fr(0x5A, P.CMD_SET_LEVEL, bytes([9]) + bytes(4))
    steps = [
        (fr(1, P.CMD_STATUS) + a[:4], 300_000),   # A's head lands during the 44-ms reply to 1
        (a[4:] + fr(3, P.CMD_STATUS), 400_000),   # A's tail, then B at once
        (fr(4, P.CMD_STATUS), 300_000),
    ]
    _, tx = run_gpsim(tmp_path, cod, steps)
    got = replies(tx)
    assert [(s, k) for s, k, _ in got] == [(n, P.CMD_STATUS | P.REPLY_ACK) for n in (1, 3, 4)]
    st = P.Status.from_payload(got[-1][2])
    assert st.link_errors == 1 and st.last_error == P.REASONS[P.ERR_OVERRUN]  # no CRC error from a glued frame


def ram_address(name):
    """Address of a (static) C variable from gplink's map of the PIC build."""
    text = (FIRMWARE / "build" / "pic" / "firmware.map").read_text()
    return int(re.search(rf"^\s*_{name}\s+0x([0-9a-f]+)\s+data", text, re.M).group(1), 16)


def second_writes(writes, addr):
    """Cycles at which the board's seconds counter was written (= board seconds)."""
    reg = f"REG{addr:03X}"
    return [c for c, name, _ in writes if name == reg]


def test_timer_period_gives_exact_10_ms_ticks(tmp_path, cod):
    """Timer1 + CCP1 special event trigger: on silicon Timer1 is cleared on the count after
    the match, so a tick is CCPR1 + 1 counts. CCPR1 = 6250 gave 6251 counts (160 ppm slow,
    14 s a day); 6249 gives 6250 * 8 * 200 ns = 10.000 ms. gpsim 0.31 models the period as
    CCPR1 counts, so in gpsim each board second must be exactly 100 * 8 * CCPR1 cycles:
    one board tick per timer period, none lost, none extra."""
    addr = ram_address("clock_s")
    run_gpsim(tmp_path, cod, [(None, int(4.2 * CYCLES_PER_S))], watch=[f"0x{addr:x}", "_CCPR1H", "_CCPR1L"])
    regs = {name: v for _, name, v in run_gpsim.writes if name in ("_CCPR1H", "_CCPR1L")}
    ccpr1 = (regs["_CCPR1H"] << 8) | regs["_CCPR1L"]
    assert ccpr1 + 1 == CYCLES_PER_S // 8 // 100  # silicon: 6250 counts = 10 ms
    ticks = second_writes(run_gpsim.writes, addr)[1:]  # [0] is board_init's clear
    assert len(ticks) == 4
    per_second = [b - a for a, b in zip(ticks, ticks[1:])]
    assert all(abs(d - 100 * 8 * ccpr1) <= 100 for d in per_second), per_second


def test_clock_keeps_time_while_answering_status_polls(tmp_path, cod):
    """Blocking transmits used to swallow the 10 ms ticks (each 42-byte STATUS reply
    is 44 ms on the wire). 100 polls in 6 s: the board clock still counts 6 s."""
    addr = ram_address("clock_s")
    steps = [(P.encode_frame(k, P.CMD_STATUS), 300_000) for k in range(100)]
    steps.append((None, int(0.3 * CYCLES_PER_S)))
    _, tx = run_gpsim(tmp_path, cod, steps, watch=[f"0x{addr:x}"])
    assert len(replies(tx)) == 100
    ticks = second_writes(run_gpsim.writes, addr)[1:]
    total_s = (100 * 300_000 + int(0.3 * CYCLES_PER_S)) / CYCLES_PER_S
    assert len(ticks) == int(total_s + (START_CYCLE / CYCLES_PER_S))  # one write per board second
    # every second lands within one reply (44 ms) of its exact cycle
    assert all(abs((c - ticks[0]) - k * 100 * 8 * 6249) < 200_000 for k, c in enumerate(ticks))


def test_room_above_the_hand_back_limit_gives_the_ac_back_on_the_chip(tmp_path, cod):
    """Relay mode, 1-min minimums, hand-back limit 90 °F. An MCP9700 at 0.78 V on AN0 (the
    room at ~80 °F) keeps the plan running; at 1.0 V (122 °F) for a minute the board goes
    to default with reason room-too-warm and releases the relay (RE0) and the compressor
    call (RE1): the AC is back on its own thermostat."""
    extra = ["module load pullup VS", "VS.resistance = 100", "VS.voltage = 0.78", "node an0",
             "attach an0 porta0 VS.pin"]
    limit = P.f_to_adc(90.0)
    pc = Pc()
    steps = pc.auth(P.CMD_SET_ACTUATION, bytes([P.OUT_RELAY, 1, 1, limit >> 8, limit & 0xFF]))
    steps += pc.auth(P.CMD_TIME, bytes([DAY >> 8, DAY & 0xFF, 12, 0, 0]))
    steps += pc.auth(P.CMD_LOAD, bytes([0, 12]))
    steps += pc.auth(P.CMD_SET_MODE, bytes([1]))                # 6, 7: relay engaged
    steps += [(None, int(70 * CYCLES_PER_S)),                   # 8: 70 s at 80 °F: compressor called
              pc.plain(P.CMD_STATUS, cycles=300_000),           # 9
              ("VS.voltage = 1.0", int(30 * CYCLES_PER_S)),     # 10: 30 s too warm: not yet
              (None, int(35 * CYCLES_PER_S)),                   # 11: over a minute: handed back
              pc.plain(P.CMD_STATUS, cycles=300_000)]           # 12
    snaps, tx = run_gpsim(tmp_path, cod, steps, extra=extra)
    got = replies(tx)
    cool, hot = (P.Status.from_payload(p) for _, k, p in got if k == P.CMD_STATUS | P.REPLY_ACK)
    assert snaps[7]["E"] & 1 and snaps[8]["E"] == 3 and snaps[10]["E"] == 3  # relay + compressor
    assert cool.mode == "optimized" and cool.room_temp_f == pytest.approx(80.1, abs=3.0)
    assert snaps[11]["E"] == 0 and lit(snaps[11]) == bar(0)
    assert (hot.mode, hot.default_reason, hot.relay_engaged, hot.compressor_on) == (
        "default", "room-too-warm", False, False)
    assert hot.room_temp_f > 110


@pytest.fixture(scope="module")
def hang_cod():
    build = subprocess.run(["bash", str(FIRMWARE / "build.sh"), "pic-hang"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr + build.stdout
    return FIRMWARE / "build" / "hang" / "firmware.cod"


def test_watchdog_resets_a_hung_loop_into_the_fail_safe(tmp_path, hang_cod):
    """Test build: its loop hangs for good once level 20 is output. The watchdog
    (config word WDTE = 1, 1:128 prescaler, ~2.3 s) resets the part: relay released,
    LEDs dark, and STATUS says why."""
    pc = Pc()
    steps = pc.auth(P.CMD_TIME, bytes([DAY >> 8, DAY & 0xFF, 12, 0, 0]))
    steps += pc.auth(P.CMD_SET_LEVEL, bytes([20]))  # 2, 3: relay on, 20 LEDs, then hung
    steps += [(None, int(0.5 * CYCLES_PER_S)),      # 4: still hung, still driving the AC
              (None, int(3.5 * CYCLES_PER_S)),      # 5
              pc.plain(P.CMD_STATUS, cycles=300_000)]
    snaps, tx = run_gpsim(tmp_path, hang_cod, steps)
    assert snaps[3]["E"] == 1 and (lit(snaps[4]), snaps[4]["E"]) == (bar(20), 1)
    assert (lit(snaps[5]), snaps[5]["E"]) == (bar(0), 0)
    got = replies(tx)
    assert got[-1][1] == P.CMD_STATUS | P.REPLY_ACK
    st = P.Status.from_payload(got[-1][2])
    assert st.mode == "default" and st.default_reason == "watchdog" and st.count == 1  # plan kept


def test_room_sensor_on_an0_is_averaged_and_reported(tmp_path, cod):
    """0.78 V on AN0 (an MCP9700 at 28 °C = 82.4 °F): STATUS reports ~160 ADC counts."""
    extra = ["module load pullup VS", "VS.resistance = 100", "VS.voltage = 0.78", "node an0",
             "attach an0 porta0 VS.pin"]
    pc = Pc()
    _, tx = run_gpsim(tmp_path, cod, [(None, int(1.5 * CYCLES_PER_S)), pc.plain(P.CMD_STATUS, cycles=300_000)],
                      extra=extra)
    st = P.Status.from_payload(replies(tx)[-1][2])
    assert st.room_temp_f == pytest.approx(82.4, abs=3.0)  # gpsim loads the 100-ohm source a little (80.1)
    _, tx = run_gpsim(tmp_path, cod, [(None, int(1.5 * CYCLES_PER_S)), pc.plain(P.CMD_STATUS, cycles=300_000)])
    assert P.Status.from_payload(replies(tx)[-1][2]).room_temp_f is None  # nothing on AN0


def test_compressor_pin_follows_the_level_with_minimum_off_time(tmp_path, cod):
    """Relay mode with 1-min minimums: after the take-over RE1 (compressor call) stays low for
    the minimum off time, then goes high; PWM mode sets CCP2's duty for the level."""
    pc = Pc()
    steps = pc.auth(P.CMD_SET_ACTUATION, bytes([P.OUT_RELAY, 1, 1, 0, 0]))
    steps += pc.auth(P.CMD_TIME, bytes([DAY >> 8, DAY & 0xFF, 12, 0, 0]))
    steps += pc.auth(P.CMD_LOAD, bytes([0, 12]))
    steps += pc.auth(P.CMD_SET_MODE, bytes([1]))                # 6, 7: relay engaged, compressor off
    steps += [(None, int(55 * CYCLES_PER_S)),                   # 8: still resting
              (None, int(8 * CYCLES_PER_S))]                    # 9: called
    steps += pc.auth(P.CMD_SET_ACTUATION, bytes([P.OUT_PWM, 1, 1, 0, 0]))
    steps += [(None, int(1.5 * CYCLES_PER_S))]                  # 12: PWM: the relay output hands over
    steps += [(None, 97)] * 40                                  # 13..: RC1 sampled across PWM periods
    snaps, tx = run_gpsim(tmp_path, cod, steps, watch=["_CCPR2L"])
    assert snaps[7]["E"] == 1 and snaps[8]["E"] == 1
    assert snaps[9]["E"] == 3  # RE0 relay + RE1 compressor
    # PORTC also carries LED7/8 (written as a whole byte): CCP2 still drives RC1, ~60 % high
    assert all(lit(s) == bar(12) for s in snaps[12:])
    high = sum(s["C"] >> 1 & 1 for s in snaps[13:])
    assert 16 <= high <= 32, high
    assert [v for _, name, v in run_gpsim.writes if name == "_CCPR2L"][-1] == 153  # level 12 of 20 -> 60 %


@pytest.fixture(scope="module")
def fast_wdt_cod():
    env = dict(os.environ, ALM_WDT_PS="2")
    build = subprocess.run(["bash", str(FIRMWARE / "build.sh"), "pic-wdt"], capture_output=True, text=True, env=env)
    assert build.returncode == 0, build.stderr + build.stdout
    return FIRMWARE / "build" / "wdt" / "firmware.cod"


def test_no_command_keeps_the_loop_from_clearing_the_watchdog(tmp_path, fast_wdt_cod):
    """The watchdog (1:128, 2.3 s nominal, 0.9 s at the data sheet's minimum) is cleared once
    per main-loop pass and while waiting for EEPROM writes; transmits block without clearing
    it. Test build with the prescaler at 1:4 (72 ms in gpsim, 1/12 of the 0.9 s): the longest
    commands (a 48-h LOAD: MAC over 8 blocks and two records; the 58-byte READ reply, 60 ms on
    the wire; SET_CODE), an hour boundary and a boot with a stored 48-h schedule must not
    reset the part. (At 1:2, 36 ms, the LOAD's MAC and checks already reset it.)"""
    pc = Pc()
    steps = pc.auth(P.CMD_TIME, bytes([DAY >> 8, DAY & 0xFF, 12, 59, 57]))
    steps += pc.auth(P.CMD_LOAD, bytes([0]) + bytes(range(1, 21)) * 2 + bytes(range(1, 9)), cycles=4_000_000)
    steps += [pc.plain(P.CMD_READ, cycles=400_000)]
    steps += pc.auth(P.CMD_SET_MODE, bytes([1]))
    steps += pc.auth(P.CMD_SET_CODE, bytes(2), cycles=3_000_000)
    steps += [(None, 2 * CYCLES_PER_S), pc.plain(P.CMD_STATUS, cycles=300_000)]  # past 13:00
    steps += [(RESET, int(1.5 * CYCLES_PER_S)), pc.plain(P.CMD_STATUS, cycles=300_000)]
    _, tx = run_gpsim(tmp_path, fast_wdt_cod, steps)
    got = replies(tx)
    kinds = [k for _, k, _ in got]
    ack = P.REPLY_ACK
    assert kinds == [P.CMD_CHALLENGE | ack, P.CMD_TIME | ack, P.CMD_CHALLENGE | ack, P.CMD_LOAD | ack,
                     P.CMD_READ | ack, P.CMD_CHALLENGE | ack, P.CMD_SET_MODE | ack, P.CMD_CHALLENGE | ack,
                     P.CMD_SET_CODE | ack, P.CMD_STATUS | ack, P.CMD_STATUS | ack], [hex(k) for k in kinds]
    assert [p[:2] for _, k, p in got if k == P.CMD_CHALLENGE | ack] == [bytes([0, 1])] * 4  # boot 1 throughout
    assert len(got[4][2]) == 2 + 48  # the longest reply went out whole
    before, after = (P.Status.from_payload(got[i][2]) for i in (9, 10))
    assert (before.mode, before.default_reason, before.hour, before.index) == ("optimized", "none", 13, 1)
    assert after.default_reason == "power-on" and after.count == 48  # the deliberate reset, not the watchdog


def test_status_reports_the_actuation_settings_set_and_keeps_them_over_a_reset_on_the_chip(tmp_path, cod):
    """The PIC build's STATUS is 34 bytes: bytes 30, 31 the minimum on/off minutes and 32, 33 the
    room hand-back limit (ADC counts) that SET_ACTUATION stored; the factory 3/5/off before, and
    the same 7/9/limit after a reset (read from the EEPROM record)."""
    limit = P.f_to_adc(88.0)
    pc = Pc()
    steps = [pc.plain(P.CMD_STATUS, cycles=300_000)]
    steps += pc.auth(P.CMD_SET_ACTUATION, bytes([P.OUT_RELAY, 7, 9, limit >> 8, limit & 0xFF]))
    steps += [pc.plain(P.CMD_STATUS, cycles=300_000)]
    steps += [(RESET, int(0.5 * CYCLES_PER_S)), pc.plain(P.CMD_STATUS, cycles=300_000)]
    _, tx = run_gpsim(tmp_path, cod, steps)
    got = replies(tx)
    ack = P.REPLY_ACK
    assert [k for _, k, _ in got] == [P.CMD_STATUS | ack, P.CMD_CHALLENGE | ack, P.CMD_SET_ACTUATION | ack,
                                      P.CMD_STATUS | ack, P.CMD_STATUS | ack]
    payloads = [p for _, k, p in got if k == P.CMD_STATUS | ack]
    assert [len(p) for p in payloads] == [P.STATUS_LEN] * 3 and P.STATUS_LEN == 34
    factory, set_, after_reset = (P.Status.from_payload(p) for p in payloads)
    assert (factory.min_on_min, factory.min_off_min, factory.hand_back_adc) == (3, 5, 0)
    assert list(payloads[1][30:34]) == [7, 9, limit >> 8, limit & 0xFF]
    assert (set_.output_mode, set_.min_on_min, set_.min_off_min, set_.hand_back_adc) == ("relay", 7, 9, limit)
    assert after_reset.default_reason == "power-on"
    assert (after_reset.min_on_min, after_reset.min_off_min, after_reset.hand_back_adc) == (7, 9, limit)
