/* Board core. Everything the PIC and the host build share lives here; the
 * HALs only move bytes and pins. Protocol version 2, see ../PROTOCOL.md. */
#include "board.h"
#include "crc16.h"
#include "hal.h"
#include "mac.h"

#define RX_HUNT 0u
#define RX_SYNC2 1u
#define RX_LEN 2u
#define RX_NLEN 3u
#define RX_SEQ 4u
#define RX_TYPE 5u
#define RX_PAYLOAD 6u
#define RX_CRC1 7u
#define RX_CRC2 8u

#define VARIABLE_LEN 0xFFu

/* receiver */
static uint8_t rx_state;
static uint8_t rx_len;
static uint8_t rx_pos;
uint8_t rx_seq;
uint8_t rx_type;
static uint8_t rx_idle;
static uint8_t rx_crc_hi;
static uint16_t rx_crc;
uint8_t rx_buf[BOARD_MAX_PAYLOAD];
static uint8_t rx_ready; /* a CRC-valid frame waits for board_poll() */

/* transmitter */
static uint16_t tx_crc;

/* replay protection: outcome of the last sequenced frame */
static uint8_t seq_valid;
static uint8_t last_seq;
static uint16_t last_crc;
static uint8_t last_reply;
static uint8_t last_reason;

/* pairing and authentication */
static uint8_t paired;
uint16_t code;
uint8_t pair_base;        /* EEPROM slot of the pairing record: the key is read from there */
uint8_t nonce_b[4];       /* boot counter u16, challenge counter u16 */
static uint8_t nonce_live;       /* a challenge was issued and not used yet */
static uint16_t boot_count;
static uint16_t challenge_count;
static uint8_t auth_fails;       /* kept in EEPROM: a reset does not forgive */
static uint16_t lockout_s;
uint8_t xb[8];            /* XTEA block / CBC-MAC state */

/* schedule and clock: positions are hours since 2000-01-01 00:00. The levels live
 * in the EEPROM record only (RAM is 368 bytes); sched_base is its slot. */
static uint8_t sched_base;
static uint32_t sched_start;     /* hour number of levels[0] */
static uint8_t sched_hour;       /* its hour of day (kept, so no 32-bit modulo is needed) */
static uint8_t sched_count;
static uint32_t now_hour;        /* hour number of the board clock */
static uint8_t clock_set;
static uint8_t clock_h;
static uint8_t clock_m;
static uint8_t clock_s;

/* actuation (see PROTOCOL.md, "Actuation") */
static uint8_t out_mode;
static uint16_t min_on_s, min_off_s;
static uint8_t min_on_m, min_off_m; /* the same in minutes, as set: STATUS reports them */
static uint8_t engaged;          /* the relay holds the AC: optimized, or handing back */
static uint8_t comp_on;          /* compressor called (relay mode) */
static uint16_t comp_s;          /* seconds in the present compressor state, saturating */
static uint16_t hour_on_s;       /* compressor seconds this hour */
static uint16_t last_on_s;       /* ... in the last full hour */
static uint8_t pwm_frac;         /* PWM mode: level-seconds not yet a whole full-power second */
static uint8_t set_base;         /* EEPROM slot of the actuation settings */
static uint16_t room_adc;        /* last room reading (0: no sensor) */
static uint16_t room_limit;      /* hand the AC back above this reading (0: off) */
static uint8_t room_hot_s;       /* seconds above it */

/* mode and fail-safe */
static uint8_t mode;
static uint8_t why;
static uint8_t timeout_min;
static uint8_t idle_s;
static uint8_t idle_min;
static uint8_t last_error;
static uint16_t link_errors;

/* Globals rather than out-pointers: on pic14 every store through a pointer is a
 * library call, which costs far more code than a fixed address. */
uint8_t board_leds[3];

static void note_error(uint8_t err)
{
    last_error = err;
    if (link_errors != 0xFFFFu)
        link_errors++;
}

void board_link_error(uint8_t err)
{
    /* Bytes were lost or garbled: whatever frame was in progress is broken. */
    note_error(err);
    rx_state = RX_HUNT;
}

/* ---- EEPROM records ----
 * The PIC16 has an 8-level hardware call stack (one level is the tick interrupt's):
 * command -> save -> ee_data -> HAL is as deep as a command may go, hence the
 * macros and the cached slot addresses instead of helper calls. */

#define EE_COMMIT 0xA5u

static uint16_t ee_crc_of(uint8_t addr, uint8_t n)
{
    uint16_t crc = CRC16_INIT;
    while (n--)
        crc = crc16_update(crc, hal_eeprom_read(addr++));
    return crc;
}

static uint8_t ee_valid(uint8_t base, uint8_t data_len)
{
    uint16_t crc;
    if (hal_eeprom_read((uint8_t)(base + data_len + 3u)) != EE_COMMIT)
        return 0;
    crc = ee_crc_of(base, (uint8_t)(data_len + 1u));
    return hal_eeprom_read((uint8_t)(base + data_len + 1u)) == (uint8_t)(crc >> 8) &&
           hal_eeprom_read((uint8_t)(base + data_len + 2u)) == (uint8_t)(crc & 0xFFu);
}

