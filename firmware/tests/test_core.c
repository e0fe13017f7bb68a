/* Host unit tests of the portable core with a recording HAL.
 * Exit status 0 = all passed; each failure prints file:line and the check. */
#include <stdio.h>
#include <string.h>

#include "../core/board.h"
#include "../core/crc16.h"
#include "../core/hal.h"

static uint8_t tx[512];
static size_t tx_len;
static uint8_t eeprom[256];
static uint8_t out_b, out_d, out_a, out_relay;
static int failures, checks;

#define CHECK(cond)                                                            \
    do {                                                                       \
        checks++;                                                              \
        if (!(cond)) {                                                         \
            failures++;                                                        \
            printf("%s:%d: FAILED: %s\n", __FILE__, __LINE__, #cond);          \
        }                                                                      \
    } while (0)

void hal_uart_send(uint8_t byte) { if (tx_len < sizeof tx) tx[tx_len++] = byte; }
uint8_t hal_eeprom_read(uint8_t addr) { return eeprom[addr]; }
void hal_eeprom_write(uint8_t addr, uint8_t value) { eeprom[addr] = value; }
void hal_outputs(uint8_t b, uint8_t d, uint8_t a, uint8_t relay)
{
    out_b = b; out_d = d; out_a = a; out_relay = relay;
}

static uint8_t seq = 1;

/* Build a request frame into buf, return its length. */
static size_t frame(uint8_t *buf, uint8_t s, uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint16_t crc = CRC16_INIT;
    size_t n = 0, i;
    buf[n++] = BOARD_SYNC1;
    buf[n++] = BOARD_SYNC2;
    buf[n++] = len;
    buf[n++] = s;
    buf[n++] = type;
    for (i = 0; i < len; i++)
        buf[n++] = payload[i];
    for (i = 2; i < n; i++)
        crc = crc16_update(crc, buf[i]);
    buf[n++] = (uint8_t)(crc >> 8);
    buf[n++] = (uint8_t)crc;
    return n;
}

static void feed(const uint8_t *buf, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        board_rx_byte(buf[i]);
}

/* Send a request with a fresh sequence number; return the reply type (0 = none). */
static uint8_t request(uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint8_t buf[80];
    size_t n = frame(buf, seq++, type, payload, len);
    tx_len = 0;
    feed(buf, n);
    return tx_len >= 7 ? tx[4] : 0;
}

static uint8_t nak_reason(void) { return tx[5]; }

static void login(uint16_t code)
{
    uint8_t p[2] = {(uint8_t)(code >> 8), (uint8_t)code};
    request(CMD_LOGIN, p, 2);
}

static void status(void)
{
    request(CMD_STATUS, NULL, 0);
}

#define ST(i) (tx[5 + (i)])

static void seconds(unsigned long n)
{
    while (n--)
        board_tick_second();
}

static void reset_board(void)
{
    memset(eeprom, 0xFF, sizeof eeprom);
    board_init();
}

static void test_crc(void)
{
    const char *s = "123456789";
    uint16_t crc = CRC16_INIT;
    while (*s)
        crc = crc16_update(crc, (uint8_t)*s++);
    CHECK(crc == 0x29B1); /* CRC-16/CCITT-FALSE check value, = binascii.crc_hqx(b"123456789", 0xFFFF) */
}

static void test_status_and_reply_crc(void)
{
    uint16_t crc = CRC16_INIT;
    size_t i;
    reset_board();
    status();
    CHECK(tx_len == 7u + STATUS_LEN);
    CHECK(tx[0] == BOARD_SYNC1 && tx[1] == BOARD_SYNC2 && tx[2] == STATUS_LEN);
    CHECK(tx[4] == (CMD_STATUS | REPLY_ACK));
    for (i = 2; i < tx_len - 2; i++)
        crc = crc16_update(crc, tx[i]);
    CHECK(tx[tx_len - 2] == (uint8_t)(crc >> 8) && tx[tx_len - 1] == (uint8_t)crc);
    CHECK(ST(ST_FW_MAJOR) == BOARD_FW_MAJOR);
    CHECK(ST(ST_MODE) == MODE_DEFAULT && ST(ST_WHY) == WHY_POWER_ON);
    CHECK(eeprom[0] == (BOARD_FACTORY_CODE >> 8) && eeprom[1] == (BOARD_FACTORY_CODE & 0xFF));
}

static void test_login_required_and_wrong_code(void)
{
    uint8_t sched[3] = {0, 5, 6};
    uint8_t one = MODE_OPTIMIZED;
    reset_board();
    CHECK(request(CMD_LOAD, sched, 3) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_NOT_LOGGED_IN);
    CHECK(request(CMD_SET_MODE, &one, 1) == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_NOT_LOGGED_IN);
    login(4321);
    CHECK(tx[4] == (CMD_LOGIN | REPLY_NAK) && nak_reason() == ERR_WRONG_CODE);
    CHECK(request(CMD_LOAD, sched, 3) == (CMD_LOAD | REPLY_NAK));
    login(BOARD_FACTORY_CODE);
    CHECK(tx[4] == (CMD_LOGIN | REPLY_ACK));
    CHECK(request(CMD_LOAD, sched, 3) == (CMD_LOAD | REPLY_ACK));
}

static void test_lockout(void)
{
    reset_board();
    login(1);
    login(2);
    login(3);
    login(BOARD_FACTORY_CODE);
    CHECK(tx[4] == (CMD_LOGIN | REPLY_NAK) && nak_reason() == ERR_LOCKED_OUT);
    seconds(BOARD_LOCKOUT_S);
    login(BOARD_FACTORY_CODE);
    CHECK(tx[4] == (CMD_LOGIN | REPLY_ACK));
}

static void test_schedule_leds_and_stepping(void)
{
    uint8_t time[3] = {10, 59, 58};
    uint8_t sched[4] = {0, 3, 12, 20}; /* starts this hour (10:00) */
    uint8_t opt = MODE_OPTIMIZED, minutes = 255;
    reset_board();
    login(BOARD_FACTORY_CODE);
    CHECK(request(CMD_SET_TIMEOUT, &minutes, 1) == (CMD_SET_TIMEOUT | REPLY_ACK));
    CHECK(request(CMD_TIME, time, 3) == (CMD_TIME | REPLY_ACK));
    CHECK(request(CMD_LOAD, sched, 4) == (CMD_LOAD | REPLY_ACK));
    CHECK(out_relay == 0 && out_b == 0); /* loading does not switch mode */
    CHECK(request(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_ACK));
    CHECK(out_relay == 1 && out_b == 0x07 && out_d == 0 && out_a == 0);
    seconds(2); /* 11:00:00 */
    CHECK(out_b == 0xFF && out_d == 0x0F && out_a == 0); /* 12 LEDs */
    status();
    CHECK(ST(ST_HOUR) == 11 && ST(ST_INDEX) == 1 && ST(ST_HOURS_LEFT) == 2 && ST(ST_OUTPUT) == 12);
    seconds(3600);
    CHECK(out_b == 0xFF && out_d == 0xFF && out_a == 0x0F); /* 20 LEDs */
    seconds(3600); /* schedule ran out: fail-safe */
    CHECK(out_relay == 0 && out_b == 0 && out_d == 0 && out_a == 0);
    status();
    CHECK(ST(ST_MODE) == MODE_DEFAULT && ST(ST_WHY) == WHY_SCHEDULE_END && ST(ST_HOURS_LEFT) == 0);
    CHECK(request(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_NO_SCHEDULE);
}

static void test_read_back_and_bad_values(void)
{
    uint8_t sched[26];
    uint8_t bad[3] = {0, 5, 21};
    uint8_t badhour[2] = {24, 1};
    int i;
    reset_board();
    login(BOARD_FACTORY_CODE);
    sched[0] = 0;
    for (i = 0; i < 25; i++)
        sched[1 + i] = (uint8_t)(i % 21);
    CHECK(request(CMD_LOAD, sched, 26) == (CMD_LOAD | REPLY_ACK));
    CHECK(request(CMD_LOAD, bad, 3) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_BAD_VALUE);
    CHECK(request(CMD_LOAD, badhour, 2) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_BAD_VALUE);
    CHECK(request(CMD_READ, NULL, 0) == (CMD_READ | REPLY_ACK));
    CHECK(tx[2] == 27 && tx[5] == 0 && tx[6] == 25 && memcmp(&tx[7], &sched[1], 25) == 0); /* last good kept */
}

static void test_bad_crc_truncation_and_replay(void)
{
    uint8_t buf[80], buf2[80];
    uint8_t sched[3] = {0, 4, 4};
    uint8_t lvl = 9;
    size_t n, n2;
    reset_board();
    login(BOARD_FACTORY_CODE);
    request(CMD_LOAD, sched, 3);
    /* bit flip in the payload: ignored, no reply, counted */
    n = frame(buf, seq++, CMD_SET_LEVEL, &lvl, 1);
    buf[5] ^= 0x08;
    tx_len = 0;
    feed(buf, n);
    CHECK(tx_len == 0);
    request(CMD_READ, NULL, 0);
    CHECK(tx[7] == 4);
    status();
    CHECK(ST(ST_LAST_ERROR) == ERR_CRC && ST(ST_LINK_ERRORS + 1) == 1);
    /* truncated frame then silence: parser resets, next frame is fine */
    n = frame(buf, seq++, CMD_SET_LEVEL, &lvl, 1);
    feed(buf, n - 3);
    board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms();
    CHECK(request(CMD_STATUS, NULL, 0) == (CMD_STATUS | REPLY_ACK) && ST(ST_LAST_ERROR) == ERR_FRAME_TIMEOUT);
    /* a retried frame (same seq, same bytes) is answered but applied once */
    lvl = 7;
    n = frame(buf, seq++, CMD_SET_LEVEL, &lvl, 1);
    tx_len = 0;
    feed(buf, n);
    CHECK(tx[4] == (CMD_SET_LEVEL | REPLY_ACK));
    lvl = 2;
    n2 = frame(buf2, seq++, CMD_SET_LEVEL, &lvl, 1);
    feed(buf2, n2); /* now level 2 */
    tx_len = 0;
    feed(buf, n);   /* replay of the older frame: refused */
    CHECK(tx[4] == (CMD_SET_LEVEL | REPLY_NAK) && tx[5] == ERR_STALE_SEQ);
    tx_len = 0;
    feed(buf2, n2); /* duplicate of the last frame: same answer, not re-applied */
    CHECK(tx[4] == (CMD_SET_LEVEL | REPLY_ACK));
    request(CMD_READ, NULL, 0);
    CHECK(tx[7] == 2);
    /* garbage, including sync bytes, between frames */
    {
        uint8_t junk[6] = {0xA5, 0x00, 0xA5, 0x5A, 0xFF, 0x13};
        feed(junk, 6);
        board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms();
        CHECK(request(CMD_READ, NULL, 0) == (CMD_READ | REPLY_ACK) && tx[7] == 2);
    }
}

static void test_link_timeout_and_code_change(void)
{
    uint8_t sched[3] = {0, 8, 8};
    uint8_t opt = MODE_OPTIMIZED, minutes = 2;
    uint8_t newcode[2] = {0x00, 0x2A}; /* 42 */
    reset_board();
    login(BOARD_FACTORY_CODE);
    request(CMD_SET_TIMEOUT, &minutes, 1);
    request(CMD_LOAD, sched, 3);
    request(CMD_SET_MODE, &opt, 1);
    seconds(119);
    CHECK(out_relay == 1);
    seconds(1);
    CHECK(out_relay == 0 && out_b == 0);
    status();
    CHECK(ST(ST_WHY) == WHY_LINK_TIMEOUT && (ST(ST_FLAGS) & 1u) == 0);
    CHECK(request(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_NOT_LOGGED_IN);
    CHECK(request(CMD_SET_CODE, newcode, 2) == (CMD_SET_CODE | REPLY_NAK));
    login(BOARD_FACTORY_CODE);
    CHECK(request(CMD_SET_CODE, newcode, 2) == (CMD_SET_CODE | REPLY_ACK));
    CHECK(eeprom[0] == 0 && eeprom[1] == 42);
    board_init(); /* reset keeps EEPROM */
    login(BOARD_FACTORY_CODE);
    CHECK(tx[4] == (CMD_LOGIN | REPLY_NAK));
    login(42);
    CHECK(tx[4] == (CMD_LOGIN | REPLY_ACK));
    status();
    {   /* the code is never sent back: no status byte pair equals it */
        int i, leaked = 0;
        for (i = 0; i + 1 < (int)STATUS_LEN; i++)
            if (ST(i) == 0 && ST(i + 1) == 42)
                leaked = 1;
        CHECK(!leaked);
    }
}

static void test_plan_that_starts_later(void)
{
    /* At 14:30 a 24-h plan for 15:00 on: nothing plays before 15:00, then levels[0],
     * and it runs its full 24 hours (it used to play levels[23] now and end at 15:00). */
    uint8_t time[3] = {14, 30, 0};
    uint8_t sched[25];
    uint8_t opt = MODE_OPTIMIZED, minutes = 255;
    int i;
    reset_board();
    login(BOARD_FACTORY_CODE);
    request(CMD_SET_TIMEOUT, &minutes, 1);
    request(CMD_TIME, time, 3);
    sched[0] = 1; /* begins in 1 hour */
    for (i = 0; i < 24; i++)
        sched[1 + i] = (uint8_t)(1 + i % 20);
    CHECK(request(CMD_LOAD, sched, 25) == (CMD_LOAD | REPLY_ACK));
    CHECK(request(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_ACK));
    CHECK(out_relay == 0 && out_b == 0); /* waiting: AC on its thermostat */
    status();
    CHECK(ST(ST_MODE) == MODE_OPTIMIZED && (ST(ST_FLAGS) & 16u) && ST(ST_START_HOUR) == 15 &&
          ST(ST_OUTPUT) == 0 && ST(ST_HOURS_LEFT) == 24);
    request(CMD_READ, NULL, 0);
    CHECK(tx[5] == 15 && tx[6] == 24);
    seconds(30 * 60); /* 15:00 */
    CHECK(out_relay == 1 && out_b == 0x01);
    status();
    CHECK(ST(ST_INDEX) == 0 && ST(ST_OUTPUT) == 1 && !(ST(ST_FLAGS) & 16u));
    /* a clock correction back over the start makes it wait again, forward moves it on */
    time[0] = 14; time[1] = 59; time[2] = 0;
    request(CMD_TIME, time, 3);
    CHECK(out_relay == 0);
    time[0] = 17; time[1] = 0;
    request(CMD_TIME, time, 3);
    status();
    CHECK(out_relay == 1 && ST(ST_INDEX) == 2 && ST(ST_OUTPUT) == 3);
    seconds(21UL * 3600); /* 14:00 next day: the 24th hour */
    status();
    CHECK(ST(ST_INDEX) == 23 && ST(ST_HOURS_LEFT) == 1);
    seconds(3600);
    status();
    CHECK(ST(ST_INDEX) == 24 && ST(ST_HOURS_LEFT) == 0 && ST(ST_MODE) == MODE_DEFAULT);
}

static void test_link_error_resets_the_parser(void)
{
    /* The HAL reports an overrun (bytes lost) in the middle of a frame; the next
     * frame follows at once, well inside the 50 ms gap. It must not be glued on. */
    uint8_t buf[80], lvl = 3;
    size_t n;
    reset_board();
    n = frame(buf, seq++, CMD_SET_LEVEL, &lvl, 1);
    feed(buf, 4); /* sync, LEN, SEQ: the parser waits for TYPE, payload, CRC */
    board_link_error(ERR_OVERRUN);
    CHECK(request(CMD_STATUS, NULL, 0) == (CMD_STATUS | REPLY_ACK));
    CHECK(ST(ST_LAST_ERROR) == ERR_OVERRUN && ST(ST_LINK_ERRORS + 1) == 1);
    feed(buf, 6);
    board_link_error(ERR_FRAMING);
    CHECK(request(CMD_STATUS, NULL, 0) == (CMD_STATUS | REPLY_ACK) && ST(ST_LAST_ERROR) == ERR_FRAMING);
    (void)n;
}

int main(void)
{
    test_crc();
    test_status_and_reply_crc();
    test_login_required_and_wrong_code();
    test_lockout();
    test_schedule_leds_and_stepping();
    test_read_back_and_bad_values();
    test_bad_crc_truncation_and_replay();
    test_link_timeout_and_code_change();
    test_link_error_resets_the_parser();
    test_plan_that_starts_later();
    printf("%d checks, %d failed\n", checks, failures);
    return failures ? 1 : 0;
}
