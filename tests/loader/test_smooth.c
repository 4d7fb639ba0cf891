/* tests/loader/test_smooth: --smooth against a direct (non-separable,
 * brute-force 3D) convolution with anisotropic spacing, kernels longer
 * than an axis, skipped axes, rounding back to the file's type, bit
 * identity over thread counts, byte order, NaN, and the errors. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "loader/loader.h"
#include "tests/tap.h"

static struct rtp_volume mk(const uint32_t n[3], const double sp[3], enum rtp_voxel t, bool be,
                            const double *val)
{
    struct rtp_volume v = {0};
    snprintf(v.source, sizeof v.source, "mem");
    memcpy(v.sizes, n, sizeof v.sizes);
    for (int a = 0; a < 3; a++)
        v.spacing[a] = (float)sp[a];
    v.type = t;
    v.big_endian = be;
    v.slope = 1;
    uint64_t count = (uint64_t)n[0] * n[1] * n[2];
    size_t vs = rtp_voxel_size(t);
    uint8_t *d = malloc(count * vs);
    for (uint64_t i = 0; i < count; i++) {
        uint32_t w = 0;
        if (t == RTP_VOXEL_F32) {
            float f = (float)val[i];
            memcpy(&w, &f, 4);
        } else if (t == RTP_VOXEL_I16) {
            w = (uint16_t)(int16_t)val[i];
        } else {
            w = (uint32_t)val[i];
        }
        for (size_t k = 0; k < vs; k++)
            d[i * vs + k] = (uint8_t)(w >> (8 * (be ? vs - 1 - k : k)));
    }
    v.heap_ = d;
    v.data = d;
    v.nbytes = count * vs;
    return v;
}

static uint32_t clampu(long i, uint32_t n)
{
    return i < 0 ? 0 : i >= (long)n ? n - 1 : (uint32_t)i;
}

/* The direct convolution: the 3D Gaussian G(dx)G(dy)G(dz) over the whole
 * cube of radii ceil(3 sigma), normalized over that cube, edges clamped;
 * an axis under RTP_SMOOTH_MIN_VOXELS has radius 0. */
static double *direct(const uint32_t n[3], const double sp[3], double sigma, const double *val)
{
    double s[3];
    long r[3];
    for (int a = 0; a < 3; a++) {
        s[a] = sigma / sp[a];
        r[a] = s[a] >= RTP_SMOOTH_MIN_VOXELS ? (long)ceil(3 * s[a]) : 0;
    }
    double *out = calloc((size_t)n[0] * n[1] * n[2], sizeof *out);
    for (uint32_t z = 0; z < n[2]; z++)
        for (uint32_t y = 0; y < n[1]; y++)
            for (uint32_t x = 0; x < n[0]; x++) {
                double acc = 0, wsum = 0;
                for (long dz = -r[2]; dz <= r[2]; dz++)
                    for (long dy = -r[1]; dy <= r[1]; dy++)
                        for (long dx = -r[0]; dx <= r[0]; dx++) {
                            double w = 1;
                            long d[3] = {dx, dy, dz};
                            for (int a = 0; a < 3; a++)
                                if (r[a])
                                    w *= exp(-(double)(d[a] * d[a]) / (2 * s[a] * s[a]));
                            size_t i = ((size_t)clampu((long)z + dz, n[2]) * n[1] +
                                        clampu((long)y + dy, n[1])) *
                                           n[0] +
                                       clampu((long)x + dx, n[0]);
                            acc += w * val[i];
                            wsum += w;
                        }
                out[((size_t)z * n[1] + y) * n[0] + x] = acc / wsum;
            }
    return out;
}

static double *noise(const uint32_t n[3], double lo, double hi, unsigned seed)
{
    size_t count = (size_t)n[0] * n[1] * n[2];
    double *v = malloc(count * sizeof *v);
    srand(seed);
    for (size_t i = 0; i < count; i++)
        v[i] = floor(lo + (hi - lo) * rand() / (double)RAND_MAX);
    return v;
}

/* Max |smoothed - direct| over the volume (the result read as f32 or u16). */
static double max_diff(const struct rtp_volume *v, const double *want)
{
    size_t count = rtp_volume_count(v);
    double m = 0;
    for (size_t i = 0; i < count; i++) {
        double got;
        if (v->type == RTP_VOXEL_F32) {
            float f;
            memcpy(&f, v->data + 4 * i, 4);
            got = f;
        } else {
            got = rtp_volume_at(v, (uint32_t)(i % v->sizes[0]),
                                (uint32_t)(i / v->sizes[0] % v->sizes[1]),
                                (uint32_t)(i / v->sizes[0] / v->sizes[1]));
        }
        m = fmax(m, fabs(got - want[i]));
    }
    return m;
}

