/* phantom: the synthetic volumes of tools/phantom/phantom.h. Every phantom is a
 * continuous function of the world position, sampled at voxel centres, so
 * tests can compare renderings with the analytic truth. */
#include "tools/phantom/phantom.h"

#include <assert.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

static const char *const kind_names[RTP_PHANTOM_COUNT] = {
    [RTP_PHANTOM_SPHERE] = "sphere", [RTP_PHANTOM_TORUS] = "torus", [RTP_PHANTOM_SHELLS] = "shells",
    [RTP_PHANTOM_ML] = "ml",         [RTP_PHANTOM_HEAD] = "head",
};

enum rtp_phantom_kind rtp_phantom_kind_parse(const char *s)
{
    for (int k = 1; s && k < RTP_PHANTOM_COUNT; k++)
        if (strcmp(s, kind_names[k]) == 0)
            return (enum rtp_phantom_kind)k;
    return RTP_PHANTOM_UNKNOWN;
}

const char *rtp_phantom_kind_name(int kind)
{
    if (kind <= RTP_PHANTOM_UNKNOWN || kind >= RTP_PHANTOM_COUNT)
        return NULL;
    return kind_names[kind];
}

static double min3(const double v[3])
{
    return fmin(v[0], fmin(v[1], v[2]));
}

int rtp_phantom_truth(const struct rtp_phantom_desc *desc, struct rtp_phantom_truth *t,
                      struct rtp_diag *diag)
{
    memset(t, 0, sizeof *t);
    t->kind = desc->kind;
    if (desc->kind <= RTP_PHANTOM_UNKNOWN || desc->kind >= RTP_PHANTOM_COUNT)
        return rtp_diag_set(diag, RTP_EINVAL, "phantom: kind %d unknown", (int)desc->kind);
    bool zero_sizes = !desc->sizes[0] && !desc->sizes[1] && !desc->sizes[2];
    for (int a = 0; a < 3; a++) {
        if (zero_sizes)
            t->sizes[a] = desc->kind == RTP_PHANTOM_HEAD ? (a == 2 ? 128u : 256u) : 64u;
        else
            t->sizes[a] = desc->sizes[a];
        if (t->sizes[a] < 2 || t->sizes[a] > RTP_VOLUME_DIM_MAX)
            return rtp_diag_set(diag, RTP_EINVAL, "phantom: sizes[%d] = %u is outside [2, %u]", a,
                                t->sizes[a], RTP_VOLUME_DIM_MAX);
    }
    if ((double)t->sizes[0] * t->sizes[1] * t->sizes[2] > 2147483647.0)
        return rtp_diag_set(diag, RTP_EINVAL, "phantom: sizes %ux%ux%u exceed 2^31 voxels",
                            t->sizes[0], t->sizes[1], t->sizes[2]);
    bool zero_sp = !desc->spacing[0] && !desc->spacing[1] && !desc->spacing[2];
    for (int a = 0; a < 3; a++) {
        t->spacing[a] = zero_sp ? 1.0 : desc->spacing[a];
        if (!isfinite(t->spacing[a]) || t->spacing[a] <= 0 || t->spacing[a] > 1e6)
            return rtp_diag_set(diag, RTP_EINVAL, "phantom: spacing[%d] = %g is not in (0, 1e6]", a,
                                t->spacing[a]);
    }
    double ext[3], L;
    for (int a = 0; a < 3; a++)
        ext[a] = t->sizes[a] * t->spacing[a];
    L = min3(ext);
    bool zero_c = !desc->center[0] && !desc->center[1] && !desc->center[2];
    for (int a = 0; a < 3; a++) {
        t->center[a] = zero_c ? 0.5 * ext[a] : desc->center[a];
        if (!isfinite(t->center[a]))
            return rtp_diag_set(diag, RTP_EINVAL, "phantom: center[%d] is not finite", a);
    }
    double smax = fmax(t->spacing[0], fmax(t->spacing[1], t->spacing[2]));
    t->edge = desc->edge                       ? desc->edge
              : desc->kind == RTP_PHANTOM_HEAD ? 1.5 * min3(t->spacing)
                                               : 3.0 * smax;
    if (!isfinite(t->edge) || t->edge <= 0)
        return rtp_diag_set(diag, RTP_EINVAL, "phantom: edge = %g is not > 0", t->edge);
    t->iso = 0.5;
    t->lo = 0.0;
    t->hi = 1.0;
    switch (desc->kind) {
    case RTP_PHANTOM_SPHERE:
        t->radius = desc->radius ? desc->radius : 0.3 * L;
        break;
    case RTP_PHANTOM_TORUS:
        t->radius = desc->radius ? desc->radius : 0.25 * L;
        t->tube = desc->tube ? desc->tube : 0.1 * L;
        if (!(t->tube > 0 && t->tube < t->radius))
            return rtp_diag_set(diag, RTP_EINVAL,
                                "phantom: torus tube %g must be in (0, ring "
                                "radius %g)",
                                t->tube, t->radius);
        break;
    case RTP_PHANTOM_SHELLS:
        t->radius = desc->radius ? desc->radius : 0.45 * L;
        t->nshells = desc->nshells ? desc->nshells : 3;
        if (t->nshells > RTP_PHANTOM_SHELLS_MAX)
            return rtp_diag_set(diag, RTP_EINVAL, "phantom: nshells = %u exceeds %d", t->nshells,
                                RTP_PHANTOM_SHELLS_MAX);
        t->period = desc->period ? desc->period : 0.4 * L / t->nshells;
        if (!(t->period > 0) || t->nshells * t->period > t->radius)
            return rtp_diag_set(diag, RTP_EINVAL,
                                "phantom: %u shells of period %g do not fit in "
                                "radius %g",
                                t->nshells, t->period, t->radius);
        for (uint32_t k = 0; k < t->nshells; k++) {
            t->up[k] = t->radius - t->period * (0.25 + k);
            t->down[k] = t->radius - t->period * (0.75 + k);
        }
        break;
    case RTP_PHANTOM_ML:
        break;
    case RTP_PHANTOM_HEAD:
        t->iso = RTP_HEAD_ISO_SKIN;
        t->hi = 4095.0;
        break;
    default:
        break;
    }
    if (!isfinite(t->radius) || t->radius < 0)
        return rtp_diag_set(diag, RTP_EINVAL, "phantom: radius = %g", t->radius);
    return 0;
}

