/* Tests of the reference renderer tests/lib/ref.c: B-spline reproduction,
 * derivatives against finite differences, curvature on analytic spheres and
 * a torus, rays and hits against analytic spheres, the cap rule, the n-th
 * hit on nested shells, and bricks with ghost voxels merging exactly. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tests/lib/ref.h"
#include "tests/tap.h"
#include "tools/phantom/phantom.h"

/* deterministic uniform numbers in [0, 1) */
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (rng_state >> 11) * (1.0 / 9007199254740992.0);
}

static struct rtp_ref_volume volume_of(const float *v, const struct rtp_phantom_truth *t)
{
    struct rtp_ref_volume vol;
    memset(&vol, 0, sizeof vol);
    vol.data = v;
    for (int a = 0; a < 3; a++) {
        vol.sizes[a] = t->sizes[a];
        vol.spacing[a] = t->spacing[a];
    }
    return vol;
}

/* Random world point at least `margin` voxels inside the volume. */
static void rnd_point(const struct rtp_ref_volume *vol, double margin, double p[3])
{
    for (int a = 0; a < 3; a++)
        p[a] = (margin + rnd() * (vol->sizes[a] - 2 * margin)) * vol->spacing[a];
}

/* ---- reproduction of constant, linear and quadratic fields ------------ */

static void test_reproduction(void)
{
    const uint32_t n[3] = {12, 10, 14};
    const double s[3] = {1.0, 0.75, 1.5};
    size_t nv = (size_t)n[0] * n[1] * n[2];
    float *c = malloc(nv * sizeof *c), *lin = malloc(nv * sizeof *lin);
    float *quad = malloc(nv * sizeof *quad);
    const double b[3] = {0.25, -0.5, 0.125}, a0 = 3.0;
    for (uint32_t k = 0; k < n[2]; k++)
        for (uint32_t j = 0; j < n[1]; j++)
            for (uint32_t i = 0; i < n[0]; i++) {
                size_t o = ((size_t)k * n[1] + j) * n[0] + i;
                double x = i + 0.5, y = j + 0.5, z = k + 0.5;
                c[o] = 0.625f;
                lin[o] = (float)(a0 + b[0] * x + b[1] * y + b[2] * z);
                quad[o] = (float)(x * x); /* exact in float for these */
            }
    struct rtp_ref_volume vol;
    memset(&vol, 0, sizeof vol);
    memcpy(vol.sizes, n, sizeof n);
    memcpy(vol.spacing, s, sizeof s);
    double ec = 0, el = 0, eq = 0, elt = 0, ecg = 0;
    for (int it = 0; it < 200; it++) {
        double p[3], pf[3];
        struct rtp_ref_sample smp;
        rnd_point(&vol, 2.5, p);
        rnd_point(&vol, 0.0, pf); /* anywhere, faces included */
        vol.data = c;
        rtp_ref_eval(&vol, pf, RTP_REF_VALUE | RTP_REF_GRAD | RTP_REF_HESS, &smp);
        ec = fmax(ec, fabs(smp.value - 0.625));
        for (int q = 0; q < 9; q++)
            ecg = fmax(ecg, fabs(smp.hess[q]));
        for (int q = 0; q < 3; q++)
            ecg = fmax(ecg, fabs(smp.grad[q]));
        vol.data = lin;
        rtp_ref_eval(&vol, p, RTP_REF_VALUE | RTP_REF_GRAD | RTP_REF_HESS, &smp);
        double want = a0;
        for (int q = 0; q < 3; q++)
            want += b[q] * p[q] / s[q];
        el = fmax(el, fabs(smp.value - want));
        for (int q = 0; q < 3; q++)
            el = fmax(el, fabs(smp.grad[q] - b[q] / s[q]));
        for (int q = 0; q < 9; q++)
            el = fmax(el, fabs(smp.hess[q]));
        elt = fmax(elt, fabs(rtp_ref_value(&vol, RTP_FILTER_TRILINEAR, p) - want));
        vol.data = quad;
        rtp_ref_eval(&vol, p, RTP_REF_VALUE | RTP_REF_GRAD | RTP_REF_HESS, &smp);
        double x = p[0] / s[0];
        /* sum_i B(x - i) i^2 = x^2 + 1/3 (the B-spline's variance) */
        eq = fmax(eq, fabs(smp.value - (x * x + 1.0 / 3.0)));
        eq = fmax(eq, fabs(smp.grad[0] - 2.0 * x / s[0]));
        eq = fmax(eq, fabs(smp.hess[0] - 2.0 / (s[0] * s[0])));
        eq =
            fmax(eq, fabs(smp.grad[1]) + fabs(smp.grad[2]) + fabs(smp.hess[4]) + fabs(smp.hess[1]));
    }
    tap_ok(ec < 1e-12 && ecg < 1e-12,
           "constant field: value exact, derivatives 0 up to the faces "
           "(err %.2g, %.2g)",
           ec, ecg);
    tap_ok(el < 1e-5,
           "linear field: B-spline value, gradient exact, "
           "Hessian 0 (max err %.2g)",
           el);
    tap_ok(elt < 1e-5, "linear field: trilinear exact (max err %.2g)", elt);
    tap_ok(eq < 1e-5,
           "quadratic x^2: value x^2+1/3, gradient 2x, "
           "Hessian 2 in world units (max err %.2g)",
           eq);
    /* at voxel centres trilinear returns the voxel */
    vol.data = quad;
    double ev = 0;
    for (uint32_t i = 0; i < n[0]; i++) {
        double p[3] = {(i + 0.5) * s[0], 3.5 * s[1], 7.5 * s[2]};
        ev = fmax(ev, fabs(rtp_ref_value(&vol, RTP_FILTER_TRILINEAR, p) - (i + 0.5) * (i + 0.5)));
    }
    tap_ok(ev == 0, "trilinear at voxel centres gives the voxel values");
    free(c);
    free(lin);
    free(quad);
}

