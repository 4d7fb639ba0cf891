/* ref: the reference renderer of tests/lib/ref.h. Each piece follows one
 * paragraph of docs/CONVENTIONS.md, in double precision, with the plain
 * 64-tap B-spline sum so it shares nothing with the shaders' 8-fetch path. */
#include "tests/lib/ref.h"

#include <math.h>
#include <string.h>

/* ---- reconstruction ---------------------------------------------------- */

static void spacing_of(const struct rtp_ref_volume *vol, double s[3])
{
    bool zero = !vol->spacing[0] && !vol->spacing[1] && !vol->spacing[2];
    for (int a = 0; a < 3; a++)
        s[a] = zero ? 1.0 : vol->spacing[a];
}

/* Block-relative index of whole-volume index i on axis a, clamped. */
static long tap_index(struct rtp_ref_volume *vol, int a, long i)
{
    long n = vol->sizes[a];
    bool whole = !vol->dims[0] && !vol->dims[1] && !vol->dims[2];
    long o = whole ? 0 : vol->origin[a];
    long m = whole ? n : vol->dims[a];
    if (i < 0)
        i = 0;
    if (i > n - 1)
        i = n - 1;
    if (i < o || i >= o + m) {
        vol->outside++;
        i = i < o ? o : o + m - 1;
    }
    return i - o;
}

static size_t block_dim(const struct rtp_ref_volume *vol, int a)
{
    bool whole = !vol->dims[0] && !vol->dims[1] && !vol->dims[2];
    return whole ? vol->sizes[a] : vol->dims[a];
}

static float voxel(const struct rtp_ref_volume *vol, long x, long y, long z)
{
    size_t nx = block_dim(vol, 0), ny = block_dim(vol, 1);
    return vol->data[((size_t)z * ny + (size_t)y) * nx + (size_t)x];
}

/* Cubic B-spline weights and derivatives for fraction a of taps i-1..i+2. */
static void bspline_weights(double a, double w[4], double d1[4], double d2[4])
{
    double b = 1.0 - a;
    w[0] = b * b * b / 6.0;
    w[1] = (3.0 * a * a * a - 6.0 * a * a + 4.0) / 6.0;
    w[2] = (-3.0 * a * a * a + 3.0 * a * a + 3.0 * a + 1.0) / 6.0;
    w[3] = a * a * a / 6.0;
    d1[0] = -0.5 * b * b;
    d1[1] = 0.5 * (3.0 * a * a - 4.0 * a);
    d1[2] = 0.5 * (-3.0 * a * a + 2.0 * a + 1.0);
    d1[3] = 0.5 * a * a;
    d2[0] = b;
    d2[1] = 3.0 * a - 2.0;
    d2[2] = 1.0 - 3.0 * a;
    d2[3] = a;
}

