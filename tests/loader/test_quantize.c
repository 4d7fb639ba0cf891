/* tests/loader/test_quantize: served voxels — quantization over the range
 * and a window, -q false for every type, the histogram, -s clamping — and
 * the brick logic (ghost clamping, shm descriptor, inline packing, errors). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "loader/loader.h"
#include "proto/net.h"
#include "tests/tap.h"

#define NX 7
#define NY 5
#define NZ 4
#define NV (NX * NY * NZ)

static uint8_t src[4 * NV];
static uint8_t dst[4 * NV];

static struct rtp_volume mk(enum rtp_voxel t, bool be)
{
    struct rtp_volume v = {0};
    snprintf(v.source, sizeof v.source, "mem");
    v.sizes[0] = NX;
    v.sizes[1] = NY;
    v.sizes[2] = NZ;
    v.type = t;
    v.big_endian = be;
    v.spacing[0] = v.spacing[1] = v.spacing[2] = 1;
    v.slope = 1;
    v.data = src;
    v.nbytes = NV * rtp_voxel_size(t);
    return v;
}

static double ival(int i, enum rtp_voxel t)
{
    switch (t) {
    case RTP_VOXEL_U8:
        return (i * 7) % 256;
    case RTP_VOXEL_I8:
        return (i * 7) % 256 - 128;
    case RTP_VOXEL_U16:
        return 100 + i * 301;
    case RTP_VOXEL_I16:
        return -20000 + i * 301;
    default:
        return -3.5 + i * 0.125;
    }
}

static void fill(enum rtp_voxel t, bool be)
{
    size_t vs = rtp_voxel_size(t);
    for (int i = 0; i < NV; i++) {
        double v = ival(i, t);
        uint32_t w;
        if (t == RTP_VOXEL_F32) {
            float f = (float)v;
            memcpy(&w, &f, 4);
        } else {
            w = (uint32_t)(int32_t)v;
        }
        for (size_t k = 0; k < vs; k++)
            src[i * vs + k] = (uint8_t)(w >> (8 * (be ? vs - 1 - k : k)));
    }
}

static uint8_t q(double x, double lo, double hi)
{
    double t = (x - lo) * 255.0 / (hi - lo);
    return t <= 0 ? 0 : t >= 255 ? 255 : (uint8_t)floor(t + 0.5);
}

static uint64_t hist_sum(const struct rtp_served *s)
{
    uint64_t n = 0;
    for (int i = 0; i < RTP_LOADER_HIST_BINS; i++)
        n += s->hist[i];
    return n;
}

static void test_quantize(void)
{
    struct rtp_diag d;
    struct rtp_served s;
    enum rtp_voxel types[5] = {RTP_VOXEL_U8, RTP_VOXEL_I8, RTP_VOXEL_U16, RTP_VOXEL_I16,
                               RTP_VOXEL_F32};
    for (int k = 0; k < 5; k++)
        for (int be = 0; be < 2; be++) {
            enum rtp_voxel t = types[k];
            if (be && rtp_voxel_size(t) == 1)
                continue;
            fill(t, be);
            struct rtp_volume v = mk(t, be);
            struct rtp_serve_opts o = {0};
            int rc = rtp_volume_serve(&v, &o, dst, &s, NULL, NULL, NULL, &d);
            double lo = 1e300, hi = -1e300;
            for (int i = 0; i < NV; i++) {
                lo = fmin(lo, ival(i, t));
                hi = fmax(hi, ival(i, t));
            }
            int bad = 0;
            for (int i = 0; i < NV; i++)
                bad += dst[i] != q(ival(i, t), lo, hi);
            tap_ok(rc == 0 && s.type == RTP_VOXEL_U8 && bad == 0 && s.range[0] == lo &&
                       s.range[1] == hi,
                   "-q true %s %s: round((v-lo)/(hi-lo)*255), range %g..%g", rtp_voxel_name(t),
                   be ? "BE" : "LE", lo, hi);
            tap_ok(fabs(s.scale - (hi - lo) / 255) < 1e-12 && s.offset == lo &&
                       hist_sum(&s) == NV && s.hist_lo == 0 && s.hist_hi == 255 && s.hist[0] >= 1 &&
                       s.hist[255] >= 1,
                   "-q true %s %s: scale, offset, histogram of %d over 0..255", rtp_voxel_name(t),
                   be ? "BE" : "LE", NV);
            o.keep_type = true;
            rc = rtp_volume_serve(&v, &o, dst, &s, NULL, NULL, NULL, &d);
            bad = 0;
            for (int i = 0; i < NV; i++) {
                double served;
                if (s.type == RTP_VOXEL_U8) {
                    served = dst[i];
                } else if (s.type == RTP_VOXEL_U16) {
                    uint16_t w;
                    memcpy(&w, dst + 2 * i, 2);
                    served = w;
                } else {
                    float f;
                    memcpy(&f, dst + 4 * i, 4);
                    served = f;
                }
                if (s.offset + s.scale * served != ival(i, t))
                    bad++;
            }
            enum rtp_voxel want = t == RTP_VOXEL_U8 || t == RTP_VOXEL_I8 ? RTP_VOXEL_U8
                                  : t == RTP_VOXEL_F32                   ? RTP_VOXEL_F32
                                                                         : RTP_VOXEL_U16;
            tap_ok(rc == 0 && s.type == want && bad == 0 && hist_sum(&s) == NV && s.hist[0] >= 1 &&
                       s.hist[255] >= 1,
                   "-q false %s %s: served %s, offset %g + scale %g * served "
                   "= value",
                   rtp_voxel_name(t), be ? "BE" : "LE", rtp_voxel_name(want), s.offset, s.scale);
        }
    /* i16 -q false: served = v + 32768 */
    fill(RTP_VOXEL_I16, false);
    struct rtp_volume v = mk(RTP_VOXEL_I16, false);
    struct rtp_serve_opts keep = {.keep_type = true};
    rtp_volume_serve(&v, &keep, dst, &s, NULL, NULL, NULL, &d);
    uint16_t w0;
    memcpy(&w0, dst, 2);
    tap_ok(w0 == (uint16_t)(-20000 + 32768) && s.offset == -32768 && s.scale == 1 &&
               s.hist_lo == -20000 + 32768,
           "i16 -q false: served v+32768, offset -32768, hist_lo in served "
           "units");
    /* window */
    fill(RTP_VOXEL_U16, false);
    v = mk(RTP_VOXEL_U16, false);
    struct rtp_serve_opts w = {.window = true, .window_lo = 1000, .window_hi = 20000};
    rtp_volume_serve(&v, &w, dst, &s, NULL, NULL, NULL, &d);
    int bad = 0;
    for (int i = 0; i < NV; i++)
        bad += dst[i] != q(ival(i, RTP_VOXEL_U16), 1000, 20000);
    tap_ok(bad == 0 && dst[0] == 0 && dst[NV - 1] == 255 && s.offset == 1000 &&
               fabs(s.scale - 19000.0 / 255) < 1e-9 && s.range[0] == 100,
           "--window 1000,20000: clamped below and above, scale 19000/255");
    /* slope and intercept (NIfTI): window and range in data units */
    v.slope = 0.5;
    v.inter = 7;
    struct rtp_serve_opts none = {0};
    rtp_volume_serve(&v, &none, dst, &s, NULL, NULL, NULL, &d);
    double dlo = 0.5 * 100 + 7, dhi = 0.5 * ival(NV - 1, RTP_VOXEL_U16) + 7;
    bad = 0;
    for (int i = 0; i < NV; i++)
        bad += dst[i] != q(0.5 * ival(i, RTP_VOXEL_U16) + 7, dlo, dhi);
    tap_ok(bad == 0 && s.range[0] == dlo && s.range[1] == dhi && s.offset == dlo,
           "scl_slope 0.5, inter 7: range and offset in data units");
    /* float with NaN: skipped in the range, served as 0 */
    fill(RTP_VOXEL_F32, false);
    float nan = NAN;
    memcpy(src + 4 * 3, &nan, 4);
    v = mk(RTP_VOXEL_F32, false);
    rtp_volume_serve(&v, &none, dst, &s, NULL, NULL, NULL, &d);
    tap_ok(s.nonfinite == 1 && dst[3] == 0 && s.range[0] == -3.5,
           "f32 NaN: counted, skipped in the range, served as 0");
    for (int i = 0; i < NV; i++)
        memcpy(src + 4 * i, &nan, 4);
    tap_ok(rtp_volume_serve(&v, &none, dst, &s, NULL, NULL, NULL, &d) == RTP_EFORMAT,
           "f32 all NaN: EFORMAT");
    /* constant volume: scale stays non-zero */
    memset(src, 9, NV);
    v = mk(RTP_VOXEL_U8, false);
    rtp_volume_serve(&v, &none, dst, &s, NULL, NULL, NULL, &d);
    tap_ok(s.scale == 1 && s.offset == 9 && dst[0] == 0 && s.hist[0] == NV,
           "constant volume: served 0, scale 1, offset 9");
    volatile int stop = 1;
    tap_ok(rtp_volume_serve(&v, &none, dst, &s, NULL, NULL, &stop, &d) == RTP_EINTR,
           "a stop request aborts the conversion");
}