/* ---- derivatives against finite differences -------------------------- */

static void test_finite_differences(void)
{
    struct rtp_phantom_desc pd = {
        .kind = RTP_PHANTOM_ML, .sizes = {24, 24, 24}, .spacing = {1.0, 1.25, 0.8}};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    double eg = 0, eh = 0, gmax = 0, hmax = 0;
    for (int it = 0; it < 100; it++) {
        double p[3];
        struct rtp_ref_sample smp, a, b;
        rnd_point(&vol, 3, p);
        rtp_ref_eval(&vol, p, RTP_REF_VALUE | RTP_REF_GRAD | RTP_REF_HESS, &smp);
        for (int q = 0; q < 3; q++) {
            double h = 1e-4, pp[3], pm[3];
            memcpy(pp, p, sizeof pp);
            memcpy(pm, p, sizeof pm);
            pp[q] += h;
            pm[q] -= h;
            rtp_ref_eval(&vol, pp, RTP_REF_VALUE | RTP_REF_GRAD, &a);
            rtp_ref_eval(&vol, pm, RTP_REF_VALUE | RTP_REF_GRAD, &b);
            eg = fmax(eg, fabs((a.value - b.value) / (2 * h) - smp.grad[q]));
            gmax = fmax(gmax, fabs(smp.grad[q]));
            for (int r = 0; r < 3; r++) {
                eh = fmax(eh, fabs((a.grad[r] - b.grad[r]) / (2 * h) - smp.hess[r * 3 + q]));
                hmax = fmax(hmax, fabs(smp.hess[r * 3 + q]));
            }
        }
    }
    tap_ok(eg < 1e-6 * gmax,
           "gradient = central differences of the value "
           "(ML, anisotropic spacing; err %.2g of %.2g)",
           eg, gmax);
    tap_ok(eh < 1e-5 * hmax,
           "Hessian = central differences of the gradient "
           "(err %.2g of %.2g)",
           eh, hmax);
    free(v);
}

/* ---- curvature --------------------------------------------------------- */

static void curv_at(struct rtp_ref_volume *vol, const double p[3], double *k1, double *k2)
{
    struct rtp_ref_sample smp;
    rtp_ref_eval(vol, p, RTP_REF_GRAD | RTP_REF_HESS, &smp);
    rtp_ref_curvature(smp.grad, smp.hess, NULL, k1, k2);
}

static void test_curvature_sphere(void)
{
    const double radii[3] = {6.0, 12.0, 20.0};
    for (int ri = 0; ri < 3; ri++) {
        struct rtp_phantom_desc pd = {.kind = RTP_PHANTOM_SPHERE,
                                      .sizes = {56, 56, 48},
                                      .spacing = {1.0, 1.0, 1.25},
                                      .radius = radii[ri]};
        struct rtp_phantom_truth t;
        struct rtp_diag diag = {{0}};
        float *v = rtp_phantom_make(&pd, &t, &diag);
        struct rtp_ref_volume vol = volume_of(v, &t);
        double worst = 0, rerr = 0;
        bool signs = true;
        for (int it = 0; it < 40; it++) {
            double dir[3] = {rnd() - 0.5, rnd() - 0.5, rnd() - 0.5}, p[3];
            double l = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
            double out[3];
            for (int a = 0; a < 3; a++)
                out[a] = t.center[a] + dir[a] / l * (t.radius + 6);
            rtp_ref_surface_point(&vol, 0.5, t.center, out, p);
            double r = 0, k1, k2;
            for (int a = 0; a < 3; a++)
                r += (p[a] - t.center[a]) * (p[a] - t.center[a]);
            rerr = fmax(rerr, fabs(sqrt(r) - t.radius));
            curv_at(&vol, p, &k1, &k2);
            worst = fmax(worst, fmax(fabs(k1 * t.radius - 1), fabs(k2 * t.radius - 1)));
            signs = signs && k1 > 0 && k2 > 0;
        }
        tap_ok(worst < 0.05 && signs,
               "sphere R=%g (spacing 1,1,1.25): k1 = k2 = +1/R within 5%% "
               "(worst %.2f%%)",
               t.radius, 100 * worst);
        tap_ok(rerr < 0.1,
               "sphere R=%g: iso surface within 0.1 of R "
               "(%.3f)",
               t.radius, rerr);
        free(v);
    }
}

