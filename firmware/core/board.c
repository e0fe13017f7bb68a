/* Board core. Everything the PIC and the host build share lives here; the
 * HALs only move bytes and pins. */
#include "board.h"
#include "crc16.h"
#include "hal.h"

#define RX_HUNT 0u
#define RX_SYNC2 1u
#define RX_LEN 2u
#define RX_SEQ 3u
#define RX_TYPE 4u
#define RX_PAYLOAD 5u
#define RX_CRC1 6u
#define RX_CRC2 7u

#define EE_CODE_HI 0u
#define EE_CODE_LO 1u
#define EE_CODE_CHECK 2u
#define EE_CHECK_SALT 0xA5u

/* receiver */
static uint8_t rx_state;
static uint8_t rx_len;
static uint8_t rx_pos;
static uint8_t rx_seq;
static uint8_t rx_type;
static uint8_t rx_idle;
static uint8_t rx_crc_hi;
static uint16_t rx_crc;
static uint8_t rx_buf[BOARD_MAX_PAYLOAD];

/* transmitter */
static uint16_t tx_crc;

/* replay protection: outcome of the last sequenced frame */
static uint8_t seq_valid;
static uint8_t last_seq;
static uint16_t last_crc;
static uint8_t last_reply;
static uint8_t last_reason;

/* session */
static uint16_t code;
static uint8_t logged_in;
static uint8_t wrong_codes;
static uint8_t lockout_s;

/* schedule and clock */
static uint8_t sched[BOARD_MAX_HOURS];
static uint8_t sched_start;
static uint8_t sched_count;
static uint8_t sched_index;
static uint8_t sched_wait; /* whole hours until levels[0] begins (a plan loaded ahead of time) */
static uint8_t clock_h;
static uint8_t clock_m;
static uint8_t clock_s;

/* mode and fail-safe */
static uint8_t mode;
static uint8_t why;
static uint8_t timeout_min;
static uint8_t idle_s;
static uint8_t idle_min;
static uint8_t last_error;
static uint16_t link_errors;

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

static uint8_t hours_left(void)
{
    if (sched_index >= sched_count)
        return 0;
    return (uint8_t)(sched_count - sched_index);
}

/* Globals rather than out-pointers: on pic14 every store through a pointer is a
 * library call, which costs far more code than a fixed address. */
uint8_t board_st[STATUS_LEN];
uint8_t board_leds[3];

