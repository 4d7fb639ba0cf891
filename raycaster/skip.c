/* raycaster/skip: the empty-space skipping grid. At upload, min-max over
 * blocks of B voxels covering every voxel the cubic support of any point of
 * the block reaches; per isovalue, classify blocks (active / below / above)
 * and compute each inactive block's Chebyshev distance to an active one. */
#include <assert.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/skip.h"

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

void rtp_skip_free(struct rtp_skip *s)
{
    free(s->mm);
    free(s->cells);
    free(s->row);
    free(s->xmm);
    free(s->lip);
    free(s->dpad);
    memset(s, 0, sizeof *s);
}

/* One row of voxels as texture-unit floats. */
static void load_row(float *out, const uint8_t *src, enum rtp_voxel type, uint32_t n, float norm)
{
    uint32_t i;
    switch (type) {
    case RTP_VOXEL_U8:
        for (i = 0; i < n; i++)
            out[i] = (float)src[i] * norm;
        break;
    case RTP_VOXEL_I8:
        for (i = 0; i < n; i++)
            out[i] = (float)(int8_t)src[i] * norm;
        break;
    case RTP_VOXEL_U16:
        for (i = 0; i < n; i++) {
            uint16_t v;
            memcpy(&v, src + 2 * (size_t)i, 2);
            out[i] = (float)v * norm;
        }
        break;
    case RTP_VOXEL_I16:
        for (i = 0; i < n; i++) {
            int16_t v;
            memcpy(&v, src + 2 * (size_t)i, 2);
            out[i] = (float)v * norm;
        }
        break;
    case RTP_VOXEL_F32:
        memcpy(out, src, 4 * (size_t)n);
        if (norm != 1.0f)
            for (i = 0; i < n; i++)
                out[i] *= norm;
        break;
    default:
        memset(out, 0, 4 * (size_t)n);
        break;
    }
}

static inline uint32_t lo_of(uint32_t b, uint32_t B)
{
    return b * B >= 2 ? b * B - 2 : 0;
}

static inline uint32_t hi_of(uint32_t b, uint32_t B, uint32_t n)
{
    uint32_t h = (b + 1) * B + 1; /* closed block: support reaches hi + 2 */
    return h < n - 1 ? h : n - 1;
}

/* Rows of the build are padded to whole vectors of LANES floats, and the
 * element loops below work on whole vectors (GCC's vector extension, as
 * the chamfer below): GCC's -O2 cost model leaves loops of unknown length
 * scalar, which made this build 16 ns a voxel. */
#define LANES 4
typedef float f4 __attribute__((vector_size(4 * LANES)));
typedef int32_t i4 __attribute__((vector_size(4 * LANES)));
typedef uint16_t u16x4 __attribute__((vector_size(2 * LANES)));
typedef uint8_t u8x4 __attribute__((vector_size(LANES)));

