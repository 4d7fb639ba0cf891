/* tests/raycaster/test_hits: the n-th intersection on nested shells against
 * the reference and the analytic radii; bricks with ghost voxels (2, 3 and
 * 4 bricks, also of a sub-region) merged by nearest depth give the same
 * hits as the whole volume, and each brick's owned hits match the
 * reference's brick mode; each brick's footprint framelet changes no pixel
 * (bricks cut by the image border, outside it, holding the eye, below the
 * isovalue), also where it is cut to the box's blocks not below the
 * isovalue. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

#define W 72
#define H 64
#define MAXB 8

static uint8_t wbgr[W * H * 3], rbgr[RTP_HITS_MAX * W * H * 3];
static float wdep[W * H], rdep[RTP_HITS_MAX * W * H];
static uint8_t bbgr[MAXB][RTP_HITS_MAX * W * H * 3];
static float bdep[MAXB][RTP_HITS_MAX * W * H];
static uint8_t mbgr[W * H * 3];
static float mdep[W * H];
static uint8_t fbgr[RTP_HITS_MAX * W * H * 3];
static float fdep[RTP_HITS_MAX * W * H];
/* footprints seen over all cases: 0x0, part of the image, the whole;
 * smaller than the owned box's (its blocks not below span less) */
static int n_empty, n_part, n_whole, n_tight;

