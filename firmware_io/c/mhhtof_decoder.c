/* mhhtof serial link: reference decoder, encoder and watchdog. See mhhtof_decoder.h. */
#include "mhhtof_decoder.h"

uint16_t mhhtof_crc16(const uint8_t *data, size_t n, uint16_t crc) {
    /* Bitwise on purpose: 30 bytes x 8 shifts is cheap on a Cortex-M and needs no 512-byte table. */
    for (size_t i = 0; i < n; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (int b = 0; b < 8; ++b) {
            /* shift in uint16_t first: the same code then compiles warning-free at every -O level */
            uint16_t shifted = (uint16_t)(crc << 1);
            crc = (crc & 0x8000u) ? (uint16_t)(shifted ^ 0x1021u) : shifted;
        }
    }
    return crc;
}

void mhhtof_decoder_init(mhhtof_decoder_t *d) {
    d->n = 0;
    d->discarding = 0;
    for (int i = 0; i < MHHTOF_RX_STATUS_COUNT; ++i) {
        d->counts[i] = 0;
    }
}

/* COBS-decode buf[0..n) into raw; returns the decoded length or -1 when the code bytes overrun.
 * The buffer holds no 0x00 (it ends each frame), so a zero code byte cannot occur. */
static int cobs_decode(const uint8_t *buf, size_t n, uint8_t raw[MHHTOF_MAX_RAW_BYTES]) {
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = buf[i++];
        size_t end = i + (size_t)code - 1u;
        if (end > n) {
            return -1;
        }
        while (i < end) {
            raw[o++] = buf[i++];
        }
        if (i < n && code < 0xFFu) {
            raw[o++] = 0;
        }
    }
    /* o <= n - 1 <= MHHTOF_MAX_RAW_BYTES: each code byte yields at most one zero, the last none. */
    return (int)o;
}

static mhhtof_rx_status_t check_frame(const uint8_t *buf, size_t n, mhhtof_frame_t *out) {
    uint8_t raw[MHHTOF_MAX_RAW_BYTES];
    int m = cobs_decode(buf, n, raw);
    uint8_t expected_len = 0, extra = 0;
    if (m < MHHTOF_MIN_RAW_BYTES) {
        return MHHTOF_RX_FRAMING;
    }
    if ((int)raw[2] != m - MHHTOF_MIN_RAW_BYTES) {
        return MHHTOF_RX_LENGTH;
    }
    if (!mhhtof_msg_info(raw[1], &expected_len, &extra)) {
        return MHHTOF_RX_UNKNOWN_ID;
    }
    if (raw[2] != expected_len) {
        return MHHTOF_RX_LENGTH;
    }
    {
        uint16_t crc = mhhtof_crc16(raw, (size_t)m - 2u, 0xFFFFu);
        crc = mhhtof_crc16(&extra, 1u, crc);
        if (crc != (uint16_t)(raw[m - 2] | ((uint16_t)raw[m - 1] << 8))) {
            return MHHTOF_RX_CRC;
        }
    }
    out->seq = raw[0];
    out->msg_id = raw[1];
    out->len = raw[2];
    for (uint8_t k = 0; k < raw[2]; ++k) {
        out->payload[k] = raw[3 + k];
    }
    return MHHTOF_RX_OK;
}

mhhtof_rx_status_t mhhtof_decoder_push(mhhtof_decoder_t *d, uint8_t byte, mhhtof_frame_t *out) {
    mhhtof_rx_status_t status;
    if (byte != 0) {
        if (d->discarding) {
            return MHHTOF_RX_NONE;
        }
        if (d->n == MHHTOF_MAX_ENCODED_BYTES) {
            /* Overlong: count once, drop everything up to the next delimiter (resynchronise). */
            d->n = 0;
            d->discarding = 1;
            d->counts[MHHTOF_RX_OVERFLOW]++;
            return MHHTOF_RX_OVERFLOW;
        }
        d->buf[d->n++] = byte;
        return MHHTOF_RX_NONE;
    }
    if (d->discarding) {
        d->discarding = 0;
        return MHHTOF_RX_NONE;
    }
    if (d->n == 0) {
        return MHHTOF_RX_NONE; /* idle delimiters */
    }
    status = check_frame(d->buf, d->n, out);
    d->n = 0;
    d->counts[status]++;
    return status;
}

size_t mhhtof_encode_frame(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                           uint8_t out[MHHTOF_MAX_FRAME_BYTES]) {
    uint8_t raw[MHHTOF_MAX_RAW_BYTES];
    uint8_t expected_len = 0, extra = 0;
    size_t m, o = 1, code_at = 0;
    uint8_t code = 1;
    uint16_t crc;
    if (len > MHHTOF_MAX_PAYLOAD_BYTES || !mhhtof_msg_info(msg_id, &expected_len, &extra) || len != expected_len) {
        return 0;
    }
    raw[0] = seq;
    raw[1] = msg_id;
    raw[2] = len;
    for (uint8_t k = 0; k < len; ++k) {
        raw[3 + k] = payload[k];
    }
    crc = mhhtof_crc16(raw, (size_t)len + 3u, 0xFFFFu);
    crc = mhhtof_crc16(&extra, 1u, crc);
    raw[3 + len] = (uint8_t)(crc & 0xFFu);
    raw[4 + len] = (uint8_t)(crc >> 8);
    m = (size_t)len + 5u;
    /* COBS encode; frames are < 254 bytes, so no 0xFF block occurs. */
    for (size_t i = 0; i < m; ++i) {
        if (raw[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = raw[i];
            code++;
        }
    }
    out[code_at] = code;
    out[o++] = 0;
    return o;
}

void mhhtof_watchdog_init(mhhtof_watchdog_t *w) {
    w->deadline_ms = 0;
    w->armed = 0;
    w->expiries = 0;
}

void mhhtof_watchdog_feed(mhhtof_watchdog_t *w, uint32_t now_ms, uint16_t validity_ms, uint16_t max_validity_ms) {
    uint16_t v = validity_ms < max_validity_ms ? validity_ms : max_validity_ms;
    w->deadline_ms = now_ms + (uint32_t)v;
    w->armed = 1;
}

int mhhtof_watchdog_tick(mhhtof_watchdog_t *w, uint32_t now_ms) {
    /* now at or after the deadline, modulo 2^32; unsigned compare: no implementation-defined int32 cast */
    if (w->armed && (uint32_t)(now_ms - w->deadline_ms) < 0x80000000u) {
        w->armed = 0;
        w->expiries++;
        return 1;
    }
    return 0;
}