void rtp_ref_eval(struct rtp_ref_volume *vol, const double p[3], unsigned what,
                  struct rtp_ref_sample *out)
{
    double s[3], w[3][4], d1[3][4], d2[3][4];
    long idx[3][4];
    spacing_of(vol, s);
    for (int a = 0; a < 3; a++) {
        double u = p[a] / s[a] - 0.5;
        double fl = floor(u);
        bspline_weights(u - fl, w[a], d1[a], d2[a]);
        for (int m = 0; m < 4; m++)
            idx[a][m] = tap_index(vol, a, (long)fl - 1 + m);
    }
    double v = 0, g[3] = {0, 0, 0}, h[6] = {0, 0, 0, 0, 0, 0};
    for (int k = 0; k < 4; k++)
        for (int j = 0; j < 4; j++)
            for (int i = 0; i < 4; i++) {
                double f = voxel(vol, idx[0][i], idx[1][j], idx[2][k]);
                if (what & RTP_REF_VALUE)
                    v += w[0][i] * w[1][j] * w[2][k] * f;
                if (what & (RTP_REF_GRAD | RTP_REF_HESS)) {
                    g[0] += d1[0][i] * w[1][j] * w[2][k] * f;
                    g[1] += w[0][i] * d1[1][j] * w[2][k] * f;
                    g[2] += w[0][i] * w[1][j] * d1[2][k] * f;
                }
                if (what & RTP_REF_HESS) {
                    h[0] += d2[0][i] * w[1][j] * w[2][k] * f;
                    h[1] += d1[0][i] * d1[1][j] * w[2][k] * f;
                    h[2] += d1[0][i] * w[1][j] * d1[2][k] * f;
                    h[3] += w[0][i] * d2[1][j] * w[2][k] * f;
                    h[4] += w[0][i] * d1[1][j] * d1[2][k] * f;
                    h[5] += w[0][i] * w[1][j] * d2[2][k] * f;
                }
            }
    memset(out, 0, sizeof *out);
    out->value = v;
    for (int a = 0; a < 3; a++)
        out->grad[a] = g[a] / s[a];
    const int hi[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            out->hess[a * 3 + b] = h[hi[a][b]] / (s[a] * s[b]);
}

static double trilinear(struct rtp_ref_volume *vol, const double p[3])
{
    double s[3], w[3][2];
    long idx[3][2];
    spacing_of(vol, s);
    for (int a = 0; a < 3; a++) {
        double u = p[a] / s[a] - 0.5;
        double fl = floor(u);
        w[a][1] = u - fl;
        w[a][0] = 1.0 - w[a][1];
        idx[a][0] = tap_index(vol, a, (long)fl);
        idx[a][1] = tap_index(vol, a, (long)fl + 1);
    }
    double v = 0;
    for (int k = 0; k < 2; k++)
        for (int j = 0; j < 2; j++)
            for (int i = 0; i < 2; i++)
                v += w[0][i] * w[1][j] * w[2][k] * voxel(vol, idx[0][i], idx[1][j], idx[2][k]);
    return v;
}

double rtp_ref_value(struct rtp_ref_volume *vol, enum rtp_filter filter, const double p[3])
{
    if (filter == RTP_FILTER_TRILINEAR)
        return trilinear(vol, p);
    struct rtp_ref_sample smp;
    rtp_ref_eval(vol, p, RTP_REF_VALUE, &smp);
    return smp.value;
}

void rtp_ref_curvature(const double g[3], const double H[9], double n[3], double *k1, double *k2)
{
    double len = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    double nn[3] = {0, 0, 0};
    *k1 = *k2 = 0;
    if (len > 0) {
        for (int a = 0; a < 3; a++)
            nn[a] = -g[a] / len;
        double P[3][3], PH[3][3], G[3][3];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                P[a][b] = (a == b) - nn[a] * nn[b];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                PH[a][b] = 0;
                for (int c = 0; c < 3; c++)
                    PH[a][b] += P[a][c] * H[c * 3 + b];
            }
        double T = 0, F2 = 0;
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                G[a][b] = 0;
                for (int c = 0; c < 3; c++)
                    G[a][b] += PH[a][c] * P[c][b];
                G[a][b] *= -1.0 / len;
                F2 += G[a][b] * G[a][b];
            }
        T = G[0][0] + G[1][1] + G[2][2];
        double disc = sqrt(fmax(2.0 * F2 - T * T, 0.0));
        *k1 = 0.5 * (T + disc);
        *k2 = 0.5 * (T - disc);
    }
    if (n)
        memcpy(n, nn, sizeof nn);
}

/* ---- camera, rays ------------------------------------------------------ */

static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void normalize3(double a[3])
{
    double l = sqrt(dot3(a, a));
    if (l > 0)
        for (int i = 0; i < 3; i++)
            a[i] /= l;
}

void rtp_ref_ray(const struct rtp_ref_desc *d, double px, double py, double dir[3])
{
    double f[3], r[3], u[3];
    for (int i = 0; i < 3; i++)
        f[i] = d->cam.center[i] - d->cam.eye[i];
    normalize3(f);
    cross3(f, d->cam.up, r);
    normalize3(r);
    cross3(r, f, u);
    double a = tan(d->cam.fov_deg * M_PI / 360.0);
    double W = d->width, H = d->height;
    double x = (2.0 * (px + 0.5) / W - 1.0) * (W / H) * a;
    double y = (1.0 - 2.0 * (py + 0.5) / H) * a;
    for (int i = 0; i < 3; i++)
        dir[i] = f[i] + x * r[i] + y * u[i];
    normalize3(dir);
}

/* ---- marching ---------------------------------------------------------- */

