/* tests/raycaster/mkcase (rc-mkcase): writes a recorded ray-caster case: a
 * sphere volume as a seed raw file (u16) and a .rtprec of FRAME_REQs
 * ("in", channel framereq) each followed by the FRAMELET expected from
 * rank 0 ("out", channel framelet), computed by the reference renderer:
 * a whole image (phong), a tile (normals), a brick (curv-raw, 2 layers,
 * cut to its footprint, rtp_rc_footprint); two translucent surfaces, a
 * whole image (phong, blended) and a brick (curv-raw: its crossings and
 * their surface plane);
 * one FRAME_REQ without rank 0 expects nothing.
 * Usage: rc-mkcase VOLUME.dat CASE.rtprec */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/record.h"
#include "tests/raycaster/rc_fixture.h"

#define W 64
#define H 48

#define NL RTP_HITS_MAX
static uint8_t bgr[NL * W * H * 3], buf[1 << 22];
static float dep[NL * W * H], cv[NL * W * H * 4];
static uint8_t cbgr[NL * W * H * 3], surf[NL * W * H], csurf[NL * W * H];
static float cdep[NL * W * H], ccv[NL * W * H * 2];

/* Cuts the rectangle r of nl whole-image layers out (layer-major). */
static void cut(const uint32_t r[4], uint32_t nl, bool curv)
{
    size_t px = (size_t)W * H, fpx = (size_t)r[2] * r[3];
    for (uint32_t l = 0; l < nl; l++)
        for (uint32_t y = 0; y < r[3]; y++) {
            size_t o = l * px + (size_t)(y + r[1]) * W + r[0], i = l * fpx + (size_t)y * r[2];
            memcpy(cbgr + i * 3, bgr + o * 3, (size_t)r[2] * 3);
            memcpy(cdep + i, dep + o, (size_t)r[2] * 4);
            if (curv)
                memcpy(ccv + i * 2, cv + o * 2, (size_t)r[2] * 8);
            memcpy(csurf + i, surf + o, r[2]);
        }
}

/* Layers of the rectangle r with a hit: what the raycaster sends (1 at
 * least). */
static uint32_t used_layers(const uint32_t r[4])
{
    uint32_t nl = 1;
    for (uint32_t l = 0; l < NL; l++)
        for (uint32_t y = 0; y < r[3]; y++)
            for (uint32_t x = 0; x < r[2]; x++)
                if (isfinite(dep[(size_t)l * W * H + (size_t)(y + r[1]) * W + r[0] + x]))
                    nl = l + 1;
    return nl;
}

