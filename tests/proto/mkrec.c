/* Test helper: writes a recording of three FRAMELETs (as stimuli, "in") on
 * channel "framelet"; with --perturb the pixels of the second differ, to
 * check that rtp-replay --check notices. --rect MODE writes three
 * object-space FRAMELETs of a 16x8 image whose columns 0-3 hold no hit:
 * full (the whole image), tight (columns 4-15, the same pixels), cut
 * (columns 5-15: column 4's hits lost), screen (tight, but screen space,
 * whose rectangle is the tile's). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "proto/record.h"

static uint8_t px[16 * 8 * 3], dep[16 * 8 * 4];

int main(int argc, char **argv)
{
    if (argc < 2 || argv[1][0] == '-') {
        fprintf(stderr, "usage: proto-mkrec FILE [--perturb | --rect full|tight|cut|screen]\n");
        return 2;
    }
    bool perturb = argc > 2 && strcmp(argv[2], "--perturb") == 0;
    const char *mode = argc > 3 && strcmp(argv[2], "--rect") == 0 ? argv[3] : NULL;
    uint32_t x0 = 0;
    if (mode && strcmp(mode, "full") != 0)
        x0 = strcmp(mode, "cut") == 0 ? 5 : 4;
    if (mode && strcmp(mode, "full") != 0 && strcmp(mode, "tight") != 0 &&
        strcmp(mode, "cut") != 0 && strcmp(mode, "screen") != 0) {
        fprintf(stderr, "proto-mkrec: --rect %s: not full, tight, cut or screen\n", mode);
        return 2;
    }
    struct rtp_diag diag = {""};
    struct rtp_rec_writer *w = rtp_rec_create(argv[1], &diag);
    if (!w) {
        fprintf(stderr, "%s\n", diag.msg);
        return 1;
    }
    static uint8_t buf[4096];
    for (int i = 0; i < 3; i++) {
        for (size_t k = 0; k < sizeof px; k++)
            px[k] = (uint8_t)((k * 7 + (size_t)i) ^ (perturb && i == 1 ? 0x0f : 0));
        for (size_t k = 0; k < 16 * 8; k++) {
            float d = (float)(k + (size_t)i);
            memcpy(dep + k * 4, &d, 4);
        }
        if (mode) { /* columns 0-3 without a hit; the rectangle from column x0 */
            uint32_t rw = 16 - x0;
            for (uint32_t y = 0; y < 8; y++)
                for (uint32_t x = 0; x < rw; x++) {
                    uint32_t gx = x + x0;
                    float d = gx < 4 ? INFINITY : (float)(gx + 16 * y + (uint32_t)i);
                    uint8_t c = gx < 4 ? 0 : (uint8_t)(gx * 9 + y * 5 + (uint32_t)i);
                    memset(px + 3 * (y * rw + x), c, 3);
                    memcpy(dep + 4 * (y * rw + x), &d, 4);
                }
        }
        struct rtp_msg m = {.type = RTP_MSG_FRAMELET};
        m.u.framelet = (struct rtp_framelet){.frame_id = (uint64_t)i + 1,
                                             .rank = 0,
                                             .decomp = RTP_DECOMP_SCREEN,
                                             .nlayers = 1,
                                             .width = 16,
                                             .height = 8,
                                             .w = 16,
                                             .h = 8,
                                             .render_ms = 3.0f + (float)i,
                                             .cpu_ms = 2.5f + (float)i,
                                             .pixels = 100 + (uint32_t)i,
                                             .bgr = px,
                                             .depth = dep};
        if (mode) {
            m.u.framelet.decomp =
                strcmp(mode, "screen") == 0 ? RTP_DECOMP_SCREEN : RTP_DECOMP_OBJECT;
            m.u.framelet.x = x0;
            m.u.framelet.w = 16 - x0;
            m.u.framelet.pixels = 40 + (uint32_t)i; /* of the 88 the rectangles hold */
        }
        size_t len;
        if (rtp_msg_encode(&m, buf, sizeof buf, &len, &diag) ||
            rtp_rec_write(w, (uint64_t)i * 1000, RTP_REC_DIR_IN, "framelet", buf, len, &diag)) {
            fprintf(stderr, "%s\n", diag.msg);
            rtp_rec_abort(&w);
            return 1;
        }
    }
    return rtp_rec_close(&w, &diag) ? 1 : 0;
}