static void test_curvature_torus(void)
{
    struct rtp_phantom_desc pd = {
        .kind = RTP_PHANTOM_TORUS, .sizes = {64, 64, 32}, .radius = 18.0, .tube = 7.0};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    double R = t.radius, r = t.tube;
    for (int w = 0; w < 3; w++) {
        double worst1 = 0, worst2 = 0, k2want = 0;
        bool signs = true;
        for (int it = 0; it < 12; it++) {
            double phi = 2 * M_PI * rnd();
            double cx = cos(phi), cy = sin(phi), in[3], out[3], p[3];
            /* from the tube centre outward (outer), inward (inner), up */
            double dr = w == 0 ? 1 : w == 1 ? -1 : 0, dz = w == 2 ? 1 : 0;
            for (int a = 0; a < 2; a++) {
                double c = a == 0 ? cx : cy;
                in[a] = t.center[a] + R * c;
                out[a] = in[a] + dr * (r + 5) * c;
            }
            in[2] = t.center[2];
            out[2] = in[2] + dz * (r + 5);
            rtp_ref_surface_point(&vol, 0.5, in, out, p);
            double k1, k2;
            curv_at(&vol, p, &k1, &k2);
            k2want = w == 0 ? 1 / (R + r) : w == 1 ? -1 / (R - r) : 0;
            worst1 = fmax(worst1, fabs(k1 * r - 1));
            if (w == 2)
                worst2 = fmax(worst2, fabs(k2) * r);
            else
                worst2 = fmax(worst2, fabs(k2 / k2want - 1));
            signs = signs && k1 > 0 && (w == 2 || (k2 > 0) == (k2want > 0));
        }
        const char *names[3] = {"outer equator", "inner equator", "top"};
        tap_ok(worst1 < 0.05 && worst2 < 0.05 && signs,
               "torus R=%g r=%g %s: k1 = 1/r, k2 = %+.4f within 5%% "
               "(worst %.2f%%, %.2f%%%s)",
               R, r, names[w], k2want, 100 * worst1, 100 * worst2, w == 2 ? " of 1/r" : "");
    }
    free(v);
}

/* ---- rendering --------------------------------------------------------- */

static double ray_sphere(const double eye[3], const double d[3], const double c[3], double rho,
                         bool *hit)
{
    double oc[3], b = 0, cc = 0;
    for (int a = 0; a < 3; a++) {
        oc[a] = c[a] - eye[a];
        b += d[a] * oc[a];
        cc += oc[a] * oc[a];
    }
    double disc = b * b - (cc - rho * rho);
    *hit = disc > 0;
    return b - sqrt(fmax(disc, 0));
}

static void camera_at(struct rtp_ref_desc *d, const struct rtp_phantom_truth *t, double dist,
                      double fov)
{
    for (int a = 0; a < 3; a++) {
        d->cam.center[a] = t->center[a];
        d->cam.eye[a] = t->center[a];
        d->cam.up[a] = 0;
    }
    d->cam.eye[0] += 0.6 * dist;
    d->cam.eye[1] -= 0.64 * dist;
    d->cam.eye[2] += 0.48 * dist;
    d->cam.up[2] = 1;
    d->cam.fov_deg = fov;
}

/* The refinement's hit against the crossing found by 60 bisection steps
 * on the same ray, over every hit of an image of the head's skin and of a
 * sphere: 3 Illinois steps come within 1e-4 voxels (measured 1.6e-6 and
 * 5.2e-6; no refinement at all is off by 0.02, 3 plain regula falsi steps
 * by 1.7e-4). */
