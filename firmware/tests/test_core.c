/* Host unit tests of the portable core with a recording HAL (protocol 2).
 * Exit status 0 = all passed; each failure prints file:line and the check.
 * The MAC is computed here by a second, independent XTEA implementation. */
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../core/board.h"
#include "../core/crc16.h"
#include "../core/hal.h"
#include "pc_frames.h"

static uint8_t tx[512];
static size_t tx_len;
static uint8_t eeprom[256];
static uint8_t out_b, out_d, out_a, out_relay, out_comp, out_pwm;
static int failures, checks;

/* power-cut injection: after ee_budget more writes the next one is torn and the CPU stops */
static long ee_budget = -1;
static int ee_torn_value; /* 0: the torn cell keeps its old value, 1: it gets garbage */
static long ee_writes;
static jmp_buf power_cut;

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
static uint16_t room_adc_in;
uint16_t hal_room_adc(void) { return room_adc_in; }
void hal_eeprom_write(uint8_t addr, uint8_t value)
{
    ee_writes++;
    if (ee_budget == 0) {
        if (ee_torn_value)
            eeprom[addr] = (uint8_t)(value ^ 0x5Au ^ eeprom[addr]);
        ee_budget = -1;
        longjmp(power_cut, 1);
    }
    if (ee_budget > 0)
        ee_budget--;
    eeprom[addr] = value;
}
void hal_outputs(uint8_t b, uint8_t d, uint8_t a, uint8_t relay, uint8_t comp, uint8_t pwm)
{
    out_b = b; out_d = d; out_a = a; out_relay = relay; out_comp = comp; out_pwm = pwm;
}

static const uint8_t KEY[16] = {0x1f, 0x2e, 0x3d, 0x4c, 0x5b, 0x6a, 0x79, 0x88,
                                0x97, 0xa6, 0xb5, 0xc4, 0xd3, 0xe2, 0xf1, 0x00};
#define CODE 4321u
static uint8_t seq = 1;
static uint8_t nonce[4];

static void feed(const uint8_t *buf, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        board_rx_byte(buf[i]);
        board_poll();
    }
}

#define REPLY_TYPE (tx_len >= 8 ? tx[5] : 0)
#define ST(i) (tx[6 + (i)])

/* Send an unauthenticated request; return the reply type (0 = none). */
static uint8_t request(uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint8_t buf[80];
    size_t n = frame(buf, seq++, type, payload, len);
    tx_len = 0;
    feed(buf, n);
    return REPLY_TYPE;
}

static uint8_t nak_reason(void) { return tx[6]; }

static void challenge(void)
{
    CHECK(request(CMD_CHALLENGE, NULL, 0) == (CMD_CHALLENGE | REPLY_ACK) && tx[2] == 4);
    memcpy(nonce, &tx[6], 4);
}

/* Build an authenticated frame (after a challenge) with code ``code`` and key ``k``. */
static size_t auth_frame(uint8_t *buf, uint8_t type, const uint8_t *args, uint8_t n, uint16_t code, const uint8_t *k)
{
    uint8_t p[80];
    if (n)
        memcpy(p, args, n);
    ref_mac(p + n, k, nonce, code, type, seq, args, n);
    return frame(buf, seq++, type, p, (uint8_t)(n + 4u));
}

static uint8_t auth_as(uint8_t type, const uint8_t *args, uint8_t n, uint16_t code, const uint8_t *k)
{
    uint8_t buf[96];
    size_t len;
    challenge();
    len = auth_frame(buf, type, args, n, code, k);
    tx_len = 0;
    feed(buf, len);
    return REPLY_TYPE;
}

static uint8_t auth(uint8_t type, const uint8_t *args, uint8_t n) { return auth_as(type, args, n, CODE, KEY); }

static void status(void) { request(CMD_STATUS, NULL, 0); }

static void seconds(unsigned long n)
{
    while (n--)
        board_tick_second();
}

static void reset_board(void)
{
    memset(eeprom, 0xFF, sizeof eeprom);
    board_program_pairing(CODE, KEY);
    board_init();
}

/* TIME for day 9000 (2024-08-22) h:m:s */
static uint8_t set_time(uint8_t h, uint8_t m, uint8_t s)
{
    uint8_t t[5] = {9000 >> 8, 9000 & 0xFF, h, m, s};
    return auth(CMD_TIME, t, 5);
}

