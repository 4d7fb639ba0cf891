/* tests/raycaster/test_pixels: rtp_rc_out.pixels (FRAMELET pixels, the
 * rays marched) against a brute-force count in double precision of the
 * pixels whose ray enters the owned box in front of the eye: the whole
 * image, a tile, a brick, the box off-screen (0), corners behind the eye,
 * and the eye inside the volume (every pixel). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

static struct rtp_diag rdiag;

/* The pixels of tile x, y, w, h of fr whose ray enters [lo, hi] (world). */
static uint32_t brute(const struct rtp_frame_req *fr, uint32_t x, uint32_t y, uint32_t w,
                      uint32_t h, const double lo[3], const double hi[3])
{
    double f[3], up[3], r[3], u[3], e[3];
    for (int k = 0; k < 3; k++) {
        e[k] = fr->eye[k];
        f[k] = (double)fr->center[k] - fr->eye[k];
        up[k] = fr->up[k];
    }
    double fl = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    for (int k = 0; k < 3; k++)
        f[k] /= fl;
    r[0] = f[1] * up[2] - f[2] * up[1];
    r[1] = f[2] * up[0] - f[0] * up[2];
    r[2] = f[0] * up[1] - f[1] * up[0];
    double rl = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    for (int k = 0; k < 3; k++)
        r[k] /= rl;
    u[0] = r[1] * f[2] - r[2] * f[1];
    u[1] = r[2] * f[0] - r[0] * f[2];
    u[2] = r[0] * f[1] - r[1] * f[0];
    double a = tan(fr->fov_deg * M_PI / 360.0), asp = (double)fr->width / fr->height;
    uint32_t n = 0;
    for (uint32_t j = y; j < y + h; j++)
        for (uint32_t i = x; i < x + w; i++) {
            double nx = 2.0 * (i + 0.5) / fr->width - 1, ny = 1 - 2.0 * (j + 0.5) / fr->height;
            double tin = 0, tout = INFINITY;
            for (int k = 0; k < 3; k++) {
                double d = f[k] + nx * asp * a * r[k] + ny * a * u[k];
                double ta = (lo[k] - e[k]) / d, tb = (hi[k] - e[k]) / d;
                tin = fmax(tin, fmin(ta, tb));
                tout = fmin(tout, fmax(ta, tb));
            }
            n += tout > tin;
        }
    return n;
}

static void check(struct rtp_rc *rc, const struct rtp_frame_req *fr, const struct rtp_assign *as,
                  const double lo[3], const double hi[3], const char *what)
{
    struct rtp_rc_out out;
    if (!tap_ok(rtp_rc_render(rc, fr, as, &out, &rdiag) == 0, "%s renders (%s)", what, rdiag.msg))
        return;
    uint32_t want = brute(fr, out.x, out.y, out.w, out.h, lo, hi);
    uint32_t d = out.pixels > want ? out.pixels - want : want - out.pixels;
    /* float against double: a silhouette pixel may round either way */
    tap_ok(d <= 2 + want / 500, "%s: %u pixels marched, brute force %u (of %ux%u)", what,
           out.pixels, want, out.w, out.h);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr;
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 32;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "sphere uploaded"), 1;
    double lo[3] = {0, 0, 0}, hi[3];
    for (int k = 0; k < 3; k++)
        hi[k] = v.sizes[k] * v.spacing[k];

    const double dir[3] = {0.8, -1.0, 0.6};
    rcf_frame(&fr, &v, 96, 80, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    check(rc, &fr, NULL, lo, hi, "whole image");
    struct rtp_assign tile = {.rank = 0, .box = {20, 10, 30, 40, 0, 0}};
    check(rc, &fr, &tile, lo, hi, "tile 20,10 30x40");
    struct rtp_assign corner = {.rank = 0, .box = {0, 0, 30, 25, 0, 0}};
    check(rc, &fr, &corner, lo, hi, "tile 0,0 30x25 (the silhouette)");
    struct rtp_frame_req far = fr;
    for (int k = 0; k < 3; k++) /* look 3 diagonals to the side */
        far.center[k] += (float)(k == 0 ? 3 * rcf_diag(&v) : 0);
    check(rc, &far, NULL, lo, hi, "box off-screen");
    struct rtp_frame_req side = fr;
    side.eye[0] = -2, side.eye[1] = 16, side.eye[2] = 16; /* some corners behind */
    side.center[0] = 0, side.center[1] = 100, side.center[2] = 16;
    check(rc, &side, NULL, lo, hi, "corners behind the eye");
    struct rtp_frame_req in = fr;
    in.eye[0] = in.eye[1] = in.eye[2] = 10;
    check(rc, &in, NULL, lo, hi, "eye inside the volume");

    const uint32_t box[6] = {0, 0, 0, 16, 32, 32};
    if (tap_ok(rcf_upload(rc, &v, box, box + 3, (uint32_t)ceilf(fr.step) + 2) == 0,
               "brick 16x32x32 uploaded")) {
        struct rtp_frame_req ob = fr;
        ob.decomp = RTP_DECOMP_OBJECT;
        struct rtp_assign as = {.rank = 0};
        memcpy(as.box, box, sizeof box);
        ob.assign[0] = as;
        double bhi[3] = {16 * v.spacing[0], hi[1], hi[2]};
        check(rc, &ob, &as, lo, bhi, "brick 16x32x32");
    }
    rcf_free(&v);
    rtp_rc_destroy(&rc);
    return tap_done();
}