static void test_refinement(void)
{
    static const enum rtp_phantom_kind kinds[] = {RTP_PHANTOM_HEAD, RTP_PHANTOM_SPHERE};
    for (int c = 0; c < 2; c++) {
        struct rtp_phantom_desc pd = {.kind = kinds[c]};
        if (kinds[c] == RTP_PHANTOM_HEAD) {
            pd.sizes[0] = pd.sizes[1] = 128;
            pd.sizes[2] = 64;
        }
        struct rtp_phantom_truth t;
        struct rtp_diag diag = {{0}};
        float *v = rtp_phantom_make(&pd, &t, &diag);
        size_t n = (size_t)t.sizes[0] * t.sizes[1] * t.sizes[2];
        for (size_t i = 0; v && i < n; i++)
            v[i] = (float)((v[i] - t.lo) / (t.hi - t.lo));
        struct rtp_ref_volume vol = volume_of(v, &t);
        struct rtp_ref_desc d;
        memset(&d, 0, sizeof d);
        camera_at(&d, &t, 2.0 * t.sizes[0], 40);
        d.width = d.height = 96;
        d.iso = (t.iso - t.lo) / (t.hi - t.lo);
        struct rtp_ref_pixel *px = calloc((size_t)d.width * d.height, sizeof *px);
        int rc = v && px ? rtp_ref_render(&d, &vol, px, &diag) : -1;
        double worst = 0.0;
        int checked = 0;
        for (uint32_t y = 0; rc == 0 && y < d.height; y++)
            for (uint32_t x = 0; x < d.width; x++) {
                const struct rtp_ref_pixel *p = &px[y * d.width + x];
                double dir[3], in[3], out[3], q[3], e = 0.0;
                if (p->nhits == 0 || p->hit[0].cap)
                    continue;
                rtp_ref_ray(&d, x, y, dir);
                for (int a = 0; a < 3; a++) {
                    in[a] = d.cam.eye[a] + (p->hit[0].t + 0.25) * dir[a];
                    out[a] = d.cam.eye[a] + (p->hit[0].t - 0.25) * dir[a];
                }
                if (!(rtp_ref_value(&vol, RTP_FILTER_CUBIC, in) >= d.iso &&
                      rtp_ref_value(&vol, RTP_FILTER_CUBIC, out) < d.iso))
                    continue;
                rtp_ref_surface_point(&vol, d.iso, in, out, q);
                for (int a = 0; a < 3; a++)
                    e += (q[a] - d.cam.eye[a]) * dir[a];
                worst = fmax(worst, fabs(e - p->hit[0].t));
                checked++;
            }
        tap_ok(rc == 0 && checked > 1000 && worst < 1e-4,
               "%s: the refined hit is the ray's crossing within 1e-4 voxels "
               "(%d hits, max err %.2g)",
               rtp_phantom_kind_name(kinds[c]), checked, worst);
        free(px);
        free(v);
    }
}

static void test_ray_convention(void)
{
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    d.cam.eye[2] = 10;
    d.cam.up[1] = 1;
    d.cam.fov_deg = 90;
    d.width = 5;
    d.height = 3;
    double dir[3];
    rtp_ref_ray(&d, 2, 1, dir);
    tap_ok(fabs(dir[2] + 1) < 1e-15, "centre pixel looks along center-eye");
    rtp_ref_ray(&d, 0, 0, dir);
    /* f=(0,0,-1), r = f x up = (1,0,0), u = (0,1,0); a = 1:
     * x = (2*0.5/5 - 1)*(5/3) = -4/3, y = 1 - 1/3 = 2/3 */
    double l = sqrt(1 + 16.0 / 9 + 4.0 / 9);
    tap_ok(fabs(dir[0] + 4.0 / 3 / l) < 1e-15 && fabs(dir[1] - 2.0 / 3 / l) < 1e-15 &&
               fabs(dir[2] + 1 / l) < 1e-15,
           "pixel (0,0) is top-left: d = normalize(f - 4/3 r + 2/3 u)");
}

static void test_render_sphere(void)
{
    struct rtp_phantom_desc pd = {.kind = RTP_PHANTOM_SPHERE,
                                  .sizes = {40, 40, 32},
                                  .spacing = {1.0, 1.0, 1.25},
                                  .radius = 12.0};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    camera_at(&d, &t, 70, 25);
    d.width = d.height = 33;
    d.iso = 0.5;
    for (int f = 0; f < 2; f++) {
        d.filter = f ? RTP_FILTER_TRILINEAR : RTP_FILTER_CUBIC;
        size_t np = (size_t)d.width * d.height;
        struct rtp_ref_pixel *px = calloc(np, sizeof *px);
        int rc = rtp_ref_render(&d, &vol, px, &diag);
        double edepth = 0, endot = 1;
        int nhit = 0, bad = 0;
        for (uint32_t y = 0; y < d.height; y++)
            for (uint32_t x = 0; x < d.width; x++) {
                double dir[3];
                bool ah, ah_in;
                rtp_ref_ray(&d, x, y, dir);
                ray_sphere(d.cam.eye, dir, t.center, t.radius, &ah);
                ray_sphere(d.cam.eye, dir, t.center, t.radius - 0.5, &ah_in);
                bool ah_out;
                ray_sphere(d.cam.eye, dir, t.center, t.radius + 0.5, &ah_out);
                const struct rtp_ref_pixel *p = &px[y * d.width + x];
                if (ah_in) { /* clearly inside the silhouette */
                    if (p->nhits != 1) {
                        bad++;
                        continue;
                    }
                    nhit++;
                    /* the hit lies on the ray at depth t and on the sphere;
                     * near the silhouette a radial error grows in depth */
                    double nt[3], ln = 0, dt = 0, eon = 0;
                    for (int a = 0; a < 3; a++) {
                        double q = d.cam.eye[a] + p->hit[0].t * dir[a];
                        eon = fmax(eon, fabs(q - p->hit[0].p[a]));
                        nt[a] = q - t.center[a];
                        ln += nt[a] * nt[a];
                    }
                    edepth = fmax(edepth, fabs(sqrt(ln) - t.radius) + eon);
                    for (int a = 0; a < 3; a++)
                        dt += nt[a] / sqrt(ln) * p->hit[0].n[a];
                    endot = fmin(endot, dt);
                } else if (!ah_out && p->nhits != 0) {
                    bad++;
                }
            }
        const char *fn = f ? "trilinear" : "cubic";
        tap_ok(rc == 0 && bad == 0 && nhit > 300,
               "%s sphere: %d pixels hit inside the silhouette, none outside "
               "(%d wrong)",
               fn, nhit, bad);
        tap_ok(edepth < (f ? 0.1 : 0.05),
               "%s sphere: eye + depth * d lies on the sphere (max radial "
               "err %.4f world)",
               fn, edepth);
        tap_ok(endot > 0.999,
               "%s sphere: normal = outward radial (min dot "
               "%.5f)",
               fn, endot);
        if (!f) {
            /* centre pixel: ns.L = 1: phong = 0.9*base + 0.25 */
            const struct rtp_ref_pixel *c = &px[16 * d.width + 16];
            uint8_t bgr[3];
            float depth;
            struct rtp_ref_desc d1 = d;
            d1.width = d1.height = 1;
            rtp_ref_layers(&d1, c, 1, bgr, &depth, NULL);
            /* rgb = (1.06 -> 1, 0.97, 0.88) minus a hair of off-axis */
            tap_ok(c->nhits == 1 && bgr[2] == 255 && abs(bgr[1] - 247) <= 1 &&
                       abs(bgr[0] - 224) <= 1,
                   "phong at the sphere's centre pixel: BGR %u,%u,%u ~ "
                   "224,247,255",
                   bgr[0], bgr[1], bgr[2]);
        }
        free(px);
    }
    free(v);
}