struct march {
    const struct rtp_ref_desc *d;
    struct rtp_ref_volume *vol;
    double s[3];
    uint32_t ro[3], rs[3]; /* region */
    uint32_t bo[3], bs[3]; /* owned box (the region when not a brick) */
    uint32_t nth;
    double step, iso;
    enum rtp_filter filter;
    enum rtp_shade shade;
    /* the surfaces shown, by isovalue ascending */
    uint32_t niso;
    double isos[RTP_SURF_MAX], rgb[RTP_SURF_MAX][3], alpha[RTP_SURF_MAX];
    uint8_t sidx[RTP_SURF_MAX];
    bool multi;
};

static bool owns(const struct march *m, const double p[3])
{
    for (int a = 0; a < 3; a++) {
        double v = p[a] / m->s[a];
        double rlo = m->ro[a], rhi = (double)m->ro[a] + m->rs[a];
        /* rounding may put a sample a hair outside the region box */
        v = v < rlo ? rlo : v > rhi ? rhi : v;
        double lo = m->bo[a], hi = (double)m->bo[a] + m->bs[a];
        bool far = m->bo[a] + m->bs[a] == m->ro[a] + m->rs[a];
        if (!(v >= lo && (v < hi || (far && v <= hi))))
            return false;
    }
    return true;
}

static double field_at(const struct march *m, const double eye[3], const double dir[3], double t)
{
    double p[3];
    for (int a = 0; a < 3; a++)
        p[a] = eye[a] + t * dir[a];
    return rtp_ref_value(m->vol, m->filter, p);
}

/* CONVENTIONS.md: 3 Illinois regula falsi steps (an end kept twice in a
 * row has its distance to the isovalue halved). */
static double refine(const struct march *m, double iso, const double eye[3], const double dir[3],
                     double ta, double fa, double tb, double fb)
{
    int side = 0; /* the end replaced last: -1 a, +1 b */
    for (int it = 0; it < 3; it++) {
        double tm = ta + (tb - ta) * (iso - fa) / fmax(fb - fa, 1e-30);
        double fm = field_at(m, eye, dir, tm);
        if (fm < iso) {
            ta = tm;
            fa = fm;
            if (side < 0)
                fb = iso + 0.5 * (fb - iso);
            side = -1;
        } else {
            tb = tm;
            fb = fm;
            if (side > 0)
                fa = iso + 0.5 * (fa - iso);
            side = 1;
        }
    }
    if (fb == fa)
        return tb;
    return ta + (tb - ta) * (iso - fa) / (fb - fa);
}

/* How many of the shown isovalues f is at or above. */
static uint32_t band_of(const struct march *m, double f)
{
    uint32_t b = 0;
    for (uint32_t j = 0; j < m->niso; j++)
        b += f >= m->isos[j];
    return b;
}

static const double cmap_blue[3] = {0.23, 0.30, 0.75};
static const double cmap_white[3] = {0.87, 0.87, 0.87};
static const double cmap_red[3] = {0.71, 0.02, 0.15};

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}

static void diverging(double x, double sf, double c[3])
{
    for (int i = 0; i < 3; i++) {
        double end = x < 0 ? cmap_blue[i] : cmap_red[i];
        double ax = fabs(x);
        c[i] = sf * (cmap_white[i] + (end - cmap_white[i]) * ax);
    }
}