/* A volume large enough for the conversion to run on several threads. */
static void test_threads(void)
{
    const uint32_t n = 256;
    uint64_t count = (uint64_t)n * n * n;
    uint16_t *big = malloc(count * 2);
    uint8_t *out = malloc(count * 2);
    if (!big || !out) {
        tap_ok(false, "256^3 buffers");
        goto out;
    }
    for (uint64_t i = 0; i < count; i++)
        big[i] = (uint16_t)((i * 2654435761u) >> 20) & 0x0fff;
    big[12345] = 5000; /* the maximum sits in one thread's share */
    struct rtp_volume v = {0};
    snprintf(v.source, sizeof v.source, "big");
    v.sizes[0] = v.sizes[1] = v.sizes[2] = n;
    v.type = RTP_VOXEL_U16;
    v.slope = 1;
    v.data = (const uint8_t *)big;
    v.nbytes = count * 2;
    struct rtp_serve_opts o = {0};
    struct rtp_served s;
    struct rtp_diag d;
    int rc = rtp_volume_serve(&v, &o, out, &s, NULL, NULL, NULL, &d);
    double lo = 1e9, hi = -1;
    for (uint64_t i = 0; i < count; i++) {
        lo = fmin(lo, big[i]);
        hi = fmax(hi, big[i]);
    }
    uint64_t bad = 0, sum = 0;
    for (uint64_t i = 0; i < count; i++)
        bad += out[i] != q(big[i], lo, hi);
    for (int i = 0; i < RTP_LOADER_HIST_BINS; i++)
        sum += s.hist[i];
    tap_ok(rc == 0 && bad == 0 && s.range[0] == lo && s.range[1] == 5000 && sum == count,
           "256^3 u16 (threaded): every voxel, range, histogram sum");
    o.keep_type = true;
    rc = rtp_volume_serve(&v, &o, out, &s, NULL, NULL, NULL, &d);
    tap_ok(rc == 0 && memcmp(out, big, count * 2) == 0 && s.hist[RTP_LOADER_HIST_BINS - 1] == 1,
           "256^3 u16 -q false (threaded): identical, max alone in bin 255");
out:
    free(big);
    free(out);
}

