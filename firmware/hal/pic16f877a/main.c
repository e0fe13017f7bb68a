/* PIC16F877A HAL and main loop: 20 MHz HS crystal, USART 9600 8N1 polled,
 * Timer1 + CCP1 special event trigger for an exact 10 ms tick, counted by the
 * only interrupt; watchdog on, cleared once per main-loop pass.
 *
 * Pin map: LED1..6 = RB0..RB5, LED7/8 = RC4/RC5, LED9..16 = RD0..RD7,
 * LED17..20 = RA1, RA2, RA3, RA5, room sensor (MCP9700) = RA0/AN0,
 * hand-over relay = RE0 (high = the board holds the AC), compressor call = RE1,
 * 0-10 V PWM = RC1 (CCP2), TX = RC6, RX = RC7. RB6/RB7 (PGC/PGD) stay inputs and
 * carry nothing, so the ICSP header is free; RB3 (PGM) is plain I/O with LVP off. */
#include <stdint.h>
#include "sfr.h"
#include "../../core/board.h"
#include "../../core/hal.h"

/* Configuration word (DS39582B §14.1), bit by bit; docs/board.md has the table:
 *   13 CP    0 = program memory code-protected (the pairing key's code is not read out)
 *   12 -     1 (unimplemented)
 *   11 DEBUG 1 = in-circuit debugger off, RB6/RB7 are plain I/O (kept inputs: ICSP)
 * 10-9 WRT   11 = flash self-write protection off (the firmware never writes flash)
 *    8 CPD   0 = data EEPROM protected (activation code, pairing key, schedule)
 *    7 LVP   0 = low-voltage programming off, RB3 is plain I/O
 *    6 BOREN 0 = brown-out reset off: with BOR on the part is specified only to
 *              14 MHz (D001A/D005); at 20 MHz an external supervisor on MCLR
 *              (e.g. MCP809-4.63 / MCP100-450) holds the part in reset below 4.5 V
 *  5-4 -     11 (unimplemented)
 *    3 PWRTE 0 = power-up timer on (72 ms)
 *    2 WDTE  1 = watchdog on: a hung loop resets the part into the fail-safe
 *  1-0 FOSC  10 = HS crystal (20 MHz) */
static __code uint16_t __at(0x2007) config_word = 0x1E36;

#define TICKS_PER_SECOND 100u
/* CCP1 special event trigger resets Timer1 on the count *after* the match, so the
 * period is CCPR1 + 1 counts: 6249 + 1 = 6250 counts * 8 * 200 ns = 10.000 ms.
 * Trim: a crystal measured f Hz fast/slow gives CCPR1 = f/4/8/100 - 1 (one count
 * = 160 ppm; finer trims need a tick that alternates two values). */
#define TIMER1_COMPARE 6249u

/* Stored, not discarded: SDCC drops "(void)RCREG" and an unused local, and RCIF
 * clears only when RCREG is read (§10.2.2). A store into a volatile survives. */
static volatile uint8_t rx_discard;
/* 10 ms ticks counted by the interrupt, consumed by the main loop: a blocking
 * transmit or an EEPROM write no longer loses time. */
static volatile uint8_t ticks_pending;

/* Room sensor: one conversion per 10 ms tick, 64 averaged (0.64 s). */
static uint16_t adc_sum;
static uint8_t adc_n;
static uint16_t adc_avg;

uint16_t hal_room_adc(void)
{
    return adc_avg;
}

#define CLRWDT() __asm clrwdt __endasm

/* WDT prescaler bits PS2:0 (1:2^PS). 7 = 1:128: TWDT (DS39582B parameter 31: 7/18/33 ms
 * min/typ/max) x 128 = 0.9 / 2.3 / 4.2 s. A test build lowers it to prove that no command
 * keeps the loop from its CLRWDT for anywhere near the minimum (tests/test_board_gpsim.py). */
#ifndef ALM_TEST_WDT_PS
#define ALM_TEST_WDT_PS 7
#endif