/* Every shading mode at the sphere's centre pixel, against the formulas of
 * CONVENTIONS.md with the analytic normal -d and curvature 1/R. */
static void test_shading(void)
{
    struct rtp_phantom_desc pd = {.kind = RTP_PHANTOM_SPHERE,
                                  .sizes = {40, 40, 32},
                                  .spacing = {1.0, 1.0, 1.25},
                                  .radius = 12.0};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    camera_at(&d, &t, 70, 25);
    d.width = d.height = 33;
    d.iso = 0.5;
    double f[3];
    rtp_ref_ray(&d, 16, 16, f);
    double diag_len = sqrt(40.0 * 40 * 3), D = 0.1 * diag_len;
    double x = D / t.radius, tt = 70 - t.radius;
    double nearv = 70 - 0.5 * diag_len, farv = 70 + 0.5 * diag_len;
    const double white[3] = {0.87, 0.87, 0.87}, red[3] = {0.71, 0.02, 0.15};
    struct {
        enum rtp_shade s;
        double rgb[3];
    } want[6];
    int nw = 0;
    want[nw].s = RTP_SHADE_NORMALS;
    for (int a = 0; a < 3; a++)
        want[nw].rgb[a] = 0.5 - 0.5 * f[a];
    nw++;
    want[nw].s = RTP_SHADE_DEPTH;
    for (int a = 0; a < 3; a++)
        want[nw].rgb[a] = 1 - (tt - nearv) / (farv - nearv);
    nw++;
    for (int m = 0; m < 2; m++, nw++) {
        want[nw].s = m ? RTP_SHADE_CURV_GAUSS : RTP_SHADE_CURV_MEAN;
        for (int a = 0; a < 3; a++)
            want[nw].rgb[a] = white[a] + (red[a] - white[a]) * x;
    }
    for (int m = 0; m < 2; m++, nw++) {
        want[nw].s = m ? RTP_SHADE_CURV_RAW : RTP_SHADE_CURV_2D;
        want[nw].rgb[0] = want[nw].rgb[1] = 0.5 + 0.5 * x;
        want[nw].rgb[2] = 0.5 - 0.5 * x;
    }
    struct rtp_ref_pixel *px = calloc(33 * 33, sizeof *px);
    for (int i = 0; i < nw; i++) {
        d.shade = want[i].s;
        int rc = rtp_ref_render(&d, &vol, px, &diag);
        struct rtp_ref_desc d1 = d;
        d1.width = d1.height = 1;
        uint8_t bgr[3];
        float depth, curv[2];
        rtp_ref_layers(&d1, &px[16 * 33 + 16], 1, bgr, &depth, curv);
        int worst = 0;
        for (int a = 0; a < 3; a++)
            worst = fmax(worst, abs((int)bgr[2 - a] - (int)floor(255 * want[i].rgb[a] + 0.5)));
        tap_ok(rc == 0 && worst <= 2 && fabs(curv[0] * t.radius - 1) < 0.02,
               "shade %s at the centre pixel: BGR %u,%u,%u (off by %d from "
               "the formula with k = 1/R)",
               rtp_shade_name(want[i].s), bgr[0], bgr[1], bgr[2], worst);
    }
    free(px);
    free(v);
}

