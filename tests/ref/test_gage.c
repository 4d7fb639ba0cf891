/* The reference's B-spline value, gradient, Hessian and curvature against
 * Teem's gage (gageKindScl, nrrdKernelBCCubic{,D,DD} with B=1, C=0) at
 * random surface points of a sphere, a torus and Marschner-Lobb.
 * Mapping: gage probes in index space, sample i at index i, so a world
 * point p is gage index p/s - 0.5 (our voxel centres are at i + 0.5). With
 * the axis spacings set and gageParmOrientationFromSpacing on, gage reports
 * derivatives in world units (without it, in a unit box: off by n/2). Gage's
 * K1/K2 use -PHP/|g| with curvNormalSide +1: the same signs as ours. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <teem/gage.h>
#include <teem/nrrd.h>

#include "tests/lib/ref.h"
#include "tests/tap.h"
#include "tools/phantom/phantom.h"

static uint64_t rng_state = 0x2545F4914F6CDD1Dull;
static double rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (rng_state >> 11) * (1.0 / 9007199254740992.0);
}

struct gage {
    Nrrd *nin;
    gageContext *ctx;
    gagePerVolume *pvl;
    const double *val, *grad, *hess, *k1, *k2;
};

static int gage_open(struct gage *g, float *v, const struct rtp_phantom_truth *t)
{
    double kp[NRRD_KERNEL_PARMS_NUM] = {1.0, 1.0, 0.0};
    memset(g, 0, sizeof *g);
    g->nin = nrrdNew();
    if (nrrdWrap_va(g->nin, v, nrrdTypeFloat, 3, (size_t)t->sizes[0], (size_t)t->sizes[1],
                    (size_t)t->sizes[2]))
        return -1;
    nrrdAxisInfoSet_va(g->nin, nrrdAxisInfoSpacing, t->spacing[0], t->spacing[1], t->spacing[2]);
    nrrdAxisInfoSet_va(g->nin, nrrdAxisInfoCenter, nrrdCenterCell, nrrdCenterCell, nrrdCenterCell);
    g->ctx = gageContextNew();
    gageParmSet(g->ctx, gageParmRenormalize, AIR_FALSE);
    gageParmSet(g->ctx, gageParmCheckIntegrals, AIR_TRUE);
    /* without this gage maps the volume into a unit box (derivatives off
     * by n/2); with it, world units from the axis spacings */
    gageParmSet(g->ctx, gageParmOrientationFromSpacing, AIR_TRUE);
    g->pvl = gagePerVolumeNew(g->ctx, g->nin, gageKindScl);
    if (!g->pvl || gagePerVolumeAttach(g->ctx, g->pvl) ||
        gageKernelSet(g->ctx, gageKernel00, nrrdKernelBCCubic, kp) ||
        gageKernelSet(g->ctx, gageKernel11, nrrdKernelBCCubicD, kp) ||
        gageKernelSet(g->ctx, gageKernel22, nrrdKernelBCCubicDD, kp) ||
        gageQueryItemOn(g->ctx, g->pvl, gageSclValue) ||
        gageQueryItemOn(g->ctx, g->pvl, gageSclGradVec) ||
        gageQueryItemOn(g->ctx, g->pvl, gageSclHessian) ||
        gageQueryItemOn(g->ctx, g->pvl, gageSclK1) || gageQueryItemOn(g->ctx, g->pvl, gageSclK2) ||
        gageUpdate(g->ctx)) {
        char *err = biffGetDone(GAGE);
        printf("# gage: %s\n", err);
        free(err);
        return -1;
    }
    g->val = gageAnswerPointer(g->ctx, g->pvl, gageSclValue);
    g->grad = gageAnswerPointer(g->ctx, g->pvl, gageSclGradVec);
    g->hess = gageAnswerPointer(g->ctx, g->pvl, gageSclHessian);
    g->k1 = gageAnswerPointer(g->ctx, g->pvl, gageSclK1);
    g->k2 = gageAnswerPointer(g->ctx, g->pvl, gageSclK2);
    if (!g->val || !g->grad || !g->hess || !g->k1 || !g->k2)
        return -1;
    return 0;
}

static void gage_close(struct gage *g)
{
    gageContextNix(g->ctx);
    nrrdNix(g->nin); /* wraps, does not own, the voxels */
}

