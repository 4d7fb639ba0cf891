/* tests/raycaster/test_curv: curvature from CURV_RAW framelets: a sphere of
 * radius R enclosing higher values has k1 = k2 = +1/R, a torus (ring R,
 * tube r) k1 = 1/r, k2 = cos(theta)/(R + r cos(theta)); within 5% (of 1/r
 * for the torus' k2) at every hit pixel, signs right; and within 1% of the
 * reference renderer's B-spline curvature. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

#define W 64
#define H 64

static uint8_t rbgr[W * H * 3];
static float rdep[W * H], rcurv[W * H * 2];

/* world hit point of pixel (px, py) at depth t */
static void hit_point(const struct rtp_frame_req *fr, uint32_t px, uint32_t py, double t,
                      double p[3])
{
    struct rtp_ref_desc d;
    double dir[3];
    memset(&d, 0, sizeof d);
    for (int a = 0; a < 3; a++) {
        d.cam.eye[a] = fr->eye[a];
        d.cam.center[a] = fr->center[a];
        d.cam.up[a] = fr->up[a];
    }
    d.cam.fov_deg = fr->fov_deg;
    d.width = fr->width;
    d.height = fr->height;
    rtp_ref_ray(&d, px, py, dir);
    for (int a = 0; a < 3; a++)
        p[a] = fr->eye[a] + t * dir[a];
}

static void check(struct rtp_rc *rc, const struct rcf_vol *v, const double dir[3], const char *what)
{
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    const struct rtp_phantom_truth *tr = &v->truth;
    uint32_t n = 0, bad = 0, ref_bad = 0, neg = 0;
    double worst = 0, ref_worst = 0, scale;
    rcf_frame(&fr, v, W, H, dir, 1.2, tr->iso, RTP_SHADE_CURV_RAW);
    if (!tap_ok(rtp_rc_render(rc, &fr, NULL, &out, &rdiag) == 0 && out.has_curv,
                "%s: renders curv-raw with curvature", what))
        return;
    if (rcf_ref(&fr, v, NULL, 1, rbgr, rdep, rcurv))
        return;
    scale = tr->kind == RTP_PHANTOM_SPHERE ? 1.0 / tr->radius : 1.0 / tr->tube;
    for (uint32_t py = 0; py < H; py++)
        for (uint32_t px = 0; px < W; px++) {
            uint32_t i = py * W + px;
            double t = out.depth[i], p[3], k1t, k2t;
            if (!isfinite(t))
                continue;
            double k1 = out.curv[2 * i], k2 = out.curv[2 * i + 1];
            hit_point(&fr, px, py, t, p);
            if (tr->kind == RTP_PHANTOM_SPHERE) {
                k1t = k2t = 1.0 / tr->radius;
            } else {
                double q[3] = {p[0] - tr->center[0], p[1] - tr->center[1], p[2] - tr->center[2]};
                double rho = sqrt(q[0] * q[0] + q[1] * q[1]) - tr->radius;
                double ct = rho / sqrt(rho * rho + q[2] * q[2]);
                double kr = ct / (tr->radius + tr->tube * ct);
                k1t = fmax(1.0 / tr->tube, kr);
                k2t = fmin(1.0 / tr->tube, kr);
            }
            double e = fmax(fabs(k1 - k1t), fabs(k2 - k2t)) / scale;
            worst = fmax(worst, e);
            bad += e > 0.05;
            neg += (k2t < -0.05 * scale) && !(k2 < 0);
            if (isfinite(rdep[i])) {
                double er = fmax(fabs(k1 - rcurv[2 * i]), fabs(k2 - rcurv[2 * i + 1])) / scale;
                ref_worst = fmax(ref_worst, er);
                ref_bad += er > 0.01;
            }
            n++;
        }
    tap_ok(n > 300, "%s: %u hit pixels", what, n);
    tap_ok(bad == 0,
           "%s: k1, k2 within 5%% of the analytic values at every "
           "hit (worst %.2f%%)",
           what, 100 * worst);
    tap_ok(neg == 0, "%s: k2 < 0 wherever the surface is saddle-shaped", what);
    tap_ok(ref_bad <= n / 200,
           "%s: within 1%% of the reference B-spline "
           "curvature (worst %.2f%%, %u beyond)",
           what, 100 * ref_worst, ref_bad);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    const double d1[3] = {0.9, 0.5, 0.3}, d2[3] = {0.3, 0.4, 1.0}, d3[3] = {1.0, 0.2, 0.25};

    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 48;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "sphere uploaded"), 1;
    check(rc, &v, d1, "sphere u16");
    rcf_free(&v);
    pd.spacing[0] = 0.8;
    pd.spacing[1] = 1.0;
    pd.spacing[2] = 1.25;
    if (rcf_make(&v, &pd, RTP_VOXEL_F32) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "anisotropic sphere uploaded"), 1;
    check(rc, &v, d2, "sphere f32, spacing 0.8,1,1.25");
    rcf_free(&v);

    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_TORUS;
    pd.sizes[0] = pd.sizes[1] = 64;
    pd.sizes[2] = 32;
    pd.radius = 18;
    pd.tube = 8;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "torus uploaded"), 1;
    check(rc, &v, d2, "torus u16 from above");
    check(rc, &v, d3, "torus u16 from the side");
    rcf_free(&v);
    rtp_rc_destroy(&rc);
    return tap_done();
}
