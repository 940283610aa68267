/* mhhtof serial link: reference frame decoder, encoder and motor watchdog (SPEC §16).
 *
 * Portable C99, no dynamic memory, no stdio: what the belt's microcontroller runs. Feed received bytes one
 * at a time to mhhtof_decoder_push() (from the UART interrupt or a ring buffer drained by the main loop);
 * call mhhtof_watchdog_tick() every millisecond or so and switch every motor off when it says so.
 *
 * The decoding rules are the Python FrameDecoder's (firmware_io/framing.py), byte for byte; the tests
 * drive both with the same golden frames, random bytes and corrupted frames and require identical output.
 */
#ifndef MHHTOF_DECODER_H
#define MHHTOF_DECODER_H

#include <stddef.h>
#include <stdint.h>

#include "mhhtof_messages.h"

#define MHHTOF_MAX_ENCODED_BYTES (MHHTOF_MAX_FRAME_BYTES - 1) /* the 0x00 delimiter is the last byte */
#define MHHTOF_MAX_RAW_BYTES (MHHTOF_MAX_ENCODED_BYTES - 1)   /* COBS adds 1 byte below 254 bytes */
#define MHHTOF_MIN_RAW_BYTES (MHHTOF_HEADER_BYTES + MHHTOF_CRC_BYTES)

/* Outcome of one byte: NONE while a frame is in progress, else the fate of the frame it completed. */
typedef enum {
    MHHTOF_RX_NONE = -1,
    MHHTOF_RX_OK = 0,
    MHHTOF_RX_FRAMING = 1,   /* COBS invalid or fewer than 5 decoded bytes */
    MHHTOF_RX_OVERFLOW = 2,  /* more than 64 bytes: discarded up to the next 0x00 */
    MHHTOF_RX_LENGTH = 3,    /* len field disagrees with the frame size or the message's payload length */
    MHHTOF_RX_UNKNOWN_ID = 4,
    MHHTOF_RX_CRC = 5
} mhhtof_rx_status_t;

#define MHHTOF_RX_STATUS_COUNT 6

typedef struct {
    uint8_t seq;
    uint8_t msg_id;
    uint8_t len;
    uint8_t payload[MHHTOF_MAX_PAYLOAD_BYTES];
} mhhtof_frame_t;

typedef struct {
    uint8_t buf[MHHTOF_MAX_ENCODED_BYTES];
    uint8_t n;
    uint8_t discarding;
    uint32_t counts[MHHTOF_RX_STATUS_COUNT]; /* indexed by mhhtof_rx_status_t; wrap after 2^32 */
} mhhtof_decoder_t;

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), continuing from crc. */
uint16_t mhhtof_crc16(const uint8_t *data, size_t n, uint16_t crc);

void mhhtof_decoder_init(mhhtof_decoder_t *d);
/* Push one received byte; on MHHTOF_RX_OK *out holds the accepted frame. */
mhhtof_rx_status_t mhhtof_decoder_push(mhhtof_decoder_t *d, uint8_t byte, mhhtof_frame_t *out);

/* Encode one frame (delimiter included) into out[MHHTOF_MAX_FRAME_BYTES]; returns its length, or 0 when
 * the payload is too long or the id unknown. */
size_t mhhtof_encode_frame(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                           uint8_t out[MHHTOF_MAX_FRAME_BYTES]);

/* Motor watchdog: every motor off once the last GUIDANCE's validity has run out (SPEC §16).
 * Times are a free-running millisecond counter; differences are taken modulo 2^32, so the counter
 * may wrap (valid while no deadline lies more than 2^31 ms ahead). */
typedef struct {
    uint32_t deadline_ms;
    uint8_t armed;      /* 1 while the motors may run */
    uint32_t expiries;  /* times the validity ran out */
} mhhtof_watchdog_t;

void mhhtof_watchdog_init(mhhtof_watchdog_t *w);
/* A GUIDANCE arrived at now_ms: motors may run for min(validity_ms, max_validity_ms) from now. */
void mhhtof_watchdog_feed(mhhtof_watchdog_t *w, uint32_t now_ms, uint16_t validity_ms, uint16_t max_validity_ms);
/* Returns 1 exactly once, at the first tick at or after the deadline: switch every motor off now. */
int mhhtof_watchdog_tick(mhhtof_watchdog_t *w, uint32_t now_ms);

#endif /* MHHTOF_DECODER_H */
