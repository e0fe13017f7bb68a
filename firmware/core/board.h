/* Portable board core: frame parser, commands, schedule, hour stepping,
 * LED/relay mapping and fail-safe. Plain C99, no compiler keywords; one board
 * per program (state is file-static, which is what the PIC handles best).
 * See ../PROTOCOL.md for the wire format. */
#ifndef ALM_BOARD_H
#define ALM_BOARD_H
#include <stdint.h>

#define BOARD_PROTO_VERSION 2
#define BOARD_FW_MAJOR 2
#define BOARD_FW_MINOR 1  /* 2.1: STATUS grew bytes 30..33 (the actuation settings) */

#define BOARD_SYNC1 0xA5u
#define BOARD_SYNC2 0x5Au
#define BOARD_MAX_HOURS 48u
#define BOARD_MAC_LEN 4u           /* XTEA-CBC-MAC tag bytes at the end of an authenticated payload */
#define BOARD_KEY_LEN 16u          /* pairing key, 128 bits (XTEA) */
#define BOARD_MAX_PAYLOAD (1u + BOARD_MAX_HOURS + BOARD_MAC_LEN)
#define BOARD_MAX_LEVEL 20u
#define BOARD_FRAME_GAP_TICKS 5u   /* 10 ms ticks of silence that abort a partial frame */
#define BOARD_DEFAULT_TIMEOUT_MIN 90u
#define BOARD_FREE_FAILS 3u        /* failed authentications before the lockout starts */
#define BOARD_LOCKOUT_S 30u        /* first lockout; doubles with each further failure */
#define BOARD_LOCKOUT_MAX_SHIFT 7u /* ... up to 30 s << 7 = 64 min */

/* Requests (PC -> board). Reply type: ACK = cmd | 0x80, NAK = cmd | 0xC0. */
#define CMD_STATUS 0x01u
#define CMD_CHALLENGE 0x02u
#define CMD_LOGIN 0x03u     /* authenticated, changes nothing: checks code and key */
#define CMD_SET_CODE 0x04u
#define CMD_LOAD 0x05u
#define CMD_READ 0x06u
#define CMD_SET_LEVEL 0x07u
#define CMD_SET_MODE 0x08u
#define CMD_TIME 0x09u
#define CMD_SET_TIMEOUT 0x0Au
#define CMD_PAIR 0x0Bu      /* unpaired board only: code + key, once */
#define CMD_SET_ACTUATION 0x0Cu /* output mode, minimum on and off time (minutes) */
#define REPLY_ACK 0x80u
#define REPLY_NAK 0xC0u

/* NAK reasons (also reported as "last error" in the status). */
#define ERR_NONE 0x00u
#define ERR_UNKNOWN_COMMAND 0x01u
#define ERR_BAD_LENGTH 0x02u
#define ERR_BAD_VALUE 0x03u
#define ERR_NO_CHALLENGE 0x04u
#define ERR_AUTH 0x05u
#define ERR_NO_SCHEDULE 0x06u
#define ERR_LOCKED_OUT 0x07u
#define ERR_STALE_SEQ 0x08u
#define ERR_NOT_PAIRED 0x09u
#define ERR_PAIRED 0x0Au
#define ERR_NO_CLOCK 0x0Bu   /* LOAD, SET_LEVEL, SET_MODE 1 before a TIME (after a reset) */
/* Link errors: never sent in a NAK (the frame cannot be trusted), only counted. */
#define ERR_CRC 0x10u
#define ERR_FRAME_TIMEOUT 0x11u
#define ERR_TOO_LONG 0x12u
#define ERR_OVERRUN 0x13u
#define ERR_FRAMING 0x14u
#define ERR_LEN_CHECK 0x15u

#define MODE_DEFAULT 0u
#define MODE_OPTIMIZED 1u

/* Why the board is in default mode. */
#define WHY_NONE 0u
#define WHY_POWER_ON 1u
#define WHY_SCHEDULE_END 2u
#define WHY_LINK_TIMEOUT 3u
#define WHY_COMMAND 4u
#define WHY_WATCHDOG 5u
#define WHY_ROOM_HOT 6u     /* the room sensor passed the hand-back limit */

/* Room sensor (MCP9700 on AN0: 500 mV at 0 degC, 10 mV/degC, 10-bit ADC of 5 V):
 * readings below this many counts (0.1 V, -40 degC) mean no sensor (AN0 pulled down). */
#define BOARD_NO_SENSOR_ADC 20u
#define BOARD_ROOM_HOT_S 60u  /* seconds above the limit before the hand-back */

/* EEPROM map: each record twice (slot A, slot B) as [seq][data][CRC-16 over seq+data];
 * a write goes to the slot not holding the newest valid copy, so a torn write leaves
 * the old record. The failure counter is two [value][~value] pairs. */
