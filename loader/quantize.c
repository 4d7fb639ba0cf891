/* loader/quantize: turns a volume as read into the served voxels — U8
 * quantized over the data range or a window, or the original precision as
 * U8/U16/F32 — and the served-value histogram. Two passes over the source
 * (range, then a table lookup per voxel); nothing else is allocated. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "loader/loader.h"

/* Voxels per chunk between progress reports and stop checks. */
#define CHUNK ((uint64_t)1 << 22)

static inline uint16_t ld16(const uint8_t *p, bool be)
{
    uint16_t w;
    memcpy(&w, p, 2);
    return be ? (uint16_t)(w >> 8 | w << 8) : w;
}

static inline float ldf(const uint8_t *p, bool be)
{
    uint32_t w;
    memcpy(&w, p, 4);
    if (be)
        w = __builtin_bswap32(w);
    float f;
    memcpy(&f, &w, 4);
    return f;
}

/* Integer types are handled through a "key": the stored word with the sign
 * bit flipped for signed types, so keys order like values and key = value
 * + 128 (or + 32768). */
static int32_t key_bias(enum rtp_voxel t)
{
    return t == RTP_VOXEL_I8 ? 128 : t == RTP_VOXEL_I16 ? 32768 : 0;
}

static void key_range8(const uint8_t *p, uint64_t n, uint8_t flip,
                       uint32_t *lo, uint32_t *hi)
{
    uint8_t a = 255, b = 0;
    for (uint64_t i = 0; i < n; i++) {
        uint8_t k = p[i] ^ flip;
        a = k < a ? k : a;
        b = k > b ? k : b;
    }
    *lo = a < *lo ? a : *lo;
    *hi = b > *hi ? b : *hi;
}

static void key_range16(const uint8_t *p, uint64_t n, bool be, uint16_t flip,
                        uint32_t *lo, uint32_t *hi)
{
    uint16_t a = 65535, b = 0;
    if (be) {
        for (uint64_t i = 0; i < n; i++) {
            uint16_t k = ld16(p + 2 * i, true) ^ flip;
            a = k < a ? k : a;
            b = k > b ? k : b;
        }
    } else {
        for (uint64_t i = 0; i < n; i++) {
            uint16_t k = ld16(p + 2 * i, false) ^ flip;
            a = k < a ? k : a;
            b = k > b ? k : b;
        }
    }
    *lo = a < *lo ? a : *lo;
    *hi = b > *hi ? b : *hi;
}

static void f32_range(const uint8_t *p, uint64_t n, bool be, float *lo,
                      float *hi, uint64_t *bad)
{
    float a = *lo, b = *hi;
    uint64_t nb = 0;
    for (uint64_t i = 0; i < n; i++) {
        float f = ldf(p + 4 * i, be);
        if (!isfinite(f)) {
            nb++;
            continue;
        }
        a = f < a ? f : a;
        b = f > b ? f : b;
    }
    *lo = a;
    *hi = b;
    *bad += nb;
}