/* Region starting inside the sphere: the box caps the surface. */
static void test_cap_rule(void)
{
    struct rtp_phantom_desc pd = {.kind = RTP_PHANTOM_SPHERE, .sizes = {32, 32, 32}, .radius = 12};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    d.cam.eye[0] = 16;
    d.cam.eye[1] = 16;
    d.cam.eye[2] = 80;
    d.cam.center[0] = d.cam.center[1] = d.cam.center[2] = 16;
    d.cam.up[1] = 1;
    d.cam.fov_deg = 10;
    d.width = d.height = 9;
    d.iso = 0.5;
    d.shade = RTP_SHADE_NORMALS;
    d.region_origin[0] = d.region_origin[1] = 0;
    d.region_size[0] = d.region_size[1] = 32;
    d.region_size[2] = 16; /* z in [0, 16): the top face cuts the centre */
    struct rtp_ref_pixel px[81];
    int rc = rtp_ref_render(&d, &vol, px, &diag);
    int ok = 0;
    for (int i = 0; i < 81; i++) {
        double dir[3];
        int row = i / 9, col = i % 9;
        rtp_ref_ray(&d, col, row, dir);
        double tin = (16 - 80) / dir[2];
        if (px[i].nhits == 1 && px[i].hit[0].cap && px[i].hit[0].t == tin)
            ok++;
    }
    tap_ok(rc == 0 && ok == 81,
           "cap rule: rays entering inside the sphere "
           "hit at t0 unrefined (%d/81)",
           ok);
    free(v);
}

static void test_shells_nth(void)
{
    struct rtp_phantom_desc pd = {
        .kind = RTP_PHANTOM_SHELLS, .sizes = {48, 48, 48}, .nshells = 2, .radius = 21, .period = 8};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    camera_at(&d, &t, 80, 36);
    d.width = d.height = 24;
    d.iso = 0.5;
    d.step = 0.5;
    size_t np = (size_t)d.width * d.height;
    struct rtp_ref_pixel *px = calloc(np, sizeof *px);
    for (uint32_t nth = 1; nth <= 4; nth++) {
        d.nth = nth;
        int rc = rtp_ref_render(&d, &vol, px, &diag);
        int checked = 0, good = 0;
        double err = 0;
        for (size_t i = 0; i < np; i++) {
            double dir[3], oc[3], b = 0, cc = 0;
            size_t row = i / d.width, col = i % d.width;
            rtp_ref_ray(&d, (double)col, (double)row, dir);
            for (int a = 0; a < 3; a++) {
                oc[a] = t.center[a] - d.cam.eye[a];
                b += dir[a] * oc[a];
                cc += oc[a] * oc[a];
            }
            double h = sqrt(fmax(cc - b * b, 0)); /* impact parameter */
            /* crossings from below: going in at up[k] > h, out at down[k] */
            double ts[2 * RTP_PHANTOM_SHELLS_MAX];
            int nt = 0;
            bool graze = false;
            for (uint32_t k = 0; k < t.nshells; k++) {
                graze = graze || fabs(t.up[k] - h) < 1.5 || fabs(t.down[k] - h) < 1.5;
                if (t.up[k] > h)
                    ts[nt++] = b - sqrt(t.up[k] * t.up[k] - h * h);
            }
            for (int k = (int)t.nshells - 1; k >= 0; k--)
                if (t.down[k] > h)
                    ts[nt++] = b + sqrt(t.down[k] * t.down[k] - h * h);
            if (graze)
                continue;
            checked++;
            if ((int)nth > nt) {
                good += px[i].nhits < nth;
                continue;
            }
            if (px[i].nhits == nth) {
                double e = fabs(px[i].hit[nth - 1].t - ts[nth - 1]);
                err = fmax(err, e);
                good += e < 0.1;
            }
        }
        tap_ok(rc == 0 && checked > 100 && good == checked,
               "shells: hit %u at the analytic radius for %d/%d pixels "
               "(max err %.3f)",
               nth, good, checked, err);
    }
    free(px);
    free(v);
}

/* ---- bricks ------------------------------------------------------------ */

/* Copies the block [o, o+n) of the whole volume. */
static float *cut_block(const struct rtp_ref_volume *whole, const uint32_t o[3],
                        const uint32_t n[3])
{
    float *b = malloc((size_t)n[0] * n[1] * n[2] * sizeof *b);
    for (uint32_t z = 0; z < n[2]; z++)
        for (uint32_t y = 0; y < n[1]; y++)
            memcpy(b + ((size_t)z * n[1] + y) * n[0],
                   whole->data +
                       (((size_t)(z + o[2]) * whole->sizes[1]) + y + o[1]) * whole->sizes[0] + o[0],
                   n[0] * sizeof *b);
    return b;
}

/* Renders the region as 2x2x2 bricks (split at cut[]) with `ghost` voxels
 * and merges; returns the number of pixels that differ from the whole
 * image, or -1 when a brick needed voxels outside its ghost. */
