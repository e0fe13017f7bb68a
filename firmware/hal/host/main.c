/* Host HAL: the board core on a POSIX pseudo-terminal (the virtual board).
 *
 *   alm-board-host [--code N --key HEX32] [--eeprom FILE] [--speed X]
 *
 * --code/--key program the pairing record into the EEPROM like a PIC programmer
 * would (the key may also come from $ALM_SHEET_BOARD_KEY); without them the board
 * keeps what the EEPROM file holds, or starts unpaired (erased).
 * Prints the slave device path as its first line, then one line per state
 * change. --speed X runs the board clock X times faster than real time (the
 * frame-gap timer stays real-time so frames still parse). SIGUSR1 resets the
 * board (like the reset pin: RAM lost, EEPROM kept); SIGINT/SIGTERM exit.
 *
 * Room sensor: lines "room_f 78.5" on stdin set the reading of the MCP9700 on AN0
 * (converted to ADC counts as the PIC would read them); "room none" = no sensor. */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "../../core/board.h"
#include "../../core/hal.h"

static int master_fd = -1;
static uint8_t eeprom[256];
static const char *eeprom_path;
static volatile sig_atomic_t reset_requested;
static volatile sig_atomic_t stop_requested;

void hal_uart_send(uint8_t byte)
{
    /* The pty buffer holds far more than one reply; retry only on EINTR/EAGAIN. */
    for (;;) {
        ssize_t n = write(master_fd, &byte, 1);
        if (n == 1 || (n < 0 && errno != EINTR && errno != EAGAIN))
            return;
    }
}

uint8_t hal_eeprom_read(uint8_t addr)
{
    return eeprom[addr];
}

/* Write-then-rename so a killed simulator never leaves a torn EEPROM file.
 * Returns 0 on success, else errno. */
static int eeprom_save(void)
{
    char tmp[4096];
    FILE *f;
    int err = 0;
    snprintf(tmp, sizeof tmp, "%s.tmp", eeprom_path);
    f = fopen(tmp, "wb");
    if (!f)
        return errno ? errno : EIO;
    if (fwrite(eeprom, 1, sizeof eeprom, f) != sizeof eeprom)
        err = errno ? errno : EIO;
    if (fclose(f) != 0 && !err)
        err = errno ? errno : EIO;
    if (!err && rename(tmp, eeprom_path) != 0)
        err = errno ? errno : EIO;
    if (err)
        remove(tmp);
    return err;
}

void hal_eeprom_write(uint8_t addr, uint8_t value)
{
    eeprom[addr] = value;
    if (eeprom_path) {
        int err = eeprom_save();
        if (err) {
            /* A board that "accepts" a code it cannot keep would lie: stop answering. */
            fprintf(stderr, "alm-sheet: error: board-sim: cannot save the EEPROM to %s: %s\n",
                    eeprom_path, strerror(err));
            exit(5);
        }
    }
}

static uint16_t room_adc_value; /* 0 = no sensor */

uint16_t hal_room_adc(void)
{
    return room_adc_value;
}

/* "room_f F" / "room none" from stdin (alm_sheet.board.sim feeds its room model through it). */
static void read_room_line(void)
{
    static char line[128];
    static size_t len;
    char c;
    while (read(0, &c, 1) == 1) {
        if (c != '\n') {
            if (len + 1 < sizeof line)
                line[len++] = c;
            continue;
        }
        line[len] = '\0';
        len = 0;
        if (!strncmp(line, "room_f ", 7)) {
            /* MCP9700: 0.5 V at 0 degC, 10 mV/degC; 10 bits of 5 V */
            double v = 0.5 + (atof(line + 7) - 32.0) / 1.8 * 0.01, adc = v * 1023.0 / 5.0 + 0.5;
            room_adc_value = (uint16_t)(adc < 0 ? 0 : adc > 1023 ? 1023 : adc);
        } else if (!strcmp(line, "room none")) {
            room_adc_value = 0;
        }
    }
}