static void shade_hit(const struct march *m, const double eye[3], const double dir[3],
                      const double base[3], struct rtp_ref_hit *h)
{
    struct rtp_ref_sample smp;
    for (int a = 0; a < 3; a++)
        h->p[a] = eye[a] + h->t * dir[a];
    rtp_ref_eval(m->vol, h->p, RTP_REF_GRAD | RTP_REF_HESS, &smp);
    rtp_ref_curvature(smp.grad, smp.hess, h->n, &h->k1, &h->k2);
    double V[3] = {-dir[0], -dir[1], -dir[2]};
    double ns[3];
    double nv = dot3(h->n, V);
    for (int a = 0; a < 3; a++)
        ns[a] = nv >= 0 ? h->n[a] : -h->n[a];
    double ndl = fmax(dot3(ns, V), 0.0);
    double c[3];
    /* region bounding sphere and diagonal, world units */
    double lo[3], hi[3], mid[3], diag2 = 0;
    for (int a = 0; a < 3; a++) {
        lo[a] = m->ro[a] * m->s[a];
        hi[a] = ((double)m->ro[a] + m->rs[a]) * m->s[a];
        mid[a] = 0.5 * (lo[a] + hi[a]);
        diag2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
    }
    double D = 0.1 * sqrt(diag2);
    double sf = 0.35 + 0.65 * ndl;
    switch (m->shade) {
    case RTP_SHADE_NORMALS:
        for (int a = 0; a < 3; a++)
            c[a] = 0.5 * h->n[a] + 0.5;
        break;
    case RTP_SHADE_DEPTH: {
        double e[3], rho = 0.5 * sqrt(diag2);
        for (int a = 0; a < 3; a++)
            e[a] = mid[a] - eye[a];
        double dist = sqrt(dot3(e, e));
        double nearv = fmax(dist - rho, 0.0), farv = dist + rho;
        double g = clampd(1.0 - (h->t - nearv) / (farv - nearv), 0, 1);
        c[0] = c[1] = c[2] = g;
        break;
    }
    case RTP_SHADE_CURV_MEAN:
        diverging(clampd(D * 0.5 * (h->k1 + h->k2), -1, 1), sf, c);
        break;
    case RTP_SHADE_CURV_GAUSS: {
        double K = h->k1 * h->k2;
        double x = K > 0 ? sqrt(K) : K < 0 ? -sqrt(-K) : 0.0;
        diverging(clampd(D * x, -1, 1), sf, c);
        break;
    }
    case RTP_SHADE_CURV_2D:
    case RTP_SHADE_CURV_RAW: {
        double u = clampd(D * h->k1, -1, 1), v = clampd(D * h->k2, -1, 1);
        c[0] = sf * (0.5 + 0.5 * u);
        c[1] = sf * (0.5 + 0.5 * v);
        c[2] = sf * (0.5 - 0.25 * (u + v));
        break;
    }
    default: { /* phong */
        double spec = 0.25 * pow(fmax(dot3(ns, V), 0.0), 32.0);
        for (int a = 0; a < 3; a++)
            c[a] = 0.15 * base[a] + 0.75 * ndl * base[a] + spec;
        break;
    }
    }
    for (int a = 0; a < 3; a++)
        h->rgb[a] = clampd(c[a], 0, 1);
}

/* Whether p lies within a voxel of the owned box (any distance past a
 * region face): the shader's RTP_FIRST_STOP trusts only such samples. */
static bool near_box(const struct march *m, const double p[3])
{
    for (int a = 0; a < 3; a++) {
        double v = p[a] / m->s[a];
        bool lo_face = m->bo[a] == m->ro[a], hi_face = m->bo[a] + m->bs[a] == m->ro[a] + m->rs[a];
        if ((!lo_face && v < m->bo[a] - 1.0) || (!hi_face && !(v < m->bo[a] + m->bs[a] + 1.0)))
            return false;
    }
    return true;
}

