/* tests/raycaster/test_skip: empty-space skipping changes no pixel: the same
 * FRAME_REQs with and without RTP_FRAME_NO_SKIP give bit-identical colour,
 * depth and curvature, on several volumes, isovalues, shadings, filters,
 * n-th hits and in object space; the proxy geometry changes none either,
 * also on the bench's full-size head and views at 512^2; and skipping does
 * save fetches. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

#define W 80
#define H 64
#define NL 3

/* pixels (times layers) of the largest case: the head at the bench's 512^2 */
#define MAXPX (512 * 512)
static uint8_t bgr0[MAXPX * 3];
static float dep0[MAXPX], cv0[MAXPX * 2];
static int nproxy; /* cases rendered with the proxy geometry */

/* Keeps rendering a in bgr0, dep0 and cv0; returns its pixels (times
 * layers) and adds its hits to *hits. */
static size_t keep(const struct rtp_rc_out *a, size_t *hits)
{
    size_t n = (size_t)a->w * a->h * a->nlayers;
    memcpy(bgr0, a->bgr, n * 3);
    memcpy(dep0, a->depth, n * 4);
    memcpy(cv0, a->curv, n * 8);
    for (size_t i = 0; i < n; i++)
        *hits += isfinite(dep0[i]);
    return n;
}

/* Pixels of b whose depth, colour or (with curv) k1, k2 bits differ from
 * the kept rendering's. */
static size_t differ(const struct rtp_rc_out *b, size_t n, bool curv)
{
    size_t diff = 0;
    for (size_t i = 0; i < n; i++)
        diff += memcmp(&dep0[i], &b->depth[i], 4) != 0 ||
                memcmp(bgr0 + 3 * i, b->bgr + 3 * i, 3) != 0 ||
                (curv && memcmp(cv0 + 2 * i, b->curv + 2 * i, 8) != 0);
    return diff;
}

static void same(struct rtp_rc *rc, struct rtp_frame_req *fr, const struct rtp_assign *as,
                 const char *what)
{
    struct rtp_rc_out a, b;
    size_t n, hits = 0, diff;
    fr->flags = RTP_FRAME_NO_SKIP;
    if (!tap_ok(rtp_rc_render(rc, fr, as, &a, &rdiag) == 0,
                "%s: renders without "
                "skipping %s",
                what, rdiag.msg))
        return;
    n = keep(&a, &hits);
    fr->flags = 0;
    if (!tap_ok(rtp_rc_render(rc, fr, as, &b, &rdiag) == 0,
                "%s: renders with "
                "skipping",
                what))
        return;
    diff = differ(&b, n, a.has_curv);
    tap_ok(hits > 0 && diff == 0, "%s: skipping changes no pixel (%zu hits, %zu differ)", what,
           hits, diff);
    if (!b.proxy)
        return;
    /* the proxy geometry (on above) moves only the start of the march */
    size_t faces = b.proxy_faces;
    rtp_rc_set_proxy(rc, false);
    int r = rtp_rc_render(rc, fr, as, &b, &rdiag);
    rtp_rc_set_proxy(rc, true);
    if (!tap_ok(r == 0 && !b.proxy, "%s: renders without the proxy", what))
        return;
    diff = differ(&b, n, a.has_curv);
    tap_ok(faces > 0 && diff == 0,
           "%s: the proxy geometry (%zu faces) changes no pixel (%zu differ)", what, faces, diff);
    nproxy++;
}

/* The bench's head, image size and views (an orbit of 8 frames): a crack
 * in the proxy geometry misses a few pixels in a million, which the small
 * cases above can miss. Proxy on against off, both with skipping. */
