/* Host fuzz harness for the board's receiver and command layer (protocol 2).
 *
 *   fuzz_frames [FRAMES] [SEED]      (default 200000 frames, seed 1; FRAMES also from
 *                                     $FUZZ_FRAMES, a time cap in seconds from $FUZZ_SECONDS)
 *
 * Each round asks the board for a challenge, builds a valid authenticated command
 * (LOAD, SET_LEVEL, SET_MODE, TIME, SET_TIMEOUT with random arguments), mutates it
 * (bit flips, inserted / dropped / duplicated bytes = slips, truncation, a splice with
 * the previous frame, random bytes, or a body change with LEN and CRC recomputed,
 * which only the MAC can catch) and feeds it, then 50 ms of silence. A corrupted
 * command is *accepted* when the board ACKs an authenticated command although the
 * bytes fed do not contain the original frame intact. Build with -DBOARD_TEST_HOOKS
 * and ASan/UBSan (tests/test_board_fuzz.py does): the core reports each authenticated
 * command it executes. A command is *accepted corrupted* when it is executed and is not
 * the original of this round (type, SEQ, arguments) with the original bytes intact in
 * the stream. Prints the counts; exit 1 if any was accepted. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../core/board.h"
#include "../core/crc16.h"
#include "../core/hal.h"
#include "pc_frames.h"

static uint8_t tx[4096];
static size_t tx_len;
static uint8_t eeprom[256];

void hal_uart_send(uint8_t byte) { if (tx_len < sizeof tx) tx[tx_len++] = byte; }
uint8_t hal_eeprom_read(uint8_t addr) { return eeprom[addr]; }
static uint16_t room_adc_in;
uint16_t hal_room_adc(void) { return room_adc_in; }
void hal_eeprom_write(uint8_t addr, uint8_t value) { eeprom[addr] = value; }
void hal_outputs(uint8_t b, uint8_t d, uint8_t a, uint8_t relay, uint8_t comp, uint8_t pwm)
{
    (void)b; (void)d; (void)a; (void)relay; (void)comp; (void)pwm;
}

static const uint8_t KEY[16] = {0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77,
                                0x88, 0x99, 0xaa, 0xbb, 0xcc, 0xdd, 0xee, 0xff};
#define CODE 4321u

/* what the core executed during one feed */
static int applied_n;
static uint8_t applied_type, applied_seq, applied_args[64], applied_len;

void board_test_applied(uint8_t type, uint8_t seq, const uint8_t *args, uint8_t n)
{
    applied_n++;
    applied_type = type;
    applied_seq = seq;
    applied_len = n;
    memcpy(applied_args, args, n);
}

static uint64_t rng_state = 1;
static uint32_t rnd(void)
{
    /* xorshift64*: fast and reproducible */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (uint32_t)((rng_state * 2685821657736338717ULL) >> 32);
}
static uint32_t below(uint32_t n) { return rnd() % n; }

static size_t auth_frame(uint8_t *buf, const uint8_t *nonce, uint8_t seq, uint8_t type, const uint8_t *args, uint8_t n)
{
    uint8_t p[64];
    if (n)
        memcpy(p, args, n);
    ref_mac(p + n, KEY, nonce, CODE, type, seq, args, n);
    return frame(buf, seq, type, p, (uint8_t)(n + 4u));
}

static void feed(const uint8_t *buf, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        board_rx_byte(buf[i]);
        board_poll();
    }
}

static void silence(void)
{
    unsigned i;
    for (i = 0; i < BOARD_FRAME_GAP_TICKS; i++)
        board_tick_10ms();
}

/* Did the board ACK an authenticated command in tx[0..tx_len)? */
static int acked_authenticated(void)
{
    size_t i;
    for (i = 0; i + 8 <= tx_len; i++) {
        uint8_t len = tx[i + 2], type = tx[i + 5];
        if (tx[i] != BOARD_SYNC1 || tx[i + 1] != BOARD_SYNC2 || (uint8_t)(tx[i + 3] ^ len) != 0xFFu)
            continue;
        if ((type & 0xC0u) == REPLY_ACK) {
            uint8_t cmd = type & 0x3Fu;
            if (cmd == CMD_LOGIN || cmd == CMD_SET_CODE || cmd == CMD_LOAD || cmd == CMD_SET_LEVEL ||
                cmd == CMD_SET_MODE || cmd == CMD_TIME || cmd == CMD_SET_TIMEOUT)
                return 1;
        }
    }
    return 0;
}