static void march_pixel(const struct march *m, const double dir[3], struct rtp_ref_pixel *out)
{
    const double *eye = m->d->cam.eye;
    memset(out, 0, sizeof *out);
    double tin = -INFINITY, tout = INFINITY;
    for (int a = 0; a < 3; a++) {
        double lo = m->ro[a] * m->s[a];
        double hi = ((double)m->ro[a] + m->rs[a]) * m->s[a];
        if (dir[a] == 0) {
            if (eye[a] < lo || eye[a] > hi)
                return;
            continue;
        }
        double t1 = (lo - eye[a]) / dir[a], t2 = (hi - eye[a]) / dir[a];
        if (t1 > t2) {
            double x = t1;
            t1 = t2;
            t2 = x;
        }
        tin = fmax(tin, t1);
        tout = fmin(tout, t2);
    }
    double t0 = fmax(tin, 0.0);
    if (!(tout > t0))
        return;
    double dv[3];
    for (int a = 0; a < 3; a++)
        dv[a] = dir[a] / m->s[a];
    double dt = m->step / sqrt(dot3(dv, dv));
    bool have_prev = false;
    double fprev = 0;
    /* several surfaces: the first RTP_HITS_MAX crossings, until those from
     * the nth on are opaque (A >= RTP_BLEND_OPAQUE) */
    uint32_t cap = m->multi ? RTP_HITS_MAX : m->nth;
    double A = 0;
    bool done = false;
    /* a brick's first crossing of one opaque surface: from two samples
     * before its box on, a sample within a voxel of the box (its value
     * exact through the ghosts) at or above the isovalue that is not a
     * crossing it owns ends the march without a hit, as the shader's
     * RTP_FIRST_STOP does (the ray's first crossing is another brick's) */
    bool first_stop = m->d->brick && !m->multi && m->nth == 1;
    double kwin = 0;
    if (first_stop) {
        double bin = -INFINITY;
        for (int a = 0; a < 3; a++) {
            double lo = m->bo[a] * m->s[a], hi = ((double)m->bo[a] + m->bs[a]) * m->s[a];
            double t1 = (lo - eye[a]) / dir[a], t2 = (hi - eye[a]) / dir[a];
            if (dir[a] != 0)
                bin = fmax(bin, fmin(t1, t2));
        }
        kwin = fmax(floor((bin - t0) / dt) - 2, 0);
    }
    for (uint32_t k = 0; !done; k++) {
        double t = t0 + k * dt;
        if (!(t < tout))
            break;
        double p[3];
        for (int a = 0; a < 3; a++)
            p[a] = eye[a] + t * dir[a];
        if (m->d->brick && !owns(m, p)) {
            if (first_stop && k >= kwin && near_box(m, p) &&
                band_of(m, rtp_ref_value(m->vol, m->filter, p)) > 0)
                break;
            have_prev = false;
            continue;
        }
        double f = rtp_ref_value(m->vol, m->filter, p);
        uint32_t band = band_of(m, f), lo = 0; /* k = 0: a virtual predecessor below all */
        double tp = t0 + ((double)k - 1) * dt;
        if (k > 0) {
            if (!have_prev)
                fprev = field_at(m, eye, dir, tp);
            lo = band_of(m, fprev);
        }
        if (first_stop && band > 0 && lo >= band)
            break;
        /* each isovalue crossed upward in this step is its own crossing,
         * refined to it; ordered along the ray */
        double th[RTP_SURF_MAX];
        uint32_t jj[RTP_SURF_MAX], nc = 0;
        for (uint32_t j = lo; j < band; j++) {
            double tj = k == 0 ? t0 : refine(m, m->isos[j], eye, dir, tp, fprev, t, f);
            uint32_t q = nc++;
            while (q > 0 && th[q - 1] > tj) {
                th[q] = th[q - 1];
                jj[q] = jj[q - 1];
                q--;
            }
            th[q] = tj;
            jj[q] = j;
        }
        for (uint32_t q = 0; q < nc && !done; q++) {
            uint32_t j = jj[q];
            struct rtp_ref_hit *h = &out->hit[out->nhits];
            memset(h, 0, sizeof *h);
            h->t = th[q];
            h->cap = k == 0;
            h->k = k;
            h->surf = m->sidx[j];
            shade_hit(m, eye, dir, m->rgb[j], h);
            if (m->multi && out->nhits + 1 >= m->nth)
                A += (1 - A) * m->alpha[j];
            done = ++out->nhits == cap || (m->multi && A >= RTP_BLEND_OPAQUE);
        }
        fprev = f;
        have_prev = true;
    }
}

/* The surfaces d shows, into m (by isovalue ascending). */
static void surfaces_of(const struct rtp_ref_desc *d, struct march *m)
{
    m->niso = 0;
    if (d->nsurf == 0) {
        const double base[3] = {0.9, 0.8, 0.7};
        m->niso = 1;
        m->isos[0] = d->iso;
        memcpy(m->rgb[0], base, sizeof base);
        m->alpha[0] = 1;
        m->sidx[0] = 0;
        m->multi = false;
        return;
    }
    for (uint32_t i = 0; i < d->nsurf && i < RTP_SURF_MAX; i++) {
        if (!(d->surf[i].opacity > 0))
            continue;
        uint32_t k = m->niso++;
        while (k > 0 && m->isos[k - 1] > d->surf[i].iso) {
            m->isos[k] = m->isos[k - 1];
            memcpy(m->rgb[k], m->rgb[k - 1], sizeof m->rgb[k]);
            m->alpha[k] = m->alpha[k - 1];
            m->sidx[k] = m->sidx[k - 1];
            k--;
        }
        m->isos[k] = d->surf[i].iso;
        memcpy(m->rgb[k], d->surf[i].rgb, sizeof m->rgb[k]);
        m->alpha[k] = d->surf[i].opacity;
        m->sidx[k] = (uint8_t)i;
    }
    m->multi = !(m->niso == 1 && m->alpha[0] == 1);
}