static inline f4 ld4(const float *p)
{
    f4 v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* v < a ? v : a and v > a ? v : a, lane by lane: one instruction each
 * with SSE (minps and maxps are exactly these, NaN in v included), masks
 * elsewhere */
#if defined(__SSE__)
static inline f4 vmin(f4 v, f4 a)
{
    return (f4)_mm_min_ps((__m128)v, (__m128)a);
}

static inline f4 vmax(f4 v, f4 a)
{
    return (f4)_mm_max_ps((__m128)v, (__m128)a);
}
#else
static inline f4 sel(i4 keep, f4 a, f4 b)
{
    return (f4)(((i4)a & keep) | ((i4)b & ~keep));
}

static inline f4 vmin(f4 v, f4 a)
{
    return sel(v < a, v, a);
}

static inline f4 vmax(f4 v, f4 a)
{
    return sel(v > a, v, a);
}
#endif

/* acc = min(acc, src) / max(acc, src), element-wise over n (a multiple of
 * LANES). The comparison keeps acc when src is NaN, as the per-voxel loop
 * it replaces did. */
static void row_min(float *acc, const float *src, size_t n)
{
    for (size_t i = 0; i < n; i += LANES) {
        f4 a = ld4(acc + i), v = ld4(src + i);
        a = vmin(v, a);
        memcpy(acc + i, &a, sizeof a);
    }
}

static void row_max(float *acc, const float *src, size_t n)
{
    for (size_t i = 0; i < n; i += LANES) {
        f4 a = ld4(acc + i), v = ld4(src + i);
        a = vmax(v, a);
        memcpy(acc + i, &a, sizeof a);
    }
}

/* |a - b| element-wise into out (n a multiple of LANES). */
static void row_absdiff(float *out, const float *a, const float *b, size_t n)
{
    const i4 mag = (i4){0} + 0x7fffffff;
    for (size_t i = 0; i < n; i += LANES) {
        f4 d = ld4(a + i) - ld4(b + i);
        d = (f4)((i4)d & mag);
        memcpy(out + i, &d, sizeof d);
    }
}

/* One row of n voxels as texture-unit floats into out (room for n rounded
 * up to LANES; what lies past n is left): whole vectors for the u8 and u16
 * the loader serves, load_row for the rest and the tail. The products are
 * the same float operations load_row does. */
static void load_row_fast(float *out, const uint8_t *src, enum rtp_voxel type, uint32_t n,
                          float norm)
{
    uint32_t i = 0;
    if (type == RTP_VOXEL_U16)
        for (; i + LANES <= n; i += LANES) {
            u16x4 u;
            memcpy(&u, src + 2 * (size_t)i, sizeof u);
            f4 f = __builtin_convertvector(u, f4) * norm;
            memcpy(out + i, &f, sizeof f);
        }
    else if (type == RTP_VOXEL_U8)
        for (; i + LANES <= n; i += LANES) {
            u8x4 u;
            memcpy(&u, src + i, sizeof u);
            f4 f = __builtin_convertvector(u, f4) * norm;
            memcpy(out + i, &f, sizeof f);
        }
    if (i < n)
        load_row(out + i, src + (size_t)i * rtp_voxel_size(type), type, n - i, norm);
}

static void row_fill(float *out, float v, size_t n)
{
    const f4 f = (f4){0} + v;
    for (size_t i = 0; i < n; i += LANES)
        memcpy(out + i, &f, sizeof f);
}

/* The five quantities a block keeps, in this order: min and max value,
 * max |difference| to the +x, +y, +z neighbour. */
enum { Q_MIN, Q_MAX, Q_DX, Q_DY, Q_DZ, NQ };
static const float q_init[NQ] = {FLT_MAX, -FLT_MAX, 0.0f, 0.0f, 0.0f};

static void acc_init(float *acc, size_t xp)
{
    for (int q = 0; q < NQ; q++)
        row_fill(acc + q * xp, q_init[q], xp);
}

/* acc (NQ rows of xp) op= src (NQ rows of xp). */
static void acc_merge(float *restrict acc, const float *restrict src, size_t xp)
{
    row_min(acc, src, xp);
    row_max(acc + xp, src + xp, xp);
    for (int q = Q_DX; q < NQ; q++)
        row_max(acc + q * xp, src + q * xp, xp);
}

/* The blocks b of edge B whose reach [lo_of(b), hi_of(b)] holds voxel v
 * (n voxels, nb blocks): [*b0, *b1], empty when *b0 > *b1. */
static void blocks_of(uint32_t v, uint32_t B, uint32_t n, uint32_t nb, uint32_t *b0, uint32_t *b1)
{
    uint32_t hi = (v + 2) / B;              /* lo_of(b) <= v */
    uint32_t lo = v >= 2 ? (v - 2) / B : 0; /* (b + 1) B + 1 >= v, or about */
    if (hi >= nb)
        hi = nb - 1;
    while (lo <= hi && hi_of(lo, B, n) < v)
        lo++;
    *b0 = lo;
    *b1 = hi;
}

/* One block row from its z- and y-reduced rows (NQ rows of xp): the
 * x-reduction over each block's reach, into mm (min, max: 2 floats a
 * block) and lip (4 a block). |df/dx_a| <= the max difference along a
 * (voxel units), a little more for rounding; the shader takes sum_a |u_a|
 * D_a along the ray. Returns the largest |value|. */
static float finish_row(float *mm, float *lip, const float *acc, size_t xp, uint32_t X, uint32_t gx,
                        uint32_t B)
{
    float gmax = 0.0f;
    for (uint32_t bx = 0; bx < gx; bx++) {
        float c[NQ];
        memcpy(c, q_init, sizeof c);
        uint32_t x0 = lo_of(bx, B), x1 = hi_of(bx, B, X);
        for (uint32_t x = x0; x <= x1; x++) {
            float v = acc[Q_MIN * xp + x];
            c[Q_MIN] = v < c[Q_MIN] ? v : c[Q_MIN];
            for (int q = Q_MAX; q < NQ; q++) {
                v = acc[q * xp + x];
                c[q] = v > c[q] ? v : c[q];
            }
        }
        mm[2 * bx] = c[Q_MIN];
        mm[2 * bx + 1] = c[Q_MAX];
        for (int a = 0; a < 3; a++)
            lip[4 * bx + a] = c[Q_DX + a] * 1.0001f + FLT_MIN;
        lip[4 * bx + 3] = 0.0f;
        if (fabsf(c[Q_MIN]) > gmax)
            gmax = fabsf(c[Q_MIN]);
        if (fabsf(c[Q_MAX]) > gmax)
            gmax = fabsf(c[Q_MAX]);
    }
    return gmax;
}

int rtp_skip_build(struct rtp_skip *s, const void *voxels, enum rtp_voxel type, size_t stride_y,
                   size_t stride_z, const uint32_t size[3], uint32_t block, float norm)
{
    const uint8_t *base = voxels;
    uint32_t B = block, X = size[0], Y = size[1], Z = size[2];
    uint32_t gx = (X + B - 1) / B, gy = (Y + B - 1) / B, gz = (Z + B - 1) / B;
    size_t nblocks = (size_t)gx * gy * gz;
    /* a row and one more float (the +x neighbour), in whole groups */
    size_t xp = ((size_t)X + 1 + LANES - 1) / LANES * LANES;
    /* z-blocks whose reach holds one slice at most: (B + 4) / B + 1 */
    uint32_t nring = (B + 3) / B + 1;
    float gmax = 0.0f;
    int rc;

    assert(nblocks > 0); /* sizes and block > 0: the raycaster checked the brick */
    /* scratch (s->row): two slices of values (z and z + 1), the three
     * difference rows, the y-reduced rows of every block row of this slice
     * (accy) and the z-reduced rows of the open z-blocks (ring) */
    size_t slice = (size_t)Y * xp, blockrow = NQ * xp;
    size_t nscratch = 2 * slice + 3 * xp + (size_t)gy * blockrow * (1 + nring);
    if ((rc = rtp_grow((void **)&s->mm, &s->mm_cap, nblocks * 2 * sizeof(float))) ||
        (rc = rtp_grow((void **)&s->cells, &s->cells_cap, nblocks)) ||
        (rc = rtp_grow((void **)&s->lip, &s->lip_cap, nblocks * 4 * sizeof(float))) ||
        (rc = rtp_grow((void **)&s->row, &s->row_cap, nscratch * sizeof(float))))
        return rc;
    s->block = B;
    s->dims[0] = gx;
    s->dims[1] = gy;
    s->dims[2] = gz;
    s->iso_valid = false;
    float *sl[2] = {s->row, s->row + slice};
    float *ddx = sl[1] + slice, *ddy = ddx + xp, *ddz = ddy + xp;
    float *accy = ddz + xp, *ring = accy + (size_t)gy * blockrow;
    /* the pad beyond X is read (as the +x neighbour, and in whole groups)
     * but never reduced into a block: zero, so it is no NaN */
    memset(s->row, 0, 2 * slice * sizeof(float));
    for (uint32_t y = 0; y < Y; y++)
        load_row_fast(sl[0] + y * xp, base + y * stride_y, type, X, norm);
    /* separable, each pass over whole rows: per slice z and row y the
     * values and their differences to the +x, +y, +z neighbour (0 at the
     * faces: each partial derivative of the B-spline is a spline of them,
     * so their maximum bounds it) go into the y-reduced rows of the block
     * rows whose reach holds y; a finished slice goes into the z-blocks
     * whose reach holds z; a z-block past its reach is reduced along x into
     * its cells. Every voxel is converted once (3x before: 0.9 s of the
     * 512^3 head's 259x512x512 brick, about 1/3 now). */
    for (uint32_t z = 0; z < Z; z++) {
        const float *cur = sl[z & 1u], *nxt = cur;
        if (z + 1 < Z) {
            float *n = sl[(z + 1) & 1u];
            for (uint32_t y = 0; y < Y; y++)
                load_row_fast(n + y * xp, base + (z + 1) * stride_z + y * stride_y, type, X, norm);
            nxt = n;
        }
        for (uint32_t by = 0; by < gy; by++)
            acc_init(accy + by * blockrow, xp);
        for (uint32_t y = 0; y < Y; y++) {
            const float *r = cur + y * xp, *ry = cur + (y + 1 < Y ? y + 1 : y) * xp;
            row_absdiff(ddx, r + 1, r, xp - LANES);
            for (size_t x = xp - LANES; x < xp; x++)
                ddx[x] = x + 1 < xp ? fabsf(r[x + 1] - r[x]) : 0.0f;
            ddx[X - 1] = 0.0f;
            row_absdiff(ddy, ry, r, xp);
            row_absdiff(ddz, nxt + y * xp, r, xp);
            uint32_t b0, b1;
            blocks_of(y, B, Y, gy, &b0, &b1);
            for (uint32_t by = b0; by <= b1; by++) {
                float *a = accy + by * blockrow;
                row_min(a, r, xp);
                row_max(a + xp, r, xp);
                row_max(a + Q_DX * xp, ddx, xp);
                row_max(a + Q_DY * xp, ddy, xp);
                row_max(a + Q_DZ * xp, ddz, xp);
            }
        }
        uint32_t b0, b1;
        blocks_of(z, B, Z, gz, &b0, &b1);
        for (uint32_t bz = b0; bz <= b1; bz++) {
            float *ra = ring + (size_t)(bz % nring) * gy * blockrow;
            if (z == lo_of(bz, B))
                memcpy(ra, accy, (size_t)gy * blockrow * sizeof(float));
            else
                for (uint32_t by = 0; by < gy; by++)
                    acc_merge(ra + by * blockrow, accy + by * blockrow, xp);
            if (z == hi_of(bz, B, Z))
                for (uint32_t by = 0; by < gy; by++) {
                    size_t b0i = ((size_t)bz * gy + by) * gx;
                    float g = finish_row(s->mm + 2 * b0i, s->lip + 4 * b0i, ra + by * blockrow, xp,
                                         X, gx, B);
                    gmax = g > gmax ? g : gmax;
                }
        }
    }
    free(s->row);
    s->row = NULL;
    s->row_cap = 0;
    s->absmax = gmax;
    return 0;
}

#define DIST_MAX 63u

/* 16 cells at a time (the compiler's -O2 cost model leaves the plain loop
 * scalar: 7.1 ms against 2.7 on the head's grid) */
typedef uint8_t u8x16 __attribute__((vector_size(16)));

static u8x16 load16(const uint8_t *p)
{
    u8x16 v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* One row of n cells of a chamfer pass (sign 1: forward, -1: backward):
 * d = min(d, 1 + the 12 neighbours at sign * off, in rows already final),
 * into the scratch m (whole 16-cell groups: both q's buffer and m have 16
 * bytes of slack), then d = min(d, 1 + the in-row neighbour before it in
 * the pass' order. */
static void chamfer_row(uint8_t *q, uint8_t *restrict m, const ptrdiff_t *off, ptrdiff_t sign,
                        size_t n)
{
    const u8x16 one = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
    for (size_t x = 0; x < n; x += 16) {
        u8x16 d = load16(q + x);
        for (int j = 0; j < 12; j++) {
            u8x16 v = load16(q + sign * off[j] + (ptrdiff_t)x) + one;
            u8x16 lt = (u8x16)(v < d);
            d = (v & lt) | (d & ~lt);
        }
        memcpy(m + x, &d, sizeof d);
    }
    if (sign > 0) {
        for (size_t x = 0; x < n; x++) {
            uint8_t v = (uint8_t)(q[(ptrdiff_t)x - 1] + 1u);
            q[x] = v < m[x] ? v : m[x];
        }
    } else {
        for (size_t x = n; x-- > 0;) {
            uint8_t v = (uint8_t)(q[x + 1] + 1u);
            q[x] = v < m[x] ? v : m[x];
        }
    }
}

int rtp_skip_classify(struct rtp_skip *s, float iso)
{
    const float isos[RTP_SURF_MAX] = {iso};
    return rtp_skip_classify_n(s, isos, 1);
}

int rtp_skip_classify_n(struct rtp_skip *s, const float *isos, uint32_t niso)
{
    uint32_t gx = s->dims[0], gy = s->dims[1], gz = s->dims[2];
    size_t n = (size_t)gx * gy * gz;
    uint8_t *c = s->cells;
    float lo = niso ? isos[0] : INFINITY, hi = niso ? isos[niso - 1] : INFINITY;
    float big = niso ? fmaxf(fabsf(lo), fabsf(hi)) : 0.0f;
    /* the 8-fetch filter rounds: keep a margin so a block whose range only
     * touches the isovalue stays active */
    float eps = 1e-5f * (big > s->absmax ? big : s->absmax) + FLT_MIN;
    s->nactive = 0;
    for (size_t i = 0; i < n; i++) {
        float mn = s->mm[2 * i], mx = s->mm[2 * i + 1];
        uint8_t cls = RTP_SKIP_ACTIVE;
        if (niso == 0 || mx < lo - eps)
            cls = RTP_SKIP_BELOW;
        else if (mn > hi + eps)
            cls = RTP_SKIP_ABOVE;
        else if (niso == 2 && mn > lo + eps && mx < hi - eps)
            cls = RTP_SKIP_BETWEEN; /* the band of one value: skipped like the others */
        /* distance in the high 6 bits, class in the low 2 */
        c[i] = cls == RTP_SKIP_ACTIVE ? 0 : (uint8_t)(DIST_MAX << 2 | cls);
        s->nactive += cls == RTP_SKIP_ACTIVE;
    }
    /* two-pass chamfer with the 26-neighbourhood and unit weights: exact
     * Chebyshev distance to the nearest active block, capped at DIST_MAX;
     * on a copy padded by one block of DIST_MAX (outside: no effect), so
     * the neighbours already visited are fixed index offsets. A row takes
     * its 12 neighbours in the rows before it (final: one vector pass),
     * then its in-row neighbour (a scan): the same recursion as cell by
     * cell, three times faster (8.1 -> 2.7 ms on the head's grid) */
    size_t px = (size_t)gx + 2, py = (size_t)gy + 2, pz = (size_t)gz + 2;
    if (rtp_grow((void **)&s->dpad, &s->dpad_cap, px * py * pz + px + 32))
        return RTP_ENOMEM;
    uint8_t *dp = s->dpad, *m = s->dpad + px * py * pz + 16;
    memset(dp, DIST_MAX, px * py * pz + 16);
    for (size_t z = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++) {
            const uint8_t *src = c + (z * gy + y) * gx;
            uint8_t *dst = dp + ((z + 1) * py + y + 1) * px + 1;
            for (size_t x = 0; x < gx; x++)
                dst[x] = (uint8_t)(src[x] >> 2);
        }
    ptrdiff_t off[12];
    int no = 0;
    for (int dz = -1; dz <= 0; dz++)
        for (int dy = -1; dy <= 1; dy++)
            for (int dx = -1; dx <= 1; dx++) {
                if (dz == 0 && dy >= 0)
                    continue;
                off[no++] = ((ptrdiff_t)dz * (ptrdiff_t)py + dy) * (ptrdiff_t)px + dx;
            }
    for (int pass = 0; pass < 2; pass++) {
        ptrdiff_t sign = pass == 0 ? 1 : -1;
        for (size_t zi = 0; zi < gz; zi++) {
            size_t z = pass == 0 ? zi : gz - 1 - zi;
            for (size_t yi = 0; yi < gy; yi++) {
                size_t y = pass == 0 ? yi : gy - 1 - yi;
                chamfer_row(dp + ((z + 1) * py + y + 1) * px + 1, m, off, sign, gx);
            }
        }
    }
    for (size_t z = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++) {
            uint8_t *dst = c + (z * gy + y) * gx;
            const uint8_t *src = dp + ((z + 1) * py + y + 1) * px + 1;
            for (size_t x = 0; x < gx; x++)
                dst[x] = (uint8_t)(src[x] << 2 | (dst[x] & 3u));
        }
    s->iso = lo;
    s->niso = niso;
    for (uint32_t k = 0; k < RTP_SURF_MAX; k++)
        s->isos[k] = k < niso ? isos[k] : 0.0f;
    s->iso_valid = true;
    return 0;
}
