/* Test driver for the reference decoder: the Python tests pipe bytes or commands in and compare lines.
 *   test_driver decode    stdin: raw bytes.  stdout per completed frame: "F seq id payloadhex | NAME f=v ..."
 *                         or "E status"; last line "C ok framing overflow length unknown_id crc".
 *   test_driver encode    stdin lines "seq id payloadhex"; stdout lines with the frame hex (or "ERR").
 *   test_driver watchdog  stdin lines "F now validity max" (feed) or "T now" (tick);
 *                         stdout per tick "T now on|off|expired".
 */
#define MHHTOF_MESSAGES_WITH_PRINT
#include <stdio.h>
#include <string.h>

#include "mhhtof_decoder.h"

static int run_decode(void) {
    static mhhtof_decoder_t dec;
    static mhhtof_frame_t frame;
    int c;
    mhhtof_decoder_init(&dec);
    while ((c = getchar()) != EOF) {
        mhhtof_rx_status_t s = mhhtof_decoder_push(&dec, (uint8_t)c, &frame);
        if (s == MHHTOF_RX_OK) {
            printf("F %u %u ", (unsigned)frame.seq, (unsigned)frame.msg_id);
            for (uint8_t k = 0; k < frame.len; ++k) {
                printf("%02x", (unsigned)frame.payload[k]);
            }
            fputs(" | ", stdout);
            mhhtof_print_message(frame.msg_id, frame.payload, stdout);
            putchar('\n');
        } else if (s != MHHTOF_RX_NONE) {
            printf("E %d\n", (int)s);
        }
    }
    printf("C");
    for (int i = 0; i < MHHTOF_RX_STATUS_COUNT; ++i) {
        printf(" %lu", (unsigned long)dec.counts[i]);
    }
    putchar('\n');
    return 0;
}

static int hexval(int ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    return -1;
}

static int run_encode(void) {
    char line[512];
    while (fgets(line, sizeof line, stdin)) {
        unsigned seq, id;
        char hex[256] = {0};
        uint8_t payload[MHHTOF_MAX_PAYLOAD_BYTES + 1];
        uint8_t out[MHHTOF_MAX_FRAME_BYTES];
        size_t hl, n = 0, len;
        int fields = sscanf(line, "%u %u %255s", &seq, &id, hex);
        if (fields < 2) continue;
        hl = strlen(hex);
        if (hl % 2 || hl / 2 > MHHTOF_MAX_PAYLOAD_BYTES) { puts("ERR"); continue; }
        for (; n < hl / 2; ++n) {
            payload[n] = (uint8_t)(hexval(hex[2 * n]) * 16 + hexval(hex[2 * n + 1]));
        }
        len = mhhtof_encode_frame((uint8_t)seq, (uint8_t)id, payload, (uint8_t)n, out);
        if (!len) { puts("ERR"); continue; }
        for (size_t k = 0; k < len; ++k) printf("%02x", (unsigned)out[k]);
        putchar('\n');
    }
    return 0;
}

static int run_watchdog(void) {
    char line[128];
    mhhtof_watchdog_t wd;
    mhhtof_watchdog_init(&wd);
    while (fgets(line, sizeof line, stdin)) {
        unsigned long now, validity, max;
        if (sscanf(line, "F %lu %lu %lu", &now, &validity, &max) == 3) {
            mhhtof_watchdog_feed(&wd, (uint32_t)now, (uint16_t)validity, (uint16_t)max);
        } else if (sscanf(line, "T %lu", &now) == 1) {
            int fired = mhhtof_watchdog_tick(&wd, (uint32_t)now);
            printf("T %lu %s\n", now, fired ? "expired" : (wd.armed ? "on" : "off"));
        }
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 2 && strcmp(argv[1], "decode") == 0) return run_decode();
    if (argc == 2 && strcmp(argv[1], "encode") == 0) return run_encode();
    if (argc == 2 && strcmp(argv[1], "watchdog") == 0) return run_watchdog();
    fputs("usage: test_driver decode|encode|watchdog\n", stderr);
    return 2;
}