bool rtp_ref_multi(const struct rtp_ref_desc *d)
{
    struct march m;
    surfaces_of(d, &m);
    return m.multi;
}

int rtp_ref_render(const struct rtp_ref_desc *d, struct rtp_ref_volume *vol,
                   struct rtp_ref_pixel *out, struct rtp_diag *diag)
{
    struct march m;
    memset(&m, 0, sizeof m);
    m.d = d;
    m.vol = vol;
    spacing_of(vol, m.s);
    m.nth = d->nth ? d->nth : 1;
    m.step = d->step ? d->step : 0.5;
    m.iso = d->iso;
    surfaces_of(d, &m);
    m.filter = d->filter ? d->filter : RTP_FILTER_CUBIC;
    m.shade = d->shade ? d->shade : RTP_SHADE_PHONG;
    if (!d->width || !d->height || d->width > RTP_IMAGE_DIM_MAX || d->height > RTP_IMAGE_DIM_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "ref: image %ux%u", d->width, d->height);
    if (m.nth > RTP_HITS_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "ref: nth = %u exceeds %d", m.nth, RTP_HITS_MAX);
    if (!(m.step > 0 && m.step <= 8))
        return rtp_diag_set(diag, RTP_EINVAL, "ref: step = %g not in (0, 8]", m.step);
    if (!(d->cam.fov_deg > 0 && d->cam.fov_deg < 180))
        return rtp_diag_set(diag, RTP_EINVAL, "ref: fov_deg = %g", d->cam.fov_deg);
    bool whole = !d->region_size[0] && !d->region_size[1] && !d->region_size[2];
    for (int a = 0; a < 3; a++) {
        if (vol->sizes[a] == 0)
            return rtp_diag_set(diag, RTP_EINVAL, "ref: volume sizes[%d] = 0", a);
        m.ro[a] = whole ? 0 : d->region_origin[a];
        m.rs[a] = whole ? vol->sizes[a] : d->region_size[a];
        if (m.rs[a] == 0 || (uint64_t)m.ro[a] + m.rs[a] > vol->sizes[a])
            return rtp_diag_set(diag, RTP_EINVAL,
                                "ref: region axis %d [%u, +%u) outside the "
                                "volume's %u voxels",
                                a, m.ro[a], m.rs[a], vol->sizes[a]);
        m.bo[a] = d->brick ? d->brick_origin[a] : m.ro[a];
        m.bs[a] = d->brick ? d->brick_size[a] : m.rs[a];
        if (m.bs[a] == 0 || m.bo[a] < m.ro[a] ||
            (uint64_t)m.bo[a] + m.bs[a] > (uint64_t)m.ro[a] + m.rs[a])
            return rtp_diag_set(diag, RTP_EINVAL,
                                "ref: brick axis %d [%u, +%u) outside the "
                                "region [%u, +%u)",
                                a, m.bo[a], m.bs[a], m.ro[a], m.rs[a]);
    }
    vol->outside = 0;
    for (uint32_t py = 0; py < d->height; py++)
        for (uint32_t px = 0; px < d->width; px++) {
            double dir[3];
            rtp_ref_ray(d, px, py, dir);
            march_pixel(&m, dir, &out[(size_t)py * d->width + px]);
        }
    if (vol->outside)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "ref: %llu voxel accesses outside the block "
                            "given (origin %u,%u,%u dims %u,%u,%u)",
                            (unsigned long long)vol->outside, vol->origin[0], vol->origin[1],
                            vol->origin[2], vol->dims[0], vol->dims[1], vol->dims[2]);
    return 0;
}