/* Base address of the newest valid copy of a record, 0xFF when neither copy is valid. */
static uint8_t ee_newest(uint8_t a, uint8_t b, uint8_t data_len)
{
    uint8_t va = ee_valid(a, data_len), vb = ee_valid(b, data_len);
    uint8_t sa = hal_eeprom_read(a), sb = hal_eeprom_read(b);
    if (va && vb)
        return (sb != sa && (uint8_t)(sb - sa) < 128u) ? b : a;
    if (va)
        return a;
    if (vb)
        return b;
    return 0xFFu;
}

static uint8_t ee_slot;   /* slot being written */
static uint8_t ee_pos;
static uint16_t ee_acc;   /* running CRC of the slot being written */
static uint8_t ee_base;   /* scratch */

/* One byte of the record being written (only if it changed: ~4 ms and wear per write). */
static void ee_data(uint8_t value)
{
    uint8_t addr = (uint8_t)(ee_slot + ee_pos);
    if (hal_eeprom_read(addr) != value)
        hal_eeprom_write(addr, value);
    ee_acc = crc16_update(ee_acc, value);
    ee_pos++;
}

/* Start writing a record into the slot that does not hold the newest copy ``cur``,
 * with the next sequence number. Slot = [seq][data][CRC hi][CRC lo][commit]: the commit
 * byte is cleared first and set last, so a power cut at any write leaves this slot
 * invalid or complete and the other slot untouched: the old record or the new, never a mix. */
#define EE_BEGIN(a, b, cur, data_len)                                                       \
    do {                                                                                    \
        ee_slot = (cur) == (a) ? (b) : (a);                                                 \
        ee_base = (uint8_t)(ee_slot + (data_len) + 3u);                                     \
        if (hal_eeprom_read(ee_base) != 0u)                                                 \
            hal_eeprom_write(ee_base, 0u);                                                  \
        ee_pos = 0;                                                                         \
        ee_acc = CRC16_INIT;                                                                \
        ee_data((cur) == 0xFFu ? 0u : (uint8_t)(hal_eeprom_read(cur) + 1u));                \
    } while (0)

#define EE_FINISH()                                                                         \
    do {                                                                                    \
        uint16_t crc_ = ee_acc;                                                             \
        ee_data((uint8_t)(crc_ >> 8));                                                      \
        ee_data((uint8_t)(crc_ & 0xFFu));                                                   \
        ee_data(EE_COMMIT);                                                                 \
    } while (0)

static void pairing_load(void)
{
    uint8_t base = ee_newest(EE_PAIR_A, EE_PAIR_B, EE_PAIR_DATA);
    pair_base = base;
    paired = base != 0xFFu;
    if (!paired)
        return; /* erased (or never paired): no code, no key, no factory default */
    code = (uint16_t)(((uint16_t)hal_eeprom_read((uint8_t)(base + 1u)) << 8) | hal_eeprom_read((uint8_t)(base + 2u)));
}

/* New pairing record with ``code``; the key comes from rx_buf[2..17] (PAIR) or,
 * with from_rx = 0, from the current record (SET_CODE). */
static void pairing_save(uint8_t from_rx)
{
    uint8_t i, old = pair_base;
    EE_BEGIN(EE_PAIR_A, EE_PAIR_B, old, EE_PAIR_DATA);
    ee_data((uint8_t)(code >> 8));
    ee_data((uint8_t)(code & 0xFFu));
    for (i = 0; i < BOARD_KEY_LEN; i++)
        ee_data(from_rx ? rx_buf[2u + i] : hal_eeprom_read((uint8_t)(old + 3u + i)));
    EE_FINISH();
    pair_base = ee_slot;
    paired = 1;
}

static void fails_save(void)
{
    hal_eeprom_write(EE_FAIL_A, auth_fails);
    hal_eeprom_write((uint8_t)(EE_FAIL_A + 1u), (uint8_t)~auth_fails);
    hal_eeprom_write(EE_FAIL_B, auth_fails);
    hal_eeprom_write((uint8_t)(EE_FAIL_B + 1u), (uint8_t)~auth_fails);
}

static void fails_load(void)
{
    /* The larger valid copy: a torn write never forgives a failure. */
    uint8_t a = hal_eeprom_read(EE_FAIL_A), b = hal_eeprom_read(EE_FAIL_B);
    uint8_t na = hal_eeprom_read((uint8_t)(EE_FAIL_A + 1u)), nb = hal_eeprom_read((uint8_t)(EE_FAIL_B + 1u));
    uint8_t va = (uint8_t)(a ^ na) == 0xFFu;
    uint8_t vb = (uint8_t)(b ^ nb) == 0xFFu;
    auth_fails = 0;
    if (va)
        auth_fails = a;
    if (vb && b > auth_fails)
        auth_fails = b;
    if (!va && !vb && paired && (a & b & na & nb) != 0xFFu)
        auth_fails = BOARD_FREE_FAILS; /* both copies broken (not erased): start locked */
}