static int put(struct rtp_rec_writer *w, uint64_t t, enum rtp_rec_dir dir, const char *ch,
               const struct rtp_msg *m)
{
    struct rtp_diag d = {{0}};
    size_t len;
    if (rtp_msg_encode(m, buf, sizeof buf, &len, &d) ||
        rtp_rec_write(w, t, dir, ch, buf, len, &d)) {
        fprintf(stderr, "rc-mkcase: %s\n", d.msg);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    struct rtp_phantom_desc pd;
    struct rcf_vol v;
    struct rtp_diag d = {{0}};
    static struct rtp_msg m, e;
    const double dir[3] = {0.9, 0.6, 0.4};
    if (argc != 3) {
        fprintf(stderr, "usage: rc-mkcase VOLUME.dat CASE.rtprec\n");
        return 2;
    }
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = 40;
    pd.sizes[1] = 36;
    pd.sizes[2] = 32;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16))
        return 1;
    /* seed raw: 3 x u16 sizes, one byte bits, voxels (little endian) */
    FILE *f = fopen(argv[1], "wb");
    uint16_t hdr[3] = {(uint16_t)v.sizes[0], (uint16_t)v.sizes[1], (uint16_t)v.sizes[2]};
    uint8_t bits = 16;
    size_t n = (size_t)v.sizes[0] * v.sizes[1] * v.sizes[2];
    if (!f || fwrite(hdr, 2, 3, f) != 3 || fwrite(&bits, 1, 1, f) != 1 ||
        fwrite(v.vox, 2, n, f) != n || fclose(f) != 0) {
        fprintf(stderr, "rc-mkcase: cannot write %s\n", argv[1]);
        return 1;
    }
    /* served as u16 unquantized: data = served, iso in those units */
    v.scale = 1.0;
    v.offset = 0.0;
    struct rtp_rec_writer *w = rtp_rec_create(argv[2], &d);
    if (!w) {
        fprintf(stderr, "rc-mkcase: %s\n", d.msg);
        return 1;
    }
    for (int c = 0; c < 6; c++) {
        struct rtp_frame_req *fr = &m.u.frame_req;
        m.type = RTP_MSG_FRAME_REQ;
        rcf_frame(fr, &v, W, H, dir, 1.2, 0.5 * 65535.0,
                  c == 0 || c == 3 ? RTP_SHADE_PHONG
                  : c == 1         ? RTP_SHADE_NORMALS
                                   : RTP_SHADE_CURV_RAW);
        fr->frame_id = (uint64_t)c + 1;
        uint32_t box[6] = {0, 0, 0, 24, 36, 32};
        bool multi = c == 3 || c == 4;
        if (multi) { /* an outer sphere at 0.4 over an inner one */
            fr->nsurf = 2;
            fr->surf[0].iso = 0.25f * 65535.0f;
            memcpy(fr->surf[0].rgb, rtp_surf_palette[1], sizeof fr->surf[0].rgb);
            fr->surf[0].opacity = 0.4f;
            fr->surf[1].iso = 0.75f * 65535.0f;
            memcpy(fr->surf[1].rgb, rtp_surf_palette[0], sizeof fr->surf[1].rgb);
            fr->surf[1].opacity = 1.0f;
        }
        bool brick = c == 2 || c == 4;
        if (c == 1) {
            uint32_t tile[4] = {16, 8, 40, 28};
            memcpy(fr->assign[0].box, tile, sizeof tile);
        } else if (brick) {
            fr->decomp = RTP_DECOMP_OBJECT;
            fr->nth = 2;
            fr->nassign = 2;
            memcpy(fr->assign[0].box, box, sizeof box);
            fr->assign[1].rank = 1;
            uint32_t b1[6] = {24, 0, 0, 16, 36, 32};
            memcpy(fr->assign[1].box, b1, sizeof b1);
        } else if (c == 5) {
            fr->assign[0].rank = 5; /* nothing for rank 0 */
        }
        if (put(w, (uint64_t)c * 1000, RTP_REC_DIR_IN, "framereq", &m))
            return 1;
        if (c == 5)
            break;
        uint32_t nl = c == 2 ? 2 : c == 4 ? NL : 1;
        if (rcf_ref_surf(fr, &v, brick ? box : NULL, nl, bgr, dep, brick ? cv : NULL, surf))
            return 1;
        memset(&e, 0, sizeof e);
        e.type = RTP_MSG_FRAMELET;
        struct rtp_framelet *fl = &e.u.framelet;
        fl->frame_id = fr->frame_id;
        fl->rank = 0;
        fl->decomp = fr->decomp;
        fl->nlayers = (uint8_t)nl;
        fl->has_curv = brick;
        fl->width = W;
        fl->height = H;
        if (c == 1) { /* cut the tile out of the whole-image reference */
            static uint8_t tb[W * H * 3];
            static float td[W * H];
            fl->x = 16, fl->y = 8, fl->w = 40, fl->h = 28;
            for (uint32_t y = 0; y < fl->h; y++) {
                memcpy(tb + (size_t)y * fl->w * 3, bgr + ((size_t)(y + fl->y) * W + fl->x) * 3,
                       (size_t)fl->w * 3);
                memcpy(td + (size_t)y * fl->w, dep + (size_t)(y + fl->y) * W + fl->x,
                       (size_t)fl->w * 4);
            }
            fl->bgr = tb;
            fl->depth = (const uint8_t *)td;
        } else if (brick) { /* the brick: its footprint */
            double lo[3], hi[3];
            uint32_t r[4];
            for (int a = 0; a < 3; a++) {
                lo[a] = box[a] * (double)v.spacing[a];
                hi[a] = (box[a] + box[3 + a]) * (double)v.spacing[a];
            }
            if (rtp_rc_footprint(fr, lo, hi, r) != RTP_RC_FOOT_SOME) {
                fprintf(stderr, "rc-mkcase: the brick should cover part of the image\n");
                return 1;
            }
            if (multi) /* the layers with a crossing, and their surfaces */
                nl = used_layers(r);
            cut(r, nl, true);
            fl->nlayers = (uint8_t)nl;
            fl->has_surf = multi;
            fl->surf = multi ? csurf : NULL;
            fl->x = r[0], fl->y = r[1], fl->w = r[2], fl->h = r[3];
            fl->bgr = cbgr;
            fl->depth = (const uint8_t *)cdep;
            fl->curv = (const uint8_t *)ccv;
        } else {
            fl->w = W;
            fl->h = H;
            fl->bgr = bgr;
            fl->depth = (const uint8_t *)dep;
            fl->curv = NULL;
        }
        if (put(w, (uint64_t)c * 1000 + 500, RTP_REC_DIR_OUT, "framelet", &e))
            return 1;
    }
    if (rtp_rec_close(&w, &d)) {
        fprintf(stderr, "rc-mkcase: %s\n", d.msg);
        return 1;
    }
    rcf_free(&v);
    return 0;
}