static int contains(const uint8_t *hay, size_t n, const uint8_t *needle, size_t m)
{
    size_t i;
    for (i = 0; i + m <= n; i++)
        if (!memcmp(hay + i, needle, m))
            return 1;
    return 0;
}

static void hexdump(const char *what, const uint8_t *b, size_t n)
{
    size_t i;
    printf("%s:", what);
    for (i = 0; i < n; i++)
        printf(" %02X", b[i]);
    printf("\n");
}

int main(int argc, char **argv)
{
    long frames = 200000, k, accepted = 0, reached = 0, intact = 0, acks_ok = 0, late_ok = 0;
    uint8_t prev_type = 0, prev_seq = 0, prev_na = 0, prev_args[64];
    double cap_s = 0;
    const char *env = getenv("FUZZ_FRAMES");
    uint8_t seq = 1, nonce[4], prev[96], orig[96], mut[256];
    size_t prev_n = 0, n, m;
    clock_t t0 = clock();
    uint16_t link_before;
    if (env)
        frames = atol(env);
    if (argc > 1)
        frames = atol(argv[1]);
    if (argc > 2)
        rng_state = (uint64_t)atoll(argv[2]) * 0x9E3779B97F4A7C15ULL + 1;
    if ((env = getenv("FUZZ_SECONDS")) != NULL)
        cap_s = atof(env);

    memset(eeprom, 0xFF, sizeof eeprom);
    board_program_pairing(CODE, KEY);
    board_init();

    for (k = 0; k < frames; k++) {
        uint8_t args[64], type, na = 0;
        uint32_t kind = below(5), how;
        size_t i;
        if (cap_s > 0 && (k & 1023) == 0 && (double)(clock() - t0) / CLOCKS_PER_SEC > cap_s)
            break;
        /* a clean challenge */
        n = frame(orig, seq, CMD_CHALLENGE, NULL, 0);
        tx_len = 0;
        feed(orig, n);
        if (tx_len < 12 || tx[5] != (CMD_CHALLENGE | REPLY_ACK)) {
            printf("no challenge answered at round %ld\n", k);
            return 2;
        }
        memcpy(nonce, &tx[6], 4);
        /* a valid command */
        switch (kind) {
        case 0:
            type = CMD_LOAD;
            na = (uint8_t)(2 + below(BOARD_MAX_HOURS));
            args[0] = (uint8_t)below(24);
            for (i = 1; i < na; i++)
                args[i] = (uint8_t)below(BOARD_MAX_LEVEL + 1);
            break;
        case 1:
            type = CMD_SET_LEVEL;
            na = 1;
            args[0] = (uint8_t)below(BOARD_MAX_LEVEL + 1);
            break;
        case 2:
            type = CMD_SET_MODE;
            na = 1;
            args[0] = (uint8_t)below(2);
            break;
        case 3:
            type = CMD_TIME;
            na = 5;
            args[0] = 0x23;
            args[1] = (uint8_t)below(256);
            args[2] = (uint8_t)below(24);
            args[3] = (uint8_t)below(60);
            args[4] = (uint8_t)below(60);
            break;
        default:
            type = CMD_SET_TIMEOUT;
            na = 1;
            args[0] = (uint8_t)(1 + below(255));
            break;
        }
        seq++;
        n = auth_frame(orig, nonce, seq, type, args, na);
        /* mutate */
        memcpy(mut, orig, n);
        m = n;
        how = below(9);
        if (how == 0 || how == 1) { /* 1..3 bit flips */
            int f, flips = 1 + (int)below(3);
            for (f = 0; f < flips; f++)
                mut[below((uint32_t)m)] ^= (uint8_t)(1u << below(8));
        } else if (how == 2) { /* slip: a byte inserted */
            i = below((uint32_t)m + 1);
            memmove(mut + i + 1, mut + i, m - i);
            mut[i] = (uint8_t)below(256);
            m++;
        } else if (how == 3) { /* slip: a byte dropped */
            i = below((uint32_t)m);
            memmove(mut + i, mut + i + 1, m - i - 1);
            m--;
        } else if (how == 4) { /* a byte duplicated */
            i = below((uint32_t)m);
            memmove(mut + i + 1, mut + i, m - i);
            m++;
        } else if (how == 5) { /* truncated, then the next frame's start glued on */
            m = 1 + below((uint32_t)m - 1);
            if (prev_n) {
                memcpy(mut + m, prev, prev_n);
                m += prev_n;
            }
        } else if (how == 6) { /* spliced with the previous frame at random cut points */
            if (prev_n) {
                size_t a = below((uint32_t)m), b = below((uint32_t)prev_n);
                memcpy(mut + a, prev + b, prev_n - b);
                m = a + prev_n - b;
            } else {
                mut[below((uint32_t)m)] ^= 0x10;
            }
        } else if (how == 8 && m > 10) { /* a CRC-valid forgery: body changed, LEN and CRC made right */
            uint16_t crc = CRC16_INIT;
            int f, flips = 1 + (int)below(3);
            for (f = 0; f < flips; f++)
                mut[4 + below((uint32_t)m - 6)] ^= (uint8_t)(1u << below(8));
            mut[3] = (uint8_t)~mut[2];
            for (i = 2; i < m - 2; i++)
                crc = crc16_update(crc, mut[i]);
            mut[m - 2] = (uint8_t)(crc >> 8);
            mut[m - 1] = (uint8_t)crc;
        } else { /* a few random bytes overwritten */
            int f, count = 1 + (int)below(4);
            for (f = 0; f < count; f++)
                mut[below((uint32_t)m)] = (uint8_t)below(256);
        }
        board_status();
        link_before = (uint16_t)((board_st[ST_LINK_ERRORS] << 8) | board_st[ST_LINK_ERRORS + 1]);
        tx_len = 0;
        applied_n = 0;
        feed(mut, m);
        silence();
        if (applied_n) {
            int same = applied_n == 1 && applied_type == type && applied_seq == seq && applied_len == na &&
                       !memcmp(applied_args, args, na);
            /* the previous round's frame, if it never ran, still holds a valid MAC for the
             * unspent nonce: executing it intact is a late authentic command, not a corrupt one */
            int late = applied_n == 1 && prev_n && prev_type == applied_type && prev_seq == applied_seq &&
                       prev_na == applied_len && !memcmp(prev_args, applied_args, prev_na) &&
                       contains(mut, m, prev, prev_n);
            if (late) {
                late_ok++;
            } else if (same && contains(mut, m, orig, n)) {
                intact++;
            } else {
                accepted++;
                hexdump("ACCEPTED corrupted", mut, m);
                hexdump("  original", orig, n);
            }
        } else if (acked_authenticated() || tx_len > 0) {
            reached++; /* answered (NAK, or a retry's stored answer): passed CRC and LEN, nothing executed */
        }
        (void)link_before;
        memcpy(prev, orig, n);
        prev_n = n;
        prev_type = type;
        prev_seq = seq;
        prev_na = na;
        memcpy(prev_args, args, na);
        /* now and then the clean frame, so the state keeps moving */
        if (below(4) == 0) {
            n = frame(orig, seq, CMD_CHALLENGE, NULL, 0);
            tx_len = 0;
            feed(orig, n);
            memcpy(nonce, &tx[6], 4);
            seq++;
            n = auth_frame(orig, nonce, seq, type, args, na);
            tx_len = 0;
            feed(orig, n);
            if (tx_len >= 8 && (tx[5] & 0xC0u) == REPLY_ACK)
                acks_ok++;
            prev_n = 0; /* its nonce is spent now */
        }
        board_status();
        while (board_st[ST_LOCKOUT_S] | board_st[ST_LOCKOUT_S + 1]) { /* wait out a lockout */
            board_tick_second();
            board_status();
        }
    }
    printf("fuzz: %ld mutated frames in %.1f s, %ld accepted corrupted, %ld refused after CRC+LEN "
           "and answered without executing (bad MAC, length, replay), %ld executed intact (original inside), "
           "%ld earlier authentic frames executed late, %ld clean frames ACKed\n",
           k, (double)(clock() - t0) / CLOCKS_PER_SEC, accepted, reached, intact, late_ok, acks_ok);
    return accepted ? 1 : 0;
}