static void start_lockout(void)
{
    uint8_t shift;
    if (auth_fails < BOARD_FREE_FAILS) {
        lockout_s = 0;
        return;
    }
    shift = (uint8_t)(auth_fails - BOARD_FREE_FAILS);
    if (shift > BOARD_LOCKOUT_MAX_SHIFT)
        shift = BOARD_LOCKOUT_MAX_SHIFT;
    lockout_s = (uint16_t)(BOARD_LOCKOUT_S << shift);
}

static uint8_t boot_base;

static void boot_save(void)
{
    EE_BEGIN(EE_BOOT_A, EE_BOOT_B, boot_base, EE_BOOT_DATA);
    ee_data((uint8_t)(boot_count >> 8));
    ee_data((uint8_t)(boot_count & 0xFFu));
    EE_FINISH();
    boot_base = ee_slot;
}

static void boot_next(void)
{
    /* A new boot counter before any nonce of this boot is given out: nonces never repeat. */
    uint8_t base = ee_newest(EE_BOOT_A, EE_BOOT_B, EE_BOOT_DATA);
    boot_base = base;
    boot_count = 0;
    if (base != 0xFFu)
        boot_count = (uint16_t)(((uint16_t)hal_eeprom_read((uint8_t)(base + 1u)) << 8) |
                                hal_eeprom_read((uint8_t)(base + 2u)));
    boot_count++;
    boot_save();
    challenge_count = 0;
}

/* a macro, not a function: it is reached 6 calls deep (PIC16 stack: 8) */
#define sched_level(i) hal_eeprom_read((uint8_t)(sched_base + 7u + (i)))

static void sched_load(void)
{
    uint8_t base = ee_newest(EE_SCHED_A, EE_SCHED_B, EE_SCHED_DATA), i, n;
    sched_count = 0;
    sched_start = 0;
    sched_base = base;
    if (base == 0xFFu)
        return;
    n = hal_eeprom_read((uint8_t)(base + 6u));
    if (n > BOARD_MAX_HOURS)
        return;
    for (i = 0; i < 4u; i++)
        sched_start = (sched_start << 8) | hal_eeprom_read((uint8_t)(base + 1u + i));
    sched_hour = hal_eeprom_read((uint8_t)(base + 5u));
    sched_count = n;
}

/* New schedule record from ``start`` (hour of day ``hour``) with ``count`` levels: from
 * rx_buf[1..] when set_at = 0xFF (LOAD), else the current levels with hour ``set_at`` = rx_buf[0]. */
static void sched_save(uint32_t start, uint8_t hour, uint8_t count, uint8_t set_at)
{
    uint8_t i, v, old = sched_base, old_count = sched_count;
    EE_BEGIN(EE_SCHED_A, EE_SCHED_B, old, EE_SCHED_DATA);
    ee_data((uint8_t)(start >> 24));
    ee_data((uint8_t)(start >> 16));
    ee_data((uint8_t)(start >> 8));
    ee_data((uint8_t)start);
    ee_data(hour);
    ee_data(count);
    for (i = 0; i < BOARD_MAX_HOURS; i++) {
        v = 0;
        if (set_at == 0xFFu) {
            if (i < count)
                v = rx_buf[1u + i];
        } else if (i == set_at) {
            v = rx_buf[0];
        } else if (old != 0xFFu && i < old_count && i < count) {
            v = hal_eeprom_read((uint8_t)(old + 7u + i));
        }
        ee_data(v);
    }
    EE_FINISH();
    sched_base = ee_slot;
    sched_start = start;
    sched_hour = hour;
    sched_count = count;
}

#ifndef __SDCC
uint8_t board_eeprom_paired(void)
{
    return ee_newest(EE_PAIR_A, EE_PAIR_B, EE_PAIR_DATA) != 0xFFu;
}

void board_program_pairing(uint16_t new_code, const uint8_t *new_key)
{
    uint8_t i;
    code = new_code;
    for (i = 0; i < BOARD_KEY_LEN; i++)
        rx_buf[2u + i] = new_key[i];
    pair_base = ee_newest(EE_PAIR_A, EE_PAIR_B, EE_PAIR_DATA);
    pairing_save(1);
}
#endif

/* ---- schedule position ---- */

/* Hours since levels[0] began (negative: the plan starts later), clamped to -128..127+. */
static int16_t sched_pos(void)
{
    int32_t d = (int32_t)(now_hour - sched_start);
    if (d < -255)
        return -255;
    if (d > 255)
        return 255;
    return (int16_t)d;
}

static uint8_t hours_left(void)
{
    int16_t p;
    if (!clock_set || !sched_count)
        return 0;
    p = sched_pos();
    if (p < 0)
        return sched_count;
    if (p >= (int16_t)sched_count)
        return 0;
    return (uint8_t)(sched_count - (uint8_t)p);
}

static uint8_t waiting(void)
{
    return clock_set && sched_count && sched_pos() < 0;
}