void rtp_ref_merge(const struct rtp_ref_pixel *const *bricks, size_t nbricks, size_t npixels,
                   uint32_t nth, struct rtp_ref_pixel *out)
{
    if (nth == 0)
        nth = 1;
    if (nth > RTP_HITS_MAX)
        nth = RTP_HITS_MAX;
    for (size_t i = 0; i < npixels; i++) {
        struct rtp_ref_pixel *o = &out[i];
        memset(o, 0, sizeof *o);
        for (size_t b = 0; b < nbricks; b++) {
            const struct rtp_ref_pixel *p = &bricks[b][i];
            for (uint32_t h = 0; h < p->nhits; h++) {
                /* insert by depth, keep the first nth */
                uint32_t pos = o->nhits;
                while (pos > 0 && o->hit[pos - 1].t > p->hit[h].t)
                    pos--;
                if (pos >= nth)
                    continue;
                uint32_t last = o->nhits < nth ? o->nhits : nth - 1;
                for (uint32_t q = last; q > pos; q--)
                    o->hit[q] = o->hit[q - 1];
                o->hit[pos] = p->hit[h];
                if (o->nhits < nth)
                    o->nhits++;
            }
        }
    }
}

void rtp_ref_layers(const struct rtp_ref_desc *d, const struct rtp_ref_pixel *px, uint32_t nlayers,
                    uint8_t *bgr, float *depth, float *curv)
{
    rtp_ref_layers_surf(d, px, nlayers, bgr, depth, curv, NULL);
}

/* Several surfaces, whole image: pixel i's blend into layer 0. */
static void blend_pixel(const struct rtp_ref_desc *d, const struct rtp_ref_pixel *p, size_t i,
                        uint8_t *bgr, float *depth, float *curv)
{
    uint32_t nth = d->nth ? d->nth : 1;
    double C[3] = {0, 0, 0}, A = 0;
    const struct rtp_ref_hit *first = NULL;
    for (uint32_t h = nth - 1; h < p->nhits && A < RTP_BLEND_OPAQUE; h++) {
        const struct rtp_ref_hit *x = &p->hit[h];
        double a = d->surf[x->surf].opacity;
        if (!first)
            first = x;
        for (int c = 0; c < 3; c++) /* each crossing's colour is u8 first */
            C[c] += (1 - A) * a * floor(255.0 * x->rgb[2 - c] + 0.5) / 255.0;
        A += (1 - A) * a;
    }
    for (int c = 0; c < 3; c++)
        bgr[i * 3 + c] = (uint8_t)clampd(floor(255.0 * C[c] + 0.5), 0, 255);
    depth[i] = first ? (float)first->t : INFINITY;
    if (curv) {
        curv[i * 2] = first ? (float)first->k1 : 0.0f;
        curv[i * 2 + 1] = first ? (float)first->k2 : 0.0f;
    }
}

void rtp_ref_layers_surf(const struct rtp_ref_desc *d, const struct rtp_ref_pixel *px,
                         uint32_t nlayers, uint8_t *bgr, float *depth, float *curv, uint8_t *surf)
{
    size_t n = (size_t)d->width * d->height;
    uint32_t nth = d->nth ? d->nth : 1;
    bool multi = rtp_ref_multi(d);
    if (multi && !d->brick) {
        for (size_t i = 0; i < n; i++)
            blend_pixel(d, &px[i], i, bgr, depth, curv);
        return;
    }
    for (uint32_t l = 0; l < nlayers; l++)
        for (size_t i = 0; i < n; i++) {
            const struct rtp_ref_hit *h = NULL;
            if (d->brick) {
                if (l < px[i].nhits)
                    h = &px[i].hit[l];
            } else if (px[i].nhits >= nth) {
                h = &px[i].hit[nth - 1];
            }
            size_t o = l * n + i;
            for (int c = 0; c < 3; c++)
                bgr[o * 3 + c] = h ? (uint8_t)floor(255.0 * h->rgb[2 - c] + 0.5) : 0;
            depth[o] = h ? (float)h->t : INFINITY;
            if (surf)
                surf[o] = h ? h->surf : RTP_SURF_NONE;
            if (curv) {
                curv[o * 2] = h ? (float)h->k1 : 0.0f;
                curv[o * 2 + 1] = h ? (float)h->k2 : 0.0f;
            }
        }
}