static int bricks_vs_whole(struct rtp_ref_volume *whole, const struct rtp_ref_desc *d0,
                           const uint32_t cut[3], uint32_t ghost, int *nhits_total)
{
    size_t np = (size_t)d0->width * d0->height;
    struct rtp_ref_pixel *all = calloc(np, sizeof *all);
    struct rtp_ref_pixel *br[8], *merged = calloc(np, sizeof *merged);
    struct rtp_diag diag = {{0}};
    int rc = rtp_ref_render(d0, whole, all, &diag), diff = 0;
    bool outside = false;
    for (int b = 0; b < 8; b++) {
        struct rtp_ref_desc d = *d0;
        d.brick = true;
        uint32_t go[3], gn[3];
        for (int a = 0; a < 3; a++) {
            uint32_t ro = d0->region_origin[a], rs = d0->region_size[a];
            bool hi = (b >> a) & 1;
            d.brick_origin[a] = hi ? ro + cut[a] : ro;
            d.brick_size[a] = hi ? rs - cut[a] : cut[a];
            long lo = (long)d.brick_origin[a] - ghost;
            long up = (long)d.brick_origin[a] + d.brick_size[a] + ghost;
            go[a] = lo < 0 ? 0 : (uint32_t)lo;
            gn[a] = (uint32_t)((up > (long)whole->sizes[a] ? (long)whole->sizes[a] : up) - go[a]);
        }
        float *blk = cut_block(whole, go, gn);
        struct rtp_ref_volume vb = *whole;
        vb.data = blk;
        memcpy(vb.origin, go, sizeof go);
        memcpy(vb.dims, gn, sizeof gn);
        br[b] = calloc(np, sizeof *br[b]);
        if (rtp_ref_render(&d, &vb, br[b], &diag) == RTP_ERANGE)
            outside = true;
        free(blk);
    }
    rtp_ref_merge((const struct rtp_ref_pixel *const *)br, 8, np, d0->nth, merged);
    *nhits_total = 0;
    for (size_t i = 0; i < np; i++) {
        *nhits_total += (int)all[i].nhits;
        bool same = all[i].nhits == merged[i].nhits;
        for (uint32_t h = 0; same && h < all[i].nhits; h++) {
            const struct rtp_ref_hit *x = &all[i].hit[h], *y = &merged[i].hit[h];
            same = x->t == y->t && x->k1 == y->k1 && x->k2 == y->k2 && x->rgb[0] == y->rgb[0] &&
                   x->rgb[1] == y->rgb[1] && x->rgb[2] == y->rgb[2];
        }
        diff += !same;
    }
    for (int b = 0; b < 8; b++)
        free(br[b]);
    free(all);
    free(merged);
    if (rc != 0)
        return -2;
    return outside ? -1 : diff;
}

static void test_bricks(void)
{
    struct rtp_phantom_desc pd = {
        .kind = RTP_PHANTOM_SHELLS, .sizes = {40, 36, 44}, .nshells = 2, .radius = 17, .period = 7};
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *v = rtp_phantom_make(&pd, &t, &diag);
    struct rtp_ref_volume vol = volume_of(v, &t);
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    camera_at(&d, &t, 75, 40);
    d.width = d.height = 24;
    d.iso = 0.5;
    d.shade = RTP_SHADE_CURV_RAW;
    const uint32_t ro[3] = {2, 1, 3}, rs[3] = {36, 34, 38};
    memcpy(d.region_origin, ro, sizeof ro);
    memcpy(d.region_size, rs, sizeof rs);
    const uint32_t cut[3] = {17, 16, 20}; /* a face through the centre */
    const double steps[3] = {0.5, 1.0, 1.7};
    for (int si = 0; si < 3; si++) {
        d.step = steps[si];
        uint32_t ghost = (uint32_t)ceil(d.step) + 2;
        for (uint32_t nth = 1; nth <= 4; nth += 3) {
            d.nth = nth;
            int nh = 0;
            int diff = bricks_vs_whole(&vol, &d, cut, ghost, &nh);
            tap_ok(diff == 0 && nh > 100,
                   "bricks 2x2x2 step %.1f ghost %u nth %u: merged hits = "
                   "whole image exactly (%d differing pixels, %d hits)",
                   d.step, ghost, nth, diff, nh);
        }
    }
    d.filter = RTP_FILTER_TRILINEAR;
    d.step = 1.3;
    d.nth = 3;
    int nht = 0;
    int difft = bricks_vs_whole(&vol, &d, cut, 4, &nht);
    tap_ok(difft == 0 && nht > 100,
           "bricks trilinear step 1.3 nth 3: merged "
           "= whole exactly (%d differing pixels, %d hits)",
           difft, nht);
    d.filter = RTP_FILTER_CUBIC;
    /* one voxel less of ghost than the rule is not enough */
    d.step = 1.0;
    d.nth = 1;
    int nh = 0;
    int diff = bricks_vs_whole(&vol, &d, cut, 2, &nh);
    tap_ok(diff == -1,
           "ghost ceil(step)+1 = 2 at step 1 reads voxels the "
           "brick lacks (reported: %d)",
           diff);
    free(v);
}