static uint8_t scheduled_level(void)
{
    int16_t p;
    if (!clock_set)
        return 0;
    p = sched_pos();
    if (p >= 0 && p < (int16_t)sched_count)
        return sched_level((uint8_t)p);
    return 0;
}

void board_led_pattern(uint8_t level)
{
    /* Bar graph: LED1..LEDn lit; bits 0..7 of board_leds[0] = LED1..8, of [1] = LED9..16,
     * bits 0..3 of [2] = LED17..20. The HAL maps them to pins (PIC: hal/pic16f877a/main.c). */
    uint8_t i;
    uint8_t vb = 0, vd = 0, va = 0;
    for (i = 0; i < level && i < BOARD_MAX_LEVEL; i++) {
        if (i < 8u)
            vb = (uint8_t)((vb << 1) | 1u);
        else if (i < 16u)
            vd = (uint8_t)((vd << 1) | 1u);
        else
            va = (uint8_t)((va << 1) | 1u);
    }
    board_leds[0] = vb;
    board_leds[1] = vd;
    board_leds[2] = va;
}

uint8_t board_output_level(void)
{
    return mode == MODE_OPTIMIZED ? scheduled_level() : 0u;
}

static void go_default(uint8_t reason)
{
    mode = MODE_DEFAULT;
    why = reason;
}

void board_watchdog_reset(void)
{
    go_default(WHY_WATCHDOG);
}

static uint16_t minutes_s(uint8_t m)
{
    return (uint16_t)(((uint16_t)m << 6) - ((uint16_t)m << 2)); /* m * 60 without a multiply routine */
}

static void update_outputs(void)
{
    uint8_t level, active;
    uint16_t target;
    /* Fail-safe first: an optimized board whose plan has run out lets go. */
    if (mode == MODE_OPTIMIZED && hours_left() == 0u)
        go_default(WHY_SCHEDULE_END);
    level = board_output_level();
    /* Waiting for a plan that starts later: the AC stays on its thermostat until then. */
    active = mode == MODE_OPTIMIZED && !waiting();
    if (active && !engaged) {
        /* Taking over: the thermostat may have stopped the compressor just now. */
        engaged = 1;
        comp_on = 0;
        comp_s = 0;
    } else if (!active && engaged) {
        /* Handing back only when the compressor has run its minimum on time (the thermostat
         * may stop it) or been off its minimum off time (the thermostat may start it). */
        if (out_mode == OUT_PWM || (comp_on ? comp_s >= min_on_s : comp_s >= min_off_s)) {
            engaged = 0;
            comp_on = 0;
            comp_s = 0;
        }
    }
    if (engaged && out_mode == OUT_RELAY) {
        /* level n = n * 3 min of compressor time in the hour, at its start, every run at
         * least min_on long and every pause at least min_off long. */
        target = (uint16_t)(((uint16_t)level << 7) + ((uint16_t)level << 5) + ((uint16_t)level << 4) +
                            ((uint16_t)level << 2)); /* level * 180 s */
        if (comp_on) {
            if (hour_on_s >= target && comp_s >= min_on_s) {
                comp_on = 0;
                comp_s = 0;
            }
        } else if (active && target > hour_on_s && (uint16_t)(target - hour_on_s) >= min_on_s &&
                   comp_s >= min_off_s) {
            comp_on = 1;
            comp_s = 0;
        }
    }
    board_led_pattern(level);
    hal_outputs(board_leds[0], board_leds[1], board_leds[2], engaged, comp_on,
                (engaged && out_mode == OUT_PWM) ? level : 0u);
}

static void settings_load(void)
{
    uint8_t base = ee_newest(EE_SET_A, EE_SET_B, EE_SET_DATA), on = BOARD_MIN_ON_MIN, off = BOARD_MIN_OFF_MIN;
    set_base = base;
    out_mode = OUT_RELAY;
    if (base != 0xFFu) {
        out_mode = hal_eeprom_read((uint8_t)(base + 1u));
        on = hal_eeprom_read((uint8_t)(base + 2u));
        off = hal_eeprom_read((uint8_t)(base + 3u));
    }
    min_on_m = on;
    min_off_m = off;
    min_on_s = minutes_s(on);
    min_off_s = minutes_s(off);
    room_limit = base == 0xFFu ? 0u : (uint16_t)(((uint16_t)hal_eeprom_read((uint8_t)(base + 4u)) << 8) |
                                                  hal_eeprom_read((uint8_t)(base + 5u)));
}

static uint8_t cmd_set_actuation(void)
{
    if (rx_buf[0] > OUT_PWM || rx_buf[1] == 0u || rx_buf[1] > BOARD_MAX_MIN_TIME || rx_buf[2] == 0u ||
        rx_buf[2] > BOARD_MAX_MIN_TIME || rx_buf[3] > 3u)
        return ERR_BAD_VALUE;
    EE_BEGIN(EE_SET_A, EE_SET_B, set_base, EE_SET_DATA);
    ee_data(rx_buf[0]);
    ee_data(rx_buf[1]);
    ee_data(rx_buf[2]);
    ee_data(rx_buf[3]);
    ee_data(rx_buf[4]);
    EE_FINISH();
    set_base = ee_slot;
    room_limit = (uint16_t)(((uint16_t)rx_buf[3] << 8) | rx_buf[4]);
    out_mode = rx_buf[0];
    min_on_m = rx_buf[1];
    min_off_m = rx_buf[2];
    min_on_s = minutes_s(rx_buf[1]);
    min_off_s = minutes_s(rx_buf[2]);
    return ERR_NONE;
}