/* Stored-unit range; for integer types also the key range. */
static int stored_range(const struct rtp_volume *v, double r[2],
                        uint32_t key[2], uint64_t *nonfinite,
                        void (*progress)(void *, double), void *user,
                        volatile int *stop, struct rtp_diag *diag)
{
    uint64_t n = rtp_volume_count(v);
    size_t vs = rtp_voxel_size(v->type);
    uint32_t klo = UINT32_MAX, khi = 0;
    float flo = INFINITY, fhi = -INFINITY;
    uint64_t bad = 0;
    for (uint64_t i = 0; i < n; i += CHUNK) {
        uint64_t m = n - i < CHUNK ? n - i : CHUNK;
        const uint8_t *p = v->data + i * vs;
        switch (v->type) {
        case RTP_VOXEL_U8:
        case RTP_VOXEL_I8:
            key_range8(p, m, v->type == RTP_VOXEL_I8 ? 0x80 : 0, &klo, &khi);
            break;
        case RTP_VOXEL_U16:
        case RTP_VOXEL_I16:
            key_range16(p, m, v->big_endian,
                        v->type == RTP_VOXEL_I16 ? 0x8000 : 0, &klo, &khi);
            break;
        case RTP_VOXEL_F32:
            f32_range(p, m, v->big_endian, &flo, &fhi, &bad);
            break;
        default:
            return rtp_diag_set(diag, RTP_EUNSUP, "%s: voxel type %d",
                                v->source, (int)v->type);
        }
        if (stop && *stop)
            return rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", v->source);
        if (progress)
            progress(user, 0.5 * (double)(i + m) / (double)n);
    }
    if (nonfinite)
        *nonfinite = bad;
    if (v->type == RTP_VOXEL_F32) {
        if (!(flo <= fhi))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: all %llu float voxels are NaN or "
                                "infinite",
                                v->source, (unsigned long long)n);
        r[0] = flo;
        r[1] = fhi;
        key[0] = key[1] = 0;
    } else {
        int32_t bias = key_bias(v->type);
        r[0] = (double)((int32_t)klo - bias);
        r[1] = (double)((int32_t)khi - bias);
        key[0] = klo;
        key[1] = khi;
    }
    return 0;
}

int rtp_volume_range(const struct rtp_volume *v, double range[2],
                     uint64_t *nonfinite, struct rtp_diag *diag)
{
    uint32_t key[2];
    double r[2];
    int rc = stored_range(v, r, key, nonfinite, NULL, NULL, NULL, diag);
    if (rc)
        return rc;
    double a = v->slope * r[0] + v->inter, b = v->slope * r[1] + v->inter;
    range[0] = a < b ? a : b;
    range[1] = a < b ? b : a;
    return 0;
}

enum rtp_voxel rtp_served_type(const struct rtp_volume *v,
                               const struct rtp_serve_opts *opts)
{
    if (!opts->keep_type)
        return RTP_VOXEL_U8;
    switch (v->type) {
    case RTP_VOXEL_U8:
    case RTP_VOXEL_I8:
        return RTP_VOXEL_U8;
    case RTP_VOXEL_U16:
    case RTP_VOXEL_I16:
        return RTP_VOXEL_U16;
    default:
        return RTP_VOXEL_F32;
    }
}

static inline uint8_t quant(double x, double lo, double hi)
{
    double t = (x - lo) * 255.0 / (hi - lo);
    if (!(t > 0.0))
        return 0;
    if (t >= 255.0)
        return 255;
    return (uint8_t)floor(t + 0.5);
}

/* Histogram bin of an integer served value s over [lo, hi]. */
static inline uint32_t ibin(uint32_t s, uint32_t lo, uint32_t hi)
{
    if (s <= lo)
        return 0;
    uint64_t b = (uint64_t)(s - lo) * RTP_LOADER_HIST_BINS /
                 ((uint64_t)hi - lo + 1);
    return b >= RTP_LOADER_HIST_BINS ? RTP_LOADER_HIST_BINS - 1 : (uint32_t)b;
}

static inline uint32_t fbin(float s, double lo, double hi)
{
    if (!(hi > lo))
        return 0;
    double b = ((double)s - lo) / (hi - lo) * RTP_LOADER_HIST_BINS;
    if (!(b > 0.0))
        return 0;
    return b >= RTP_LOADER_HIST_BINS - 1 ? RTP_LOADER_HIST_BINS - 1
                                         : (uint32_t)b;
}

/* Tables of the integer path: served value and bin, indexed by key. They
 * live in static storage: one loader converts one volume at a time. */
static uint16_t lut_served[65536];
static uint8_t lut_bin[65536];