/* 1 inside (d < 0), 0 outside, tanh edge of width w. glibc's tanh returns
 * exactly +-1 for |x| >= 22, so the cut-off changes no bit; it skips the
 * tanh of most voxels of a big head (512^3: 35 s -> see docs/TESTDATA.md). */
static double inside(double d, double w)
{
    double x = d / w;
    if (x >= 22.0)
        return 0.0;
    if (x <= -22.0)
        return 1.0;
    return 0.5 - 0.5 * tanh(x);
}

/* rho = |q / A| and |grad rho|^2 * rho^2 of the ellipsoids around the
 * centre, computed once for the nested ones (same arithmetic as before). */
struct ell {
    double rho, g2, amin;
};

static struct ell ell_of(const double q[3], const double A[3])
{
    double r2 = 0, g2 = 0;
    for (int a = 0; a < 3; a++) {
        r2 += (q[a] / A[a]) * (q[a] / A[a]);
        g2 += (q[a] / (A[a] * A[a])) * (q[a] / (A[a] * A[a]));
    }
    struct ell e = {sqrt(r2), g2, min3(A)};
    return e;
}

/* Signed distance to the ellipsoid k*A around the centre, to first order:
 * (rho - k) / |grad rho| with rho = |q / A|. */
static double ell_k(const struct ell *e, double k)
{
    if (e->g2 <= 0)
        return -k * e->amin;
    return (e->rho - k) * e->rho / sqrt(e->g2);
}

