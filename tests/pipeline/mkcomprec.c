/* mkcomprec: writes a recorded-message file for the compositor replay test:
 * FRAME_REQs and FRAMELETs as stimuli ('in'), and the FRAMEs the compositor
 * must answer ('out'), computed here by brute force (every pixel's hits of
 * every rank, sorted), independently of compositor/composite.c. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/record.h"

#define W 96
#define H 64
#define MAXL 4

static struct rtp_rec_writer *wr;
static uint64_t t_us;
static uint8_t *enc;
static size_t enc_cap = 64u << 20;

static int put(enum rtp_rec_dir dir, const char *chan, const struct rtp_msg *m)
{
    struct rtp_diag d = {{0}};
    size_t len;
    int rc = rtp_msg_encode(m, enc, enc_cap, &len, &d);
    if (!rc)
        rc = rtp_rec_write(wr, t_us, dir, chan, enc, len, &d);
    if (rc)
        fprintf(stderr, "mkcomprec: %s: %s\n", chan, d.msg);
    t_us += 1000;
    return rc;
}

/* Rank r's hit l at pixel (x, y): depth or +inf; lists are nearest first. */
static float hit_depth(uint32_t r, uint32_t l, uint32_t x, uint32_t y)
{
    uint32_t p = y * W + x;
    if ((p * 13 + r * 7) % 9 == 0)
        return INFINITY;
    float base = 20.0f + 4.0f * (float)l + (float)((p * 5 + r * 11) % 17) * 0.2f;
    return base + (float)r * 0.013f;
}

static void hit_color(uint32_t r, uint32_t l, uint32_t x, uint32_t y, uint8_t c[3])
{
    c[0] = (uint8_t)(x * 2 + r);
    c[1] = (uint8_t)(y * 3 + l * 40);
    c[2] = (uint8_t)(r * 60 + 10);
}

static uint8_t fl_bgr[W * H * 3 * MAXL];
static float fl_depth[W * H * MAXL], fl_curv[W * H * 2 * MAXL];
static uint8_t fr_bgr[W * H * 3];
static float fr_depth[W * H], fr_curv[W * H * 2];

/* One frame: the FRAME_REQ, each listed rank's framelet, the expected
 * FRAME (degraded when `present` lacks ranks), optionally a late framelet. */
