/* tests/raycaster/test_skipgrid: the skip grid against brute force on a
 * random brick: each block's min, max and derivative bounds (lip) equal the
 * definition's over the block's reach, bit for bit (u8, u16, f32 with NaN,
 * strided rows, blocks of 1..4); each block's class matches its min-max
 * range, and each inactive block's distance is the exact Chebyshev distance
 * (in blocks, capped at 63) to the nearest active block. The proxy's and
 * the occluder's faces merge into runs (rtp_rc_runs) only along a row or a
 * column of one slice. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/render_int.h"
#include "raycaster/skip.h"
#include "tests/tap.h"

static int check(struct rtp_skip *s, float iso, const char *what)
{
    int gx = (int)s->dims[0], gy = (int)s->dims[1], gz = (int)s->dims[2];
    size_t bad_d = 0, bad_c = 0, nact = 0, ninact = 0;
    if (!tap_ok(rtp_skip_classify(s, iso) == 0, "%s: classified", what))
        return 1;
    for (int z = 0; z < gz; z++)
        for (int y = 0; y < gy; y++)
            for (int x = 0; x < gx; x++) {
                size_t i = ((size_t)z * gy + y) * gx + x;
                unsigned cls = s->cells[i] & 3u, d = s->cells[i] >> 2;
                float mn = s->mm[2 * i], mx = s->mm[2 * i + 1];
                if ((cls == RTP_SKIP_BELOW && !(mx < iso)) ||
                    (cls == RTP_SKIP_ABOVE && !(mn > iso)) || (cls == RTP_SKIP_ACTIVE && d != 0))
                    bad_c++;
                if (cls == RTP_SKIP_ACTIVE) {
                    nact++;
                    continue;
                }
                ninact++;
                unsigned best = 63;
                for (int bz = 0; bz < gz; bz++)
                    for (int by = 0; by < gy; by++)
                        for (int bx = 0; bx < gx; bx++) {
                            size_t j = ((size_t)bz * gy + by) * gx + bx;
                            if ((s->cells[j] & 3u) != RTP_SKIP_ACTIVE)
                                continue;
                            unsigned e = (unsigned)abs(bx - x);
                            unsigned f = (unsigned)abs(by - y);
                            unsigned g = (unsigned)abs(bz - z);
                            e = f > e ? f : e;
                            e = g > e ? g : e;
                            best = e < best ? e : best;
                        }
                bad_d += d != best;
            }
    tap_ok(bad_c == 0, "%s: classes match the min-max ranges (%zu bad)", what, bad_c);
    return tap_ok(nact > 0 && ninact > 0 && bad_d == 0,
                  "%s: distances are exact Chebyshev distances (%zu active, "
                  "%zu inactive, %zu wrong)",
                  what, nact, ninact, bad_d)
               ? 0
               : 1;
}

/* voxel (x, y, z) in texture units, as the grid reads it */
static float val(const uint8_t *v, enum rtp_voxel t, size_t sy, size_t sz, uint32_t x, uint32_t y,
                 uint32_t z, float norm)
{
    const uint8_t *p = v + z * sz + y * sy;
    if (t == RTP_VOXEL_U8)
        return (float)p[x] * norm;
    if (t == RTP_VOXEL_U16) {
        uint16_t u;
        memcpy(&u, p + 2 * (size_t)x, 2);
        return (float)u * norm;
    }
    float f;
    memcpy(&f, p + 4 * (size_t)x, 4);
    return f * norm;
}

static uint32_t lo_of(uint32_t b, uint32_t B)
{
    return b * B >= 2 ? b * B - 2 : 0;
}

static uint32_t hi_of(uint32_t b, uint32_t B, uint32_t n)
{
    uint32_t h = (b + 1) * B + 1;
    return h < n - 1 ? h : n - 1;
}

/* Builds the grid of a random brick of type t and compares every block's
 * min, max and lip with the definition, computed voxel by voxel. */