static void test_expected(void)
{
    uint32_t sz[3] = {64, 32, 16}, out[3];
    uint32_t want[3] = {512, 20, 0};
    rtp_loader_expected(sz, want, out);
    tap_ok(out[0] == 64 && out[1] == 20 && out[2] == 16,
           "-s 512x20x(none) on 64x32x16 clamps to 64x20x16");
}

static void test_brick(void)
{
    /* served u16 volume NX x NY x NZ: value = index */
    static uint16_t vox[NV];
    for (int i = 0; i < NV; i++)
        vox[i] = (uint16_t)i;
    struct rtp_shm shm = {.size = RTP_SHM_HEADER_SIZE + sizeof vox};
    snprintf(shm.name, sizeof shm.name, "/rtpara-test");
    struct rtp_loader_state st = {0};
    st.info.sizes[0] = NX;
    st.info.sizes[1] = NY;
    st.info.sizes[2] = NZ;
    st.info.served_type = RTP_VOXEL_U16;
    st.shm = &shm;
    st.voxels = (const uint8_t *)vox;
    st.generation = 42;
    struct rtp_buf pack = {0};
    struct rtp_msg m;
    struct rtp_brick_req r = {
        .req_id = 7, .origin = {1, 0, 2}, .size = {3, 2, 10}, .ghost = 2, .xfer = RTP_XFER_INLINE};
    rtp_loader_brick(&st, &r, &pack, &m);
    const struct rtp_brick *b = &m.u.brick;
    bool box = m.type == RTP_MSG_BRICK && b->inner_origin[0] == 1 && b->inner_size[0] == 3 &&
               b->inner_size[2] == 2 && b->origin[0] == 0 && b->size[0] == 6 && b->origin[1] == 0 &&
               b->size[1] == 4 && b->origin[2] == 0 && b->size[2] == 4;
    tap_ok(box, "inline brick: inner box clamped, ghost 2 clamped at faces");
    int bad = 0;
    for (uint32_t z = 0; z < b->size[2]; z++)
        for (uint32_t y = 0; y < b->size[1]; y++)
            for (uint32_t x = 0; x < b->size[0]; x++) {
                uint16_t got;
                memcpy(&got, b->voxels + 2 * (x + b->size[0] * (y + b->size[1] * z)), 2);
                uint32_t gx = b->origin[0] + x, gy = b->origin[1] + y, gz = b->origin[2] + z;
                if (got != gx + NX * (gy + NY * gz))
                    bad++;
            }
    tap_ok(box && bad == 0 && b->nbytes == 2u * 6 * 4 * 4 && b->req_id == 7,
           "inline brick voxels packed x fastest");
    struct rtp_diag d;
    tap_ok(rtp_msg_validate(&m, &d) == 0, "inline BRICK validates");
    r.xfer = RTP_XFER_SHM;
    r.origin[0] = 4;
    r.size[0] = 1;
    r.ghost = 1;
    rtp_loader_brick(&st, &r, &pack, &m);
    tap_ok(m.type == RTP_MSG_BRICK && b->origin[0] == 3 && b->size[0] == 3 &&
               b->offset == RTP_SHM_HEADER_SIZE + 2 * (3 + NX * (0 + NY * 1)) &&
               b->stride_y == 2 * NX && b->stride_z == 2 * NX * NY && b->shm_size == shm.size &&
               b->generation == 42 && strcmp(b->shm_name, "/rtpara-test") == 0 &&
               rtp_msg_validate(&m, &d) == 0,
           "shm brick: offset and strides into the whole volume");
    struct rtp_brick_req slab = {
        .req_id = 8, .origin = {0, 0, 1}, .size = {NX, NY, 2}, .ghost = 1, .xfer = RTP_XFER_INLINE};
    rtp_loader_brick(&st, &slab, &pack, &m);
    tap_ok(m.type == RTP_MSG_BRICK && b->origin[2] == 0 && b->size[2] == 4 &&
               b->voxels == (const uint8_t *)vox && b->nbytes == 2u * NX * NY * 4,
           "inline slab of whole slices points into the volume (no copy)");
    r.origin[1] = NY;
    rtp_loader_brick(&st, &r, &pack, &m);
    tap_ok(m.type == RTP_MSG_ERROR && m.u.error.code == RTP_ERANGE &&
               strstr(m.u.error.text, "origin y 5") != NULL,
           "origin outside the volume: ERROR naming the field (%s)", m.u.error.text);
    r.origin[1] = 0;
    r.size[2] = 0;
    rtp_loader_brick(&st, &r, &pack, &m);
    tap_ok(m.type == RTP_MSG_ERROR && strstr(m.u.error.text, "size z is 0"), "zero size: ERROR");
    r.size[2] = 1;
    r.xfer = 9;
    rtp_loader_brick(&st, &r, &pack, &m);
    tap_ok(m.type == RTP_MSG_ERROR && strstr(m.u.error.text, "xfer 9"), "unknown xfer: ERROR");
    rtp_buf_free(&pack);
}

