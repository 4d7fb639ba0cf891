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

int rtp_skip_build(struct rtp_skip *s, const void *voxels, enum rtp_voxel type, size_t stride_y,
                   size_t stride_z, const uint32_t size[3], uint32_t block, float norm)
{
    const uint8_t *base = voxels;
    uint32_t B = block, X = size[0], Y = size[1], Z = size[2];
    uint32_t gx = (X + B - 1) / B, gy = (Y + B - 1) / B, gz = (Z + B - 1) / B;
    size_t nblocks = (size_t)gx * gy * gz;
    float gmax = 0.0f;
    int rc;

    assert(nblocks > 0); /* sizes and block > 0: the raycaster checked the brick */
    if ((rc = rtp_grow((void **)&s->mm, &s->mm_cap, nblocks * 5 * sizeof(float))) ||
        (rc = rtp_grow((void **)&s->cells, &s->cells_cap, nblocks)) ||
        (rc = rtp_grow((void **)&s->lip, &s->lip_cap, nblocks * 4 * sizeof(float))) ||
        (rc = rtp_grow((void **)&s->row, &s->row_cap, (size_t)X * 6 * sizeof(float))) ||
        (rc = rtp_grow((void **)&s->xmm, &s->xmm_cap, (size_t)gx * Y * 5 * sizeof(float))))
        return rc;
    s->block = B;
    s->dims[0] = gx;
    s->dims[1] = gy;
    s->dims[2] = gz;
    s->iso_valid = false;
    for (size_t i = 0; i < nblocks; i++) {
        s->mm[5 * i] = FLT_MAX;
        s->mm[5 * i + 1] = -FLT_MAX;
        s->mm[5 * i + 2] = s->mm[5 * i + 3] = s->mm[5 * i + 4] = 0.0f;
    }
    /* separable: per slice, min-max along x over each block's reach, then
     * along y; every slice then widens the z-range of the blocks it feeds */
    for (uint32_t z = 0; z < Z; z++) {
        for (uint32_t y = 0; y < Y; y++) {
            float *r = s->row, *ry = r + X, *rz = ry + X, *ddx = rz + X, *ddy = ddx + X,
                  *ddz = ddy + X;
            uint32_t y1 = y + 1 < Y ? y + 1 : y, z1 = z + 1 < Z ? z + 1 : z;
            load_row(r, base + z * stride_z + y * stride_y, type, X, norm);
            load_row(ry, base + z * stride_z + y1 * stride_y, type, X, norm);
            load_row(rz, base + z1 * stride_z + y * stride_y, type, X, norm);
            /* differences to the +x, +y, +z neighbour (clamped at the
             * faces, where they are 0): each partial derivative of the
             * B-spline is a spline of these, so their maximum bounds it */
            for (uint32_t x = 0; x < X; x++) {
                ddx[x] = x + 1 < X ? fabsf(r[x + 1] - r[x]) : 0.0f;
                ddy[x] = fabsf(ry[x] - r[x]);
                ddz[x] = fabsf(rz[x] - r[x]);
            }
            for (uint32_t bx = 0; bx < gx; bx++) {
                float mn = FLT_MAX, mx = -FLT_MAX, ax = 0, ay = 0, az = 0;
                for (uint32_t x = lo_of(bx, B); x <= hi_of(bx, B, X); x++) {
                    mn = r[x] < mn ? r[x] : mn;
                    mx = r[x] > mx ? r[x] : mx;
                    ax = ddx[x] > ax ? ddx[x] : ax;
                    ay = ddy[x] > ay ? ddy[x] : ay;
                    az = ddz[x] > az ? ddz[x] : az;
                }
                float *o = s->xmm + 5 * ((size_t)y * gx + bx);
                o[0] = mn;
                o[1] = mx;
                o[2] = ax;
                o[3] = ay;
                o[4] = az;
                if (fabsf(mn) > gmax)
                    gmax = fabsf(mn);
                if (fabsf(mx) > gmax)
                    gmax = fabsf(mx);
            }
        }
        /* blocks bz whose reach includes slice z */
        uint32_t bz1 = (z + 2) / B;
        uint32_t bz0 = bz1 >= 3 ? bz1 - 3 : 0;
        for (uint32_t bz = bz0; bz <= bz1 && bz < gz; bz++) {
            if (!(lo_of(bz, B) <= z && z <= hi_of(bz, B, Z)))
                continue;
            for (uint32_t by = 0; by < gy; by++) {
                uint32_t y0 = lo_of(by, B), y1 = hi_of(by, B, Y);
                float *cell = s->mm + 5 * (((size_t)bz * gy + by) * gx);
                for (uint32_t bx = 0; bx < gx; bx++) {
                    float *c = cell + 5 * bx;
                    for (uint32_t y = y0; y <= y1; y++) {
                        const float *m = s->xmm + 5 * ((size_t)y * gx + bx);
                        c[0] = m[0] < c[0] ? m[0] : c[0];
                        c[1] = m[1] > c[1] ? m[1] : c[1];
                        for (int a = 2; a < 5; a++)
                            c[a] = m[a] > c[a] ? m[a] : c[a];
                    }
                }
            }
        }
    }
    /* |df/dx_a| <= max difference along a (voxel units), a little more for
     * rounding; the shader takes sum_a |u_a| D_a along the ray */
    for (size_t i = 0; i < nblocks; i++) {
        for (int a = 0; a < 3; a++)
            s->lip[4 * i + a] = s->mm[5 * i + 2 + a] * 1.0001f + FLT_MIN;
        s->lip[4 * i + 3] = 0.0f;
    }
    /* keep min and max only (classification), and drop the scratch: the
     * grid stays in memory for the brick's lifetime */
    for (size_t i = 0; i < nblocks; i++) {
        float mn = s->mm[5 * i], mx = s->mm[5 * i + 1];
        s->mm[2 * i] = mn;
        s->mm[2 * i + 1] = mx;
    }
    float *shrunk = realloc(s->mm, nblocks * 2 * sizeof(float));
    if (shrunk) {
        s->mm = shrunk;
        s->mm_cap = nblocks * 2 * sizeof(float);
    }
    free(s->row);
    free(s->xmm);
    s->row = s->xmm = NULL;
    s->row_cap = s->xmm_cap = 0;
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