static void add_hist(uint64_t acc[RTP_LOADER_HIST_BINS],
                     uint32_t h[4][RTP_LOADER_HIST_BINS])
{
    for (int j = 0; j < 4; j++)
        for (int b = 0; b < RTP_LOADER_HIST_BINS; b++) {
            acc[b] += h[j][b];
            h[j][b] = 0;
        }
}

/* Converts an integer volume through the key tables. out_size: 1 or 2. */
static int convert_int(const struct rtp_volume *v, void *dst, int out_size,
                       uint64_t acc[RTP_LOADER_HIST_BINS],
                       void (*progress)(void *, double), void *user,
                       volatile int *stop, struct rtp_diag *diag)
{
    static uint32_t h[4][RTP_LOADER_HIST_BINS];
    memset(h, 0, sizeof h);
    uint64_t n = rtp_volume_count(v);
    bool wide = rtp_voxel_size(v->type) == 2;
    uint16_t flip = v->type == RTP_VOXEL_I16 ? 0x8000
                    : v->type == RTP_VOXEL_I8 ? 0x80
                                               : 0;
    /* chunks stay below 2^30 voxels, so u32 counts cannot overflow */
    for (uint64_t i = 0; i < n; i += CHUNK) {
        uint64_t m = n - i < CHUNK ? n - i : CHUNK;
        uint64_t j = 0;
        if (wide && out_size == 1) {
            const uint8_t *p = v->data + 2 * i;
            uint8_t *q = (uint8_t *)dst + i;
            if (v->big_endian)
                for (j = 0; j < m; j++) {
                    uint16_t k = ld16(p + 2 * j, true) ^ flip;
                    q[j] = (uint8_t)lut_served[k];
                    h[j & 3][lut_bin[k]]++;
                }
            else
                for (j = 0; j < m; j++) {
                    uint16_t k = ld16(p + 2 * j, false) ^ flip;
                    q[j] = (uint8_t)lut_served[k];
                    h[j & 3][lut_bin[k]]++;
                }
        } else if (wide) {
            const uint8_t *p = v->data + 2 * i;
            uint16_t *q = (uint16_t *)dst + i;
            if (v->big_endian)
                for (j = 0; j < m; j++) {
                    uint16_t k = ld16(p + 2 * j, true) ^ flip;
                    q[j] = k;
                    h[j & 3][lut_bin[k]]++;
                }
            else
                for (j = 0; j < m; j++) {
                    uint16_t k = ld16(p + 2 * j, false) ^ flip;
                    q[j] = k;
                    h[j & 3][lut_bin[k]]++;
                }
        } else {
            const uint8_t *p = v->data + i;
            uint8_t *q = (uint8_t *)dst + i;
            for (j = 0; j < m; j++) {
                uint8_t k = (uint8_t)(p[j] ^ flip);
                q[j] = (uint8_t)lut_served[k];
                h[j & 3][lut_bin[k]]++;
            }
        }
        add_hist(acc, h);
        if (stop && *stop)
            return rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", v->source);
        if (progress)
            progress(user, 0.5 + 0.5 * (double)(i + m) / (double)n);
    }
    return 0;
}

static int convert_f32(const struct rtp_volume *v, void *dst, bool quantize,
                       double lo, double hi, double hlo, double hhi,
                       uint64_t acc[RTP_LOADER_HIST_BINS],
                       void (*progress)(void *, double), void *user,
                       volatile int *stop, struct rtp_diag *diag)
{
    uint64_t n = rtp_volume_count(v);
    for (uint64_t i = 0; i < n; i += CHUNK) {
        uint64_t m = n - i < CHUNK ? n - i : CHUNK;
        const uint8_t *p = v->data + 4 * i;
        if (quantize) {
            uint8_t *q = (uint8_t *)dst + i;
            for (uint64_t j = 0; j < m; j++) {
                float f = ldf(p + 4 * j, v->big_endian);
                double d = v->slope * f + v->inter;
                uint8_t s = isfinite(f) ? quant(d, lo, hi) : 0;
                q[j] = s;
                acc[ibin(s, (uint32_t)hlo, (uint32_t)hhi)]++;
            }
        } else {
            float *q = (float *)dst + i;
            for (uint64_t j = 0; j < m; j++) {
                float f = ldf(p + 4 * j, v->big_endian);
                q[j] = f;
                if (isfinite(f))
                    acc[fbin(f, hlo, hhi)]++;
            }
        }
        if (stop && *stop)
            return rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", v->source);
        if (progress)
            progress(user, 0.5 + 0.5 * (double)(i + m) / (double)n);
    }
    return 0;
}