static double ell_dist(const double q[3], const double A[3], double k)
{
    struct ell e = ell_of(q, A);
    return ell_k(&e, k);
}

/* far(q2, A, w): whether the ellipsoid A is so far from q (|q|^2 = q2) that
 * inside() of its ell_dist is exactly 0: rho >= |q| / Amax and rho / |grad
 * rho| >= Amin, so ell_dist >= (|q| / Amax - 1) * Amin, and 23 edge widths
 * (one spare over inside's 22) give the same bits without the 9 divisions
 * and 2 square roots (the head phantom: 3x faster). */
static bool far_ell(double q2, const double A[3], double w)
{
    double amin = min3(A), amax = fmax(A[0], fmax(A[1], A[2]));
    double t = amax * (1.0 + 23.0 * w / amin);
    return q2 >= t * t;
}

static double norm2(const double q[3])
{
    return q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
}

static double head_eval(const struct rtp_phantom_truth *t, const double p[3])
{
    double E[3], A[3], q[3], w = t->edge;
    for (int a = 0; a < 3; a++) {
        E[a] = 0.5 * t->sizes[a] * t->spacing[a];
        q[a] = p[a] - t->center[a];
    }
    A[0] = 0.78 * E[0];
    A[1] = 0.90 * E[1];
    A[2] = 0.86 * E[2];
    double v = RTP_HEAD_AIR;
    struct ell e = ell_of(q, A);
    v += inside(ell_k(&e, 1.00), w) * (RTP_HEAD_SKIN - RTP_HEAD_AIR);
    v += inside(ell_k(&e, 0.93), w) * (RTP_HEAD_BONE - RTP_HEAD_SKIN);
    v += inside(ell_k(&e, 0.83), w) * (RTP_HEAD_BRAIN - RTP_HEAD_BONE);
    /* two ventricles left and right of the centre */
    double V[3] = {0.08 * A[0], 0.25 * A[1], 0.12 * A[2]};
    for (int s = -1; s <= 1; s += 2) {
        double qv[3] = {q[0] - s * 0.13 * A[0], q[1] - 0.05 * A[1], q[2] - 0.10 * A[2]};
        double f = far_ell(norm2(qv), V, w) ? 0.0 : inside(ell_dist(qv, V, 1.0), w);
        v += f * (RTP_HEAD_CSF - RTP_HEAD_BRAIN);
    }
    /* eyes at the front (+y), through holes of the skull */
    double re = 0.14 * fmin(A[0], A[1]);
    for (int s = -1; s <= 1; s += 2) {
        double qe[3] = {q[0] - s * 0.33 * A[0], q[1] - 0.74 * A[1], q[2] - 0.15 * A[2]};
        double q2 = norm2(qe), rf = re + 23.0 * w;
        double f = q2 >= rf * rf ? 0.0 : inside(sqrt(q2) - re, w);
        v += f * (RTP_HEAD_EYE - v);
    }
    /* a nose of soft tissue in front of the face */
    double N[3] = {0.08 * A[0], 0.14 * A[1], 0.22 * A[2]};
    double qn[3] = {q[0], q[1] - 0.97 * A[1], q[2] + 0.12 * A[2]};
    double f = far_ell(norm2(qn), N, w) ? 0.0 : inside(ell_dist(qn, N, 1.0), w);
    v = fmax(v, f * RTP_HEAD_SKIN);
    return v;
}