static void nth_vs_ref(struct rtp_rc *rc, const struct rcf_vol *v)
{
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    struct rcf_cmp c;
    const double dir[3] = {0.3, -1.0, 0.45};
    double diag = rcf_diag(v);
    for (uint32_t n = 1; n <= 4; n++) {
        rcf_frame(&fr, v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
        fr.nth = n;
        if (!tap_ok(rtp_rc_render(rc, &fr, NULL, &out, &rdiag) == 0,
                    "shells nth %u "
                    "renders",
                    n) ||
            rcf_ref(&fr, v, NULL, 1, rbgr, rdep, NULL))
            continue;
        rcf_compare(&c, out.bgr, out.depth, rbgr, rdep, W * H, 1e-3 * diag, 2);
        tap_ok(c.both > 200 && c.hit_mismatch <= W * H / 500 && c.depth_bad == 0 &&
                   c.chan_bad <= c.chan_total / 200,
               "shells hit %u = reference: %u hits, %u mask differences, "
               "depth max %.1e diag, %u/%u channels off by > 2",
               n, c.both, c.hit_mismatch, c.depth_max / diag, c.chan_bad, c.chan_total);
    }
    /* the centre pixel of a view through the centre: hits at the shells'
     * radii, alternating rising (up) and falling (down) surfaces */
    const double axis[3] = {0.0, -1.0, 0.0};
    rcf_frame(&fr, v, 2, 2, axis, 1.3, 0.5, RTP_SHADE_PHONG);
    fr.width = fr.height = 1;
    fr.assign[0].box[2] = fr.assign[0].box[3] = 1;
    double dist = 1.3 * diag;
    for (uint32_t n = 1; n <= 2 * v->truth.nshells && n <= 6; n++) {
        fr.nth = n;
        if (rtp_rc_render(rc, &fr, NULL, &out, &rdiag))
            continue;
        /* crossings from below to at-or-above: going inward, a rising
         * surface (up[]) is crossed upward; going outward after the
         * centre, a falling one (down[]) */
        uint32_t m = v->truth.nshells;
        double want = n <= m ? dist - v->truth.up[n - 1] : dist + v->truth.down[2 * m - n];
        tap_ok(fabs(out.depth[0] - want) < 0.02 * v->truth.period,
               "ray through the centre: hit %u at %.3f, analytic %.3f", n, (double)out.depth[0],
               want);
    }
}

/* Renders the bricks of `boxes` (origin xyz, size xyz) in object space,
 * merges the n-th nearest, compares with the whole; each brick's footprint
 * rendering (its assign), pasted into the image, must equal bit for bit
 * its whole-image rendering (no assign: the same owned box everywhere). */
static void bricks(struct rtp_rc *rc, const struct rcf_vol *v, const struct rtp_frame_req *whole_fr,
                   const char *what, const uint32_t (*boxes)[6], int nb)
{
    struct rtp_frame_req fr = *whole_fr;
    struct rtp_rc_out out;
    uint32_t n = fr.nth, ghost = (uint32_t)ceilf(fr.step) + 2;
    double diag = 0;
    for (int a = 0; a < 3; a++)
        diag += pow(fr.region_size[a] * (double)v->spacing[a], 2);
    diag = sqrt(diag);
    if (rcf_upload_whole(rc, v) || rtp_rc_render(rc, &fr, NULL, &out, &rdiag)) {
        tap_ok(false, "%s: whole renders", what);
        return;
    }
    memcpy(wbgr, out.bgr, sizeof wbgr);
    memcpy(wdep, out.depth, sizeof wdep);
    fr.decomp = RTP_DECOMP_OBJECT;
    fr.nassign = 0; /* each brick's assign is passed on its own (a valid FRAME_REQ) */
    int ref_ok = 0, empty = 0;
    size_t differ = 0, area = 0;
    for (int b = 0; b < nb; b++) {
        struct rtp_assign as = {(uint32_t)b, {0}};
        memcpy(as.box, boxes[b], sizeof as.box);
        if (rcf_upload(rc, v, boxes[b], boxes[b] + 3, ghost) ||
            rtp_rc_render(rc, &fr, NULL, &out, &rdiag)) {
            tap_ok(false, "%s: brick %d renders: %s", what, b, rdiag.msg);
            return;
        }
        memcpy(bbgr[b], out.bgr, (size_t)n * W * H * 3);
        memcpy(bdep[b], out.depth, (size_t)n * W * H * 4);
        if (rtp_rc_render(rc, &fr, &as, &out, &rdiag) || out.nlayers != n) {
            tap_ok(false, "%s: brick %d renders its footprint: %s", what, b, rdiag.msg);
            return;
        }
        rcf_paste(&out, W, H, fbgr, fdep, NULL);
        for (size_t i = 0; i < (size_t)n * W * H; i++)
            differ += memcmp(&fdep[i], &bdep[b][i], 4) != 0 ||
                      memcmp(fbgr + 3 * i, bbgr[b] + 3 * i, 3) != 0;
        area += (size_t)out.w * out.h;
        double blo[3], bhi[3];
        uint32_t br[4];
        for (int a = 0; a < 3; a++) {
            blo[a] = boxes[b][a] * (double)v->spacing[a];
            bhi[a] = (boxes[b][a] + boxes[b][3 + a]) * (double)v->spacing[a];
        }
        rtp_rc_footprint(&fr, blo, bhi, br);
        n_tight += out.w > 0 && (uint64_t)out.w * out.h < (uint64_t)br[2] * br[3];
        empty += out.w == 0;
        n_empty += out.w == 0;
        n_part += out.w > 0 && (size_t)out.w * out.h < W * H;
        n_whole += (size_t)out.w * out.h == W * H;
        /* the brick's own hits against the reference's brick mode */
        if (rcf_ref(&fr, v, boxes[b], n, rbgr, rdep, NULL) == 0) {
            struct rcf_cmp c;
            rcf_compare(&c, bbgr[b], bdep[b], rbgr, rdep, n * W * H, 1e-3 * diag, 2);
            ref_ok += c.hit_mismatch <= n * W * H / 500 && c.depth_bad == 0;
        }
    }
    tap_ok(ref_ok == nb,
           "%s: every brick's %u layers match the reference's "
           "brick mode (%d of %d)",
           what, n, ref_ok, nb);
    tap_ok(differ == 0,
           "%s: footprints (%.0f%% of the image per brick, %d empty) change no pixel "
           "(%zu differ)",
           what, 100.0 * (double)area / ((double)nb * W * H), empty, differ);
    /* merge: per pixel the n-th nearest of all bricks' hits */
    for (uint32_t p = 0; p < W * H; p++) {
        float best[RTP_HITS_MAX * MAXB];
        int who[RTP_HITS_MAX * MAXB], lay[RTP_HITS_MAX * MAXB], k = 0;
        for (int b = 0; b < nb; b++)
            for (uint32_t l = 0; l < n; l++)
                if (isfinite(bdep[b][l * W * H + p])) {
                    best[k] = bdep[b][l * W * H + p];
                    who[k] = b;
                    lay[k++] = (int)l;
                }
        for (int i = 1; i < k; i++) /* insertion sort by depth */
            for (int j = i; j > 0 && best[j] < best[j - 1]; j--) {
                float tf = best[j];
                best[j] = best[j - 1];
                best[j - 1] = tf;
                int ti = who[j];
                who[j] = who[j - 1];
                who[j - 1] = ti;
                ti = lay[j];
                lay[j] = lay[j - 1];
                lay[j - 1] = ti;
            }
        if ((uint32_t)k >= n) {
            mdep[p] = best[n - 1];
            memcpy(mbgr + 3 * p, bbgr[who[n - 1]] + ((size_t)lay[n - 1] * W * H + p) * 3, 3);
        } else {
            mdep[p] = INFINITY;
            memset(mbgr + 3 * p, 0, 3);
        }
    }
    struct rcf_cmp c;
    rcf_compare(&c, mbgr, mdep, wbgr, wdep, W * H, 1e-4 * diag, 2);
    tap_ok(c.both > 100 && c.hit_mismatch <= W * H / 1000 && c.depth_bad == 0 &&
               c.chan_bad <= c.chan_total / 200,
           "%s: %d bricks merged = whole (%u hits, %u mask differences, depth "
           "max %.1e diag, %u channels off by > 2)",
           what, nb, c.both, c.hit_mismatch, c.depth_max / diag, c.chan_bad);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr;

    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SHELLS;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 48;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "shells uploaded"), 1;
    nth_vs_ref(rc, &v);

    const double dir[3] = {0.8, -1.0, 0.6};
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    const uint32_t two[2][6] = {{0, 0, 0, 24, 48, 48}, {24, 0, 0, 24, 48, 48}};
    bricks(rc, &v, &fr, "shells 1st hit", two, 2);
    const uint32_t four[4][6] = {{0, 0, 0, 20, 27, 48},
                                 {20, 0, 0, 28, 27, 48},
                                 {0, 27, 0, 20, 21, 48},
                                 {20, 27, 0, 28, 21, 48}};
    fr.nth = 2;
    bricks(rc, &v, &fr, "shells 2nd hit", four, 4);
    fr.nth = 3;
    fr.step = 0.8f;
    const uint32_t three[3][6] = {
        {0, 0, 0, 48, 48, 13}, {0, 0, 13, 48, 48, 22}, {0, 0, 35, 48, 48, 13}};
    bricks(rc, &v, &fr, "shells 3rd hit step 0.8", three, 3);
    /* a sub-region: the box caps the surface; bricks of the region */
    fr.nth = 1;
    fr.step = 0.5f;
    fr.region_origin[0] = 8;
    fr.region_origin[1] = 4;
    fr.region_origin[2] = 10;
    fr.region_size[0] = 30;
    fr.region_size[1] = 40;
    fr.region_size[2] = 30;
    const uint32_t sub[2][6] = {{8, 4, 10, 30, 17, 30}, {8, 21, 10, 30, 23, 30}};
    bricks(rc, &v, &fr, "sub-region 30x40x30 (capped)", sub, 2);
    fr.region_origin[0] = fr.region_origin[1] = fr.region_origin[2] = 0;
    fr.region_size[0] = fr.region_size[1] = fr.region_size[2] = 48;
    /* 8 bricks seen from close by, the view panned: the image border cuts
     * bricks, some lie outside it */
    const uint32_t eight[8][6] = {{0, 0, 0, 24, 24, 24},   {24, 0, 0, 24, 24, 24},
                                  {0, 24, 0, 24, 24, 24},  {24, 24, 0, 24, 24, 24},
                                  {0, 0, 24, 24, 24, 24},  {24, 0, 24, 24, 24, 24},
                                  {0, 24, 24, 24, 24, 24}, {24, 24, 24, 24, 24, 24}};
    const double dclose[3] = {0.7, -1.0, 0.4};
    rcf_frame(&fr, &v, W, H, dclose, 0.75, 0.5, RTP_SHADE_PHONG);
    fr.center[0] += 12.0f;
    fr.center[2] -= 20.0f;
    int e0 = n_empty, p0 = n_part;
    bricks(rc, &v, &fr, "8 bricks, close and panned", eight, 8);
    fr.nth = 2;
    bricks(rc, &v, &fr, "8 bricks, close and panned, 2nd hit", eight, 8);
    tap_ok(n_empty > e0 && n_part > p0,
           "close and panned: some bricks cut by the image border (%d), some outside it (%d)",
           n_part - p0, n_empty - e0);
    /* the eye inside the volume (inside brick 0): that brick falls back to
     * the whole image, the others project (or lie behind the eye) */
    fr.nth = 1;
    fr.eye[0] = 14.0f;
    fr.eye[1] = 12.0f;
    fr.eye[2] = 16.0f;
    fr.center[0] = 40.0f;
    fr.center[1] = 30.0f;
    fr.center[2] = 26.0f;
    int w0 = n_whole;
    bricks(rc, &v, &fr, "8 bricks, the eye inside brick 0", eight, 8);
    tap_ok(n_whole > w0, "eye inside: %d bricks rendered the whole image", n_whole - w0);
    /* split at 8 voxels per axis: the corner brick 0..8 (with its blocks'
     * support, 0..10) lies outside the outer shell (radius 21.6 about 24):
     * wholly below the isovalue, in view */
    static uint32_t uneven[8][6];
    for (int b = 0; b < 8; b++)
        for (int a = 0; a < 3; a++) {
            uneven[b][a] = (b >> a & 1) ? 8 : 0;
            uneven[b][3 + a] = (b >> a & 1) ? 40 : 8;
        }
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    e0 = n_empty;
    bricks(rc, &v, &fr, "8 bricks split at 8, a corner below the isovalue",
           (const uint32_t(*)[6])uneven, 8);
    tap_ok(n_empty == e0 + 1, "the corner brick below the isovalue sends a 0x0 framelet (%d)",
           n_empty - e0);
    rcf_free(&v);

    pd.kind = RTP_PHANTOM_TORUS;
    pd.sizes[0] = 56;
    pd.sizes[1] = 48;
    pd.sizes[2] = 32;
    if (rcf_make(&v, &pd, RTP_VOXEL_U8) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "torus uploaded"), 1;
    const double dir2[3] = {0.2, 0.9, 1.0};
    rcf_frame(&fr, &v, W, H, dir2, 1.3, 0.5, RTP_SHADE_CURV_RAW);
    const uint32_t t2[2][6] = {{0, 0, 0, 29, 48, 32}, {29, 0, 0, 27, 48, 32}};
    bricks(rc, &v, &fr, "torus u8 curv-raw", t2, 2);
    rcf_free(&v);
    /* the footprints that change no pixel above: those of a box's blocks
     * not below the isovalue, smaller than the whole box's in some */
    tap_ok(n_tight > 0, "%d footprints cut to the blocks not below, smaller than their box's",
           n_tight);
    rtp_rc_destroy(&rc);
    return tap_done();
}