static void test_crc_and_xtea(void)
{
    const char *s = "123456789";
    uint16_t crc = CRC16_INIT;
    uint8_t b[8] = {0x41, 0x42, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48};
    const uint8_t k[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
    const uint8_t want[8] = {0x49, 0x7d, 0xf3, 0xd0, 0x72, 0x61, 0x2c, 0xb5}; /* published XTEA vector */
    while (*s)
        crc = crc16_update(crc, (uint8_t)*s++);
    CHECK(crc == 0x29B1); /* CRC-16/CCITT-FALSE check value, = binascii.crc_hqx(b"123456789", 0xFFFF) */
    ref_xtea(b, k);
    CHECK(memcmp(b, want, 8) == 0);
}

static void test_status_and_reply_crc(void)
{
    uint16_t crc = CRC16_INIT;
    size_t i;
    reset_board();
    status();
    CHECK(tx_len == 8u + STATUS_LEN);
    CHECK(tx[0] == BOARD_SYNC1 && tx[1] == BOARD_SYNC2 && tx[2] == STATUS_LEN && tx[3] == (uint8_t)~STATUS_LEN);
    CHECK(tx[5] == (CMD_STATUS | REPLY_ACK));
    for (i = 2; i < tx_len - 2; i++)
        crc = crc16_update(crc, tx[i]);
    CHECK(tx[tx_len - 2] == (uint8_t)(crc >> 8) && tx[tx_len - 1] == (uint8_t)crc);
    CHECK(ST(ST_PROTO) == 2 && ST(ST_FW_MAJOR) == BOARD_FW_MAJOR);
    CHECK(ST(ST_MODE) == MODE_DEFAULT && ST(ST_WHY) == WHY_POWER_ON && (ST(ST_FLAGS) & 1u));
}

static void test_unpaired_board_takes_only_one_pairing(void)
{
    uint8_t pair[18];
    uint8_t lvl = 5;
    memset(eeprom, 0xFF, sizeof eeprom); /* erased: no factory code to fall back on */
    board_init();
    status();
    CHECK((ST(ST_FLAGS) & 1u) == 0);
    CHECK(auth(CMD_SET_LEVEL, &lvl, 1) == (CMD_SET_LEVEL | REPLY_NAK) && nak_reason() == ERR_NOT_PAIRED);
    pair[0] = CODE >> 8;
    pair[1] = CODE & 0xFF;
    memcpy(pair + 2, KEY, 16);
    CHECK(request(CMD_PAIR, pair, 18) == (CMD_PAIR | REPLY_ACK));
    CHECK(request(CMD_PAIR, pair, 18) == (CMD_PAIR | REPLY_NAK) && nak_reason() == ERR_PAIRED);
    CHECK(auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_ACK));
    board_init();
    CHECK(auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_ACK));
}

static void test_every_state_change_needs_a_fresh_mac(void)
{
    uint8_t sched[3] = {0, 5, 6}, buf[96], wrong_key[16];
    uint8_t one = MODE_OPTIMIZED;
    size_t n;
    reset_board();
    set_time(10, 0, 0);
    /* no challenge */
    CHECK(request(CMD_LOAD, sched, 3) == (CMD_LOAD | REPLY_NAK));
    /* wrong code, wrong key */
    CHECK(auth_as(CMD_LOAD, sched, 3, 1234, KEY) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_AUTH);
    memcpy(wrong_key, KEY, 16);
    wrong_key[15] ^= 1;
    CHECK(auth_as(CMD_LOAD, sched, 3, CODE, wrong_key) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_AUTH);
    CHECK(auth(CMD_LOAD, sched, 3) == (CMD_LOAD | REPLY_ACK));
    CHECK(auth(CMD_SET_MODE, &one, 1) == (CMD_SET_MODE | REPLY_ACK) && out_relay == 1);
    /* a captured frame is worthless later: its nonce is spent */
    challenge();
    n = auth_frame(buf, CMD_SET_MODE, &one, 1, CODE, KEY);
    feed(buf, n);
    buf[4] = seq++; /* same MAC under a new SEQ */
    tx_len = 0;
    feed(buf, n); /* CRC now wrong: dropped */
    CHECK(tx_len == 0);
    challenge();
    n = auth_frame(buf, CMD_SET_MODE, &one, 1, CODE, KEY);
    seq--;
    memcpy(nonce, "\0\0\0\0", 4); /* a MAC made for another nonce */
    n = auth_frame(buf, CMD_SET_MODE, &one, 1, CODE, KEY);
    tx_len = 0;
    feed(buf, n);
    CHECK(REPLY_TYPE == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_AUTH);
    /* the status never carries the code */
    status();
    {
        int i, leaked = 0;
        for (i = 0; i + 1 < (int)STATUS_LEN; i++)
            if (ST(i) == (CODE >> 8) && ST(i + 1) == (CODE & 0xFF))
                leaked = 1;
        CHECK(!leaked);
    }
}