double rtp_phantom_eval(const struct rtp_phantom_truth *t, const double p[3])
{
    double q[3], r;
    for (int a = 0; a < 3; a++)
        q[a] = p[a] - t->center[a];
    switch (t->kind) {
    case RTP_PHANTOM_SPHERE:
        r = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        return inside(r - t->radius, t->edge);
    case RTP_PHANTOM_TORUS: {
        double ring = sqrt(q[0] * q[0] + q[1] * q[1]) - t->radius;
        double d = sqrt(ring * ring + q[2] * q[2]);
        return inside(d - t->tube, t->edge);
    }
    case RTP_PHANTOM_SHELLS: {
        r = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        double u = t->radius - r;
        if (u <= 0 || u >= t->nshells * t->period)
            return 0.0;
        return 0.5 - 0.5 * cos(2.0 * M_PI * u / t->period);
    }
    case RTP_PHANTOM_ML: {
        /* node-centred on [-1,1]: voxel 0 at -1, voxel n-1 at +1 */
        double x[3];
        for (int a = 0; a < 3; a++)
            x[a] = -1.0 + 2.0 * (p[a] / t->spacing[a] - 0.5) / (t->sizes[a] - 1);
        const double alpha = 0.25, fm = 6.0;
        double rr = sqrt(x[0] * x[0] + x[1] * x[1]);
        double pr = cos(2.0 * M_PI * fm * cos(M_PI * rr / 2.0));
        return (1.0 - sin(M_PI * x[2] / 2.0) + alpha * (1.0 + pr)) / (2.0 * (1.0 + alpha));
    }
    case RTP_PHANTOM_HEAD:
        return head_eval(t, p);
    default:
        return 0.0;
    }
}

void rtp_phantom_fill(const struct rtp_phantom_truth *t, uint32_t z0, uint32_t nz, uint32_t j0,
                      uint32_t nj, float *out)
{
    size_t nx = t->sizes[0], ny = t->sizes[1];
    assert(z0 + nz <= t->sizes[2] && j0 + nj <= ny && out);
    for (size_t k = z0; k < (size_t)z0 + nz; k++)
        for (size_t j = j0; j < (size_t)j0 + nj; j++)
            for (size_t i = 0; i < nx; i++) {
                double p[3] = {(i + 0.5) * t->spacing[0], (j + 0.5) * t->spacing[1],
                               (k + 0.5) * t->spacing[2]};
                out[((k - z0) * ny + j) * nx + i] = (float)rtp_phantom_eval(t, p);
            }
}

float *rtp_phantom_make(const struct rtp_phantom_desc *desc, struct rtp_phantom_truth *truth,
                        struct rtp_diag *diag)
{
    struct rtp_phantom_truth local = {0};
    struct rtp_phantom_truth *t = truth ? truth : &local;
    if (rtp_phantom_truth(desc, t, diag) < 0)
        return NULL;
    size_t nx = t->sizes[0], ny = t->sizes[1], nz = t->sizes[2];
    float *v = malloc(nx * ny * nz * sizeof *v);
    if (!v) {
        rtp_diag_set(diag, RTP_ENOMEM, "phantom: %zux%zux%zu floats", nx, ny, nz);
        return NULL;
    }
    rtp_phantom_fill(t, 0, t->sizes[2], 0, t->sizes[1], v);
    return v;
}

int rtp_phantom_convert(const float *src, size_t n, enum rtp_voxel type, double lo, double hi,
                        void *dst)
{
    double max;
    switch (type) {
    case RTP_VOXEL_U8:
        max = 255;
        break;
    case RTP_VOXEL_U16:
        max = 65535;
        break;
    case RTP_VOXEL_I16:
        max = 32767;
        break;
    case RTP_VOXEL_F32:
        memcpy(dst, src, n * sizeof *src);
        return 0;
    default:
        return RTP_EINVAL;
    }
    if (!(hi > lo) || !isfinite(lo) || !isfinite(hi))
        return RTP_EINVAL;
    double k = max / (hi - lo);
    for (size_t i = 0; i < n; i++) {
        double q = floor((src[i] - lo) * k + 0.5);
        q = q < 0 ? 0 : q > max ? max : q;
        if (!(q == q))
            q = 0;
        if (type == RTP_VOXEL_U8)
            ((uint8_t *)dst)[i] = (uint8_t)q;
        else if (type == RTP_VOXEL_U16)
            ((uint16_t *)dst)[i] = (uint16_t)q;
        else
            ((int16_t *)dst)[i] = (int16_t)q;
    }
    return 0;
}