static void test_direct(void)
{
    /* spacing 1, 0.5, 0.25 at sigma 1.2: 1.2, 2.4, 4.8 voxels, radii 4, 8
     * and 15, the last longer than the 9 slices (folded taps) */
    const uint32_t n[3] = {13, 11, 9};
    const double sp[3] = {1, 0.5, 0.25};
    double *val = noise(n, 0, 60000, 1);
    double *want = direct(n, sp, 1.2, val);
    struct rtp_volume v = mk(n, sp, RTP_VOXEL_U16, false, val);
    struct rtp_smoothed info;
    struct rtp_diag diag = {{0}};
    int rc = rtp_volume_smooth(&v, 1.2, RTP_VOXEL_F32, 2, &info, NULL, NULL, NULL, &diag);
    double d = rc ? INFINITY : max_diff(&v, want);
    tap_ok(rc == 0 && v.type == RTP_VOXEL_F32 && v.nbytes == 4u * 13 * 11 * 9,
           "u16 -> f32 smoothed (rc %d: %s)", rc, diag.msg);
    tap_ok(d < 60000 * 2e-6,
           "anisotropic sigma 1.2, 2.4, 4.8 voxels: max |separable - direct 3D| "
           "%.3g of a 60000 range",
           d);
    tap_ok(fabs(info.sigma_vox[0] - 1.2) < 1e-6 && fabs(info.sigma_vox[1] - 2.4) < 1e-6 &&
               fabs(info.sigma_vox[2] - 4.8) < 1e-6 && info.radius[0] == 4 && info.radius[1] == 8 &&
               info.radius[2] == 8 && info.ms > 0,
           "info: sigma %g,%g,%g voxels, radii %u,%u,%u (z folded to size - 1)", info.sigma_vox[0],
           info.sigma_vox[1], info.sigma_vox[2], info.radius[0], info.radius[1], info.radius[2]);
    rtp_volume_free(&v);

    /* i16 rounded back: within half a unit of the direct result */
    for (size_t i = 0; i < 13u * 11 * 9; i++)
        val[i] -= 30000;
    free(want);
    want = direct(n, sp, 1.2, val);
    v = mk(n, sp, RTP_VOXEL_I16, true, val);
    rc = rtp_volume_smooth(&v, 1.2, RTP_VOXEL_I16, 3, &info, NULL, NULL, NULL, &diag);
    d = rc ? INFINITY : max_diff(&v, want);
    tap_ok(rc == 0 && v.type == RTP_VOXEL_I16 && !v.big_endian && d <= 0.5 + 0.01,
           "big-endian i16 rounded back to i16: max |rounded - direct| %.3g (<= 0.5)", d);
    rtp_volume_free(&v);
    free(want);
    free(val);

    /* z spacing 30: sigma 0.04 voxels there, left alone */
    const double sp2[3] = {1, 1, 30};
    val = noise(n, 0, 255, 2);
    want = direct(n, sp2, 1.2, val);
    v = mk(n, sp2, RTP_VOXEL_U8, false, val);
    rc = rtp_volume_smooth(&v, 1.2, RTP_VOXEL_F32, 1, &info, NULL, NULL, NULL, &diag);
    d = rc ? INFINITY : max_diff(&v, want);
    tap_ok(rc == 0 && info.sigma_vox[2] == 0 && info.radius[2] == 0 && d < 255 * 2e-6,
           "an axis under %.1f voxel is left alone (z sigma 0.04): max diff %.3g",
           RTP_SMOOTH_MIN_VOXELS, d);
    rtp_volume_free(&v);
    free(want);
    free(val);
}

static void test_threads(void)
{
    /* slabs split differently at every count: the bytes never change */
    const uint32_t n[3] = {40, 37, 23};
    const double sp[3] = {0.7, 1.0, 1.9};
    double *val = noise(n, 0, 4000, 3);
    size_t bytes = 4u * 40 * 37 * 23;
    uint8_t *ref = NULL;
    const int counts[] = {1, 2, 3, 7, 16, 64};
    bool same = true;
    for (size_t c = 0; c < sizeof counts / sizeof counts[0]; c++) {
        struct rtp_volume v = mk(n, sp, RTP_VOXEL_U16, false, val);
        struct rtp_smoothed info;
        struct rtp_diag diag = {{0}};
        int rc =
            rtp_volume_smooth(&v, 2.0, RTP_VOXEL_F32, counts[c], &info, NULL, NULL, NULL, &diag);
        bool good = rc == 0 && info.threads == counts[c];
        if (good && !ref)
            ref = memcpy(malloc(bytes), v.data, bytes);
        same = same && good && memcmp(ref, v.data, bytes) == 0;
        rtp_volume_free(&v);
    }
    tap_ok(same && ref, "threads 1, 2, 3, 7, 16, 64 give bit-identical voxels");
    free(ref);

    /* a constant stays constant: the kernel is normalized */
    for (size_t i = 0; i < 40u * 37 * 23; i++)
        val[i] = 1234;
    struct rtp_volume v = mk(n, sp, RTP_VOXEL_U16, false, val);
    struct rtp_smoothed info;
    struct rtp_diag diag = {{0}};
    int rc = rtp_volume_smooth(&v, 3.0, RTP_VOXEL_F32, 0, &info, NULL, NULL, NULL, &diag);
    double d = 0;
    for (size_t i = 0; rc == 0 && i < 40u * 37 * 23; i++) {
        float f;
        memcpy(&f, v.data + 4 * i, 4);
        d = fmax(d, fabs(f - 1234.0));
    }
    tap_ok(rc == 0 && info.threads >= 1 && d < 1234 * 1e-6,
           "a constant volume stays constant (max deviation %.3g; threads 0 -> %d)", d,
           info.threads);
    rtp_volume_free(&v);
    free(val);
}