static void test_merge_and_layers(void)
{
    struct rtp_ref_pixel a[1], b[1], m[1];
    memset(a, 0, sizeof a);
    memset(b, 0, sizeof b);
    a[0].nhits = 2;
    a[0].hit[0].t = 1;
    a[0].hit[1].t = 4;
    b[0].nhits = 2;
    b[0].hit[0].t = 2;
    b[0].hit[1].t = 3;
    const struct rtp_ref_pixel *br[2] = {a, b};
    rtp_ref_merge(br, 2, 1, 3, m);
    tap_ok(m[0].nhits == 3 && m[0].hit[0].t == 1 && m[0].hit[1].t == 2 && m[0].hit[2].t == 3,
           "merge keeps the nearest nth hits of all bricks in depth order");
    struct rtp_ref_desc d;
    memset(&d, 0, sizeof d);
    d.width = d.height = 1;
    d.nth = 3;
    uint8_t bgr[3];
    float depth, curv[2];
    m[0].hit[2].rgb[0] = 1.0;
    m[0].hit[2].rgb[1] = 0.5;
    m[0].hit[2].rgb[2] = 0.0;
    m[0].hit[2].k1 = 0.25;
    rtp_ref_layers(&d, m, 1, bgr, &depth, curv);
    tap_ok(bgr[0] == 0 && bgr[1] == 128 && bgr[2] == 255 && depth == 3 && curv[0] == 0.25f,
           "layers: the nth hit, BGR order, round(255 c), depth, k1");
    d.nth = 4;
    rtp_ref_layers(&d, m, 1, bgr, &depth, curv);
    tap_ok(isinf(depth) && bgr[0] == 0 && bgr[2] == 0,
           "layers: fewer than nth hits is background (+inf, black)");
}

static void test_frame_req(void)
{
    static struct rtp_frame_req fr;
    struct rtp_volume_info vi;
    memset(&vi, 0, sizeof vi);
    fr.eye[2] = 5;
    fr.up[1] = 1;
    fr.fov_deg = 30;
    fr.width = 64;
    fr.height = 48;
    rtp_frame_req_one_surface(&fr, 1000.0f);
    fr.nth = 2;
    fr.step = 0.5f;
    fr.shade = RTP_SHADE_PHONG;
    fr.filter = RTP_FILTER_CUBIC;
    fr.decomp = RTP_DECOMP_OBJECT;
    fr.nassign = 2;
    fr.assign[1].rank = 7;
    fr.assign[1].box[0] = 8;
    fr.assign[1].box[3] = 16;
    vi.served_type = RTP_VOXEL_U16;
    vi.served_bits = 16;
    vi.scale = 2.0;
    vi.offset = -1024.0;
    struct rtp_ref_desc d;
    struct rtp_diag diag = {{0}};
    int rc = rtp_ref_desc_from_frame_req(&d, &fr, &vi, 7, &diag);
    tap_ok(rc == 0 && fabs(d.iso - 1012.0 / 65535.0) < 1e-12 && d.brick && d.brick_origin[0] == 8 &&
               d.brick_size[0] == 16 && d.nth == 2 && d.width == 64 && d.cam.fov_deg == 30,
           "from FRAME_REQ: iso (1000+1024)/2/65535 normalized, rank 7's "
           "brick, camera and size");
    vi.served_type = RTP_VOXEL_I16;
    rtp_ref_desc_from_frame_req(&d, &fr, &vi, 7, &diag);
    tap_ok(fabs(d.iso - 1012.0 / 32767.0) < 1e-12,
           "from FRAME_REQ: i16 served iso / 32767 (SNORM)");
    vi.served_type = RTP_VOXEL_F32;
    rtp_ref_desc_from_frame_req(&d, &fr, &vi, 7, &diag);
    tap_ok(fabs(d.iso - 1012.0) < 1e-12, "from FRAME_REQ: f32 served iso "
                                         "not normalized");
    vi.served_type = RTP_VOXEL_U16;
    const uint16_t u16[3] = {0, 32768, 65535};
    const int16_t i16[3] = {-32768, 0, 32767};
    float nu[3], ni[3];
    rtp_ref_normalize(u16, RTP_VOXEL_U16, 3, nu);
    rtp_ref_normalize(i16, RTP_VOXEL_I16, 3, ni);
    tap_ok(nu[0] == 0 && nu[1] == (float)(32768.0 / 65535) && nu[2] == 1 && ni[0] == -1 &&
               ni[1] == 0 && ni[2] == 1,
           "normalize: u16 / 65535, i16 / 32767 clamped at -1");
    rc = rtp_ref_desc_from_frame_req(&d, &fr, &vi, 3, &diag);
    tap_ok(rc == RTP_EINVAL && strstr(diag.msg, "rank 3"),
           "from FRAME_REQ: an unassigned rank is refused (%s)", diag.msg);
}

int main(void)
{
    test_reproduction();
    test_finite_differences();
    test_curvature_sphere();
    test_curvature_torus();
    test_ray_convention();
    test_render_sphere();
    test_refinement();
    test_shading();
    test_cap_rule();
    test_shells_nth();
    test_bricks();
    test_merge_and_layers();
    test_frame_req();
    return tap_done();
}