void isr(void) __interrupt 0
{
    if (PIR1 & PIR1_CCP1IF) {
        PIR1 &= (uint8_t)~PIR1_CCP1IF;
        ticks_pending++;
    }
}

static void irq_off(void)
{
    /* Clearing GIE can race an interrupt whose RETFIE sets it again: repeat until it sticks. */
    do {
        INTCON &= (uint8_t)~INTCON_GIE;
    } while (INTCON & INTCON_GIE);
}

static void irq_on(void)
{
    INTCON |= INTCON_GIE;
}

void hal_uart_send(uint8_t byte)
{
    while (!(PIR1 & PIR1_TXIF))
        ;
    TXREG = byte;
}

uint8_t hal_eeprom_read(uint8_t addr)
{
    EEADR = addr;
    EECON1 &= (uint8_t)~EECON1_EEPGD;
    EECON1 |= EECON1_RD;
    return EEDATA;
}

void hal_eeprom_write(uint8_t addr, uint8_t value)
{
    while (EECON1 & EECON1_WR)
        ;
    EEADR = addr;
    EEDATA = value;
    EECON1 &= (uint8_t)~EECON1_EEPGD;
    EECON1 |= EECON1_WREN;
    /* The unlock sequence must be these exact instructions back to back
     * (no bank switches in between, no interrupt), hence assembler. */
    do {
        INTCON &= (uint8_t)~INTCON_GIE; /* inline, not irq_off(): the PIC16 stack is 8 deep */
    } while (INTCON & INTCON_GIE);
    __asm
        extern  _EECON2
        BANKSEL _EECON2
        movlw   0x55
        movwf   _EECON2
        movlw   0xAA
        movwf   _EECON2
        bsf     _EECON1, 1
    __endasm;
    INTCON |= INTCON_GIE;
    EECON1 &= (uint8_t)~EECON1_WREN;
    while (EECON1 & EECON1_WR)
        CLRWDT(); /* ~4 ms per byte */
}

/* CCPR2L for level 0..20: round(level * 255 / 20), duty = CCPR2L * 4 / 1023 (0..99.7 %) */
static __code const uint8_t pwm_duty[21] = {0, 13, 26, 38, 51, 64, 77, 89, 102, 115, 128,
                                            140, 153, 166, 179, 191, 204, 217, 230, 242, 255};

void hal_outputs(uint8_t leds_b, uint8_t leds_d, uint8_t leds_a, uint8_t relay, uint8_t compressor,
                 uint8_t pwm_level)
{
    /* LED1..6 = RB0..RB5; RB6/RB7 are ICSP inputs (their latch bits are written 0). */
    PORTB = (uint8_t)(leds_b & 0x3Fu);
    /* LED7/8 = RC4/RC5. A whole-byte write, no read-modify-write: RC6/RC7 belong to the
     * USART (SPEN) and RC1 to CCP2's PWM, which override their latch bits; RC0, RC2, RC3
     * are unused outputs held low (CCP1's special event trigger does not use its pin). */
    PORTC = (uint8_t)((leds_b >> 2) & 0x30u);
    PORTD = leds_d;
    /* LED17..19 = RA1..RA3, LED20 = RA5: RA0 is the room sensor's AN0, RA4 is open-drain */
    PORTA = (uint8_t)(((leds_a & 0x07u) << 1) | ((leds_a & 0x08u) << 2));
    PORTE = (uint8_t)((relay ? 0x01u : 0x00u) | (compressor ? 0x02u : 0x00u));
    /* CCP2 PWM on RC1 (19.5 kHz, 10 bits) -> RC filter -> x2 amplifier = 0..10 V */
    CCPR2L = pwm_duty[pwm_level <= BOARD_MAX_LEVEL ? pwm_level : BOARD_MAX_LEVEL];
}