static void check_bounds(enum rtp_voxel t, const uint32_t size[3], uint32_t B, unsigned seed)
{
    size_t vs = t == RTP_VOXEL_U8 ? 1 : t == RTP_VOXEL_U16 ? 2 : 4;
    size_t sy = vs * size[0] + 8, sz = sy * size[1] + 16; /* strided rows and slices */
    uint8_t *v = calloc(sz * size[2], 1);
    struct rtp_skip s;
    memset(&s, 0, sizeof s);
    float norm = t == RTP_VOXEL_U8 ? 1.0f / 255.0f : t == RTP_VOXEL_U16 ? 1.0f / 65535.0f : 1.0f;
    if (!v) {
        tap_ok(false, "memory");
        return;
    }
    srand(seed);
    for (uint32_t z = 0; z < size[2]; z++)
        for (uint32_t y = 0; y < size[1]; y++)
            for (uint32_t x = 0; x < size[0]; x++) {
                uint8_t *p = v + z * sz + y * sy + vs * x;
                int r = rand();
                if (t == RTP_VOXEL_U8) {
                    *p = (uint8_t)r;
                } else if (t == RTP_VOXEL_U16) {
                    uint16_t u = (uint16_t)(r * 7919);
                    memcpy(p, &u, 2);
                } else {
                    float f = r % 97 == 0 ? NAN : (float)(r % 2001 - 1000) / 37.0f;
                    memcpy(p, &f, 4);
                }
            }
    size_t bad = 0, n = 0;
    if (tap_ok(rtp_skip_build(&s, v, t, sy, sz, size, B, norm) == 0,
               "bounds %s %ux%ux%u B %u: built", rtp_voxel_name(t), size[0], size[1], size[2], B)) {
        for (uint32_t bz = 0; bz < s.dims[2]; bz++)
            for (uint32_t by = 0; by < s.dims[1]; by++)
                for (uint32_t bx = 0; bx < s.dims[0]; bx++) {
                    float mn = FLT_MAX, mx = -FLT_MAX, d[3] = {0, 0, 0};
                    for (uint32_t z = lo_of(bz, B); z <= hi_of(bz, B, size[2]); z++)
                        for (uint32_t y = lo_of(by, B); y <= hi_of(by, B, size[1]); y++)
                            for (uint32_t x = lo_of(bx, B); x <= hi_of(bx, B, size[0]); x++) {
                                float f = val(v, t, sy, sz, x, y, z, norm);
                                uint32_t x1 = x + 1 < size[0] ? x + 1 : x;
                                uint32_t y1 = y + 1 < size[1] ? y + 1 : y;
                                uint32_t z1 = z + 1 < size[2] ? z + 1 : z;
                                float e[3] = {fabsf(val(v, t, sy, sz, x1, y, z, norm) - f),
                                              fabsf(val(v, t, sy, sz, x, y1, z, norm) - f),
                                              fabsf(val(v, t, sy, sz, x, y, z1, norm) - f)};
                                if (x1 == x)
                                    e[0] = 0.0f;
                                mn = f < mn ? f : mn;
                                mx = f > mx ? f : mx;
                                for (int a = 0; a < 3; a++)
                                    d[a] = e[a] > d[a] ? e[a] : d[a];
                            }
                    size_t i = ((size_t)bz * s.dims[1] + by) * s.dims[0] + bx;
                    bool ok = s.mm[2 * i] == mn && s.mm[2 * i + 1] == mx;
                    for (int a = 0; a < 3; a++)
                        ok = ok && s.lip[4 * i + a] == d[a] * 1.0001f + FLT_MIN;
                    bad += !ok;
                    n++;
                }
    }
    tap_ok(n > 0 && bad == 0,
           "bounds %s B %u: min, max and lip of %zu blocks as defined (%zu differ)",
           rtp_voxel_name(t), B, n, bad);
    rtp_skip_free(&s);
    free(v);
}

/* Two isovalues: BELOW under the lower, ABOVE over the higher, BETWEEN
 * strictly inside, ACTIVE where either may lie; three: no BETWEEN. */