static void proxy_orbit(struct rtp_rc *rc, struct rtp_phantom_desc *pd)
{
    struct rcf_vol v;
    struct rtp_frame_req fr;
    const double front[3] = {0.0, 1.0, 0.25}; /* the bench's views: the face */
    size_t diff = 0, hits = 0, tdiff = 0, thits = 0, wfaces = 0, tfaces = 0;
    pd->sizes[0] = pd->sizes[1] = 256;
    pd->sizes[2] = 128;
    pd->edge = 0;
    if (!tap_ok(rcf_make(&v, pd, RTP_VOXEL_U8) == 0 && rcf_upload_whole(rc, &v) == 0,
                "full-size head uploaded"))
        return;
    rcf_frame(&fr, &v, 512, 512, front, 1.0, RTP_HEAD_ISO_SKIN, RTP_SHADE_PHONG);
    fr.fov_deg = 40.0f;
    for (int i = 0; i < 8; i++) {
        struct rtp_rc_out a, b;
        double dist = 1.25 * 256.0, ang = 0.05 * i; /* 1.25 x the largest extent */
        fr.eye[0] = (float)(fr.center[0] + dist * sin(ang));
        fr.eye[1] = (float)(fr.center[1] + dist * cos(ang));
        fr.eye[2] = (float)(fr.center[2] + 0.25 * dist);
        if (rtp_rc_render(rc, &fr, NULL, &a, &rdiag) != 0 || !a.proxy)
            break;
        wfaces += a.proxy_faces;
        size_t n = keep(&a, &hits);
        rtp_rc_set_proxy(rc, false);
        int r = rtp_rc_render(rc, &fr, NULL, &b, &rdiag);
        rtp_rc_set_proxy(rc, true);
        if (r != 0)
            break;
        diff += differ(&b, n, false);
        nproxy += i == 0;
        /* tile i of 8 (3 rows: 3, 3, 2): a tile draws only the proxy faces
         * of the block rows it may see */
        uint32_t row = i < 3 ? 0 : i < 6 ? 1 : 2, cols = row < 2 ? 3 : 2, col = i - 3 * row;
        struct rtp_assign t = {0,
                               {512 * col / cols, 512 * row / 3,
                                512 * (col + 1) / cols - 512 * col / cols,
                                512 * (row + 1) / 3 - 512 * row / 3, 0, 0}};
        if (rtp_rc_render(rc, &fr, &t, &a, &rdiag) != 0 || !a.proxy)
            break;
        tfaces += a.proxy_faces;
        n = keep(&a, &thits);
        rtp_rc_set_proxy(rc, false);
        r = rtp_rc_render(rc, &fr, &t, &b, &rdiag);
        rtp_rc_set_proxy(rc, true);
        if (r != 0)
            break;
        tdiff += differ(&b, n, false);
    }
    tap_ok(hits > 500000 && diff == 0,
           "head 256x256x128 at 512^2, 8 views: the proxy changes no pixel (%zu hits, %zu differ)",
           hits, diff);
    tap_ok(thits > 50000 && tdiff == 0 && tfaces < wfaces / 2,
           "the same views, tile k of 8 each: the tile's culled proxy faces (%.0f%% of the "
           "image's) change no pixel (%zu hits, %zu differ)",
           100.0 * (double)tfaces / (double)(wfaces ? wfaces : 1), thits, tdiff);
    rcf_free(&v);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr;
    const double d1[3] = {1.0, 0.7, 0.4}, d2[3] = {-0.2, -1.0, 0.5};

    /* head phantom: thin skin, skull, brain; several isovalues */
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_HEAD;
    pd.sizes[0] = 64;
    pd.sizes[1] = 64;
    pd.sizes[2] = 40;
    pd.edge = 1.0;
    if (rcf_make(&v, &pd, RTP_VOXEL_U8) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "head uploaded"), 1;
    rcf_frame(&fr, &v, W, H, d1, 1.4, RTP_HEAD_ISO_SKIN, RTP_SHADE_PHONG);
    same(rc, &fr, NULL, "head skin phong cubic");
    fr.surf[0].iso = (float)RTP_HEAD_ISO_SKULL;
    same(rc, &fr, NULL, "head skull phong cubic");
    fr.surf[0].iso = 1030.0f; /* inside the brain, near CSF */
    fr.shade = RTP_SHADE_CURV_RAW;
    same(rc, &fr, NULL, "head brain curv-raw cubic");
    fr.filter = RTP_FILTER_TRILINEAR;
    fr.shade = RTP_SHADE_PHONG;
    fr.surf[0].iso = (float)RTP_HEAD_ISO_SKIN;
    same(rc, &fr, NULL, "head skin phong trilinear");
    fr.filter = RTP_FILTER_CUBIC;
    fr.nth = 2;
    fr.surf[0].iso = 1050.0f; /* skin, then the inner face of the skull */
    same(rc, &fr, NULL, "head iso 1050, 2nd hit");
    fr.nth = 1;
    fr.surf[0].iso = (float)RTP_HEAD_ISO_SKIN;
    fr.step = 1.7f;
    same(rc, &fr, NULL, "head skin step 1.7");
    rcf_free(&v);

    proxy_orbit(rc, &pd);

    /* shells: several crossings, object space with 3 layers, a tile */
    pd.kind = RTP_PHANTOM_SHELLS;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 48;
    pd.edge = 0;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "shells uploaded"), 1;
    rcf_frame(&fr, &v, W, H, d2, 1.3, 0.5, RTP_SHADE_NORMALS);
    fr.nth = 2;
    same(rc, &fr, NULL, "shells 2nd hit normals");
    fr.decomp = RTP_DECOMP_OBJECT;
    fr.nassign = 0; /* the assigns are passed on their own (a valid FRAME_REQ) */
    fr.nth = NL;
    struct rtp_assign as = {0, {0, 0, 0, 48, 48, 48}};
    same(rc, &fr, &as, "shells object space, 3 layers");
    fr.decomp = RTP_DECOMP_SCREEN;
    fr.nth = 1;
    struct rtp_assign tile = {0, {17, 9, 40, 30, 0, 0}};
    same(rc, &fr, &tile, "shells screen tile 40x30 at 17,9");
    rcf_free(&v);

    /* Marschner-Lobb: high-frequency, many active blocks; fetch savings */
    pd.kind = RTP_PHANTOM_ML;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 41;
    if (rcf_make(&v, &pd, RTP_VOXEL_F32) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "ml uploaded"), 1;
    rcf_frame(&fr, &v, W, H, d1, 1.5, 0.5, RTP_SHADE_CURV_MEAN);
    same(rc, &fr, NULL, "marschner-lobb curv-mean f32");
    rcf_free(&v);

    /* another block size (5: not a divisor of the sizes) */
    {
        struct rtp_rc_desc d5;
        struct rtp_diag dg = {{0}};
        memset(&d5, 0, sizeof d5);
        d5.block = 5;
        struct rtp_rc *rc5 = rtp_rc_create(&d5, &dg);
        pd.kind = RTP_PHANTOM_HEAD;
        pd.sizes[0] = 48;
        pd.sizes[1] = 44;
        pd.sizes[2] = 29;
        pd.edge = 1.0;
        if (!rc5 || rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc5, &v))
            return tap_ok(false, "head for block 5 uploaded"), 1;
        rcf_frame(&fr, &v, W, H, d2, 1.4, 1050.0, RTP_SHADE_PHONG);
        fr.nth = 2;
        same(rc5, &fr, NULL, "block 5: head iso 1050, 2nd hit");
        rcf_free(&v);
        rtp_rc_destroy(&rc5);
        memset(&pd, 0, sizeof pd);
    }

    /* the eye inside the volume: no proxy (faces behind the eye), same
     * pixels; every case above with the eye outside used it */
    tap_ok(nproxy == 12, "the proxy geometry was used in %d of 12 cases", nproxy);
    pd.kind = RTP_PHANTOM_HEAD;
    pd.sizes[0] = 64;
    pd.sizes[1] = 64;
    pd.sizes[2] = 40;
    pd.edge = 1.0;
    if (rcf_make(&v, &pd, RTP_VOXEL_U8) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "head uploaded"), 1;
    rcf_frame(&fr, &v, W, H, d1, 0.3, 1030.0, RTP_SHADE_PHONG);
    nproxy = 0;
    same(rc, &fr, NULL, "eye inside the head, iso 1030");
    tap_ok(nproxy == 0, "eye inside the grid: no proxy geometry");
    rcf_free(&v);
    memset(&pd, 0, sizeof pd);

    /* fetch counts: the sphere with and without skipping */
    rtp_rc_set_count(rc, true);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 64;
    if (rcf_make(&v, &pd, RTP_VOXEL_U8) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "sphere uploaded"), 1;
    rcf_frame(&fr, &v, W, H, d1, 1.4, 0.5, RTP_SHADE_PHONG);
    struct rtp_rc_out o;
    fr.flags = RTP_FRAME_NO_SKIP;
    rtp_rc_render(rc, &fr, NULL, &o, &rdiag);
    double noskip = o.fetches_per_pixel;
    fr.flags = 0;
    rtp_rc_render(rc, &fr, NULL, &o, &rdiag);
    tap_ok(o.fetches_per_pixel > 0 && o.fetches_per_pixel < 0.5 * noskip,
           "skipping saves fetches on a sphere: %.1f vs %.1f per pixel", o.fetches_per_pixel,
           noskip);
    rcf_free(&v);
    rtp_rc_destroy(&rc);
    return tap_done();
}