void board_led_pattern(uint8_t level)
{
    /* Bar graph: LED1..LEDn lit. LED1..8 = RB0..7, LED9..16 = RD0..7, LED17..20 = RA0..3. */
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

static uint8_t scheduled_level(void)
{
    if (!sched_wait && sched_index < sched_count)
        return sched[sched_index];
    return 0;
}

uint8_t board_output_level(void)
{
    return (mode == MODE_OPTIMIZED && !sched_wait) ? scheduled_level() : 0u;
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

static void update_outputs(void)
{
    /* Fail-safe first: an optimized board without a plan for this hour lets go. */
    if (mode == MODE_OPTIMIZED && hours_left() == 0u)
        go_default(WHY_SCHEDULE_END);
    board_led_pattern(board_output_level());
    /* Waiting for a plan that starts later: the AC stays on its thermostat until then. */
    hal_outputs(board_leds[0], board_leds[1], board_leds[2], (mode == MODE_OPTIMIZED && !sched_wait) ? 1u : 0u);
}

void board_status(void)
{
    board_st[ST_PROTO] = BOARD_PROTO_VERSION;
    board_st[ST_FW_MAJOR] = BOARD_FW_MAJOR;
    board_st[ST_FW_MINOR] = BOARD_FW_MINOR;
    board_st[ST_MODE] = mode;
    board_st[ST_WHY] = why;
    board_st[ST_FLAGS] = (uint8_t)((logged_in ? 1u : 0u) | (sched_count ? 2u : 0u) | (lockout_s ? 4u : 0u) |
                              (seq_valid ? 8u : 0u) | (sched_wait ? 16u : 0u));
    board_st[ST_HOUR] = clock_h;
    board_st[ST_MINUTE] = clock_m;
    board_st[ST_SECOND] = clock_s;
    board_st[ST_INDEX] = sched_index;
    board_st[ST_HOURS_LEFT] = hours_left();
    board_st[ST_LEVEL] = scheduled_level();
    board_st[ST_OUTPUT] = board_output_level();
    board_st[ST_LAST_ERROR] = last_error;
    board_st[ST_TIMEOUT_MIN] = timeout_min;
    board_st[ST_START_HOUR] = sched_start;
    board_st[ST_COUNT] = sched_count;
    board_st[ST_LAST_SEQ] = last_seq;
    board_st[ST_LINK_ERRORS] = (uint8_t)(link_errors >> 8);
    board_st[ST_LINK_ERRORS + 1] = (uint8_t)(link_errors & 0xFFu);
}

static void load_code(void)
{
    uint8_t hi = hal_eeprom_read(EE_CODE_HI);
    uint8_t lo = hal_eeprom_read(EE_CODE_LO);
    uint8_t check = hal_eeprom_read(EE_CODE_CHECK);
    if ((uint8_t)(hi ^ lo ^ EE_CHECK_SALT) == check) {
        code = (uint16_t)(((uint16_t)hi << 8) | lo);
    } else {
        /* Erased or torn EEPROM: fall back to the factory code and store it. */
        code = BOARD_FACTORY_CODE;
        hi = (uint8_t)(code >> 8);
        lo = (uint8_t)(code & 0xFFu);
        hal_eeprom_write(EE_CODE_HI, hi);
        hal_eeprom_write(EE_CODE_LO, lo);
        hal_eeprom_write(EE_CODE_CHECK, (uint8_t)(hi ^ lo ^ EE_CHECK_SALT));
    }
}

static void store_code(uint16_t value)
{
    uint8_t hi = (uint8_t)(value >> 8);
    uint8_t lo = (uint8_t)(value & 0xFFu);
    /* Invalidate first so a power cut mid-write leaves the factory code, never a mix. */
    hal_eeprom_write(EE_CODE_CHECK, (uint8_t)~(hal_eeprom_read(EE_CODE_HI) ^ hal_eeprom_read(EE_CODE_LO) ^ EE_CHECK_SALT));
    hal_eeprom_write(EE_CODE_HI, hi);
    hal_eeprom_write(EE_CODE_LO, lo);
    hal_eeprom_write(EE_CODE_CHECK, (uint8_t)(hi ^ lo ^ EE_CHECK_SALT));
    code = value;
}

void board_init(void)
{
    rx_state = RX_HUNT;
    rx_idle = 0;
    seq_valid = 0;
    last_seq = 0;
    logged_in = 0;
    wrong_codes = 0;
    lockout_s = 0;
    sched_start = 0;
    sched_count = 0;
    sched_index = 0;
    sched_wait = 0;
    clock_h = 0;
    clock_m = 0;
    clock_s = 0;
    timeout_min = BOARD_DEFAULT_TIMEOUT_MIN;
    idle_s = 0;
    idle_min = 0;
    last_error = ERR_NONE;
    link_errors = 0;
    go_default(WHY_POWER_ON);
    load_code();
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

/* ---- commands ---- */

static uint8_t hours_from(uint8_t from, uint8_t to)
{
    /* (to - from) mod 24 for hours of day 0..23 */
    return to >= from ? (uint8_t)(to - from) : (uint8_t)(to + 24u - from);
}

static uint8_t cmd_login(void)
{
    uint16_t given;
    if (rx_len != 2u)
        return ERR_BAD_LENGTH;
    if (lockout_s)
        return ERR_LOCKED_OUT;
    given = (uint16_t)(((uint16_t)rx_buf[0] << 8) | rx_buf[1]);
    if (given != code) {
        logged_in = 0;
        if (++wrong_codes >= BOARD_MAX_WRONG_CODES) {
            wrong_codes = 0;
            lockout_s = BOARD_LOCKOUT_S;
        }
        return ERR_WRONG_CODE;
    }
    wrong_codes = 0;
    logged_in = 1;
    return ERR_NONE;
}

static uint8_t cmd_load(void)
{
    uint8_t i, count;
    if (rx_len < 2u)
        return ERR_BAD_LENGTH;
    count = (uint8_t)(rx_len - 1u);
    if (rx_buf[0] > 23u)
        return ERR_BAD_VALUE;
    for (i = 0; i < count; i++)
        if (rx_buf[1u + i] > BOARD_MAX_LEVEL)
            return ERR_BAD_VALUE;
    /* Validated as a whole before anything is touched: all or nothing.
     * rx_buf[0] = hours from the board's current hour until levels[0] begins:
     * "start at 15:00" sent at 14:30 is 1, never "23 hours ago". */
    for (i = 0; i < count; i++)
        sched[i] = rx_buf[1u + i];
    sched_wait = rx_buf[0];
    sched_start = (uint8_t)(clock_h + sched_wait);
    if (sched_start >= 24u)
        sched_start = (uint8_t)(sched_start - 24u);
    sched_count = count;
    sched_index = 0;
    return ERR_NONE;
}

static uint8_t cmd_set_level(void)
{
    if (rx_len != 1u)
        return ERR_BAD_LENGTH;
    if (rx_buf[0] > BOARD_MAX_LEVEL)
        return ERR_BAD_VALUE;
    if (hours_left() == 0u || sched_wait) {
        sched_wait = 0;
        sched_start = clock_h;
        sched_count = 1;
        sched_index = 0;
    }
    sched[sched_index] = rx_buf[0];
    mode = MODE_OPTIMIZED;
    why = WHY_NONE;
    return ERR_NONE;
}

static uint8_t cmd_set_mode(void)
{
    if (rx_len != 1u)
        return ERR_BAD_LENGTH;
    if (rx_buf[0] == MODE_DEFAULT) {
        go_default(WHY_COMMAND);
        return ERR_NONE;
    }
    if (rx_buf[0] != MODE_OPTIMIZED)
        return ERR_BAD_VALUE;
    if (hours_left() == 0u)
        return ERR_NO_SCHEDULE;
    mode = MODE_OPTIMIZED;
    why = WHY_NONE;
    return ERR_NONE;
}

static uint8_t cmd_time(void)
{
    uint8_t ahead;
    int16_t pos; /* hours since levels[0] began; negative while waiting */
    if (rx_len != 3u)
        return ERR_BAD_LENGTH;
    if (rx_buf[0] > 23u || rx_buf[1] > 59u || rx_buf[2] > 59u)
        return ERR_BAD_VALUE;
    /* Move the schedule by the signed hour difference (-12..+11), so a clock
     * that ran a little fast or slow does not skip a day. */
    ahead = hours_from(clock_h, rx_buf[0]);
    pos = (int16_t)sched_index - (int16_t)sched_wait;
    if (ahead < 12u)
        pos += ahead;
    else
        pos -= (int16_t)(24u - ahead);
    if (pos < 0) {
        sched_wait = (uint8_t)(-pos);
        sched_index = 0;
    } else {
        sched_wait = 0;
        sched_index = pos > (int16_t)sched_count ? sched_count : (uint8_t)pos;
    }
    clock_h = rx_buf[0];
    clock_m = rx_buf[1];
    clock_s = rx_buf[2];
    return ERR_NONE;
}

static uint8_t run_sequenced(void)
{
    if (rx_type == CMD_LOGIN)
        return cmd_login();
    if (rx_type == CMD_LOGOUT) {
        logged_in = 0;
        return rx_len ? ERR_BAD_LENGTH : ERR_NONE;
    }
    if (rx_type > CMD_SET_TIMEOUT || rx_type == 0u)
        return ERR_UNKNOWN_COMMAND;
    if (!logged_in)
        return ERR_NOT_LOGGED_IN;
    switch (rx_type) {
    case CMD_SET_CODE:
        if (rx_len != 2u)
            return ERR_BAD_LENGTH;
        store_code((uint16_t)(((uint16_t)rx_buf[0] << 8) | rx_buf[1]));
        return ERR_NONE;
    case CMD_LOAD:
        return cmd_load();
    case CMD_SET_LEVEL:
        return cmd_set_level();
    case CMD_SET_MODE:
        return cmd_set_mode();
    case CMD_TIME:
        return cmd_time();
    case CMD_SET_TIMEOUT:
        if (rx_len != 1u)
            return ERR_BAD_LENGTH;
        if (rx_buf[0] == 0u)
            return ERR_BAD_VALUE;
        timeout_min = rx_buf[0];
        return ERR_NONE;
    default:
        return ERR_UNKNOWN_COMMAND;
    }
}

static void handle_frame(void)
{
    uint8_t i, reason, ahead;

    /* Any good frame proves the PC is alive. */
    idle_s = 0;
    idle_min = 0;

    if (rx_type == CMD_STATUS || rx_type == CMD_READ) {
        /* Read-only: answered every time, no sequence check. */
        if (rx_len != 0u) {
            reply_short((uint8_t)(rx_type | REPLY_NAK), ERR_BAD_LENGTH);
            return;
        }
        if (rx_type == CMD_STATUS) {
            board_status();
            tx_begin(CMD_STATUS | REPLY_ACK, STATUS_LEN);
            for (i = 0; i < STATUS_LEN; i++)
                tx_byte(board_st[i]);
        } else {
            tx_begin(CMD_READ | REPLY_ACK, (uint8_t)(2u + sched_count));
            tx_byte(sched_start);
            tx_byte(sched_count);
            for (i = 0; i < sched_count; i++)
                tx_byte(sched[i]);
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

    reason = run_sequenced();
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
            handle_frame();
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
    if (lockout_s)
        lockout_s--;
    if (++clock_s >= 60u) {
        clock_s = 0;
        if (++clock_m >= 60u) {
            clock_m = 0;
            if (++clock_h >= 24u)
                clock_h = 0;
            if (sched_wait)
                sched_wait--;
            else if (sched_index < sched_count)
                sched_index++;
        }
    }
    if (++idle_s >= 60u) {
        idle_s = 0;
        if (idle_min != 0xFFu)
            idle_min++;
    }
    if (idle_min >= timeout_min) {
        if (mode == MODE_OPTIMIZED)
            go_default(WHY_LINK_TIMEOUT);
        logged_in = 0; /* a silent PC must log in again */
    }
    update_outputs();
}