/* One byte of the STATUS reply, computed when sent: no 34-byte buffer in the PIC's RAM. */
uint8_t board_status_byte(uint8_t i)
{
    int16_t p;
    switch (i) {
    case ST_PROTO: return BOARD_PROTO_VERSION;
    case ST_FW_MAJOR: return BOARD_FW_MAJOR;
    case ST_FW_MINOR: return BOARD_FW_MINOR;
    case ST_MODE: return mode;
    case ST_WHY: return why;
    case ST_FLAGS:
        return (uint8_t)((paired ? 1u : 0u) | (sched_count ? 2u : 0u) | (lockout_s ? 4u : 0u) |
                         (seq_valid ? 8u : 0u) | (waiting() ? 16u : 0u) | (clock_set ? 32u : 0u));
    case ST_HOUR: return clock_h;
    case ST_MINUTE: return clock_m;
    case ST_SECOND: return clock_s;
    case ST_INDEX:
        p = sched_pos();
        return (clock_set && sched_count && p > 0) ? (uint8_t)p : 0u;
    case ST_HOURS_LEFT: return hours_left();
    case ST_LEVEL: return scheduled_level();
    case ST_OUTPUT: return board_output_level();
    case ST_LAST_ERROR: return last_error;
    case ST_TIMEOUT_MIN: return timeout_min;
    case ST_START_HOUR: return sched_hour;
    case ST_COUNT: return sched_count;
    case ST_LAST_SEQ: return last_seq;
    case ST_LINK_ERRORS: return (uint8_t)(link_errors >> 8);
    case ST_LINK_ERRORS + 1: return (uint8_t)(link_errors & 0xFFu);
    case ST_AUTH_FAILS: return auth_fails;
    case ST_LOCKOUT_S: return (uint8_t)(lockout_s >> 8);
    case ST_LOCKOUT_S + 1: return (uint8_t)(lockout_s & 0xFFu);
    case ST_ACT: return (uint8_t)((comp_on ? 1u : 0u) | (engaged ? 2u : 0u) | (out_mode == OUT_PWM ? 4u : 0u));
    case ST_ON_S: return (uint8_t)(hour_on_s >> 8);
    case ST_ON_S + 1: return (uint8_t)(hour_on_s & 0xFFu);
    case ST_LAST_ON_S: return (uint8_t)(last_on_s >> 8);
    case ST_LAST_ON_S + 1: return (uint8_t)(last_on_s & 0xFFu);
    case ST_ROOM_ADC: return (uint8_t)(room_adc >> 8);
    case ST_ROOM_ADC + 1: return (uint8_t)(room_adc & 0xFFu);
    case ST_MIN_ON_MIN: return min_on_m;
    case ST_MIN_OFF_MIN: return min_off_m;
    case ST_ROOM_LIMIT: return (uint8_t)(room_limit >> 8);
    default: return (uint8_t)(room_limit & 0xFFu); /* ST_ROOM_LIMIT + 1 */
    }
}

#ifndef __SDCC
uint8_t board_st[STATUS_LEN];

void board_status(void)
{
    uint8_t i;
    for (i = 0; i < STATUS_LEN; i++)
        board_st[i] = board_status_byte(i);
}
#endif

void board_init(void)
{
    rx_state = RX_HUNT;
    rx_idle = 0;
    rx_ready = 0;
    seq_valid = 0;
    last_seq = 0;
    nonce_live = 0;
    clock_set = 0;
    now_hour = 0;
    clock_h = 0;
    clock_m = 0;
    clock_s = 0;
    timeout_min = BOARD_DEFAULT_TIMEOUT_MIN;
    idle_s = 0;
    idle_min = 0;
    last_error = ERR_NONE;
    link_errors = 0;
    go_default(WHY_POWER_ON);
    engaged = 0;     /* the relay drops at reset (and its pull-down holds it during the PWRT) */
    comp_on = 0;
    comp_s = 0;
    hour_on_s = 0;
    last_on_s = 0;
    pwm_frac = 0;
    room_hot_s = 0;
    room_adc = 0;
    settings_load();
    pairing_load();
    fails_load();
    start_lockout(); /* a reset restarts the delay, it does not end it */
    boot_next();
    sched_load();    /* kept, but placed only once TIME tells the board the date */
    update_outputs();
}

/* ---- transmitter ---- */

static void tx_byte(uint8_t byte)
{
    tx_crc = crc16_update(tx_crc, byte);
    hal_uart_send(byte);
}