#define EE_PAIR_A 0x00u
#define EE_PAIR_B 0x18u
#define EE_PAIR_DATA 18u   /* code u16, key 16 */
#define EE_FAIL_A 0x30u
#define EE_FAIL_B 0x32u
#define EE_BOOT_A 0x34u
#define EE_BOOT_B 0x3Au
#define EE_BOOT_DATA 2u    /* boot counter u16: the high half of every nonce */
#define EE_SCHED_A 0x40u
#define EE_SCHED_B 0x80u
#define EE_SCHED_DATA (6u + BOARD_MAX_HOURS) /* start (hours since 2000-01-01) u32, its hour of day, count, levels */
#define EE_SET_A 0xC0u
#define EE_SET_B 0xC8u
#define EE_SET_DATA 5u     /* output mode, minimum on, minimum off (minutes), room limit u16 (ADC) */

/* Actuation: level n = n * 3 min of compressor time in the hour (relay mode), or a
 * 0-10 V signal n/20 (PWM mode, variable-speed units). */
#define OUT_RELAY 0u
#define OUT_PWM 1u
#define BOARD_ON_S_PER_LEVEL 180u
#define BOARD_MIN_ON_MIN 3u
#define BOARD_MIN_OFF_MIN 5u
#define BOARD_MAX_MIN_TIME 15u

#define STATUS_LEN 34u  /* firmware 2.0: 30 (no bytes 30..33) */
#define ST_PROTO 0
#define ST_FW_MAJOR 1
#define ST_FW_MINOR 2
#define ST_MODE 3
#define ST_WHY 4
#define ST_FLAGS 5 /* bit0 paired, bit1 schedule loaded, bit2 locked out, bit3 seq valid,
                    * bit4 waiting: the schedule starts at a later hour, bit5 clock set */
#define ST_HOUR 6
#define ST_MINUTE 7
#define ST_SECOND 8
#define ST_INDEX 9
#define ST_HOURS_LEFT 10
#define ST_LEVEL 11   /* scheduled level for this hour */
#define ST_OUTPUT 12  /* level shown on the LEDs / sent to the AC (0 in default mode) */
#define ST_LAST_ERROR 13
#define ST_TIMEOUT_MIN 14
#define ST_START_HOUR 15
#define ST_COUNT 16
#define ST_LAST_SEQ 17
#define ST_LINK_ERRORS 18 /* 2 bytes, big-endian, saturating */
#define ST_AUTH_FAILS 20  /* failed authentications since the last good one (kept in EEPROM) */
#define ST_LOCKOUT_S 21   /* 2 bytes, big-endian: seconds until authenticated commands are heard again */
#define ST_ACT 23         /* bit0 compressor called, bit1 relay engaged (board holds the AC), bit2 PWM mode */
#define ST_ON_S 24        /* 2 bytes: compressor seconds (full-power seconds in PWM mode) this hour so far */
#define ST_LAST_ON_S 26   /* 2 bytes: the same for the last full hour: the energy delivered */
#define ST_ROOM_ADC 28    /* 2 bytes: room sensor, averaged 10-bit ADC counts; 0 = no sensor */
#define ST_MIN_ON_MIN 30  /* the actuation settings the board runs (SET_ACTUATION, EEPROM): minimum on, */
#define ST_MIN_OFF_MIN 31 /* ... minimum off time, minutes 1..15, */
#define ST_ROOM_LIMIT 32  /* 2 bytes: room hand-back limit, ADC counts as the room reading; 0 = off */

void board_init(void);                 /* power-on / reset */
void board_rx_byte(uint8_t byte);      /* feed one received byte ... */
void board_poll(void);                 /* ... then call this: handles a complete frame */
void board_tick_10ms(void);            /* real-time tick: frame gap timer */
void board_tick_second(void);          /* board clock: hour stepping, link timeout */
void board_link_error(uint8_t err);    /* HAL-detected error (ERR_OVERRUN, ERR_FRAMING): counted, parser reset */
void board_watchdog_reset(void);       /* after board_init: the reset was the watchdog's */
/* Like a PIC programmer writing the EEPROM: pairing record (code + key) into slot A. */
void board_program_pairing(uint16_t code, const uint8_t *key);
uint8_t board_eeprom_paired(void);     /* host only: the EEPROM holds a valid pairing record */
#ifdef BOARD_TEST_HOOKS
/* Test builds only: called for every authenticated command about to be executed. */
void board_test_applied(uint8_t type, uint8_t seq, const uint8_t *args, uint8_t n);
#endif
uint8_t board_status_byte(uint8_t i);   /* byte i of the STATUS reply */
void board_status(void);               /* host builds: fill board_st[] as in the STATUS reply */
extern uint8_t board_st[STATUS_LEN];
uint8_t board_output_level(void);
void board_led_pattern(uint8_t level); /* sets board_leds[0..2] = LED1..8, LED9..16, LED17..20 bits */
extern uint8_t board_leds[3];

#endif