static void test_lockout_grows_and_survives_reset(void)
{
    int i;
    reset_board();
    for (i = 0; i < 3; i++)
        CHECK(auth_as(CMD_LOGIN, NULL, 0, 1111, KEY) == (CMD_LOGIN | REPLY_NAK) && nak_reason() == ERR_AUTH);
    CHECK(auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_NAK) && nak_reason() == ERR_LOCKED_OUT);
    status();
    CHECK(ST(ST_AUTH_FAILS) == 3 && ST(ST_LOCKOUT_S) == 0 && ST(ST_LOCKOUT_S + 1) == 30);
    seconds(30);
    CHECK(auth_as(CMD_LOGIN, NULL, 0, 1112, KEY) == (CMD_LOGIN | REPLY_NAK) && nak_reason() == ERR_AUTH);
    status();
    CHECK(ST(ST_AUTH_FAILS) == 4 && ST(ST_LOCKOUT_S + 1) == 60); /* doubled */
    board_init(); /* a reset restarts the delay and keeps the count */
    status();
    CHECK(ST(ST_AUTH_FAILS) == 4 && ST(ST_LOCKOUT_S + 1) == 60);
    seconds(59);
    CHECK(auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_NAK) && nak_reason() == ERR_LOCKED_OUT);
    seconds(1);
    CHECK(auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_ACK));
    status();
    CHECK(ST(ST_AUTH_FAILS) == 0);
    /* at most about one guess an hour once it is long: 30 s << 7 */
    for (i = 0; i < 12; i++) {
        seconds(4000);
        auth_as(CMD_LOGIN, NULL, 0, 1111, KEY);
    }
    status();
    CHECK(ST(ST_LOCKOUT_S) == (3840 >> 8) && ST(ST_LOCKOUT_S + 1) == (3840 & 0xFF));
}