static void tx_begin(uint8_t type, uint8_t len)
{
    hal_uart_send(BOARD_SYNC1);
    hal_uart_send(BOARD_SYNC2);
    tx_crc = CRC16_INIT;
    tx_byte(len);
    tx_byte((uint8_t)~len);
    tx_byte(rx_seq);
    tx_byte(type);
}

static void tx_end(void)
{
    uint16_t crc = tx_crc;
    hal_uart_send((uint8_t)(crc >> 8));
    hal_uart_send((uint8_t)(crc & 0xFFu));
}

static void reply_short(uint8_t type, uint8_t reason)
{
    if (type & 0x40u) {
        tx_begin(type, 1);
        tx_byte(reason);
    } else {
        tx_begin(type, 0);
    }
    tx_end();
}

/* ---- commands (rx_len = argument bytes here, the MAC already checked and cut) ---- */

static uint8_t cmd_load(void)
{
    uint8_t i, count;
    if (rx_len < 2u || rx_len > 1u + BOARD_MAX_HOURS)
        return ERR_BAD_LENGTH;
    if (!clock_set)
        return ERR_NO_CLOCK; /* "hours from now" means nothing yet: the PC syncs the clock and retries */
    count = (uint8_t)(rx_len - 1u);
    if (rx_buf[0] > 23u)
        return ERR_BAD_VALUE;
    for (i = 0; i < count; i++)
        if (rx_buf[1u + i] > BOARD_MAX_LEVEL)
            return ERR_BAD_VALUE;
    /* Validated as a whole before anything is touched: all or nothing.
     * rx_buf[0] = hours from the board's current hour until levels[0] begins:
     * "start at 15:00" sent at 14:30 is 1, never "23 hours ago". */
    i = (uint8_t)(clock_h + rx_buf[0]);
    sched_save(now_hour + rx_buf[0], i >= 24u ? (uint8_t)(i - 24u) : i, count, 0xFFu);
    /* Only an authenticated schedule push proves the PC is alive. */
    idle_s = 0;
    idle_min = 0;
    return ERR_NONE;
}

static uint8_t cmd_set_level(void)
{
    if (rx_buf[0] > BOARD_MAX_LEVEL)
        return ERR_BAD_VALUE;
    if (!clock_set)
        return ERR_NO_CLOCK;
    if (hours_left() == 0u || waiting())
        sched_save(now_hour, clock_h, 1, 0);
    else
        sched_save(sched_start, sched_hour, sched_count, (uint8_t)sched_pos());
    mode = MODE_OPTIMIZED;
    why = WHY_NONE;
    return ERR_NONE;
}

static uint8_t cmd_set_mode(void)
{
    if (rx_buf[0] == MODE_DEFAULT) {
        go_default(WHY_COMMAND);
        return ERR_NONE;
    }
    if (rx_buf[0] != MODE_OPTIMIZED)
        return ERR_BAD_VALUE;
    if (!clock_set)
        return ERR_NO_CLOCK;
    if (hours_left() == 0u)
        return ERR_NO_SCHEDULE;
    mode = MODE_OPTIMIZED;
    why = WHY_NONE;
    return ERR_NONE;
}

static uint8_t cmd_time(void)
{
    /* day u16 (days since 2000-01-01), hour, minute, second. The schedule's place
     * follows from the date and hour, so a correction either way is exact. */
    uint16_t day = (uint16_t)(((uint16_t)rx_buf[0] << 8) | rx_buf[1]);
    if (rx_buf[2] > 23u || rx_buf[3] > 59u || rx_buf[4] > 59u)
        return ERR_BAD_VALUE;
    now_hour = (((uint32_t)day << 4) + ((uint32_t)day << 3)) + rx_buf[2]; /* day * 24, no multiply routine */
    clock_h = rx_buf[2];
    clock_m = rx_buf[3];
    clock_s = rx_buf[4];
    clock_set = 1;
    return ERR_NONE;
}

static uint8_t cmd_set_code(void)
{
    /* The new code travels XOR-ed with E_K(nonce | "CODE"): never in clear. */
    uint8_t j;
    for (j = 0; j < 4u; j++)
        xb[j] = nonce_b[j];
    xb[4] = 'C';
    xb[5] = 'O';
    xb[6] = 'D';
    xb[7] = 'E';
    xtea_block();
    code = (uint16_t)(((uint16_t)(rx_buf[0] ^ xb[0]) << 8) | (uint8_t)(rx_buf[1] ^ xb[1]));
    pairing_save(0);
    return ERR_NONE;
}

/* Argument bytes (without the MAC) of the authenticated commands, VARIABLE_LEN for LOAD. */
static uint8_t arg_len(uint8_t type)
{
    switch (type) {
    case CMD_LOGIN: return 0;
    case CMD_SET_CODE: return 2;
    case CMD_LOAD: return VARIABLE_LEN;
    case CMD_SET_LEVEL: return 1;
    case CMD_SET_MODE: return 1;
    case CMD_TIME: return 5;
    case CMD_SET_TIMEOUT: return 1;
    case CMD_SET_ACTUATION: return 5;
    default: return 0xFEu; /* not an authenticated command */
    }
}