static int frame(uint64_t id, enum rtp_decomp dc, uint32_t n, uint32_t nth, bool curv,
                 uint32_t present_mask, bool late_extra)
{
    static struct rtp_msg m;
    memset(&m, 0, sizeof m);
    m.type = RTP_MSG_FRAME_REQ;
    struct rtp_frame_req *q = &m.u.frame_req;
    q->frame_id = id;
    q->eye[0] = 1;
    q->up[2] = 1;
    q->fov_deg = 40;
    q->width = W;
    q->height = H;
    rtp_frame_req_one_surface(q, 0.5f);
    q->nth = nth;
    q->shade = curv ? RTP_SHADE_CURV_RAW : RTP_SHADE_PHONG;
    q->filter = RTP_FILTER_CUBIC;
    q->decomp = (uint8_t)dc;
    q->step = 0.5f;
    q->region_size[0] = q->region_size[1] = q->region_size[2] = 64;
    q->deadline_ms = 300;
    q->nassign = n;
    for (uint32_t r = 0; r < n; r++) {
        q->assign[r].rank = r;
        if (dc == RTP_DECOMP_SCREEN) {
            q->assign[r].box[0] = 0;
            q->assign[r].box[1] = H * r / n;
            q->assign[r].box[2] = W;
            q->assign[r].box[3] = H * (r + 1) / n - H * r / n;
        } else {
            q->assign[r].box[0] = 64 * r / n;
            q->assign[r].box[3] = 64 * (r + 1) / n - 64 * r / n;
            q->assign[r].box[4] = q->assign[r].box[5] = 64;
        }
    }
    struct rtp_frame_req req = *q;
    int rc = put(RTP_REC_DIR_IN, "framereq", &m);
    /* framelets */
    for (uint32_t r = 0; r < n && !rc; r++) {
        if (!(present_mask & (1u << r)))
            continue;
        bool obj = dc == RTP_DECOMP_OBJECT;
        uint32_t x0 = obj ? 0 : req.assign[r].box[0], y0 = obj ? 0 : req.assign[r].box[1];
        uint32_t w = obj ? W : req.assign[r].box[2], h = obj ? H : req.assign[r].box[3];
        uint32_t nl = obj ? nth : 1;
        size_t lpx = (size_t)w * h;
        for (uint32_t l = 0; l < nl; l++)
            for (uint32_t y = 0; y < h; y++)
                for (uint32_t x = 0; x < w; x++) {
                    size_t o = l * lpx + (size_t)y * w + x;
                    uint32_t hl = obj ? l : nth - 1;
                    fl_depth[o] = hit_depth(r, hl, x0 + x, y0 + y);
                    hit_color(r, hl, x0 + x, y0 + y, fl_bgr + 3 * o);
                    fl_curv[2 * o] = (float)(r + 1);
                    fl_curv[2 * o + 1] = (float)hl;
                }
        memset(&m, 0, sizeof m);
        m.type = RTP_MSG_FRAMELET;
        struct rtp_framelet *f = &m.u.framelet;
        f->frame_id = id;
        f->rank = r;
        f->decomp = (uint8_t)dc;
        f->nlayers = (uint8_t)nl;
        f->has_curv = curv;
        f->width = W;
        f->height = H;
        f->x = x0;
        f->y = y0;
        f->w = w;
        f->h = h;
        f->render_ms = 10.0f + (float)r;
        f->cpu_ms = 9.0f + (float)r;
        f->pixels = w * h / 2 + r;
        f->bgr = fl_bgr;
        f->depth = (const uint8_t *)fl_depth;
        f->curv = curv ? (const uint8_t *)fl_curv : NULL;
        rc = put(RTP_REC_DIR_IN, "framelet", &m);
    }
    /* expected frame, by brute force */
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++) {
            size_t p = (size_t)y * W + x;
            float bd = INFINITY;
            uint32_t br = 0, bl = 0;
            bool any = false;
            if (dc == RTP_DECOMP_SCREEN) {
                uint32_t r = 0;
                while (r + 1 < n && y >= req.assign[r + 1].box[1])
                    r++;
                if (present_mask & (1u << r)) {
                    bd = hit_depth(r, nth - 1, x, y);
                    br = r;
                    bl = nth - 1;
                    any = true;
                }
            } else {
                float all[64] = {0};
                uint32_t who[64] = {0}, lay[64] = {0}, k = 0;
                for (uint32_t r = 0; r < n; r++) {
                    if (!(present_mask & (1u << r)))
                        continue;
                    for (uint32_t l = 0; l < nth; l++) {
                        float dd = hit_depth(r, l, x, y);
                        if (isinf(dd))
                            break;
                        uint32_t j = k++;
                        while (j > 0 && all[j - 1] > dd) {
                            all[j] = all[j - 1];
                            who[j] = who[j - 1];
                            lay[j] = lay[j - 1];
                            j--;
                        }
                        all[j] = dd;
                        who[j] = r;
                        lay[j] = l;
                    }
                }
                if (k >= nth) {
                    bd = all[nth - 1];
                    br = who[nth - 1];
                    bl = lay[nth - 1];
                    any = true;
                }
            }
            fr_depth[p] = any ? bd : INFINITY;
            if (any && !isinf(bd)) {
                hit_color(br, bl, x, y, fr_bgr + 3 * p);
                fr_curv[2 * p] = (float)(br + 1);
                fr_curv[2 * p + 1] = (float)bl;
            } else {
                memset(fr_bgr + 3 * p, 0, 3);
                fr_curv[2 * p] = fr_curv[2 * p + 1] = 0;
            }
            if (any && isinf(bd) && dc == RTP_DECOMP_SCREEN) {
                /* a tile pixel without a hit: the raycaster's zeros */
                memset(fr_bgr + 3 * p, 0, 3);
                fr_curv[2 * p] = (float)(br + 1);
                fr_curv[2 * p + 1] = (float)bl;
                hit_color(br, bl, x, y, fr_bgr + 3 * p);
            }
        }
    memset(&m, 0, sizeof m);
    m.type = RTP_MSG_FRAME;
    struct rtp_frame *fr = &m.u.frame;
    fr->frame_id = id;
    fr->width = W;
    fr->height = H;
    fr->has_curv = curv;
    for (uint32_t r = 0; r < n; r++) {
        if (present_mask & (1u << r)) {
            fr->ranks[fr->nranks].rank = r;
            fr->ranks[fr->nranks].render_ms = 10.0f + (float)r;
            fr->ranks[fr->nranks].cpu_ms = 9.0f + (float)r;
            uint32_t area =
                dc == RTP_DECOMP_OBJECT ? W * H : req.assign[r].box[2] * req.assign[r].box[3];
            fr->ranks[fr->nranks].pixels = area / 2 + r;
            fr->nranks++;
        } else {
            fr->missing[fr->nmissing++] = r;
        }
    }
    fr->flags = fr->nmissing ? RTP_FRAME_DEGRADED : 0;
    fr->bgr = fr_bgr;
    fr->depth = (const uint8_t *)fr_depth;
    fr->curv = curv ? (const uint8_t *)fr_curv : NULL;
    if (!rc)
        rc = put(RTP_REC_DIR_OUT, "frame", &m);
    if (!rc && late_extra) {
        /* a framelet of this (already sent) frame: must be dropped */
        memset(&m, 0, sizeof m);
        m.type = RTP_MSG_FRAMELET;
        struct rtp_framelet *f = &m.u.framelet;
        f->frame_id = id;
        f->rank = 0;
        f->decomp = (uint8_t)dc;
        f->nlayers = 1;
        f->width = W;
        f->height = H;
        f->w = dc == RTP_DECOMP_OBJECT ? W : req.assign[0].box[2];
        f->h = dc == RTP_DECOMP_OBJECT ? H : req.assign[0].box[3];
        f->bgr = fl_bgr;
        f->depth = (const uint8_t *)fl_depth;
        rc = put(RTP_REC_DIR_IN, "framelet", &m);
    }
    return rc;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: mkcomprec OUT.rtprec\n");
        return 2;
    }
    struct rtp_diag d = {{0}};
    enc = malloc(enc_cap);
    wr = enc ? rtp_rec_create(argv[1], &d) : NULL;
    if (!wr) {
        fprintf(stderr, "mkcomprec: %s: %s\n", argv[1], d.msg);
        return 1;
    }
    int rc = frame(0, RTP_DECOMP_SCREEN, 3, 1, false, 7, true);
    if (!rc) { /* a truncated framelet: logged and dropped, nothing breaks */
        size_t len;
        static struct rtp_msg m;
        memset(&m, 0, sizeof m);
        m.type = RTP_MSG_FRAMELET;
        m.u.framelet = (struct rtp_framelet){.frame_id = 1,
                                             .rank = 0,
                                             .decomp = RTP_DECOMP_OBJECT,
                                             .nlayers = 1,
                                             .width = W,
                                             .height = H,
                                             .w = W,
                                             .h = H,
                                             .bgr = fl_bgr,
                                             .depth = (const uint8_t *)fl_depth};
        rc = rtp_msg_encode(&m, enc, enc_cap, &len, &d);
        if (!rc)
            rc = rtp_rec_write(wr, t_us, RTP_REC_DIR_IN, "framelet", enc, len / 2, &d);
    }
    if (!rc)
        rc = frame(1, RTP_DECOMP_OBJECT, 3, 1, false, 7, false);
    if (!rc)
        rc = frame(2, RTP_DECOMP_OBJECT, 3, 2, true, 7, true);
    if (!rc)
        rc = frame(3, RTP_DECOMP_OBJECT, 4, 3, true, 15, false);
    if (!rc)
        rc = frame(4, RTP_DECOMP_SCREEN, 2, 2, true, 3, false);
    if (!rc) /* rank 1 never sends: degraded after the deadline */
        rc = frame(5, RTP_DECOMP_OBJECT, 3, 2, false, 5, false);
    if (!rc)
        rc = frame(6, RTP_DECOMP_SCREEN, 4, 1, false, 11, false);
    if (rc) {
        rtp_rec_abort(&wr);
        free(enc);
        return 1;
    }
    rc = rtp_rec_close(&wr, &d);
    free(enc);
    if (rc) {
        fprintf(stderr, "mkcomprec: %s\n", d.msg);
        return 1;
    }
    return 0;
}