static void check2(struct rtp_skip *s, const float *iso, uint32_t niso, const char *what)
{
    size_t n = (size_t)s->dims[0] * s->dims[1] * s->dims[2], bad = 0, nb = 0;
    if (!tap_ok(rtp_skip_classify_n(s, iso, niso) == 0, "%s: classified", what))
        return;
    for (size_t i = 0; i < n; i++) {
        unsigned cls = s->cells[i] & 3u;
        float mn = s->mm[2 * i], mx = s->mm[2 * i + 1], lo = iso[0], hi = iso[niso - 1];
        bool holds = false; /* some isovalue in [mn, mx] */
        for (uint32_t j = 0; j < niso; j++)
            holds = holds || (mn <= iso[j] && iso[j] <= mx);
        nb += cls == RTP_SKIP_BETWEEN;
        bad += (cls == RTP_SKIP_BELOW && !(mx < lo)) || (cls == RTP_SKIP_ABOVE && !(mn > hi)) ||
               (cls == RTP_SKIP_BETWEEN && (niso != 2 || !(mn > lo && mx < hi))) ||
               (cls != RTP_SKIP_ACTIVE && holds);
    }
    tap_ok(bad == 0 && (niso != 2 || nb > 0),
           "%s: no block holding an isovalue is skipped (%zu bad, %zu between)", what, bad, nb);
}

/* One run of buf: its first block, face and length */
static bool run_is(const uint32_t *buf, size_t q, size_t blk, uint32_t f, uint32_t len)
{
    return buf[2 * q] == ((uint32_t)blk << 3 | f) && buf[2 * q + 1] == len;
}

/* rtp_rc_runs on a 4 x 3 x 2 grid: y and z faces merge along x within a
 * row, x faces along y within a column of a slice, and nothing else */
static void runs(void)
{
    struct rtp_rc *rc = calloc(1, sizeof *rc);
    uint32_t *buf = NULL;
    size_t cap = 0;
    const uint32_t dims[3] = {4, 3, 2};
    struct rtp_rc_runs m;
    if (!rc || rtp_rc_runs_begin(rc, &m, &buf, &cap, dims)) {
        tap_ok(false, "runs: begun");
        free(rc);
        return;
    }
#define ADD(x, y, z, f) rtp_rc_runs_add(&m, ((size_t)(z)*3 + (y)) * 4 + (x), x, y, z, f)
    bool ok = true;
    /* row (y 0, z 0): -y faces of x 0, 1, 2 (one run), then x 3 has none */
    for (int x = 0; x < 3; x++)
        ok = ok && ADD(x, 0, 0, 2) == 0;
    /* row (y 1, z 0): +z faces of x 0 and x 2 (a gap: two runs) */
    ok = ok && ADD(0, 1, 0, 5) == 0 && ADD(2, 1, 0, 5) == 0;
    /* -y of x 3 at row y 1 and of x 0 at row y 2: adjacent indices, other rows */
    ok = ok && ADD(3, 1, 0, 2) == 0 && ADD(0, 2, 0, 2) == 0;
    /* -x faces of column x 1 in rows y 0..2 of slice z 0, then row y 0 of slice z 1 */
    for (int y = 0; y < 3; y++)
        ok = ok && ADD(1, y, 0, 0) == 0;
    ok = ok && ADD(1, 0, 1, 0) == 0;
    /* +x faces of column 1 at rows 0 and 2 (a gap) */
    ok = ok && ADD(1, 0, 1, 1) == 0 && ADD(1, 2, 1, 1) == 0;
    tap_ok(ok && rtp_rc_runs_add(&m, 0, 0, 0, 0, 6) == RTP_EINVAL,
           "runs: faces added, face 6 refused");
    /* in the order each run began */
    tap_ok(m.n == 9, "runs: 9 runs of 13 faces (%zu)", m.n);
    tap_ok(run_is(buf, 0, 0, 2, 3), "runs: the -y faces of a row are one run of 3");
    tap_ok(run_is(buf, 1, 4, 5, 1) && run_is(buf, 2, 6, 5, 1), "runs: a gap in x splits a run");
    tap_ok(run_is(buf, 3, 7, 2, 1) && run_is(buf, 4, 8, 2, 1),
           "runs: the end of one row and the start of the next stay apart");
    /* the -x run of column 1 began at (1, 0, 0) = block 1, after the -y run of row 2 */
    bool col = false;
    for (size_t q = 0; q < m.n; q++)
        col = col || run_is(buf, q, 1, 0, 3);
    tap_ok(col, "runs: the -x faces of a column of a slice are one run of 3");
    tap_ok(m.n >= 3 && run_is(buf, m.n - 3, 13, 0, 1) && run_is(buf, m.n - 2, 13, 1, 1) &&
               run_is(buf, m.n - 1, 21, 1, 1),
           "runs: a new slice and a gap in y start new runs");
    tap_ok(cap % (RTP_RC_QUAD_W * 2 * sizeof(uint32_t)) == 0 && cap > 0,
           "runs: the buffer holds whole rows of the quad texture (%zu bytes)", cap);
    /* more runs than a row: -z faces of alternate blocks of a long grid */
    const uint32_t long_dims[3] = {3 * RTP_RC_QUAD_W, 1, 1};
    ok = rtp_rc_runs_begin(rc, &m, &buf, &cap, long_dims) == 0;
    for (size_t x = 0; ok && x < long_dims[0]; x += 2)
        ok = rtp_rc_runs_add(&m, x, x, 0, 0, 4) == 0;
    tap_ok(ok && m.n == long_dims[0] / 2 && cap >= 2 * RTP_RC_QUAD_W * 2 * sizeof(uint32_t) &&
               cap % (RTP_RC_QUAD_W * 2 * sizeof(uint32_t)) == 0 &&
               run_is(buf, m.n - 1, long_dims[0] - 2, 4, 1),
           "runs: %zu runs grow the buffer in whole rows (%zu bytes)", m.n, cap);
#undef ADD
    free(buf);
    free(rc->run_col);
    free(rc);
}

