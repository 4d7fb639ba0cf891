/* tests/raycaster/test_filter: the shaders' fast 8-trilinear-fetch cubic
 * B-spline (value, gradient from the derivative weights, Hessian from first
 * and second derivative weights) against the reference's plain 64-tap sums
 * at random points, on R16, R16-from-u8 and R32F textures, including points
 * next to the faces (clamp-to-edge); trilinear against the reference too. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

#define NP 2000

static float pts[NP * 3], got[NP * 10];

static double rnd(unsigned *s)
{
    *s = *s * 1103515245u + 12345u;
    return (double)((*s >> 8) & 0xffffff) / 16777216.0;
}

static void run(struct rtp_rc *rc, const struct rcf_vol *v, const char *what)
{
    struct rtp_ref_volume rv;
    unsigned seed = 7;
    double ev = 0, eg = 0, eh = 0, et = 0, mg = 0, mh = 0;
    memset(&rv, 0, sizeof rv);
    rv.data = v->norm;
    memcpy(rv.sizes, v->sizes, sizeof rv.sizes);
    for (int a = 0; a < 3; a++)
        rv.spacing[a] = v->spacing[a];
    for (int i = 0; i < NP; i++)
        for (int a = 0; a < 3; a++) /* also a voxel beyond the faces */
            pts[3 * i + a] = (float)(-1.0 + rnd(&seed) * (v->sizes[a] + 2.0));
    if (!tap_ok(rtp_rc_probe(rc, pts, NP, false, got, &rdiag) == 0, "%s: probe %s", what,
                rdiag.msg))
        return;
    for (int i = 0; i < NP; i++) {
        struct rtp_ref_sample s;
        double p[3];
        for (int a = 0; a < 3; a++)
            p[a] = pts[3 * i + a] * v->spacing[a];
        rtp_ref_eval(&rv, p, RTP_REF_VALUE | RTP_REF_GRAD | RTP_REF_HESS, &s);
        const float *g = got + 10 * i;
        ev = fmax(ev, fabs(g[0] - s.value));
        /* shader derivatives are in voxel units: world * spacing */
        for (int a = 0; a < 3; a++) {
            eg = fmax(eg, fabs(g[1 + a] - s.grad[a] * v->spacing[a]));
            mg = fmax(mg, fabs(s.grad[a] * v->spacing[a]));
        }
        const int hi[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
        for (int k = 0; k < 6; k++) {
            int r = hi[k][0], c = hi[k][1];
            double want = s.hess[3 * r + c] * v->spacing[r] * v->spacing[c];
            eh = fmax(eh, fabs(g[4 + k] - want));
            mh = fmax(mh, fabs(want));
        }
    }
    tap_ok(ev < 2e-6, "%s: value = 64-tap sum (max error %.1e)", what, ev);
    tap_ok(eg < 1e-5 * fmax(mg, 1e-3),
           "%s: gradient = derivative-kernel sum "
           "(max error %.1e of max %.2e)",
           what, eg, mg);
    tap_ok(eh < 1e-4 * fmax(mh, 1e-3),
           "%s: Hessian = second-derivative "
           "kernel sums (max error %.1e of max %.2e)",
           what, eh, mh);
    if (rtp_rc_probe(rc, pts, NP, true, got, &rdiag) == 0) {
        for (int i = 0; i < NP; i++) {
            double p[3];
            for (int a = 0; a < 3; a++)
                p[a] = pts[3 * i + a] * v->spacing[a];
            et = fmax(et, fabs(got[10 * i] - rtp_ref_value(&rv, RTP_FILTER_TRILINEAR, p)));
        }
        tap_ok(et < 2e-6, "%s: trilinear = reference (max error %.1e)", what, et);
    }
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_ML;
    pd.sizes[0] = 24;
    pd.sizes[1] = 20;
    pd.sizes[2] = 16;
    pd.spacing[0] = 1.0;
    pd.spacing[1] = 0.7;
    pd.spacing[2] = 1.3;
    const enum rtp_voxel types[3] = {RTP_VOXEL_U16, RTP_VOXEL_U8, RTP_VOXEL_F32};
    const char *names[3] = {"marschner-lobb R16", "marschner-lobb R16 from u8",
                            "marschner-lobb R32F"};
    for (int t = 0; t < 3; t++) {
        if (rcf_make(&v, &pd, types[t]) || rcf_upload_whole(rc, &v)) {
            tap_ok(false, "%s uploaded", names[t]);
            continue;
        }
        run(rc, &v, names[t]);
        rcf_free(&v);
    }
    rtp_rc_destroy(&rc);
    return tap_done();
}