static void hal_init(void)
{
    INTCON = 0;            /* only the 10 ms tick interrupts (enabled in main) */
    OPTION_REG = 0x88 | ALM_TEST_WDT_PS; /* pull-ups off, prescaler on the WDT (1:128: 2.3 s nominal, 0.9 s min) */
    ADCON1 = 0x8E;         /* AN0 analog (room sensor), the rest digital; result right-justified */
    ADCON0 = 0x81;         /* Fosc/32 (1.6 us Tad at 20 MHz), channel AN0, ADC on */
    CMCON = 0x07;          /* comparators off */
    PORTA = 0;
    PORTB = 0;
    PORTC = 0;
    PORTD = 0;
    PORTE = 0;
    TRISA = 0x11;          /* RA0 = AN0 input, RA1..RA3 and RA5 LEDs, RA4 unused */
    TRISB = 0xC0;          /* RB0..RB5 LEDs; RB6/RB7 = PGC/PGD inputs, left to the programmer */
    TRISD = 0x00;
    TRISE = 0x04;          /* RE0 hand-over relay, RE1 compressor call; PSP off */
    TRISC = 0xC0;          /* RC1 PWM (CCP2), RC4/RC5 LED7/8, RC0/RC2/RC3 low; RC6/RC7 set for the USART */
    PR2 = 0xFF;            /* PWM period 256 * 4 / 20 MHz = 51.2 us (19.5 kHz) */
    CCPR2L = 0;
    CCP2CON = 0x0C;        /* PWM, duty 0 */
    T2CON = 0x04;          /* Timer2 on, 1:1 */
    SPBRG = 129;           /* 20 MHz / (16 * (129 + 1)) = 9615 baud, +0.16 % */
    TXSTA = TXSTA_TXEN | TXSTA_BRGH;
    RCSTA = RCSTA_SPEN | RCSTA_CREN;
    CCPR1H = (uint8_t)(TIMER1_COMPARE >> 8);
    CCPR1L = (uint8_t)(TIMER1_COMPARE & 0xFFu);
    CCP1CON = 0x0B;        /* compare, special event trigger resets Timer1 */
    T1CON = 0x31;          /* Fosc/4, 1:8 prescale, on */
    PIR1 = 0;
    PIE1 = PIE1_CCP1IE;
    INTCON = INTCON_PEIE;
}

void main(void)
{
    uint8_t ticks = 0;
    uint8_t byte;
    /* STATUS.TO is 0 only after a watchdog time-out reset (§14.3). */
    uint8_t watchdog = (STATUS & STATUS_TO) ? 0u : 1u;

    hal_init();
    board_init();
    if (watchdog)
        board_watchdog_reset();
    irq_on();
    for (;;) {
        CLRWDT();
        if (RCSTA & RCSTA_OERR) {
            /* The 2-byte FIFO overflowed: restart the receiver, drop what it holds
             * (the bytes around the gap belong to a broken frame) and reset the parser. */
            RCSTA &= (uint8_t)~RCSTA_CREN;
            RCSTA |= RCSTA_CREN;
            while (PIR1 & PIR1_RCIF)
                rx_discard = RCREG;
            board_link_error(ERR_OVERRUN);
        } else if (PIR1 & PIR1_RCIF) {
            if (RCSTA & RCSTA_FERR) {
                rx_discard = RCREG; /* the byte is garbage, but reading it clears RCIF and FERR */
                board_link_error(ERR_FRAMING);
            } else {
                byte = RCREG;
                board_rx_byte(byte);
                board_poll();
            }
        }
        if (ticks_pending) {
            irq_off();
            ticks_pending--;
            irq_on();
            board_tick_10ms();
            if (!(ADCON0 & ADCON0_GO)) {
                adc_sum += (uint16_t)(((uint16_t)ADRESH << 8) | ADRESL);
                if (++adc_n >= 64u) {
                    adc_avg = adc_sum >> 6;
                    adc_sum = 0;
                    adc_n = 0;
                }
                ADCON0 |= ADCON0_GO; /* the next one; the 10 ms since gave the hold capacitor its time */
            }
            if (++ticks >= TICKS_PER_SECOND) {
                ticks = 0;
                board_tick_second();
            }
        }
#ifdef ALM_TEST_HANG
        /* Test build only: level 20 hangs the loop, so the watchdog must reset the part. */
        if (board_output_level() == BOARD_MAX_LEVEL)
            for (;;)
                ;
#endif
    }
}