int main(void)
{
    runs();
    const uint32_t odd[3] = {23, 17, 13}, thin[3] = {9, 1, 5};
    check_bounds(RTP_VOXEL_U8, odd, 3, 1);
    check_bounds(RTP_VOXEL_U16, odd, 3, 2);
    check_bounds(RTP_VOXEL_F32, odd, 3, 3);
    check_bounds(RTP_VOXEL_U16, odd, 1, 4);
    check_bounds(RTP_VOXEL_U8, odd, 2, 5);
    check_bounds(RTP_VOXEL_F32, odd, 4, 6);
    check_bounds(RTP_VOXEL_U16, thin, 3, 7);

    const uint32_t size[3] = {61, 47, 38};
    size_t n = (size_t)size[0] * size[1] * size[2];
    uint8_t *v = malloc(n);
    struct rtp_skip s;
    memset(&s, 0, sizeof s);
    if (!v)
        return tap_ok(false, "memory"), 1;
    /* a smooth blob with a little noise: a few active shells */
    srand(7);
    for (uint32_t z = 0; z < size[2]; z++)
        for (uint32_t y = 0; y < size[1]; y++)
            for (uint32_t x = 0; x < size[0]; x++) {
                double dx = x - 20.0, dy = y - 25.0, dz = z - 18.0;
                double r2 = dx * dx + dy * dy + dz * dz;
                int val = (int)(255.0 * 100.0 / (100.0 + r2)) + rand() % 3;
                v[(size_t)(z * size[1] + y) * size[0] + x] = (uint8_t)(val > 255 ? 255 : val);
            }
    tap_ok(rtp_skip_build(&s, v, RTP_VOXEL_U8, size[0], (size_t)size[0] * size[1], size, 3,
                          1.0f / 255.0f) == 0,
           "grid built");
    check(&s, 0.5f, "block 3, iso 0.5");
    check(&s, 0.05f, "block 3, iso 0.05 (far shell)");
    check(&s, 0.98f, "block 3, iso 0.98 (small core)");
    check2(&s, (const float[]){0.05f, 0.5f}, 2, "block 3, isos 0.05 and 0.5");
    check2(&s, (const float[]){0.05f, 0.3f, 0.5f}, 3, "block 3, isos 0.05, 0.3, 0.5");
    rtp_skip_free(&s);
    tap_ok(rtp_skip_build(&s, v, RTP_VOXEL_U8, size[0], (size_t)size[0] * size[1], size, 2,
                          1.0f / 255.0f) == 0,
           "grid built, block 2");
    check(&s, 0.3f, "block 2, iso 0.3");
    rtp_skip_free(&s);
    free(v);
    return tap_done();
}
