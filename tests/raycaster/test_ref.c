/* tests/raycaster/test_ref: the shaders against the double-precision
 * reference renderer (tests/lib/ref.c) on synthetic volumes: hit masks,
 * depths (within 1e-3 of the region diagonal), colours (>= 99.5% of the
 * channels within 2/255) for several shading modes, types and filters. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

#define W 96
#define H 80

static uint8_t rbgr[W * H * 3];
static float rdepth[W * H];

static void check(struct rtp_rc *rc, const struct rcf_vol *v, const char *what,
                  enum rtp_shade shade, enum rtp_filter filter, const double dir[3], double iso)
{
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    struct rcf_cmp c;
    double diag = rcf_diag(v);
    rcf_frame(&fr, v, W, H, dir, 1.6, iso, shade);
    fr.filter = (uint8_t)filter;
    if (!tap_ok(rtp_rc_render(rc, &fr, &fr.assign[0], &out, &rdiag) == 0, "%s: renders (%s)", what,
                rdiag.msg))
        return;
    if (!tap_ok(rcf_ref(&fr, v, NULL, 1, rbgr, rdepth, NULL) == 0, "%s: reference renders", what))
        return;
    rcf_compare(&c, out.bgr, out.depth, rbgr, rdepth, W * H, 1e-3 * diag, 2);
    tap_ok(c.both > W * H / 20, "%s: the surface covers %u pixels", what, c.both);
    tap_ok(c.hit_mismatch <= W * H / 500,
           "%s: hit mask matches the reference (%u of %u pixels differ)", what, c.hit_mismatch,
           W * H);
    tap_ok(c.depth_bad == 0, "%s: depth within 1e-3 diagonal (max error %.2e diag)", what,
           c.depth_max / diag);
    tap_ok(c.chan_bad <= c.chan_total / 200,
           "%s: %.3f%% of colour channels within 2/255 (max off %g)", what,
           100.0 * (1.0 - (double)c.chan_bad / c.chan_total), c.chan_max);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    const double d1[3] = {1.0, 0.55, 0.35}, d2[3] = {-0.3, 1.0, -0.6};

    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 48;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "sphere u16 uploaded"), 1;
    tap_ok(strcmp(rtp_rc_texture_format(rc), "r16") == 0, "u16 -> R16 texture");
    check(rc, &v, "sphere u16 phong", RTP_SHADE_PHONG, RTP_FILTER_CUBIC, d1, v.truth.iso);
    check(rc, &v, "sphere u16 normals", RTP_SHADE_NORMALS, RTP_FILTER_CUBIC, d2, v.truth.iso);
    check(rc, &v, "sphere u16 depth", RTP_SHADE_DEPTH, RTP_FILTER_CUBIC, d1, v.truth.iso);
    check(rc, &v, "sphere u16 curv-mean", RTP_SHADE_CURV_MEAN, RTP_FILTER_CUBIC, d1, v.truth.iso);
    check(rc, &v, "sphere u16 trilinear phong", RTP_SHADE_PHONG, RTP_FILTER_TRILINEAR, d2,
          v.truth.iso);
    rcf_free(&v);

    pd.kind = RTP_PHANTOM_ML;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 40;
    if (rcf_make(&v, &pd, RTP_VOXEL_F32) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "ml f32 uploaded"), 1;
    tap_ok(strcmp(rtp_rc_texture_format(rc), "r32f") == 0, "f32 -> R32F texture");
    check(rc, &v, "marschner-lobb f32 phong", RTP_SHADE_PHONG, RTP_FILTER_CUBIC, d1, v.truth.iso);
    check(rc, &v, "marschner-lobb f32 curv-2d", RTP_SHADE_CURV_2D, RTP_FILTER_CUBIC, d2,
          v.truth.iso);
    rcf_free(&v);

    pd.kind = RTP_PHANTOM_TORUS;
    pd.sizes[0] = 48;
    pd.sizes[1] = 40;
    pd.sizes[2] = 32;
    pd.spacing[0] = 1.0;
    pd.spacing[1] = 1.2;
    pd.spacing[2] = 1.5;
    if (rcf_make(&v, &pd, RTP_VOXEL_U8) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "torus u8 uploaded"), 1;
    tap_ok(strcmp(rtp_rc_texture_format(rc), "r16 (from u8)") == 0,
           "u8 -> R16 texture (exact widening)");
    check(rc, &v, "torus u8 anisotropic phong", RTP_SHADE_PHONG, RTP_FILTER_CUBIC, d1, v.truth.iso);
    check(rc, &v, "torus u8 anisotropic curv-gauss", RTP_SHADE_CURV_GAUSS, RTP_FILTER_CUBIC, d2,
          v.truth.iso);
    /* the GL 3.3 core fallback (#version 330) gives the same image */
    {
        struct rtp_rc_desc d33;
        struct rtp_diag dg = {{0}};
        struct rtp_frame_req fr;
        struct rtp_rc_out a, b;
        memset(&d33, 0, sizeof d33);
        d33.ctx.force_gl33 = true;
        struct rtp_rc *rc33 = rtp_rc_create(&d33, &dg);
        tap_ok(rc33 != NULL,
               "a 3.3 core context and #version 330 shaders "
               "%s",
               dg.msg);
        if (rc33 && rcf_upload_whole(rc33, &v) == 0 && rcf_upload_whole(rc, &v) == 0) {
            rcf_frame(&fr, &v, W, H, d1, 1.6, v.truth.iso, RTP_SHADE_PHONG);
            size_t n = (size_t)W * H, diff = 0;
            if (rtp_rc_render(rc, &fr, NULL, &a, &rdiag) == 0) {
                memcpy(rbgr, a.bgr, n * 3);
                memcpy(rdepth, a.depth, n * 4);
                if (rtp_rc_render(rc33, &fr, NULL, &b, &rdiag) == 0)
                    for (size_t i = 0; i < n; i++)
                        diff += memcmp(rbgr + 3 * i, b.bgr + 3 * i, 3) != 0 ||
                                memcmp(&rdepth[i], &b.depth[i], 4) != 0;
                else
                    diff = n;
            }
            tap_ok(diff == 0,
                   "GL 3.3 rendering = GL 4.5 rendering (%zu "
                   "pixels differ)",
                   diff);
        }
        rtp_rc_destroy(&rc33);
    }
    rcf_free(&v);
    rtp_rc_destroy(&rc);
    return tap_done();
}