void hal_outputs(uint8_t leds_b, uint8_t leds_d, uint8_t leds_a, uint8_t relay, uint8_t compressor,
                 uint8_t pwm_level)
{
    (void)leds_b;
    (void)leds_d;
    (void)leds_a;
    (void)relay; /* state is printed from board_status() by the main loop */
    (void)compressor;
    (void)pwm_level;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static const char *mode_name(uint8_t m)
{
    return m == MODE_OPTIMIZED ? "optimized" : "default";
}

static const char *why_name(uint8_t w)
{
    switch (w) {
    case WHY_NONE: return "none";
    case WHY_POWER_ON: return "power-on";
    case WHY_SCHEDULE_END: return "schedule-end";
    case WHY_LINK_TIMEOUT: return "link-timeout";
    case WHY_COMMAND: return "command";
    case WHY_WATCHDOG: return "watchdog";
    case WHY_ROOM_HOT: return "room-too-warm";
    default: return "?";
    }
}

/* One line per change of mode, reason, clock hour, schedule position, level,
 * LEDs, relay or login. Minutes and seconds alone do not count as a change. */
static void print_state(int force)
{
    static uint8_t last[STATUS_LEN];
    static int have_last;
    static const int keys[] = {ST_MODE, ST_WHY, ST_FLAGS, ST_HOUR, ST_INDEX, ST_HOURS_LEFT, ST_LEVEL, ST_OUTPUT, ST_ACT};
    static const char *const act_mode[] = {"relay", "pwm"};
    char leds[BOARD_MAX_LEVEL + 1];
    size_t i;
    int changed = force || !have_last;
    board_status();
    for (i = 0; i < sizeof keys / sizeof keys[0]; i++)
        if (board_st[keys[i]] != last[keys[i]])
            changed = 1;
    if (!changed)
        return;
    memcpy(last, board_st, sizeof last);
    have_last = 1;
    for (i = 0; i < BOARD_MAX_LEVEL; i++)
        leds[i] = i < board_st[ST_OUTPUT] ? '#' : '.';
    leds[BOARD_MAX_LEVEL] = '\0';
    printf("%02u:%02u:%02u mode=%s reason=%s hour=%u index=%u left=%u level=%u leds=%s relay=%s compressor=%s "
           "output=%s paired=%s\n",
           board_st[ST_HOUR], board_st[ST_MINUTE], board_st[ST_SECOND], mode_name(board_st[ST_MODE]),
           why_name(board_st[ST_WHY]), board_st[ST_HOUR], board_st[ST_INDEX], board_st[ST_HOURS_LEFT],
           board_st[ST_OUTPUT], leds, (board_st[ST_ACT] & 2u) ? "on" : "off", (board_st[ST_ACT] & 1u) ? "on" : "off",
           act_mode[(board_st[ST_ACT] >> 2) & 1u], (board_st[ST_FLAGS] & 1u) ? "yes" : "no");
    fflush(stdout);
}

static void on_usr1(int sig)
{
    (void)sig;
    reset_requested = 1;
}

static void on_stop(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static void usage(void)
{
    fprintf(stderr, "alm-sheet: error: board-sim: usage: alm-board-host [--code N --key HEX32] [--eeprom FILE] [--speed X]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    long code = -1;
    const char *key_hex = getenv("ALM_SHEET_BOARD_KEY");
    uint8_t key[BOARD_KEY_LEN];
    double speed = 1.0;
    int slave_fd, i;
    const char *slave;
    struct termios tio;
    struct sigaction sa;
    double t0, next_tick;
    unsigned long seconds_done = 0;
    int room_input = 1;

    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--code") && i + 1 < argc) {
            char *end;
            code = strtol(argv[++i], &end, 10);
            if (*end || code < 0 || code > 65535) {
                fprintf(stderr, "alm-sheet: error: board-sim: --code must be 0..65535\n");
                return 2;
            }
        } else if (!strcmp(argv[i], "--key") && i + 1 < argc) {
            key_hex = argv[++i];
        } else if (!strcmp(argv[i], "--eeprom") && i + 1 < argc) {
            eeprom_path = argv[++i];
        } else if (!strcmp(argv[i], "--speed") && i + 1 < argc) {
            speed = atof(argv[++i]);
            if (speed <= 0) {
                fprintf(stderr, "alm-sheet: error: board-sim: --speed must be > 0\n");
                return 2;
            }
        } else {
            usage();
        }
    }

    memset(eeprom, 0xFF, sizeof eeprom); /* erased */
    if (eeprom_path) {
        FILE *f = fopen(eeprom_path, "rb");
        if (f) {
            /* Exactly one 256-byte image; anything else is not ours and is refused, not erased. */
            size_t n = fread(eeprom, 1, sizeof eeprom, f);
            int extra = fgetc(f) != EOF;
            fclose(f);
            if (n != sizeof eeprom || extra) {
                fprintf(stderr, "alm-sheet: error: board-sim: %s is not an EEPROM image (expected %u bytes)\n",
                        eeprom_path, (unsigned)sizeof eeprom);
                return 2;
            }
            if (code < 0 && !board_eeprom_paired()) {
                size_t k;
                int erased = 1;
                for (k = 0; k < 0x30; k++)
                    erased &= eeprom[k] == 0xFF;
                if (!erased) {
                    fprintf(stderr, "alm-sheet: error: board-sim: %s has no valid pairing record "
                                    "(not an EEPROM image of this board); give --code N --key K to program one\n",
                            eeprom_path);
                    return 2;
                }
            }
        } else if (errno != ENOENT) {
            fprintf(stderr, "alm-sheet: error: board-sim: cannot read %s: %s\n", eeprom_path, strerror(errno));
            return 2;
        }
        /* Prove the image can be kept before the board accepts anything. */
        if ((errno = eeprom_save()) != 0) {
            fprintf(stderr, "alm-sheet: error: board-sim: cannot save the EEPROM to %s: %s\n", eeprom_path,
                    strerror(errno));
            return 2;
        }
    }
    if (code >= 0) {
        /* Program the pairing record like a PIC programmer would (an erased EEPROM first). */
        size_t k;
        if (!key_hex || strlen(key_hex) != 2 * BOARD_KEY_LEN) {
            fprintf(stderr, "alm-sheet: error: board-sim: --code needs a pairing key of 32 hex digits "
                            "(--key or $ALM_SHEET_BOARD_KEY)\n");
            return 2;
        }
        for (k = 0; k < BOARD_KEY_LEN; k++) {
            unsigned v;
            if (sscanf(key_hex + 2 * k, "%2x", &v) != 1 || !strchr("0123456789abcdefABCDEF", key_hex[2 * k]) ||
                !strchr("0123456789abcdefABCDEF", key_hex[2 * k + 1])) {
                fprintf(stderr, "alm-sheet: error: board-sim: --key must be 32 hex digits\n");
                return 2;
            }
            key[k] = (uint8_t)v;
        }
        memset(eeprom, 0xFF, sizeof eeprom);
        board_program_pairing((uint16_t)code, key);
        if (eeprom_path && (errno = eeprom_save()) != 0) {
            fprintf(stderr, "alm-sheet: error: board-sim: cannot save the EEPROM to %s: %s\n", eeprom_path,
                    strerror(errno));
            return 2;
        }
    }

    master_fd = posix_openpt(O_RDWR | O_NOCTTY);
    if (master_fd < 0 || grantpt(master_fd) || unlockpt(master_fd) || !(slave = ptsname(master_fd))) {
        perror("alm-sheet: error: board-sim: pseudo-terminal");
        return 1;
    }
    /* Keep the slave open ourselves: the PC may open and close it many times,
     * and the master must not see a hang-up in between. Raw: no echo, no CR/LF mangling. */
    slave_fd = open(slave, O_RDWR | O_NOCTTY);
    if (slave_fd < 0 || tcgetattr(slave_fd, &tio)) {
        perror("alm-sheet: error: board-sim: open slave");
        return 1;
    }
    cfmakeraw(&tio);
    cfsetispeed(&tio, B9600);
    cfsetospeed(&tio, B9600);
    tcsetattr(slave_fd, TCSANOW, &tio);

    fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_usr1;
    sigaction(SIGUSR1, &sa, NULL);
    sa.sa_handler = on_stop;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    board_init(); /* before the device is announced: its EEPROM writes are done when a client connects */
    printf("%s\n", slave);
    fflush(stdout);
    print_state(1);

    t0 = now_s();
    next_tick = t0 + 0.01;
    while (!stop_requested) {
        struct pollfd pfd[2];
        double t = now_s();
        int wait_ms = (int)((next_tick - t) * 1000.0);
        unsigned long target;
        if (wait_ms < 0)
            wait_ms = 0;
        pfd[0].fd = master_fd;
        pfd[0].events = POLLIN;
        pfd[0].revents = 0;
        pfd[1].fd = room_input ? 0 : -1;
        pfd[1].events = POLLIN;
        pfd[1].revents = 0;
        if (poll(pfd, 2, wait_ms) > 0 && (pfd[1].revents & (POLLIN | POLLHUP))) {
            if (pfd[1].revents & POLLIN)
                read_room_line();
            else
                room_input = 0; /* stdin closed */
        }
        if (pfd[0].revents & POLLIN) {
            uint8_t buf[256];
            ssize_t n = read(master_fd, buf, sizeof buf), k;
            for (k = 0; k < n; k++) {
                board_rx_byte(buf[k]);
                board_poll();
            }
        }
        if (reset_requested) {
            reset_requested = 0;
            printf("reset\n");
            board_init();
            print_state(1);
            t0 = now_s();
            seconds_done = 0;
        }
        t = now_s();
        while (t >= next_tick) {
            board_tick_10ms();
            next_tick += 0.01;
        }
        target = (unsigned long)((t - t0) * speed);
        while (seconds_done < target) {
            board_tick_second();
            seconds_done++;
            print_state(0);
        }
        print_state(0);
    }
    close(slave_fd);
    close(master_fd);
    return 0;
}