/* Sets the stop flag once progress passes half way. */
static volatile int stop_flag;
static void on_progress(void *user, double f)
{
    (void)user;
    if (f >= 0.5)
        stop_flag = 1;
}

static void test_errors(void)
{
    const uint32_t n[3] = {8, 6, 4};
    const double sp[3] = {1, 1, 2.5}; /* largest extent: 10 */
    double *val = noise(n, 0, 100, 4);
    const double bad[] = {-1, NAN, INFINITY, 10.5};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        struct rtp_volume v = mk(n, sp, RTP_VOXEL_U8, false, val);
        const uint8_t *before = v.data;
        struct rtp_smoothed info;
        struct rtp_diag diag = {{0}};
        char num[32];
        snprintf(num, sizeof num, "--smooth %g", bad[i]);
        int rc = rtp_volume_smooth(&v, bad[i], RTP_VOXEL_F32, 1, &info, NULL, NULL, NULL, &diag);
        tap_ok(rc == RTP_EINVAL && v.data == before && v.type == RTP_VOXEL_U8 &&
                   strstr(diag.msg, num) && strstr(diag.msg, "extent 10"),
               "%s: RTP_EINVAL naming the flag, the value and the extent (%s)", num, diag.msg);
        rtp_volume_free(&v);
    }
    struct rtp_volume v = mk(n, sp, RTP_VOXEL_U8, false, val);
    const uint8_t *before = v.data;
    struct rtp_smoothed info;
    struct rtp_diag diag = {{0}};
    int rc = rtp_volume_smooth(&v, 0, RTP_VOXEL_F32, 1, &info, NULL, NULL, NULL, &diag);
    tap_ok(rc == 0 && v.data == before && v.type == RTP_VOXEL_U8 && info.ms == 0,
           "--smooth 0 leaves the volume alone");
    rc = rtp_volume_smooth(&v, 10, RTP_VOXEL_F32, 1, &info, NULL, NULL, NULL, &diag);
    tap_ok(rc == 0 && v.type == RTP_VOXEL_F32, "sigma equal to the extent is accepted");
    rtp_volume_free(&v);

    v = mk(n, sp, RTP_VOXEL_U8, false, val);
    before = v.data;
    stop_flag = 0;
    rc = rtp_volume_smooth(&v, 1, RTP_VOXEL_F32, 1, &info, on_progress, NULL, &stop_flag, &diag);
    tap_ok(rc == RTP_EINTR && v.data == before && v.type == RTP_VOXEL_U8,
           "stopped half way: RTP_EINTR, the volume untouched (%s)", diag.msg);
    rtp_volume_free(&v);

    /* f32 with NaN and inf: they become the finite minimum before smoothing */
    for (size_t i = 0; i < 8u * 6 * 4; i++)
        val[i] = 10 + (double)(i % 5);
    val[3] = NAN;
    val[17] = INFINITY;
    double *ref = malloc(8u * 6 * 4 * sizeof *ref);
    memcpy(ref, val, 8u * 6 * 4 * sizeof *ref);
    ref[3] = ref[17] = 10; /* the finite minimum */
    double *want = direct(n, sp, 1.5, ref);
    v = mk(n, sp, RTP_VOXEL_F32, false, val);
    rc = rtp_volume_smooth(&v, 1.5, RTP_VOXEL_F32, 2, &info, NULL, NULL, NULL, &diag);
    double d = rc ? INFINITY : max_diff(&v, want);
    tap_ok(rc == 0 && d < 1e-4, "f32 NaN/inf smoothed as the finite minimum: max diff %.3g", d);
    rtp_volume_free(&v);
    free(want);
    free(ref);
    free(val);
}

int main(void)
{
    test_direct();
    test_threads();
    test_errors();
    return tap_done();
}