int rtp_volume_serve(const struct rtp_volume *v,
                     const struct rtp_serve_opts *opts, void *dst,
                     struct rtp_served *s,
                     void (*progress)(void *user, double fraction),
                     void *user, volatile int *stop, struct rtp_diag *diag)
{
    static uint64_t acc[RTP_LOADER_HIST_BINS];
    double r[2];
    uint32_t key[2];
    memset(s, 0, sizeof *s);
    memset(acc, 0, sizeof acc);
    int rc = stored_range(v, r, key, &s->nonfinite, progress, user, stop,
                          diag);
    if (rc)
        return rc;
    /* range in data units; the window arrives in data units too */
    double a = v->slope * r[0] + v->inter, b = v->slope * r[1] + v->inter;
    s->range[0] = a < b ? a : b;
    s->range[1] = a < b ? b : a;
    s->type = rtp_served_type(v, opts);
    s->bits = (uint8_t)(8 * rtp_voxel_size(s->type));
    bool quantize = !opts->keep_type;
    /* [wlo, whi]: the mapped interval, in data units (slope applied) */
    double wlo = opts->window ? opts->window_lo : s->range[0];
    double whi = opts->window ? opts->window_hi : s->range[1];
    if (quantize) {
        s->offset = wlo;
        s->scale = whi > wlo ? (whi - wlo) / 255.0 : 1.0;
    } else {
        s->scale = v->slope;
        s->offset = v->inter - v->slope * key_bias(v->type);
    }
    if (v->type != RTP_VOXEL_F32) {
        int32_t bias = key_bias(v->type);
        uint32_t nkeys = rtp_voxel_size(v->type) == 2 ? 65536 : 256;
        for (uint32_t k = 0; k < nkeys; k++) {
            double d = v->slope * (double)((int32_t)k - bias) + v->inter;
            lut_served[k] = quantize ? quant(d, wlo, whi) : (uint16_t)k;
        }
        /* served is monotonic in the key: its extremes are at the ends */
        uint32_t e0 = lut_served[key[0]], e1 = lut_served[key[1]];
        uint32_t slo = e0 < e1 ? e0 : e1, shi = e0 < e1 ? e1 : e0;
        for (uint32_t k = 0; k < nkeys; k++)
            lut_bin[k] = (uint8_t)ibin(lut_served[k], slo, shi);
        s->hist_lo = slo;
        s->hist_hi = shi;
        rc = convert_int(v, dst, (int)rtp_voxel_size(s->type), acc, progress,
                         user, stop, diag);
    } else {
        double e0 = r[0], e1 = r[1];
        if (quantize) {
            e0 = quant(v->slope * r[0] + v->inter, wlo, whi);
            e1 = quant(v->slope * r[1] + v->inter, wlo, whi);
        }
        s->hist_lo = e0 < e1 ? e0 : e1;
        s->hist_hi = e0 < e1 ? e1 : e0;
        rc = convert_f32(v, dst, quantize, wlo, whi, s->hist_lo, s->hist_hi,
                         acc, progress, user, stop, diag);
    }
    if (rc)
        return rc;
    for (int i = 0; i < RTP_LOADER_HIST_BINS; i++)
        s->hist[i] = acc[i] > UINT32_MAX ? UINT32_MAX : (uint32_t)acc[i];
    return 0;
}
