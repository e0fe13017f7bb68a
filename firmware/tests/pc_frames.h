/* The PC's side of protocol 2 for the host tests and the fuzz harness: request frames and the
 * reference XTEA-CBC-MAC, written apart from the board's (core/mac.c) so that a test checks one
 * against the other. Header-only (static inline): each harness is one C file. */
#ifndef PC_FRAMES_H
#define PC_FRAMES_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "../core/board.h"
#include "../core/crc16.h"

static inline uint32_t be32(const uint8_t *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static inline void put32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v >> 24); p[1] = (uint8_t)(v >> 16); p[2] = (uint8_t)(v >> 8); p[3] = (uint8_t)v;
}

/* XTEA, 32 cycles, big-endian words: encrypt the 8-byte block b in place with the 16-byte key k. */
static inline void ref_xtea(uint8_t *b, const uint8_t *k)
{
    uint32_t v0 = be32(b), v1 = be32(b + 4), sum = 0, kw[4];
    int i;
    for (i = 0; i < 4; i++)
        kw[i] = be32(k + 4 * i);
    for (i = 0; i < 32; i++) {
        v0 += (((v1 << 4) ^ (v1 >> 5)) + v1) ^ (sum + kw[sum & 3]);
        sum += 0x9E3779B9u;
        v1 += (((v0 << 4) ^ (v0 >> 5)) + v0) ^ (sum + kw[(sum >> 11) & 3]);
    }
    put32(b, v0);
    put32(b + 4, v1);
}

/* The 4-byte tag: XTEA-CBC-MAC with key k over nonce ‖ code ‖ TYPE ‖ n ‖ SEQ ‖ args, zero-padded
 * to whole blocks (PROTOCOL.md). */
static inline void ref_mac(uint8_t *tag, const uint8_t *k, const uint8_t *nonce, uint16_t code, uint8_t type,
                           uint8_t s, const uint8_t *args, uint8_t n)
{
    uint8_t msg[96] = {0}, st[8] = {0};
    size_t len, i, j;
    memcpy(msg, nonce, 4);
    msg[4] = (uint8_t)(code >> 8);
    msg[5] = (uint8_t)code;
    msg[6] = type;
    msg[7] = n;
    msg[8] = s;
    if (n)
        memcpy(msg + 9, args, n);
    len = (9u + n + 7u) / 8u * 8u;
    for (i = 0; i < len; i += 8) {
        for (j = 0; j < 8; j++)
            st[j] ^= msg[i + j];
        ref_xtea(st, k);
    }
    memcpy(tag, st, 4);
}

/* Build a request frame into buf, return its length. */
static inline size_t frame(uint8_t *buf, uint8_t s, uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint16_t crc = CRC16_INIT;
    size_t n = 0, i;
    buf[n++] = BOARD_SYNC1;
    buf[n++] = BOARD_SYNC2;
    buf[n++] = len;
    buf[n++] = (uint8_t)~len;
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

#endif