static uint8_t cmd_pair(void)
{
    if (rx_len != 2u + BOARD_KEY_LEN)
        return ERR_BAD_LENGTH;
    if (paired)
        return ERR_PAIRED; /* once; re-pairing means erasing the EEPROM with a programmer */
    code = (uint16_t)(((uint16_t)rx_buf[0] << 8) | rx_buf[1]);
    pairing_save(1);
    auth_fails = 0;
    fails_save();
    return ERR_NONE;
}

/* Called by the HAL main loop after each received byte (one call level less than
 * handling the frame inside board_rx_byte: the PIC16 stack has 8). */
void board_poll(void)
{
    uint8_t i, reason, ahead, want, args;

    if (!rx_ready)
        return;
    rx_ready = 0;

    if (rx_type == CMD_STATUS || rx_type == CMD_READ || rx_type == CMD_CHALLENGE) {
        /* Read-only: answered every time, no sequence check, no effect on the link timeout. */
        if (rx_len != 0u) {
            reply_short((uint8_t)(rx_type | REPLY_NAK), ERR_BAD_LENGTH);
            return;
        }
        if (rx_type == CMD_STATUS) {
            tx_begin(CMD_STATUS | REPLY_ACK, STATUS_LEN);
            for (i = 0; i < STATUS_LEN; i++)
                tx_byte(board_status_byte(i));
        } else if (rx_type == CMD_READ) {
            tx_begin(CMD_READ | REPLY_ACK, (uint8_t)(2u + sched_count));
            tx_byte(sched_hour);
            tx_byte(sched_count);
            for (i = 0; i < sched_count; i++)
                tx_byte(sched_level(i));
        } else {
            if (!nonce_live) {
                /* A retried CHALLENGE gets the same nonce until one command uses it. */
                if (++challenge_count == 0u) {
                    boot_count++;
                    boot_save();
                }
                nonce_b[0] = (uint8_t)(boot_count >> 8);
                nonce_b[1] = (uint8_t)(boot_count & 0xFFu);
                nonce_b[2] = (uint8_t)(challenge_count >> 8);
                nonce_b[3] = (uint8_t)(challenge_count & 0xFFu);
                nonce_live = 1;
            }
            tx_begin(CMD_CHALLENGE | REPLY_ACK, 4);
            for (i = 0; i < 4u; i++)
                tx_byte(nonce_b[i]);
        }
        tx_end();
        return;
    }

    if (seq_valid && rx_seq == last_seq) {
        if (rx_crc == last_crc) {
            /* A retry of a frame already applied: repeat the answer, apply nothing. */
            reply_short(last_reply, last_reason);
        } else {
            reply_short((uint8_t)(rx_type | REPLY_NAK), ERR_STALE_SEQ);
        }
        return;
    }
    ahead = (uint8_t)(rx_seq - last_seq);
    if (seq_valid && ahead >= 128u) {
        /* Older than the last applied frame: a replay. */
        reply_short((uint8_t)(rx_type | REPLY_NAK), ERR_STALE_SEQ);
        return;
    }

    /* Authenticated commands: [args][MAC 4]. Fixed argument length per command. */
    want = arg_len(rx_type);
    args = (uint8_t)(rx_len - BOARD_MAC_LEN);
    if (rx_type == CMD_PAIR)
        reason = cmd_pair();
    else if (want == 0xFEu)
        reason = ERR_UNKNOWN_COMMAND;
    else if (rx_len < BOARD_MAC_LEN || (want != VARIABLE_LEN && args != want))
        reason = ERR_BAD_LENGTH;
    else if (!paired)
        reason = ERR_NOT_PAIRED;
    else if (lockout_s)
        reason = ERR_LOCKED_OUT;
    else if (!nonce_live)
        reason = ERR_NO_CHALLENGE;
    else {
        nonce_live = 0; /* one command per challenge, right or wrong */
        /* Count the attempt as failed *before* checking it: cutting the power once the
         * answer is known cannot erase a failure. A good MAC clears the count again. */
        if (auth_fails != 0xFFu)
            auth_fails++;
        fails_save();
        if (!mac_ok(args)) {
            start_lockout();
            reason = ERR_AUTH;
        } else {
            auth_fails = 0;
            fails_save();
            rx_len = args;
#ifdef BOARD_TEST_HOOKS
            board_test_applied(rx_type, rx_seq, rx_buf, args); /* the fuzz harness watches this */
#endif
            switch (rx_type) {
            case CMD_SET_CODE:
                reason = cmd_set_code();
                break;
            case CMD_LOAD:
                reason = cmd_load();
                break;
            case CMD_SET_LEVEL:
                reason = cmd_set_level();
                break;
            case CMD_SET_MODE:
                reason = cmd_set_mode();
                break;
            case CMD_TIME:
                reason = cmd_time();
                break;
            case CMD_SET_ACTUATION:
                reason = cmd_set_actuation();
                break;
            case CMD_SET_TIMEOUT:
                reason = ERR_NONE;
                if (rx_buf[0] == 0u)
                    reason = ERR_BAD_VALUE;
                else
                    timeout_min = rx_buf[0];
                break;
            default: /* CMD_LOGIN: the MAC was the point */
                reason = ERR_NONE;
                break;
            }
        }
    }
    seq_valid = 1;
    last_seq = rx_seq;
    last_crc = rx_crc;
    last_reason = reason;
    last_reply = (uint8_t)(rx_type | (reason ? REPLY_NAK : REPLY_ACK));
    if (reason)
        last_error = reason;
    update_outputs();
    reply_short(last_reply, reason);
}

