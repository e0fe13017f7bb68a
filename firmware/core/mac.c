/* XTEA (Needham & Wheeler 1997) and the 4-byte CBC-MAC of authenticated frames.
 * See ../PROTOCOL.md, "Authentication". */
#include "board.h"
#include "hal.h"
#include "mac.h"

/* ---- XTEA (Needham & Wheeler 1997), 32 cycles, on xb[0..7] big-endian ---- */

static uint32_t key_word(uint8_t i)
{
    uint8_t a = (uint8_t)(pair_base + 3u + (uint8_t)(i << 2));
    return ((uint32_t)hal_eeprom_read(a) << 24) | ((uint32_t)hal_eeprom_read((uint8_t)(a + 1u)) << 16) |
           ((uint32_t)hal_eeprom_read((uint8_t)(a + 2u)) << 8) | hal_eeprom_read((uint8_t)(a + 3u));
}

static uint32_t xv0, xv1, xsum;

/* ((v << 4) ^ (v >> 5)) + v, once as a function: SDCC expands 32-bit shifts inline */
static uint32_t xtea_mix(uint32_t v)
{
    return ((v << 4) ^ (v >> 5)) + v;
}

void xtea_block(void)
{
    uint8_t i;
    xv0 = ((uint32_t)xb[0] << 24) | ((uint32_t)xb[1] << 16) | ((uint32_t)xb[2] << 8) | xb[3];
    xv1 = ((uint32_t)xb[4] << 24) | ((uint32_t)xb[5] << 16) | ((uint32_t)xb[6] << 8) | xb[7];
    xsum = 0;
    for (i = 0; i < 32u; i++) {
        xv0 += xtea_mix(xv1) ^ (xsum + key_word((uint8_t)(xsum & 3u)));
        xsum += 0x9E3779B9UL;
        xv1 += xtea_mix(xv0) ^ (xsum + key_word((uint8_t)((xsum >> 11) & 3u)));
    }
    xb[0] = (uint8_t)(xv0 >> 24);
    xb[1] = (uint8_t)(xv0 >> 16);
    xb[2] = (uint8_t)(xv0 >> 8);
    xb[3] = (uint8_t)xv0;
    xb[4] = (uint8_t)(xv1 >> 24);
    xb[5] = (uint8_t)(xv1 >> 16);
    xb[6] = (uint8_t)(xv1 >> 8);
    xb[7] = (uint8_t)xv1;
}

/* Byte k of the authenticated message: nonce[4] code[2] TYPE arglen SEQ args..., zero padded.
 * The length sits in the first block, so CBC-MAC over these prefix-free messages is sound. */
static uint8_t msg_byte(uint8_t k, uint8_t arglen)
{
    if (k < 4u)
        return nonce_b[k];
    if (k == 4u)
        return (uint8_t)(code >> 8);
    if (k == 5u)
        return (uint8_t)(code & 0xFFu);
    if (k == 6u)
        return rx_type;
    if (k == 7u)
        return arglen;
    if (k == 8u)
        return rx_seq;
    k = (uint8_t)(k - 9u);
    return k < arglen ? rx_buf[k] : 0u;
}

uint8_t mac_ok(uint8_t arglen)
{
    uint8_t k, j, n = (uint8_t)(9u + arglen), diff = 0;
    for (j = 0; j < 8u; j++)
        xb[j] = 0;
    for (k = 0; k < n; k = (uint8_t)(k + 8u)) {
        for (j = 0; j < 8u; j++)
            xb[j] ^= msg_byte((uint8_t)(k + j), arglen);
        xtea_block();
    }
    for (j = 0; j < BOARD_MAC_LEN; j++)
        diff |= (uint8_t)(xb[j] ^ rx_buf[arglen + j]);
    return diff == 0u;
}