/* Resident pages of this process, in kB (/proc/self/statm), 0 if unknown. */
static uint64_t rss_kb(void)
{
    unsigned long size = 0, res = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f)
        return 0;
    if (fscanf(f, "%lu %lu", &size, &res) != 2)
        res = 0;
    fclose(f);
    return (uint64_t)res * 4u;
}

/* release_source: a 96 MiB u16 source loses its pages as it is converted
 * (the loader's peak RSS is one volume), and the served voxels and the
 * histogram are those of a conversion that keeps them. */
static void test_release(void)
{
    const uint32_t n[3] = {512, 512, 192};
    uint64_t count = (uint64_t)n[0] * n[1] * n[2], bytes = 2 * count;
    uint16_t *a = malloc(bytes), *out1 = malloc(bytes), *out2 = malloc(bytes);
    if (!a || !out1 || !out2) {
        tap_ok(false, "release: memory");
        goto out;
    }
    for (uint64_t i = 0; i < count; i++)
        a[i] = (uint16_t)(i * 2654435761u >> 16);
    struct rtp_volume v = {0};
    snprintf(v.source, sizeof v.source, "mem");
    memcpy(v.sizes, n, sizeof v.sizes);
    v.type = RTP_VOXEL_U16;
    v.spacing[0] = v.spacing[1] = v.spacing[2] = 1;
    v.slope = 1;
    v.data = (const uint8_t *)a;
    v.nbytes = bytes;
    struct rtp_serve_opts keep = {.keep_type = true},
                          rel = {.keep_type = true, .release_source = true};
    struct rtp_served s1, s2;
    struct rtp_diag d = {{0}};
    memset(out2, 0, bytes); /* resident before either conversion */
    int r1 = rtp_volume_serve(&v, &keep, out1, &s1, NULL, NULL, NULL, &d);
    uint64_t before = rss_kb();
    int r2 = rtp_volume_serve(&v, &rel, out2, &s2, NULL, NULL, NULL, &d);
    uint64_t after = rss_kb();
    tap_ok(r1 == 0 && r2 == 0 && memcmp(out1, out2, bytes) == 0 &&
               memcmp(s1.hist, s2.hist, sizeof s1.hist) == 0 && s1.range[0] == s2.range[0] &&
               s1.range[1] == s2.range[1],
           "release_source: the same voxels, range and histogram");
    if (before == 0)
        printf("ok %d - # SKIP release_source: /proc/self/statm unreadable\n", ++tap_count);
    else
        tap_ok(before > after && before - after > (bytes >> 10) * 9 / 10,
               "release_source: the source's %llu MiB left the RSS (%llu -> %llu MiB)",
               (unsigned long long)(bytes >> 20), (unsigned long long)(before >> 10),
               (unsigned long long)(after >> 10));
out:
    free(a);
    free(out1);
    free(out2);
}

int main(void)
{
    test_release();
    test_quantize();
    test_threads();
    test_expected();
    test_brick();
    return tap_done();
}