void board_rx_byte(uint8_t byte)
{
    rx_idle = 0;
    switch (rx_state) {
    case RX_HUNT:
        if (byte == BOARD_SYNC1)
            rx_state = RX_SYNC2;
        break;
    case RX_SYNC2:
        if (byte == BOARD_SYNC2)
            rx_state = RX_LEN;
        else if (byte != BOARD_SYNC1)
            rx_state = RX_HUNT;
        break;
    case RX_LEN:
        if (byte > BOARD_MAX_PAYLOAD) {
            note_error(ERR_TOO_LONG);
            rx_state = byte == BOARD_SYNC1 ? RX_SYNC2 : RX_HUNT;
            break;
        }
        rx_len = byte;
        rx_crc = crc16_update(CRC16_INIT, byte);
        rx_state = RX_NLEN;
        break;
    case RX_NLEN:
        /* LEN and its complement: a slipped byte cannot reframe a valid command. */
        if ((uint8_t)(byte ^ rx_len) != 0xFFu) {
            note_error(ERR_LEN_CHECK);
            rx_state = byte == BOARD_SYNC1 ? RX_SYNC2 : RX_HUNT;
            break;
        }
        rx_crc = crc16_update(rx_crc, byte);
        rx_state = RX_SEQ;
        break;
    case RX_SEQ:
        rx_seq = byte;
        rx_crc = crc16_update(rx_crc, byte);
        rx_state = RX_TYPE;
        break;
    case RX_TYPE:
        rx_type = byte;
        rx_crc = crc16_update(rx_crc, byte);
        rx_pos = 0;
        rx_state = rx_len ? RX_PAYLOAD : RX_CRC1;
        break;
    case RX_PAYLOAD:
        rx_buf[rx_pos++] = byte;
        rx_crc = crc16_update(rx_crc, byte);
        if (rx_pos == rx_len)
            rx_state = RX_CRC1;
        break;
    case RX_CRC1:
        rx_crc_hi = byte;
        rx_state = RX_CRC2;
        break;
    default: /* RX_CRC2 */
        rx_state = RX_HUNT;
        if (rx_crc_hi == (uint8_t)(rx_crc >> 8) && byte == (uint8_t)(rx_crc & 0xFFu))
            rx_ready = 1;
        else
            note_error(ERR_CRC);
        break;
    }
}

void board_tick_10ms(void)
{
    if (rx_state != RX_HUNT && rx_state != RX_SYNC2) {
        if (++rx_idle >= BOARD_FRAME_GAP_TICKS) {
            /* Truncated frame: drop it rather than glue the next one onto it. */
            rx_state = RX_HUNT;
            rx_idle = 0;
            note_error(ERR_FRAME_TIMEOUT);
        }
    } else if (rx_state == RX_SYNC2 && ++rx_idle >= BOARD_FRAME_GAP_TICKS) {
        rx_state = RX_HUNT;
    }
}

void board_tick_second(void)
{
    /* the second that just ended, with the outputs it had */
    if (comp_s != 0xFFFFu)
        comp_s++;
    if (engaged) {
        if (out_mode == OUT_PWM) {
            pwm_frac = (uint8_t)(pwm_frac + board_output_level());
            if (pwm_frac >= BOARD_MAX_LEVEL) {
                pwm_frac = (uint8_t)(pwm_frac - BOARD_MAX_LEVEL);
                hour_on_s++;
            }
        } else if (comp_on) {
            hour_on_s++;
        }
    }
    if (lockout_s)
        lockout_s--;
    if (++clock_s >= 60u) {
        clock_s = 0;
        if (++clock_m >= 60u) {
            clock_m = 0;
            if (++clock_h >= 24u)
                clock_h = 0;
            now_hour++;
            last_on_s = hour_on_s;
            hour_on_s = 0;
        }
    }
    if (++idle_s >= 60u) {
        idle_s = 0;
        if (idle_min != 0xFFu)
            idle_min++;
    }
    if (idle_min >= timeout_min && mode == MODE_OPTIMIZED)
        go_default(WHY_LINK_TIMEOUT);
    /* The room got too warm for the plan: the AC's own thermostat takes over again. */
    room_adc = hal_room_adc();
    if (room_adc < BOARD_NO_SENSOR_ADC)
        room_adc = 0;
    if (room_limit && room_adc >= room_limit && mode == MODE_OPTIMIZED) {
        if (++room_hot_s >= BOARD_ROOM_HOT_S)
            go_default(WHY_ROOM_HOT);
    } else {
        room_hot_s = 0;
    }
    update_outputs();
}