static void test_schedule_leds_and_stepping(void)
{
    uint8_t sched[4] = {0, 3, 12, 20}; /* starts this hour (10:00) */
    uint8_t opt = MODE_OPTIMIZED, minutes = 255;
    reset_board();
    CHECK(auth(CMD_SET_TIMEOUT, &minutes, 1) == (CMD_SET_TIMEOUT | REPLY_ACK));
    CHECK(set_time(10, 59, 58) == (CMD_TIME | REPLY_ACK));
    CHECK(auth(CMD_LOAD, sched, 4) == (CMD_LOAD | REPLY_ACK));
    CHECK(out_relay == 0 && out_b == 0); /* loading does not switch mode */
    CHECK(auth(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_ACK));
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
    CHECK(auth(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_NO_SCHEDULE);
}

static void test_schedule_survives_a_reset(void)
{
    uint8_t sched[4] = {0, 7, 8, 9}, opt = MODE_OPTIMIZED;
    reset_board();
    set_time(10, 30, 0);
    auth(CMD_LOAD, sched, 4);
    board_init(); /* reset: RAM lost, clock unknown */
    request(CMD_READ, NULL, 0);
    CHECK(tx[6] == 10 && tx[7] == 3 && tx[8] == 7 && tx[10] == 9);
    status();
    CHECK(ST(ST_MODE) == MODE_DEFAULT && ST(ST_WHY) == WHY_POWER_ON && !(ST(ST_FLAGS) & 32u));
    CHECK(auth(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_NO_CLOCK);
    CHECK(auth(CMD_LOAD, sched, 4) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_NO_CLOCK);
    set_time(11, 15, 0); /* the date places it: second hour */
    CHECK(auth(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_ACK));
    status();
    CHECK(ST(ST_INDEX) == 1 && ST(ST_OUTPUT) == 8 && ST(ST_HOURS_LEFT) == 2);
}

static void test_read_back_and_bad_values(void)
{
    uint8_t sched[26];
    uint8_t bad[3] = {0, 5, 21};
    uint8_t badhour[2] = {24, 1};
    int i;
    reset_board();
    set_time(0, 0, 0);
    sched[0] = 0;
    for (i = 0; i < 25; i++)
        sched[1 + i] = (uint8_t)(i % 21);
    CHECK(auth(CMD_LOAD, sched, 26) == (CMD_LOAD | REPLY_ACK));
    CHECK(auth(CMD_LOAD, bad, 3) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_BAD_VALUE);
    CHECK(auth(CMD_LOAD, badhour, 2) == (CMD_LOAD | REPLY_NAK) && nak_reason() == ERR_BAD_VALUE);
    CHECK(auth(CMD_SET_MODE, sched, 2) == (CMD_SET_MODE | REPLY_NAK) && nak_reason() == ERR_BAD_LENGTH);
    CHECK(request(CMD_READ, NULL, 0) == (CMD_READ | REPLY_ACK));
    CHECK(tx[2] == 27 && tx[6] == 0 && tx[7] == 25 && memcmp(&tx[8], &sched[1], 25) == 0); /* last good kept */
}

static void test_bad_crc_truncation_slip_and_replay(void)
{
    uint8_t buf[96], buf2[96];
    uint8_t sched[3] = {0, 4, 4};
    uint8_t lvl = 9;
    size_t n, n2;
    reset_board();
    set_time(0, 0, 0);
    auth(CMD_LOAD, sched, 3);
    /* bit flip in the payload: ignored, no reply, counted */
    challenge();
    n = auth_frame(buf, CMD_SET_LEVEL, &lvl, 1, CODE, KEY);
    buf[6] ^= 0x08;
    tx_len = 0;
    feed(buf, n);
    CHECK(tx_len == 0);
    request(CMD_READ, NULL, 0);
    CHECK(tx[8] == 4);
    status();
    CHECK(ST(ST_LAST_ERROR) == ERR_CRC && ST(ST_LINK_ERRORS + 1) == 1);
    /* a dropped byte: LEN and ~LEN no longer line up with what follows */
    challenge();
    n = auth_frame(buf, CMD_SET_LEVEL, &lvl, 1, CODE, KEY);
    memmove(buf + 3, buf + 4, n - 4);
    tx_len = 0;
    feed(buf, n - 1);
    CHECK(tx_len == 0);
    status();
    CHECK(ST(ST_LAST_ERROR) == ERR_LEN_CHECK);
    /* truncated frame then silence: parser resets, next frame is fine */
    n = frame(buf, seq++, CMD_STATUS, NULL, 0);
    feed(buf, n - 3);
    board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms();
    CHECK(request(CMD_STATUS, NULL, 0) == (CMD_STATUS | REPLY_ACK) && ST(ST_LAST_ERROR) == ERR_FRAME_TIMEOUT);
    /* a retried frame (same seq, same bytes) is answered but applied once */
    lvl = 7;
    challenge();
    n = auth_frame(buf, CMD_SET_LEVEL, &lvl, 1, CODE, KEY);
    tx_len = 0;
    feed(buf, n);
    CHECK(tx[5] == (CMD_SET_LEVEL | REPLY_ACK));
    tx_len = 0;
    feed(buf, n);
    CHECK(tx[5] == (CMD_SET_LEVEL | REPLY_ACK)); /* same answer again */
    lvl = 2;
    challenge();
    n2 = auth_frame(buf2, CMD_SET_LEVEL, &lvl, 1, CODE, KEY);
    feed(buf2, n2); /* now level 2 */
    tx_len = 0;
    feed(buf, n);   /* replay of the older frame: refused */
    CHECK(tx[5] == (CMD_SET_LEVEL | REPLY_NAK) && tx[6] == ERR_STALE_SEQ);
    request(CMD_READ, NULL, 0);
    CHECK(tx[8] == 2);
    /* garbage, including sync bytes, between frames */
    {
        uint8_t junk[6] = {0xA5, 0x00, 0xA5, 0x5A, 0xFF, 0x13};
        feed(junk, 6);
        board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms(); board_tick_10ms();
        CHECK(request(CMD_READ, NULL, 0) == (CMD_READ | REPLY_ACK) && tx[8] == 2);
    }
}

static void test_link_timeout_only_pushes_refresh(void)
{
    uint8_t sched[3] = {0, 8, 8};
    uint8_t opt = MODE_OPTIMIZED, minutes = 2;
    int i;
    reset_board();
    set_time(5, 0, 0);
    auth(CMD_SET_TIMEOUT, &minutes, 1);
    auth(CMD_LOAD, sched, 3);
    auth(CMD_SET_MODE, &opt, 1);
    for (i = 0; i < 119; i++) {
        seconds(1);
        status(); /* unauthenticated polling does not keep "optimized" alive */
    }
    CHECK(out_relay == 1);
    seconds(1);
    CHECK(out_b == 0 && out_comp == 0); /* fail-safe: LEDs dark, compressor not called */
    status();
    CHECK(ST(ST_WHY) == WHY_LINK_TIMEOUT && ST(ST_MODE) == MODE_DEFAULT);
    /* the relay hands back once the compressor has been off its 5 minutes (taken over at 5:00) */
    CHECK(out_relay == 1);
    seconds(179);
    CHECK(out_relay == 1);
    seconds(1);
    CHECK(out_relay == 0);
    auth(CMD_LOAD, sched, 3); /* an authenticated push does */
    auth(CMD_SET_MODE, &opt, 1);
    seconds(119);
    auth(CMD_LOAD, sched, 3);
    seconds(119);
    CHECK(out_relay == 1);
}

static void test_code_change_is_encrypted_and_kept(void)
{
    uint8_t enc[2], buf[96], pad[8];
    size_t n;
    reset_board();
    challenge();
    memcpy(pad, nonce, 4);
    memcpy(pad + 4, "CODE", 4);
    ref_xtea(pad, KEY);
    enc[0] = (uint8_t)(0x00 ^ pad[0]);
    enc[1] = (uint8_t)(42 ^ pad[1]);
    n = auth_frame(buf, CMD_SET_CODE, enc, 2, CODE, KEY);
    tx_len = 0;
    feed(buf, n);
    CHECK(tx[5] == (CMD_SET_CODE | REPLY_ACK));
    board_init(); /* reset keeps EEPROM */
    CHECK(auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_NAK));
    CHECK(auth_as(CMD_LOGIN, NULL, 0, 42, KEY) == (CMD_LOGIN | REPLY_ACK));
}

/* Cut the power at every EEPROM write of a SET_CODE (the torn cell keeping its old value
 * or getting garbage): the board must boot paired with the old code or the new one. */
static void test_torn_writes_boot_old_or_new(void)
{
    uint8_t image[256], enc[2], buf[96], pad[8];
    size_t n;
    volatile long k, total, old_ok = 0, new_ok = 0, bad = 0;
    volatile int torn;
    uint8_t sched_old[3] = {0, 3, 3}, sched_new[4] = {0, 9, 9, 9};
    reset_board();
    set_time(0, 0, 0);
    auth(CMD_LOAD, sched_old, 3);
    memcpy(image, eeprom, sizeof image);
    /* count the writes of one SET_CODE */
    ee_writes = 0;
    challenge();
    memcpy(pad, nonce, 4);
    memcpy(pad + 4, "CODE", 4);
    ref_xtea(pad, KEY);
    enc[0] = (uint8_t)(0x10 ^ pad[0]);
    enc[1] = (uint8_t)(0x01 ^ pad[1]);
    n = auth_frame(buf, CMD_SET_CODE, enc, 2, CODE, KEY);
    ee_writes = 0;
    feed(buf, n);
    total = ee_writes;
    CHECK(total >= 20);
    for (torn = 0; torn < 2; torn++) {
        for (k = 0; k <= total; k++) {
            uint8_t keep_seq = seq;
            memcpy(eeprom, image, sizeof image);
            board_init();
            challenge();
            memcpy(pad, nonce, 4);
            memcpy(pad + 4, "CODE", 4);
            ref_xtea(pad, KEY);
            enc[0] = (uint8_t)(0x10 ^ pad[0]);
            enc[1] = (uint8_t)(0x01 ^ pad[1]);
            n = auth_frame(buf, CMD_SET_CODE, enc, 2, CODE, KEY);
            ee_budget = k;
            ee_torn_value = torn;
            if (!setjmp(power_cut))
                feed(buf, n);
            ee_budget = -1;
            board_init(); /* power back */
            seconds(7200); /* past any lockout the cut left */
            if (auth(CMD_LOGIN, NULL, 0) == (CMD_LOGIN | REPLY_ACK))
                old_ok++;
            else if (auth_as(CMD_LOGIN, NULL, 0, 0x1001, KEY) == (CMD_LOGIN | REPLY_ACK))
                new_ok++;
            else
                bad++;
            seq = (uint8_t)(keep_seq + 8u);
        }
    }
    CHECK(bad == 0 && old_ok > 0 && new_ok > 0);
    printf("torn SET_CODE: %ld cut points, old code %ld, new code %ld, neither %ld\n", 2 * (total + 1), old_ok,
           new_ok, bad);
    /* the same for a LOAD: the old schedule or the new one */
    reset_board();
    set_time(0, 0, 0);
    auth(CMD_LOAD, sched_old, 3);
    memcpy(image, eeprom, sizeof image);
    challenge();
    n = auth_frame(buf, CMD_LOAD, sched_new, 4, CODE, KEY);
    ee_writes = 0;
    feed(buf, n);
    total = ee_writes;
    old_ok = new_ok = bad = 0;
    for (torn = 0; torn < 2; torn++) {
        for (k = 0; k <= total; k++) {
            memcpy(eeprom, image, sizeof image);
            board_init();
            set_time(0, 0, 0);
            challenge();
            n = auth_frame(buf, CMD_LOAD, sched_new, 4, CODE, KEY);
            ee_budget = k;
            ee_torn_value = torn;
            if (!setjmp(power_cut))
                feed(buf, n);
            ee_budget = -1;
            board_init();
            request(CMD_READ, NULL, 0);
            if (tx[7] == 2 && tx[8] == 3 && tx[9] == 3)
                old_ok++;
            else if (tx[7] == 3 && tx[8] == 9 && tx[9] == 9 && tx[10] == 9)
                new_ok++;
            else
                bad++;
        }
    }
    CHECK(bad == 0 && old_ok > 0 && new_ok > 0);
    printf("torn LOAD: %ld cut points, old schedule %ld, new schedule %ld, neither %ld\n", 2 * (total + 1), old_ok,
           new_ok, bad);
}

static void test_link_error_resets_the_parser(void)
{
    /* The HAL reports an overrun (bytes lost) in the middle of a frame; the next
     * frame follows at once, well inside the 50 ms gap. It must not be glued on. */
    uint8_t buf[80], lvl = 3;
    reset_board();
    frame(buf, seq++, CMD_SET_LEVEL, &lvl, 1);
    feed(buf, 5); /* sync, LEN, ~LEN, SEQ: the parser waits for TYPE, payload, CRC */
    board_link_error(ERR_OVERRUN);
    CHECK(request(CMD_STATUS, NULL, 0) == (CMD_STATUS | REPLY_ACK));
    CHECK(ST(ST_LAST_ERROR) == ERR_OVERRUN && ST(ST_LINK_ERRORS + 1) == 1);
    feed(buf, 7);
    board_link_error(ERR_FRAMING);
    CHECK(request(CMD_STATUS, NULL, 0) == (CMD_STATUS | REPLY_ACK) && ST(ST_LAST_ERROR) == ERR_FRAMING);
}

static void test_plan_that_starts_later(void)
{
    /* At 14:30 a 24-h plan for 15:00 on: nothing plays before 15:00, then levels[0],
     * and it runs its full 24 hours (it used to play levels[23] now and end at 15:00). */
    uint8_t sched[25];
    uint8_t opt = MODE_OPTIMIZED, minutes = 255;
    int i;
    reset_board();
    auth(CMD_SET_TIMEOUT, &minutes, 1);
    set_time(14, 30, 0);
    sched[0] = 1; /* begins in 1 hour */
    for (i = 0; i < 24; i++)
        sched[1 + i] = (uint8_t)(1 + i % 20);
    CHECK(auth(CMD_LOAD, sched, 25) == (CMD_LOAD | REPLY_ACK));
    CHECK(auth(CMD_SET_MODE, &opt, 1) == (CMD_SET_MODE | REPLY_ACK));
    CHECK(out_relay == 0 && out_b == 0); /* waiting: AC on its thermostat */
    status();
    CHECK(ST(ST_MODE) == MODE_OPTIMIZED && (ST(ST_FLAGS) & 16u) && ST(ST_START_HOUR) == 15 &&
          ST(ST_OUTPUT) == 0 && ST(ST_HOURS_LEFT) == 24);
    request(CMD_READ, NULL, 0);
    CHECK(tx[6] == 15 && tx[7] == 24);
    seconds(30 * 60); /* 15:00 */
    CHECK(out_relay == 1 && out_b == 0x01);
    status();
    CHECK(ST(ST_INDEX) == 0 && ST(ST_OUTPUT) == 1 && !(ST(ST_FLAGS) & 16u));
    /* a clock correction back over the start makes it wait again, forward moves it on */
    set_time(14, 59, 0);
    CHECK(out_comp == 0 && out_b == 0); /* waiting again (the relay hands back after the minimum off) */
    set_time(17, 0, 0);
    status();
    CHECK(out_relay == 1 && ST(ST_INDEX) == 2 && ST(ST_OUTPUT) == 3);
    seconds(21UL * 3600); /* 14:00 next day: the 24th hour */
    status();
    CHECK(ST(ST_INDEX) == 23 && ST(ST_HOURS_LEFT) == 1);
    seconds(3600);
    status();
    CHECK(ST(ST_HOURS_LEFT) == 0 && ST(ST_MODE) == MODE_DEFAULT);
}

/* ---- actuation ---- */

static uint16_t room_limit_in;

static uint8_t set_act(uint8_t mode, uint8_t on_min, uint8_t off_min)
{
    uint8_t a[5] = {mode, on_min, off_min, (uint8_t)(room_limit_in >> 8), (uint8_t)room_limit_in};
    return auth(CMD_SET_ACTUATION, a, 5);
}

static void test_room_sensor_hands_back_when_too_warm(void)
{
    uint8_t sched[3] = {0, 6, 6}, opt = MODE_OPTIMIZED;
    reset_board();
    set_time(14, 0, 0);
    room_adc_in = 5; /* AN0 pulled down: no sensor */
    seconds(1);
    status();
    CHECK(ST(ST_ROOM_ADC) == 0 && ST(ST_ROOM_ADC + 1) == 0);
    room_limit_in = 176; /* 0.86 V = 36 degC = 96.8 degF */
    CHECK(set_act(OUT_RELAY, 3, 5) == (CMD_SET_ACTUATION | REPLY_ACK));
    room_limit_in = 0;
    auth(CMD_LOAD, sched, 3);
    auth(CMD_SET_MODE, &opt, 1);
    room_adc_in = 160; /* 0.78 V = 28 degC */
    seconds(120);
    status();
    CHECK(ST(ST_MODE) == MODE_OPTIMIZED && ST(ST_ROOM_ADC + 1) == 160);
    room_adc_in = 180;
    seconds(59);
    status();
    CHECK(ST(ST_MODE) == MODE_OPTIMIZED);
    seconds(1); /* a minute above the limit */
    status();
    CHECK(ST(ST_MODE) == MODE_DEFAULT && ST(ST_WHY) == WHY_ROOM_HOT && out_b == 0);
    board_init(); /* the limit is kept in EEPROM */
    set_time(14, 30, 0);
    auth(CMD_SET_MODE, &opt, 1);
    seconds(60);
    status();
    CHECK(ST(ST_WHY) == WHY_ROOM_HOT);
    room_adc_in = 0;
}

/* Load ``levels`` from this hour (clock at hh:00:00), optimized, then run ``hours``;
 * on_s[k] = the board's reported compressor seconds of hour k. Checks min on/off on
 * every transition of the compressor call and of the hand-over relay. */
static long min_on_viol, min_off_viol, relay_viol, comp_transitions, relay_transitions;

static void run_hours(const uint8_t *levels, int n, int hours, uint16_t *on_s, unsigned long on_lim, unsigned long off_lim,
                      int toggle_at)
{
    uint8_t sched[50], opt = MODE_OPTIMIZED, def = MODE_DEFAULT;
    unsigned long t, since = 0;
    uint8_t comp = 0, relay = 0;
    int h;
    sched[0] = 0;
    memcpy(sched + 1, levels, (size_t)n);
    auth(CMD_LOAD, sched, (uint8_t)(n + 1));
    auth(CMD_SET_MODE, &opt, 1);
    comp = out_comp;
    relay = out_relay;
    for (h = 0; h < hours; h++) {
        for (t = 0; t < 3600; t++) {
            if (toggle_at >= 0 && h == toggle_at && t >= 600 && t < 700)
                auth(CMD_SET_MODE, (t & 1) ? &opt : &def, 1); /* 100 mode changes in 100 s */
            if (h > 0 && h < n && t == 10) { /* the hourly push of what is left of the plan */
                memcpy(sched + 1, levels + h, (size_t)(n - h));
                sched[0] = 0;
                auth(CMD_LOAD, sched, (uint8_t)(n - h + 1));
            }
            board_tick_second();
            since++;
            if (out_relay != relay) {
                relay_transitions++;
                /* handed back: the compressor (on or off) has held its state long enough for
                 * the thermostat to stop or start it */
                if (!out_relay && since < (comp ? on_lim : off_lim))
                    relay_viol++;
                relay = out_relay;
            }
            if (out_comp != comp) {
                comp_transitions++;
                if (comp && since < on_lim)
                    min_on_viol++;
                if (!comp && since < off_lim)
                    min_off_viol++;
                comp = out_comp;
                since = 0;
            }
        }
        status();
        on_s[h] = (uint16_t)((ST(ST_LAST_ON_S) << 8) | ST(ST_LAST_ON_S + 1));
    }
}

static void test_level_becomes_compressor_time(void)
{
    uint8_t lv[6] = {5, 5, 10, 20, 0, 1};
    uint16_t on[8];
    reset_board();
    set_time(8, 0, 0);
    run_hours(lv, 6, 6, on, 180, 300, -1);
    /* hour 0: 5 min off after the take-over, then 15 min on; then n * 3 min each hour */
    CHECK(on[0] == 900 && on[1] == 900 && on[2] == 1800 && on[3] == 3600 && on[4] == 0 && on[5] == 180);
    CHECK(min_on_viol == 0 && min_off_viol == 0 && relay_viol == 0);
    /* level 19 then 19: 57 min on, but a 3-min pause is shorter than 5: the run goes on */
    {
        uint8_t l19[3] = {19, 19, 19};
        reset_board();
        set_time(8, 0, 0);
        min_on_viol = min_off_viol = relay_viol = 0;
        run_hours(l19, 3, 3, on, 180, 300, -1);
        CHECK(min_on_viol == 0 && min_off_viol == 0 && relay_viol == 0);
        CHECK(on[0] == 3300 && on[1] + on[2] >= 2 * 3300 && on[1] <= 3600);
    }
}

static void test_compressor_protection_under_mode_changes(void)
{
    uint8_t lv[4] = {12, 12, 12, 12};
    uint16_t on[4];
    reset_board();
    set_time(8, 0, 0);
    min_on_viol = min_off_viol = relay_viol = comp_transitions = relay_transitions = 0;
    run_hours(lv, 4, 3, on, 180, 300, 1);
    /* 100 SET_MODE frames used to give 101 relay transitions; now the pauses stay >= 5 min */
    CHECK(min_on_viol == 0 && min_off_viol == 0 && relay_viol == 0);
    CHECK(relay_transitions <= 3 && comp_transitions <= 10); /* ~2 a hour at level 12, + one hand-over */
    printf("100 mode changes: %ld relay transitions, %ld compressor transitions in 3 h\n", relay_transitions, comp_transitions);
    /* custom limits 2/7 min, persisted across a reset */
    CHECK(set_act(OUT_RELAY, 2, 7) == (CMD_SET_ACTUATION | REPLY_ACK));
    CHECK(set_act(OUT_RELAY, 0, 7) == (CMD_SET_ACTUATION | REPLY_NAK) && nak_reason() == ERR_BAD_VALUE);
    board_init();
    set_time(12, 0, 0);
    min_on_viol = min_off_viol = relay_viol = 0;
    {
        uint8_t lv2[3] = {3, 17, 2};
        run_hours(lv2, 3, 3, on, 120, 420, -1);
        CHECK(min_on_viol == 0 && min_off_viol == 0 && relay_viol == 0);
        CHECK(on[0] == 540 && on[2] == 360); /* 7 min off first, then 9 min; 2 * 3 min */
    }
}

static void test_pwm_mode(void)
{
    uint8_t lv[2] = {10, 4}, sched[3] = {0, 10, 4}, opt = MODE_OPTIMIZED;
    (void)lv;
    reset_board();
    set_time(8, 0, 0);
    CHECK(set_act(OUT_PWM, 3, 5) == (CMD_SET_ACTUATION | REPLY_ACK));
    auth(CMD_LOAD, sched, 3);
    auth(CMD_SET_MODE, &opt, 1);
    CHECK(out_relay == 1 && out_pwm == 10 && out_comp == 0);
    seconds(3600);
    status();
    CHECK(ST(ST_LAST_ON_S) == (1800 >> 8) && ST(ST_LAST_ON_S + 1) == (1800 & 0xFF) && (ST(ST_ACT) & 4u));
    CHECK(out_pwm == 4);
}

/* STATUS bytes 30..33 report what the board runs: min on/off minutes and the hand-back limit
 * (ADC counts), the factory 3/5/off on an erased record, the set values after SET_ACTUATION,
 * and the same after a reset (EEPROM). */
static void test_status_reports_the_actuation_settings(void)
{
    reset_board();
    status();
    CHECK(tx[2] == STATUS_LEN && STATUS_LEN == 34u);
    CHECK(ST(ST_MIN_ON_MIN) == BOARD_MIN_ON_MIN && ST(ST_MIN_OFF_MIN) == BOARD_MIN_OFF_MIN);
    CHECK(ST(ST_ROOM_LIMIT) == 0 && ST(ST_ROOM_LIMIT + 1) == 0);
    room_limit_in = 0x0123; /* 291 counts */
    CHECK(set_act(OUT_RELAY, 7, 9) == (CMD_SET_ACTUATION | REPLY_ACK));
    room_limit_in = 0;
    status();
    CHECK(ST(ST_MIN_ON_MIN) == 7 && ST(ST_MIN_OFF_MIN) == 9 && ST(ST_ROOM_LIMIT) == 0x01 &&
          ST(ST_ROOM_LIMIT + 1) == 0x23 && !(ST(ST_ACT) & 4u));
    board_init(); /* kept in EEPROM */
    status();
    CHECK(ST(ST_MIN_ON_MIN) == 7 && ST(ST_MIN_OFF_MIN) == 9 && ST(ST_ROOM_LIMIT) == 0x01 &&
          ST(ST_ROOM_LIMIT + 1) == 0x23);
    CHECK(set_act(OUT_PWM, 15, 1) == (CMD_SET_ACTUATION | REPLY_ACK));
    status();
    CHECK(ST(ST_MIN_ON_MIN) == 15 && ST(ST_MIN_OFF_MIN) == 1 && ST(ST_ROOM_LIMIT + 1) == 0 && (ST(ST_ACT) & 4u));
    /* a refused value changes nothing the status reports */
    CHECK(set_act(OUT_RELAY, 16, 5) == (CMD_SET_ACTUATION | REPLY_NAK));
    status();
    CHECK(ST(ST_MIN_ON_MIN) == 15 && ST(ST_MIN_OFF_MIN) == 1);
}

/* test_core --actuate MIN_ON MIN_OFF L1,L2,...: compressor seconds of each hour, one per line
 * (the Python mirror alm_sheet/board/actuation.py is checked against this). */
static int actuate_main(int argc, char **argv)
{
    uint8_t lv[48];
    uint16_t on[48];
    int n = 0, h;
    char *p = argv[4];
    if (argc < 5)
        return 2;
    while (*p && n < 48) {
        lv[n++] = (uint8_t)strtol(p, &p, 10);
        if (*p == ',')
            p++;
    }
    reset_board();
    set_time(8, 0, 0);
    set_act(argc > 5 ? (uint8_t)atoi(argv[5]) : OUT_RELAY, (uint8_t)atoi(argv[2]), (uint8_t)atoi(argv[3]));
    run_hours(lv, n, n, on, 0, 0, -1);
    for (h = 0; h < n; h++)
        printf("%u\n", on[h]);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "--actuate"))
        return actuate_main(argc, argv);
    test_crc_and_xtea();
    test_status_and_reply_crc();
    test_unpaired_board_takes_only_one_pairing();
    test_every_state_change_needs_a_fresh_mac();
    test_lockout_grows_and_survives_reset();
    test_schedule_leds_and_stepping();
    test_schedule_survives_a_reset();
    test_read_back_and_bad_values();
    test_bad_crc_truncation_slip_and_replay();
    test_link_timeout_only_pushes_refresh();
    test_code_change_is_encrypted_and_kept();
    test_torn_writes_boot_old_or_new();
    test_link_error_resets_the_parser();
    test_plan_that_starts_later();
    test_level_becomes_compressor_time();
    test_compressor_protection_under_mode_changes();
    test_pwm_mode();
    test_room_sensor_hands_back_when_too_warm();
    test_status_reports_the_actuation_settings();
    printf("%d checks, %d failed\n", checks, failures);
    return failures ? 1 : 0;
}
