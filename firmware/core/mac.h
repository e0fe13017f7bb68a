/* XTEA and the CBC-MAC of authenticated frames (core/mac.c), and the board state they
 * read. A separate file because SDCC's pic14 port keeps each file's temporaries in one
 * RAM bank (96 bytes at most). Internal to the core. */
#ifndef ALM_MAC_H
#define ALM_MAC_H
#include <stdint.h>

extern uint8_t rx_seq, rx_type, rx_buf[];
extern uint16_t code;
extern uint8_t pair_base;  /* EEPROM slot of the pairing record: the key is read from there */
extern uint8_t nonce_b[4];
extern uint8_t xb[8];      /* XTEA block / CBC-MAC state */

void xtea_block(void);                /* xb = E_K(xb) */
uint8_t mac_ok(uint8_t arglen);       /* rx_buf[arglen..+3] is the MAC of the frame in rx_* */

#endif
