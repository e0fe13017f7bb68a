/* What a board HAL provides to the portable core (hal/pic16f877a, hal/host,
 * tests/mock). All calls are synchronous. */
#ifndef ALM_HAL_H
#define ALM_HAL_H
#include <stdint.h>

/* Send one byte to the PC (blocks until the transmitter accepts it). */
void hal_uart_send(uint8_t byte);
/* Data EEPROM, addresses 0..255. An erased cell reads 0xFF. */
uint8_t hal_eeprom_read(uint8_t addr);
void hal_eeprom_write(uint8_t addr, uint8_t value);
/* Drive the outputs: LED bar bits (bit 0 = the lowest LED) for LED1..8, LED9..16 and
 * bits 0..3 for LED17..20 (the HAL puts them on its pins), the hand-over relay (1 = the board holds the AC, 0 = the
 * AC's thermostat), the compressor call (relay mode) and the PWM level 0..20 (PWM mode). */
void hal_outputs(uint8_t leds_b, uint8_t leds_d, uint8_t leds_a, uint8_t relay, uint8_t compressor,
                 uint8_t pwm_level);

/* Room sensor on AN0: the averaged 10-bit ADC reading (0..1023). */
uint16_t hal_room_adc(void);

#endif