int rtp_ref_desc_from_frame_req(struct rtp_ref_desc *out, const struct rtp_frame_req *fr,
                                const struct rtp_volume_info *vi, uint32_t rank,
                                struct rtp_diag *diag)
{
    memset(out, 0, sizeof *out);
    for (int a = 0; a < 3; a++) {
        out->cam.eye[a] = fr->eye[a];
        out->cam.center[a] = fr->center[a];
        out->cam.up[a] = fr->up[a];
        out->region_origin[a] = fr->region_origin[a];
        out->region_size[a] = fr->region_size[a];
    }
    out->cam.fov_deg = fr->fov_deg;
    out->width = fr->width;
    out->height = fr->height;
    if (!(vi->scale != 0) || !isfinite(vi->scale))
        return rtp_diag_set(diag, RTP_EINVAL, "ref: VOLUME_INFO scale = %g", vi->scale);
    double iso = ((double)fr->surf[0].iso - vi->offset) / vi->scale;
    enum rtp_voxel st = (enum rtp_voxel)vi->served_type;
    double div = rtp_ref_norm_divisor(st);
    if (div == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "ref: VOLUME_INFO served_type = %u", vi->served_type);
    iso /= div;
    out->iso = iso;
    out->nsurf = fr->nsurf;
    for (uint32_t i = 0; i < fr->nsurf && i < RTP_SURF_MAX; i++) {
        out->surf[i].iso = ((double)fr->surf[i].iso - vi->offset) / vi->scale / div;
        for (int c = 0; c < 3; c++)
            out->surf[i].rgb[c] = fr->surf[i].rgb[c];
        out->surf[i].opacity = fr->surf[i].opacity;
    }
    out->nth = fr->nth;
    out->step = fr->step;
    out->shade = (enum rtp_shade)fr->shade;
    out->filter = (enum rtp_filter)fr->filter;
    if (fr->decomp == RTP_DECOMP_OBJECT) {
        uint32_t i;
        for (i = 0; i < fr->nassign && i < RTP_ASSIGN_MAX; i++)
            if (fr->assign[i].rank == rank)
                break;
        if (i == fr->nassign || i == RTP_ASSIGN_MAX)
            return rtp_diag_set(diag, RTP_EINVAL, "ref: rank %u has no brick in the FRAME_REQ",
                                rank);
        out->brick = true;
        for (int a = 0; a < 3; a++) {
            out->brick_origin[a] = fr->assign[i].box[a];
            out->brick_size[a] = fr->assign[i].box[3 + a];
        }
    }
    return 0;
}

double rtp_ref_norm_divisor(enum rtp_voxel type)
{
    switch (type) {
    case RTP_VOXEL_U8:
        return 255.0;
    case RTP_VOXEL_U16:
        return 65535.0;
    case RTP_VOXEL_I8:
        return 127.0;
    case RTP_VOXEL_I16:
        return 32767.0;
    case RTP_VOXEL_F32:
        return 1.0;
    default:
        return 0.0;
    }
}

int rtp_ref_normalize(const void *vox, enum rtp_voxel type, size_t n, float *out)
{
    double div = rtp_ref_norm_divisor(type);
    if (div == 0)
        return RTP_EINVAL;
    for (size_t i = 0; i < n; i++) {
        double v;
        switch (type) {
        case RTP_VOXEL_U8:
            v = ((const uint8_t *)vox)[i];
            break;
        case RTP_VOXEL_I8:
            v = ((const int8_t *)vox)[i];
            break;
        case RTP_VOXEL_U16: {
            uint16_t x;
            memcpy(&x, (const uint8_t *)vox + 2 * i, 2);
            v = x;
            break;
        }
        case RTP_VOXEL_I16: {
            int16_t x;
            memcpy(&x, (const uint8_t *)vox + 2 * i, 2);
            v = x;
            break;
        }
        default: {
            float x;
            memcpy(&x, (const uint8_t *)vox + 4 * i, 4);
            v = x;
            break;
        }
        }
        v /= div;
        if (type == RTP_VOXEL_I8 || type == RTP_VOXEL_I16)
            v = v < -1.0 ? -1.0 : v;
        out[i] = (float)v;
    }
    return 0;
}

void rtp_ref_surface_point(struct rtp_ref_volume *vol, double iso, const double in[3],
                           const double out[3], double p[3])
{
    double lo = 0, hi = 1; /* f(in) >= iso, f(out) < iso */
    for (int it = 0; it < 60; it++) {
        double m = 0.5 * (lo + hi);
        for (int a = 0; a < 3; a++)
            p[a] = in[a] + m * (out[a] - in[a]);
        if (rtp_ref_value(vol, RTP_FILTER_CUBIC, p) >= iso)
            lo = m;
        else
            hi = m;
    }
}