static void compare(const char *name, const struct rtp_phantom_desc *pd, int npts)
{
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(pd, &t, &diag);
    struct gage g;
    bool up = v && gage_open(&g, v, &t) == 0;
    tap_ok(up, "%s: gage set up", name);
    if (!up) {
        free(v);
        return;
    }
    struct rtp_ref_volume vol;
    memset(&vol, 0, sizeof vol);
    vol.data = v;
    for (int a = 0; a < 3; a++) {
        vol.sizes[a] = t.sizes[a];
        vol.spacing[a] = t.spacing[a];
    }
    double ev = 0, eg = 0, eh = 0, ek = 0, gm = 0, hm = 0, km = 0;
    int probed = 0;
    for (int it = 0; it < npts; it++) {
        double p[3] = {0, 0, 0}, in[3], out[3];
        /* a random segment through the surface, away from the faces */
        if (t.kind == RTP_PHANTOM_ML) {
            /* ML: along z, the field falls with z (sin term) */
            double x = 0.25 + 0.5 * rnd(), y = 0.25 + 0.5 * rnd();
            double ext[3];
            for (int a = 0; a < 3; a++)
                ext[a] = t.sizes[a] * t.spacing[a];
            in[0] = out[0] = x * ext[0];
            in[1] = out[1] = y * ext[1];
            in[2] = 0.1 * ext[2];
            out[2] = 0.9 * ext[2];
            if (rtp_ref_value(&vol, RTP_FILTER_CUBIC, in) < t.iso ||
                rtp_ref_value(&vol, RTP_FILTER_CUBIC, out) >= t.iso)
                continue;
        } else {
            double dir[3] = {rnd() - 0.5, rnd() - 0.5, rnd() - 0.5}, l = 0;
            for (int a = 0; a < 3; a++)
                l += dir[a] * dir[a];
            double reach = t.kind == RTP_PHANTOM_TORUS ? t.tube : t.radius;
            for (int a = 0; a < 3; a++) {
                in[a] = t.center[a];
                out[a] = t.center[a] + dir[a] / sqrt(l) * (reach + 5);
            }
            if (t.kind == RTP_PHANTOM_TORUS) {
                /* start on the tube circle */
                double phi = 2 * M_PI * rnd();
                in[0] += t.radius * cos(phi);
                in[1] += t.radius * sin(phi);
                out[0] += t.radius * cos(phi);
                out[1] += t.radius * sin(phi);
            }
        }
        rtp_ref_surface_point(&vol, t.iso, in, out, p);
        struct rtp_ref_sample s;
        rtp_ref_eval(&vol, p, RTP_REF_VALUE | RTP_REF_GRAD | RTP_REF_HESS, &s);
        double k1, k2;
        rtp_ref_curvature(s.grad, s.hess, NULL, &k1, &k2);
        if (gageProbe(g.ctx, p[0] / t.spacing[0] - 0.5, p[1] / t.spacing[1] - 0.5,
                      p[2] / t.spacing[2] - 0.5))
            continue;
        probed++;
        ev = fmax(ev, fabs(*g.val - s.value));
        for (int a = 0; a < 3; a++) {
            eg = fmax(eg, fabs(g.grad[a] - s.grad[a]));
            gm = fmax(gm, fabs(s.grad[a]));
        }
        for (int a = 0; a < 9; a++) {
            eh = fmax(eh, fabs(g.hess[a] - s.hess[a]));
            hm = fmax(hm, fabs(s.hess[a]));
        }
        ek = fmax(ek, fmax(fabs(*g.k1 - k1), fabs(*g.k2 - k2)));
        km = fmax(km, fmax(fabs(k1), fabs(k2)));
    }
    tap_ok(probed == npts, "%s: %d/%d surface points probed", name, probed, npts);
    tap_ok(ev < 1e-6, "%s: value = gage's (max err %.2g)", name, ev);
    tap_ok(eg < 1e-6 * fmax(gm, 1e-3),
           "%s: gradient (world) = gage's "
           "(max err %.2g of %.2g)",
           name, eg, gm);
    tap_ok(eh < 1e-6 * fmax(hm, 1e-3),
           "%s: Hessian (world) = gage's "
           "(max err %.2g of %.2g)",
           name, eh, hm);
    tap_ok(ek < 1e-5 * fmax(km, 1e-3),
           "%s: k1, k2 = gage's K1, K2 "
           "(max err %.2g of %.2g)",
           name, ek, km);
    gage_close(&g);
    free(v);
}

int main(void)
{
    struct rtp_phantom_desc sph = {.kind = RTP_PHANTOM_SPHERE, .sizes = {40, 40, 40}, .radius = 11};
    compare("sphere 40^3", &sph, 40);
    struct rtp_phantom_desc sph2 = {.kind = RTP_PHANTOM_SPHERE,
                                    .sizes = {40, 36, 30},
                                    .spacing = {1.0, 1.2, 1.5},
                                    .radius = 13};
    compare("sphere 40x36x30 spacing 1,1.2,1.5", &sph2, 40);
    struct rtp_phantom_desc tor = {
        .kind = RTP_PHANTOM_TORUS, .sizes = {56, 56, 32}, .radius = 16, .tube = 6};
    compare("torus 56x56x32", &tor, 40);
    struct rtp_phantom_desc ml = {
        .kind = RTP_PHANTOM_ML, .sizes = {41, 41, 41}, .spacing = {1.0, 1.0, 0.8}};
    compare("Marschner-Lobb 41^3", &ml, 40);
    return tap_done();
}
