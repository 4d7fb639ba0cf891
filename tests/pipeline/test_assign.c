/* test-pipeline-assign: the driver's assignment tables — tiles cover the image once,
 * bricks partition the region once (origin offsets, non-cubic sizes,
 * anisotropic spacing), ranks 0..n-1, sizes balanced; too many parts for a
 * tiny image or region is an error naming the sizes; the cost-balanced kd
 * split (rtp_driver_kd, rtp_driver_map_update): a partition for any n and
 * image, the 2x2 grid for 4 without a measurement or on a symmetric
 * picture, degenerate maps, the map's bookkeeping, damping, convergence on
 * a synthetic picture within 3 frames without oscillation, reassignment;
 * the object-space brick split (rtp_driver_bricks_kd, rtp_driver_vmap_*):
 * without map and view the plain bisection, a partition for any n, slabs
 * across an orbit's axis, no cut along a view, planes that divide the
 * map's cost, hysteresis of axis and plane, the map's bookkeeping and the
 * hits of a synthetic picture landing in their bins. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tests/tap.h"
#include "viewer/driver.h"

static void tiles(uint32_t w, uint32_t h)
{
    bool cover = true, ranks = true, shape = true;
    uint8_t *seen = malloc((size_t)w * h);
    for (uint32_t n = 1; n <= 16; n++) {
        struct rtp_assign a[16];
        struct rtp_diag d = {{0}};
        if (rtp_driver_tiles(n, w, h, a, &d)) {
            cover = false;
            continue;
        }
        memset(seen, 0, (size_t)w * h);
        uint64_t amin = UINT64_MAX, amax = 0;
        for (uint32_t i = 0; i < n; i++) {
            if (a[i].rank != i)
                ranks = false;
            uint64_t area = (uint64_t)a[i].box[2] * a[i].box[3];
            amin = area < amin ? area : amin;
            amax = area > amax ? area : amax;
            for (uint32_t y = a[i].box[1]; y < a[i].box[1] + a[i].box[3] && y < h; y++)
                for (uint32_t x = a[i].box[0]; x < a[i].box[0] + a[i].box[2] && x < w; x++)
                    seen[(size_t)y * w + x]++;
        }
        for (size_t p = 0; p < (size_t)w * h; p++)
            if (seen[p] != 1)
                cover = false;
        if (amax > 2 * amin + 2 * (w + h))
            shape = false;
    }
    free(seen);
    tap_ok(cover, "tiles %ux%u, n = 1..16: every pixel in exactly one tile", w, h);
    tap_ok(ranks, "tiles %ux%u: ranks 0..n-1 in order", w, h);
    tap_ok(shape, "tiles %ux%u: the largest tile at most about twice the smallest", w, h);
}

static void bricks(const uint32_t o[3], const uint32_t s[3], const float sp[3])
{
    bool part = true, ranks = true, bal = true;
    uint64_t vol = (uint64_t)s[0] * s[1] * s[2];
    uint8_t *seen = malloc(vol);
    for (uint32_t n = 1; n <= 16; n++) {
        struct rtp_assign a[16];
        struct rtp_diag d = {{0}};
        if (rtp_driver_bricks(n, o, s, sp, a, &d)) {
            part = false;
            continue;
        }
        memset(seen, 0, vol);
        uint64_t vmin = UINT64_MAX, vmax = 0;
        for (uint32_t i = 0; i < n; i++) {
            const uint32_t *b = a[i].box;
            if (a[i].rank != i)
                ranks = false;
            uint64_t v = (uint64_t)b[3] * b[4] * b[5];
            vmin = v < vmin ? v : vmin;
            vmax = v > vmax ? v : vmax;
            for (uint32_t z = b[2]; z < b[2] + b[5]; z++)
                for (uint32_t y = b[1]; y < b[1] + b[4]; y++)
                    for (uint32_t x = b[0]; x < b[0] + b[3]; x++) {
                        if (x < o[0] || y < o[1] || z < o[2] || x >= o[0] + s[0] ||
                            y >= o[1] + s[1] || z >= o[2] + s[2]) {
                            part = false;
                            continue;
                        }
                        seen[((uint64_t)(z - o[2]) * s[1] + (y - o[1])) * s[0] + (x - o[0])]++;
                    }
        }
        for (uint64_t p = 0; p < vol; p++)
            if (seen[p] != 1)
                part = false;
        if (vmax > vmin * 2 + vmin / 2)
            bal = false;
    }
    free(seen);
    tap_ok(part,
           "bricks of %ux%ux%u at %u,%u,%u spacing %g,%g,%g, n = 1..16: a partition "
           "of the region",
           s[0], s[1], s[2], o[0], o[1], o[2], sp[0], sp[1], sp[2]);
    tap_ok(ranks, "bricks: ranks 0..n-1 in order");
    tap_ok(bal, "bricks: the largest at most 2.5x the smallest");
}

/* Every pixel of w x h in exactly one of the n boxes, tile k rank k. */
static bool partition(const struct rtp_assign *a, uint32_t n, uint32_t w, uint32_t h)
{
    uint8_t *seen = calloc((size_t)w * h, 1);
    bool ok = seen != NULL;
    for (uint32_t k = 0; k < n && ok; k++) {
        const uint32_t *b = a[k].box;
        if (a[k].rank != k || !b[2] || !b[3] || b[0] + b[2] > w || b[1] + b[3] > h)
            ok = false;
        for (uint32_t y = b[1]; ok && y < b[1] + b[3]; y++)
            for (uint32_t x = b[0]; x < b[0] + b[2]; x++)
                seen[(size_t)y * w + x]++;
    }
    for (size_t p = 0; ok && p < (size_t)w * h; p++)
        ok = seen[p] == 1;
    free(seen);
    return ok;
}

/* A synthetic picture: per-pixel cost of a W x H image (a bump off the
 * centre, like a head filling part of the screen, over background), and
 * its summed-area table for the cost of any box. */
enum { W = 256, H = 192, B = RTP_DRIVER_MAP_BINS };
static double sat[(H + 1) * (W + 1)];

static void picture(double cx, double cy, double r)
{
    for (uint32_t y = 0; y <= H; y++)
        for (uint32_t x = 0; x <= W; x++) {
            double v = 0;
            if (x && y) {
                double dx = (x - 0.5 - cx) / r, dy = (y - 0.5 - cy) / r;
                v = 0.05 + exp(-(dx * dx + dy * dy));
                v += sat[(y - 1) * (W + 1) + x] + sat[y * (W + 1) + x - 1] -
                     sat[(y - 1) * (W + 1) + x - 1];
            }
            sat[y * (W + 1) + x] = v;
        }
}
static double box_cost(const uint32_t *b)
{
    uint32_t x0 = b[0], y0 = b[1], x1 = b[0] + b[2], y1 = b[1] + b[3];
    return sat[y1 * (W + 1) + x1] - sat[y0 * (W + 1) + x1] - sat[y1 * (W + 1) + x0] +
           sat[y0 * (W + 1) + x0];
}

/* The driver's loop on the synthetic picture: measure each tile, fold it
 * into the map, split again (damped toward the last split). *ratio[it]:
 * busiest / mean of frame it; *move[it]: its largest tile-edge move in
 * pixels against the frame before. Starts from map (may be fresh). */
static bool loop(uint32_t n, float *map, int frames, double *ratio, double *move)
{
    struct rtp_assign a[RTP_ASSIGN_MAX], na[RTP_ASSIGN_MAX];
    struct rtp_driver_cut cut[RTP_ASSIGN_MAX], ncut[RTP_ASSIGN_MAX];
    struct rtp_diag d = {{0}};
    float c[RTP_ASSIGN_MAX];
    bool fresh = true;
    for (uint32_t i = 0; i < B * B; i++)
        fresh &= map[i] == 0;
    bool ok = rtp_driver_kd(n, W, H, fresh ? NULL : map, NULL, 0, a, cut, &d) == 0;
    for (int it = 0; it < frames && ok; it++) {
        double mx = 0, tot = 0;
        for (uint32_t k = 0; k < n; k++) {
            c[k] = (float)box_cost(a[k].box);
            tot += c[k];
            mx = c[k] > mx ? c[k] : mx;
        }
        ratio[it] = mx / (tot / n);
        ok &= rtp_driver_map_update(map, W, H, a, c, n, &d) == 0;
        ok &= rtp_driver_kd(n, W, H, map, cut, RTP_DRIVER_DAMPING, na, ncut, &d) == 0;
        ok &= partition(na, n, W, H);
        double mv = 0;
        for (uint32_t k = 0; k < n; k++)
            for (int e = 0; e < 4; e++)
                mv = fmax(mv, fabs((double)na[k].box[e] - a[k].box[e]));
        move[it] = mv;
        memcpy(a, na, sizeof a);
        memcpy(cut, ncut, sizeof cut);
    }
    return ok;
}

static void kd(void)
{
    struct rtp_assign a[RTP_ASSIGN_MAX], b2[RTP_ASSIGN_MAX];
    struct rtp_driver_cut cuts[RTP_ASSIGN_MAX];
    struct rtp_diag d = {{0}};
    static float map[B * B], zero[B * B];
    bool ok = true;

    /* no measurement: a partition for every n on odd and tiny images */
    const uint32_t sz[][2] = {{128, 128}, {800, 600}, {17, 9}, {1, 40}, {300, 2}};
    for (uint32_t s = 0; s < 5; s++) {
        uint32_t w = sz[s][0], h = sz[s][1], top = w > h ? w : h;
        for (uint32_t n = 1; n <= 16 && n <= top; n++)
            ok &= rtp_driver_kd(n, w, h, NULL, NULL, 0, a, cuts, &d) == 0 && partition(a, n, w, h);
    }
    tap_ok(ok, "kd, no measurement: tiles partition 128x128, 800x600, 17x9, 1x40, 300x2 "
               "exactly, one per rank, n = 1..16");

    /* n = 4 starts as the 2x2 grid; a map of zeros is no measurement */
    ok = rtp_driver_kd(4, 512, 512, NULL, NULL, 0, a, NULL, &d) == 0;
    for (uint32_t k = 0; k < 4; k++)
        ok &= a[k].box[2] == 256 && a[k].box[3] == 256;
    ok &= rtp_driver_kd(4, 512, 512, zero, NULL, 0, b2, NULL, &d) == 0 &&
          !memcmp(a, b2, 4 * sizeof a[0]);
    tap_ok(ok, "kd, 4 tiles of 512x512 without a measurement (or a map of zeros): the 2x2 grid");

    /* any n up to RTP_ASSIGN_MAX, with a skewed map: all cost in one bin,
     * NaN and negative bins counting as 0 */
    for (uint32_t i = 0; i < B * B; i++)
        map[i] = i % 7 == 0 ? NAN : i % 5 == 0 ? -3.0f : 0;
    map[B * 10 + 50] = 1000;
    ok = true;
    for (uint32_t n = 1; n <= RTP_ASSIGN_MAX; n++)
        ok &=
            rtp_driver_kd(n, 512, 384, map, NULL, 0, a, NULL, &d) == 0 && partition(a, n, 512, 384);
    tap_ok(ok,
           "kd, n = 1..%u of 512x384, all cost in one bin, NaN and negative bins: a "
           "partition, no tile empty",
           RTP_ASSIGN_MAX);
    ok = rtp_driver_kd(2, 512, 384, map, NULL, 0, a, NULL, &d) == 0 && a[0].box[2] > 16 &&
         a[1].box[2] > 16;
    tap_ok(ok,
           "kd, all cost in one bin: the background floor keeps both of 2 tiles wide "
           "(%u and %u px)",
           a[0].box[2], a[1].box[2]);

    int rc = rtp_driver_kd(5, 4, 3, NULL, NULL, 0, a, NULL, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "4x3"), "5 tiles of 4x3: %s", d.msg);
    rc = rtp_driver_kd(0, 64, 64, NULL, NULL, 0, a, NULL, &d);
    tap_ok(rc == RTP_EINVAL, "0 tiles: %s", d.msg);
    rc = rtp_driver_kd(RTP_ASSIGN_MAX + 1, 1024, 1024, NULL, NULL, 0, a, NULL, &d);
    tap_ok(rc == RTP_EINVAL, "%u tiles: %s", RTP_ASSIGN_MAX + 1, d.msg);

    /* the map: a tile's bins add up to its cost; bins that held nothing
     * share it evenly; bins keep their shape inside a tile */
    memset(map, 0, sizeof map);
    struct rtp_assign t2[2] = {{.rank = 0, .box = {0, 0, 32, 64}},
                               {.rank = 1, .box = {32, 0, 32, 64}}};
    const float c2[2] = {8 * 64, 2 * 64};
    ok = rtp_driver_map_update(map, 64, 64, t2, c2, 2, &d) == 0;
    double left = 0, right = 0;
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t i = 0; i < B; i++)
            *(i < B / 2 ? &left : &right) += map[j * B + i];
    ok &= fabs(left - 512) < 1e-2 && fabs(right - 128) < 1e-2 && map[5] == map[6];
    /* then one tile over all: the 4:1 shape stays, scaled to its cost */
    struct rtp_assign t1 = {.rank = 0, .box = {0, 0, 64, 64}};
    const float c1 = 100;
    ok &= rtp_driver_map_update(map, 64, 64, &t1, &c1, 1, &d) == 0;
    ok &= fabsf(map[0] - 4 * map[B - 1]) < 1e-4f && fabsf(map[0] * B * B / 2 * 1.25f - 100) < 1e-2f;
    tap_ok(ok, "map: 8:2 over halves, then 100 over the whole: halves hold 4:1 of 100 (%g %g)",
           (double)map[0], (double)map[B - 1]);
    struct rtp_assign bad = {.rank = 3, .box = {60, 0, 10, 64}};
    rc = rtp_driver_map_update(map, 64, 64, &bad, &c1, 1, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "rank 3") && strstr(d.msg, "64x64"),
           "a tile outside the image: %s", d.msg);

    /* the model: a hit pixel counts hit_cost, any other 1; rescaled to
     * one tile's cost it keeps that shape */
    {
        enum { MW = 128, MH = 64 };
        static float depth[MW * MH];
        for (uint32_t y = 0; y < MH; y++)
            for (uint32_t x = 0; x < MW; x++)
                depth[y * MW + x] = x < MW / 4 && y < MH / 2 ? 5.0f : INFINITY;
        rtp_driver_map_model((const uint8_t *)depth, MW, MH, 10, map);
        /* a bin is 2 x 1 pixels */
        ok = map[0] == 20 && map[B / 4 - 1] == 20 && map[B / 4] == 2 && map[B * (B / 2)] == 2;
        struct rtp_assign all = {.rank = 0, .box = {0, 0, MW, MH}};
        const float c = 1000; /* 1/8 of the pixels at 10x: 10/17 of the cost */
        ok &= rtp_driver_map_update(map, MW, MH, &all, &c, 1, &d) == 0;
        double hit = 0;
        for (uint32_t j = 0; j < B / 2; j++)
            for (uint32_t i = 0; i < B / 4; i++)
                hit += map[j * B + i];
        ok &= fabs(hit - 1000.0 * 10 / 17) < 0.05;
        tap_ok(ok,
               "model: hits 10x the other pixels; rescaled, the hit quarter holds %.1f of "
               "1000 (want %.1f)",
               hit, 1000.0 * 10 / 17);
    }

    /* damping: a cut moves (1 - damping) of the way to its target */
    memset(map, 0, sizeof map);
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t i = 0; i < B / 2; i++)
            map[j * B + i] = 3; /* left half 3x the cost of ... */
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t i = B / 2; i < B; i++)
            map[j * B + i] = 1; /* ... the right */
    const struct rtp_driver_cut half = {0.5f, 0};
    struct rtp_assign full[2], damped[2];
    rtp_driver_kd(2, 640, 480, map, NULL, 0, full, NULL, &d);
    rtp_driver_kd(2, 640, 480, map, &half, 0.3f, damped, NULL, &d);
    double moved = 320.0 - damped[0].box[2], want = 320.0 - full[0].box[2];
    tap_ok(want > 50 && fabs(moved - 0.7 * want) <= 1,
           "damping 0.3 moves the cut %.0f of %.0f pixels (want 0.7 of it)", moved, want);

    /* closed loop on the synthetic picture: busiest / mean within 10 %
     * from the 3rd frame on, the moves shrink and settle */
    const uint32_t ns[] = {2, 3, 4, 5, 8, 16};
    picture(W * 0.6, H * 0.45, W * 0.2);
    for (uint32_t q = 0; q < sizeof ns / sizeof ns[0]; q++) {
        uint32_t n = ns[q];
        double ratio[12], move[12], worst = 0, late = 0;
        int from = n < 16 ? 2 : 3; /* more levels of cuts to settle */
        memset(map, 0, sizeof map);
        ok = loop(n, map, 12, ratio, move);
        for (int it = from; it < 12; it++)
            worst = fmax(worst, ratio[it]);
        for (int it = 6; it < 12; it++)
            late = fmax(late, move[it]);
        tap_ok(ok && worst <= 1.10,
               "closed loop, %u tiles: busiest / mean %.3f from frame %d on "
               "(<= 1.10; frame 0: %.3f)",
               n, worst, from, ratio[0]);
        tap_ok(ok && late <= 2,
               "closed loop, %u tiles: no oscillation (from the 7th frame on "
               "tile edges move at most %.0f px, want <= 2)",
               n, late);
        if (n == 4) {
            /* a rank leaves: the map is in image space, so the first split
             * for 3 ranks is near balance already, from equal tiles it would
             * be 1.58 (above); and one comes back */
            double r3[4] = {0}, m3[4], r4[4] = {0}, m4[4];
            ok = loop(3, map, 4, r3, m3) && loop(4, map, 4, r4, m4);
            tap_ok(ok && r3[0] <= 1.20 && r4[0] <= 1.20 && r3[1] <= 1.10 && r4[1] <= 1.10,
                   "reassignment 4 -> 3 -> 4 ranks: busiest / mean of the first two frames after "
                   "each %.3f %.3f, %.3f %.3f (<= 1.20, then <= 1.10)",
                   r3[0], r3[1], r4[0], r4[1]);
        }
    }

    /* a symmetric picture: 4 tiles stay the 2x2 grid */
    picture(W * 0.5, H * 0.5, W * 0.2);
    memset(map, 0, sizeof map);
    double ratio[10], move[10];
    ok = loop(4, map, 10, ratio, move);
    ok &= rtp_driver_kd(4, W, H, map, NULL, 0, a, NULL, &d) == 0;
    for (uint32_t k = 0; k < 4; k++)
        ok &= abs((int)a[k].box[2] - W / 2) <= 1 && abs((int)a[k].box[3] - H / 2) <= 1;
    tap_ok(ok, "a symmetric picture: 4 tiles stay the 2x2 grid (tile 0 %ux%u)", a[0].box[2],
           a[0].box[3]);
}

/* ---- object space ------------------------------------------------------- */

enum { VB = RTP_DRIVER_VMAP_BINS };

/* Every voxel of the region in exactly one of the n boxes, brick k rank k. */
static bool bpartition(const struct rtp_assign *a, uint32_t n, const uint32_t o[3],
                       const uint32_t s[3])
{
    uint64_t vol = (uint64_t)s[0] * s[1] * s[2];
    uint8_t *seen = calloc(vol, 1);
    bool ok = seen != NULL;
    for (uint32_t k = 0; k < n && ok; k++) {
        const uint32_t *b = a[k].box;
        ok = a[k].rank == k;
        for (int i = 0; i < 3 && ok; i++)
            ok = b[3 + i] && b[i] >= o[i] && b[i] + b[3 + i] <= o[i] + s[i];
        for (uint32_t z = b[2]; ok && z < b[2] + b[5]; z++)
            for (uint32_t y = b[1]; y < b[1] + b[4]; y++)
                for (uint32_t x = b[0]; x < b[0] + b[3]; x++)
                    seen[((uint64_t)(z - o[2]) * s[1] + (y - o[1])) * s[0] + (x - o[0])]++;
    }
    for (uint64_t p = 0; ok && p < vol; p++)
        ok = seen[p] == 1;
    free(seen);
    return ok;
}

/* The map's cost of a voxel box, bins uniform inside (as the driver's). */
static double vbox_cost(const float *map, const uint32_t vs[3], const uint32_t *b)
{
    double sum = 0;
    for (uint32_t k = 0; k < VB; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++) {
                uint32_t ijk[3] = {i, j, k};
                double w = 1;
                for (int a = 0; a < 3 && w > 0; a++) {
                    double lo = (double)vs[a] * ijk[a] / VB, hi = (double)vs[a] * (ijk[a] + 1) / VB;
                    double l = fmax(lo, b[a]), h = fmin(hi, (double)b[a] + b[3 + a]);
                    w *= h > l ? (h - l) / (hi - lo) : 0;
                }
                sum += w * map[((size_t)k * VB + j) * VB + i];
            }
    return sum;
}

static void bricks_kd(void)
{
    struct rtp_assign a[RTP_ASSIGN_MAX], b[RTP_ASSIGN_MAX];
    struct rtp_driver_bcut cuts[RTP_ASSIGN_MAX], cuts2[RTP_ASSIGN_MAX];
    struct rtp_diag d = {{0}};
    const float iso[3] = {1, 1, 1}, aniso[3] = {0.5f, 0.5f, 3.0f};
    /* without map and view: rtp_driver_bricks' split, box for box */
    const uint32_t regs[4][6] = {
        {0, 0, 0, 64, 64, 64}, {0, 0, 0, 64, 48, 40}, {10, 5, 3, 40, 30, 20}, {0, 0, 0, 9, 5, 3}};
    bool same = true;
    for (int r = 0; r < 4; r++)
        for (uint32_t n = 1; n <= 16; n++) {
            const float *sp = r == 2 ? aniso : iso;
            int r1 = rtp_driver_bricks(n, regs[r], regs[r] + 3, sp, a, &d);
            int r2 = rtp_driver_bricks_kd(n, regs[r], regs[r] + 3, sp, NULL, NULL, NULL, NULL, b,
                                          NULL, &d);
            if (r1 != r2 || (!r1 && memcmp(a, b, n * sizeof a[0]) != 0))
                same = false;
        }
    tap_ok(same, "bricks_kd without map or view: rtp_driver_bricks' bricks for 4 regions, "
                 "n = 1..16");

    /* a partition for any n, view and map, prev or not */
    float *map = malloc((size_t)VB * VB * VB * sizeof *map);
    const uint32_t vs[3] = {96, 80, 72};
    srand(7);
    for (size_t i = 0; i < (size_t)VB * VB * VB; i++)
        map[i] = (float)(rand() % 100) * (rand() % 4 == 0);
    bool part = true;
    uint32_t nbad = 0;
    for (uint32_t n = 1; n <= 64 && part; n++)
        for (int t = 0; t < 3; t++) {
            uint32_t o[3] = {(uint32_t)(rand() % 8), (uint32_t)(rand() % 8),
                             (uint32_t)(rand() % 8)};
            uint32_t s[3] = {vs[0] - o[0] - (uint32_t)(rand() % 8),
                             vs[1] - o[1] - (uint32_t)(rand() % 8),
                             vs[2] - o[2] - (uint32_t)(rand() % 8)};
            float v[3] = {(float)(rand() % 100) / 100, (float)(rand() % 100) / 100,
                          (float)(rand() % 100) / 100};
            int rc = rtp_driver_bricks_kd(n, o, s, aniso, vs, t ? map : NULL, v, NULL, a, cuts, &d);
            if (rc || !bpartition(a, n, o, s)) {
                part = false;
                nbad = n;
                break;
            }
            rc = rtp_driver_bricks_kd(n, o, s, aniso, vs, map, v, cuts, b, NULL, &d);
            if (rc || !bpartition(b, n, o, s)) {
                part = false;
                nbad = n;
            }
        }
    tap_ok(part,
           "bricks_kd: a partition of random regions for n = 1..64, any view, with and "
           "without map and prev (first bad n %u)",
           nbad);

    /* an orbit around z (every view sees z at 0.22, x and y up to 0.98):
     * slabs across z, 32 and 16 voxels thick */
    const uint32_t o0[3] = {0, 0, 0}, head[3] = {256, 256, 128};
    const float orbit[3] = {0.98f, 0.98f, 0.22f};
    bool slabs = true;
    for (uint32_t n = 2; n <= 8; n *= 2) {
        rtp_driver_bricks_kd(n, o0, head, iso, head, NULL, orbit, NULL, a, NULL, &d);
        for (uint32_t k = 0; k < n; k++)
            slabs &= a[k].box[3] == 256 && a[k].box[4] == 256 && a[k].box[5] == 128 / n;
    }
    tap_ok(slabs, "an orbit around z: 2, 4 and 8 slabs across z of 64, 32, 16 voxels");
    /* looking down z: no cut across z */
    const float down[3] = {0.05f, 0.1f, 0.99f};
    rtp_driver_bricks_kd(4, o0, head, iso, head, NULL, down, NULL, a, NULL, &d);
    bool noz = true;
    for (uint32_t k = 0; k < 4; k++)
        noz &= a[k].box[5] == 128;
    tap_ok(noz, "looking down z: 4 bricks, none cut across z (brick 0 %ux%ux%u)", a[0].box[3],
           a[0].box[4], a[0].box[5]);
    /* slabs stop at 8 voxels: 32 bricks of an orbit around z of 64^3 */
    const uint32_t c64[3] = {64, 64, 64};
    rtp_driver_bricks_kd(32, o0, c64, iso, c64, NULL, orbit, NULL, a, NULL, &d);
    uint32_t zmin = 64;
    for (uint32_t k = 0; k < 32; k++)
        zmin = a[k].box[5] < zmin ? a[k].box[5] : zmin;
    tap_ok(zmin >= 8 && bpartition(a, 32, o0, c64),
           "32 bricks of 64^3 around z: a partition, no slab under 8 voxels (thinnest %u)", zmin);
    /* 5 bricks of 64^3 around z with all the cost in its top eighth: the
     * planes crowd there, and each side keeps 8 voxels per brick, so every
     * brick is still a slab */
    for (size_t i = 0; i < (size_t)VB * VB * VB; i++)
        map[i] = i >= (size_t)VB * VB * (VB - VB / 8) ? 1.0f : 0.0f;
    rtp_driver_bricks_kd(5, o0, c64, iso, c64, map, orbit, NULL, a, NULL, &d);
    bool allslab = bpartition(a, 5, o0, c64);
    for (uint32_t k = 0; k < 5; k++)
        allslab &= a[k].box[3] == 64 && a[k].box[4] == 64 && a[k].box[5] >= 8;
    tap_ok(allslab,
           "5 bricks of 64^3 around z, the cost in the top eighth: 5 slabs of 8 voxels "
           "or more (the last at z %u)",
           a[4].box[2]);

    /* planes divide the map's cost: all of it in the lower half of z,
     * growing upward */
    memset(map, 0, (size_t)VB * VB * VB * sizeof *map);
    for (uint32_t k = 0; k < VB / 2; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++)
                map[((size_t)k * VB + j) * VB + i] = 1.0f + (float)k;
    rtp_driver_bricks_kd(4, o0, head, iso, head, map, orbit, NULL, a, cuts, &d);
    double c[4], mean = 0, mx = 0;
    for (uint32_t k = 0; k < 4; k++) {
        c[k] = vbox_cost(map, head, a[k].box);
        mean += c[k] / 4;
    }
    for (uint32_t k = 0; k < 4; k++)
        mx = fmax(mx, c[k] / mean);
    /* the 2 % floor gives the upper two thirds some cost: the top slab is
     * the big empty one */
    tap_ok(mx < 1.08 && a[3].box[5] > 64,
           "cost in the lower half of z: 4 slabs within 8 %% of the mean cost (busiest %.3f), "
           "the top one %u voxels thick",
           mx, a[3].box[5]);
    /* hysteresis: the same map again keeps every cut; a map that moved by
     * 5 % keeps them too; the cost moved to the top third moves them */
    rtp_driver_bricks_kd(4, o0, head, iso, head, map, orbit, cuts, b, cuts2, &d);
    bool samecuts = true;
    for (int k = 0; k < 3; k++)
        samecuts &= cuts[k].at == cuts2[k].at && cuts[k].axis == cuts2[k].axis;
    tap_ok(!memcmp(a, b, 4 * sizeof a[0]) && samecuts,
           "the same map with its split as prev: the same bricks");
    for (uint32_t k = 0; k < VB / 2; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++)
                map[((size_t)k * VB + j) * VB + i] *= k < 4 ? 1.05f : 1.0f;
    rtp_driver_bricks_kd(4, o0, head, iso, head, map, orbit, cuts, b, NULL, &d);
    tap_ok(!memcmp(a, b, 4 * sizeof a[0]), "the lowest bins 5 %% dearer: the planes stay");
    float *top = calloc((size_t)VB * VB * VB, sizeof *top);
    for (uint32_t k = 2 * VB / 3; k < VB; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++)
                top[((size_t)k * VB + j) * VB + i] = 1.0f;
    rtp_driver_bricks_kd(4, o0, head, iso, head, top, orbit, cuts, b, NULL, &d);
    tap_ok(!memcmp(a, b, 4 * sizeof a[0]),
           "the cost moved to the top third right after the planes moved: they hold");
    for (int k = 0; k < 3; k++)
        cuts[k].age = 2;
    rtp_driver_bricks_kd(4, o0, head, iso, head, top, orbit, cuts, b, cuts2, &d);
    tap_ok(cuts2[0].at > 85 && cuts2[0].age == 0 && cuts2[1].at != cuts[1].at && cuts2[1].age == 0,
           "... 2 splits later the planes follow in one split: the root (at z %u) and the one "
           "below it (at z %u, from %u)",
           cuts2[0].at, cuts2[1].at, cuts[1].at);
    struct rtp_driver_bcut cuts3[RTP_ASSIGN_MAX];
    memset(top, 0, (size_t)VB * VB * VB * sizeof *top);
    for (uint32_t k = 0; k < VB / 3; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++)
                top[((size_t)k * VB + j) * VB + i] = 1.0f;
    rtp_driver_bricks_kd(4, o0, head, iso, head, top, orbit, cuts2, b, cuts3, &d);
    bool held = true;
    for (int k = 0; k < 3; k++)
        held &= cuts3[k].at == cuts2[k].at;
    for (int k = 0; k < 3; k++)
        cuts2[k].age = 2;
    rtp_driver_bricks_kd(4, o0, head, iso, head, top, orbit, cuts2, b, cuts3, &d);
    tap_ok(held && cuts3[0].at < cuts2[0].at,
           "... the cost back in the lowest third: the next split holds every plane, and 2 "
           "later the root follows (at z %u, from %u)",
           cuts3[0].at, cuts2[0].at);
    /* a plane along the views does not follow the map: looking along x
     * (x is seen at 0.98) with an orbit's tilt, the cost in low x */
    memset(top, 0, (size_t)VB * VB * VB * sizeof *top);
    for (uint32_t k = 0; k < VB; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < 4; i++)
                top[((size_t)k * VB + j) * VB + i] = 1.0f;
    const float alongx[3] = {0.98f, 0.6f, 0.6f};
    const uint32_t wide[3] = {256, 64, 64};
    rtp_driver_bricks_kd(2, o0, wide, iso, wide, top, alongx, NULL, a, NULL, &d);
    tap_ok(a[0].box[3] == 128 && a[1].box[0] == 128,
           "a cut along the views (x at 0.98) halves the voxels, whatever the map (cut at %u)",
           a[1].box[0]);

    /* the last split's cut stays while it still divides the map's cost,
     * even where the views now favour another axis: a 128^3 cube, cut
     * across z (the only axis looked across), then looked at from above
     * (only x across): uniform cost keeps z at 64; cost in low z moves
     * the cut to x, as a split without prev gives */
    const uint32_t cube[3] = {128, 128, 128};
    const float side[3] = {0.6f, 0.6f, 0.2f}, above[3] = {0.1f, 0.6f, 0.8f};
    for (size_t i = 0; i < (size_t)VB * VB * VB; i++)
        top[i] = 1.0f;
    rtp_driver_bricks_kd(2, o0, cube, iso, cube, top, side, NULL, a, cuts, &d);
    uint8_t kax0 = cuts[0].axis;
    uint32_t kat0 = cuts[0].at;
    cuts[0].age = 2;
    rtp_driver_bricks_kd(2, o0, cube, iso, cube, top, above, cuts, b, cuts2, &d);
    uint8_t kax1 = cuts2[0].axis;
    uint32_t kat1 = cuts2[0].at;
    bool kax_kept = kax1 == kax0 && kat1 == kat0 && !memcmp(a, b, 2 * sizeof a[0]);
    rtp_driver_bricks_kd(2, o0, cube, iso, cube, top, above, NULL, b, cuts3, &d);
    uint8_t fresh = cuts3[0].axis;
    for (uint32_t k = 0; k < VB; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++)
                top[((size_t)k * VB + j) * VB + i] = k < VB / 4 ? 1.0f : 0.0f;
    rtp_driver_bricks_kd(2, o0, cube, iso, cube, top, above, cuts, b, cuts2, &d);
    tap_ok(kax0 == 2 && kat0 == 64 && kax_kept && fresh == 0 && cuts2[0].axis == 0,
           "a cut that still divides the cost stays when the views turn: axis %u at %u, then "
           "%u at %u; without prev axis %u; once the cost is in low z, axis %u",
           kax0, kat0, kax1, kat1, fresh, cuts2[0].axis);

    /* axis hysteresis: the last split's axis stays while the best one is
     * not 30 % better, and goes when it is */
    /* 128x64x128: the planes across x and z are 64 x 128 each, y is seen
     * along (0.98) */
    const float tilt1[3] = {0.30f, 0.98f, 0.40f};
    const uint32_t box[3] = {128, 64, 128};
    rtp_driver_bricks_kd(2, o0, box, iso, box, NULL, tilt1, NULL, a, cuts, &d);
    uint8_t ax0 = cuts[0].axis;
    const float tilt2[3] = {0.36f, 0.98f, 0.33f};
    rtp_driver_bricks_kd(2, o0, box, iso, box, NULL, tilt2, cuts, b, cuts2, &d);
    uint8_t ax1 = cuts2[0].axis;
    rtp_driver_bricks_kd(2, o0, box, iso, box, NULL, tilt2, NULL, b, cuts2, &d);
    uint8_t ax1n = cuts2[0].axis;
    const float tilt3[3] = {0.45f, 0.98f, 0.10f};
    rtp_driver_bricks_kd(2, o0, box, iso, box, NULL, tilt3, cuts, b, cuts2, &d);
    tap_ok(ax0 == 0 && ax1 == 0 && ax1n == 2 && cuts2[0].axis == 2,
           "axis hysteresis: x kept when z is 8 %% better (%u; %u without prev), z taken when "
           "it is 4.5x better (%u)",
           ax1, ax1n, cuts2[0].axis);

    /* the default view (RTP_VIEW_DIR 1, 2, 0.5) of a 512^3 cube: x and z
     * tie in its halves, and the one looked more across (z) wins: 4 slabs */
    const uint32_t c512[3] = {512, 512, 512};
    float dv[3] = {1, 2, 0.5f};
    float dvl = sqrtf(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]);
    for (int k = 0; k < 3; k++)
        dv[k] /= dvl;
    rtp_driver_bricks_kd(4, o0, c512, iso, c512, NULL, dv, NULL, a, cuts, &d);
    bool zs = true;
    for (uint32_t k = 0; k < 4; k++)
        zs &= a[k].box[3] == 512 && a[k].box[4] == 512 && a[k].box[5] == 128;
    tap_ok(zs, "512^3 from the default view: 4 slabs across z (brick 0 %ux%ux%u)", a[0].box[3],
           a[0].box[4], a[0].box[5]);
    /* big bricks (32 Mi voxels) keep their planes whatever the map says,
     * and their axis while it is allowed */
    for (int k = 0; k < 3; k++)
        cuts[k].age = 9;
    rtp_driver_bricks_kd(4, o0, c512, iso, c512, top, dv, cuts, b, NULL, &d);
    bool kept = !memcmp(a, b, 4 * sizeof a[0]);
    const float xbetter[3] = {0.05f, 0.9f, 0.45f};
    rtp_driver_bricks_kd(4, o0, c512, iso, c512, NULL, xbetter, cuts, b, cuts2, &d);
    tap_ok(kept && cuts2[0].axis == 2,
           "512^3 in 4 bricks: the planes stay under a map that would move them, and the axis "
           "where x is 9x better (axis %u)",
           cuts2[0].axis);
    free(top);

    /* the map's bookkeeping: two bricks' bins scaled to their costs, the
     * rest kept; an empty or outside brick is refused naming it */
    for (size_t i = 0; i < (size_t)VB * VB * VB; i++)
        map[i] = 1.0f;
    struct rtp_assign two[2] = {{.rank = 0, .box = {0, 0, 0, 64, 64, 32}},
                                {.rank = 1, .box = {0, 0, 32, 64, 64, 16}}};
    const float cost2[2] = {300.0f, 10.0f};
    int rc = rtp_driver_vmap_update(map, c64, two, cost2, 2, &d);
    const uint32_t rest[6] = {0, 0, 48, 64, 64, 16};
    double c0 = vbox_cost(map, c64, two[0].box), c1 = vbox_cost(map, c64, two[1].box);
    double cr = vbox_cost(map, c64, rest);
    tap_ok(rc == 0 && fabs(c0 - 300) < 1e-2 && fabs(c1 - 10) < 1e-3 &&
               fabs(cr - VB * VB * VB / 4.0) < 1e-2,
           "vmap_update: the bricks' bins add up to 300 and 10, the rest keep %.0f (%.3f %.3f "
           "%.1f)",
           VB * VB * VB / 4.0, c0, c1, cr);
    struct rtp_assign bad = {.rank = 3, .box = {0, 0, 60, 64, 64, 8}};
    rc = rtp_driver_vmap_update(map, c64, &bad, cost2, 1, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "rank 3") && strstr(d.msg, "60+8"),
           "vmap_update: a brick past the volume: %s", d.msg);

    /* the model: a camera on +y looking down -y at the plane y = 11 of a
     * 64^3 volume (inside bin 5, 2 voxels wide); every hit lands there */
    struct rtp_frame_req req = {.width = 32, .height = 32, .fov_deg = 30};
    const float eye[3] = {32, 100, 32}, ctr[3] = {32, 11, 32}, up[3] = {0, 0, 1};
    memcpy(req.eye, eye, sizeof eye);
    memcpy(req.center, ctr, sizeof ctr);
    memcpy(req.up, up, sizeof up);
    uint8_t depth[32 * 32 * 4];
    for (uint32_t y = 0; y < 32; y++)
        for (uint32_t x = 0; x < 32; x++) {
            /* the ray distance to the plane y = 11 */
            double ta = tan(15 * M_PI / 180), nx = 2.0 * (x + 0.5) / 32 - 1,
                   ny = 1 - 2.0 * (y + 0.5) / 32;
            double dl = sqrt(1 + nx * nx * ta * ta + ny * ny * ta * ta);
            float t = (float)(89 * dl);
            if (x == 3)
                t = INFINITY; /* a column of background */
            memcpy(depth + (y * 32 + x) * 4, &t, 4);
        }
    const float sp1[3] = {1, 1, 1};
    rtp_driver_vmap_model(depth, &req, sp1, c64, 2.0f, map);
    double in = 0, out = 0;
    uint32_t by = 11 * VB / 64;
    for (uint32_t k = 0; k < VB; k++)
        for (uint32_t j = 0; j < VB; j++)
            for (uint32_t i = 0; i < VB; i++)
                *(j == by ? &in : &out) += map[((size_t)k * VB + j) * VB + i];
    tap_ok(fabs(in - 2.0 * 31 * 32) < 1e-3 && out == 0,
           "vmap_model: 992 hits of a plane y = 11 at 2 each in the bins of y = 11 (%.0f there, "
           "%.0f elsewhere)",
           in, out);
    free(map);
}

/* rtp_driver_map_prior: a 64^3 region seen from +y at distance 168 from
 * its centre, fov 30: the front face (y = 64, 136 away) spans ndc
 * +-tan(atan(32/136))/tan(15 deg) = +-0.878, so bins 4..59 each way (the
 * bin centres within it) meet the box, the others not; eye inside: all
 * alike. */
static void prior(void)
{
    static float map[B * B];
    struct rtp_frame_req req = {.width = 512, .height = 512, .fov_deg = 30};
    const float eye[3] = {32, 200, 32}, ctr[3] = {32, 32, 32}, up[3] = {0, 0, 1}, sp[3] = {1, 1, 1};
    memcpy(req.eye, eye, sizeof eye);
    memcpy(req.center, ctr, sizeof ctr);
    memcpy(req.up, up, sizeof up);
    for (int a = 0; a < 3; a++)
        req.region_size[a] = 64;
    rtp_driver_map_prior(&req, sp, 10.0f, map);
    uint32_t hit = 0, other = 0, wrong = 0;
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t i = 0; i < B; i++) {
            bool in = i >= 4 && i <= 59 && j >= 4 && j <= 59;
            float v = map[j * B + i];
            hit += v == 640.0f;
            other += v == 64.0f;
            wrong += v != (in ? 640.0f : 64.0f);
        }
    tap_ok(hit == 56 * 56 && other == B * B - 56 * 56 && wrong == 0,
           "map_prior: the box's footprint, bins 4..59 each way, at 10x a pixel (%u there, %u "
           "beside, %u wrong)",
           hit, other, wrong);
    /* 8 tiles from it: each holds an eighth of the footprint's cost, so
     * none lies beside the box (equal tiles of 8: see rtp_driver_tiles) */
    struct rtp_assign a[8];
    struct rtp_diag d = {{0}};
    bool ok = rtp_driver_kd(8, 512, 512, map, NULL, 0, a, NULL, &d) == 0;
    double cmin = INFINITY, cmax = 0;
    for (uint32_t k = 0; ok && k < 8; k++) {
        double c = 0;
        for (uint32_t y = a[k].box[1]; y < a[k].box[1] + a[k].box[3]; y++)
            for (uint32_t x = a[k].box[0]; x < a[k].box[0] + a[k].box[2]; x++)
                c += map[(y * B / 512) * B + x * B / 512] / 64.0;
        cmin = fmin(cmin, c);
        cmax = fmax(cmax, c);
    }
    tap_ok(ok && cmax < 1.1 * cmin, "map_prior: 8 kd tiles of it cost alike (%.0f..%.0f)", cmin,
           cmax);
    const float in_eye[3] = {32, 40, 32};
    memcpy(req.eye, in_eye, sizeof in_eye);
    rtp_driver_map_prior(&req, sp, 10.0f, map);
    wrong = 0;
    for (uint32_t i = 0; i < B * B; i++)
        wrong += map[i] != 64.0f;
    tap_ok(wrong == 0, "map_prior: the eye inside the region: uniform (%u bins not)", wrong);
}

/* The oracle of geo(): where the ray eye + t d, t >= 0, meets the box
 * [lo, hi) (t0 < t1), analytically. */
static bool ray_box(const double eye[3], const double d[3], const double lo[3], const double hi[3])
{
    double t0 = 0, t1 = INFINITY;
    for (int i = 0; i < 3; i++) {
        if (d[i] == 0) {
            if (eye[i] < lo[i] || eye[i] > hi[i])
                return false;
            continue;
        }
        double ta = (lo[i] - eye[i]) / d[i], tb = (hi[i] - eye[i]) / d[i];
        t0 = fmax(t0, fmin(ta, tb));
        t1 = fmin(t1, fmax(ta, tb));
    }
    return t1 > t0;
}

/* geo_ray: the oracle's cost of one ray (ndc nx, ny) of geo_case: PX, BOX
 * where it meets the region [rlo, rhi), ACTIVE where it meets [alo, ahi)
 * inside it, by ray-box intersection; counts into *nbox and *nact. */
static double geo_ray(const double eye[3], const double f[3], const double ra[3],
                      const double ua[3], const double rlo[3], const double rhi[3],
                      const double alo[3], const double ahi[3], double nx, double ny,
                      uint32_t *nbox, uint32_t *nact)
{
    double d[3];
    for (int i = 0; i < 3; i++)
        d[i] = f[i] + nx * ra[i] + ny * ua[i];
    bool box = ray_box(eye, d, rlo, rhi);
    bool act =
        box && alo[0] < ahi[0] && alo[1] < ahi[1] && alo[2] < ahi[2] && ray_box(eye, d, alo, ahi);
    *nbox += box;
    *nact += act;
    return RTP_DRIVER_GEO_PX + (box ? RTP_DRIVER_GEO_BOX : 0) + (act ? RTP_DRIVER_GEO_ACTIVE : 0);
}

/* geo_case: rtp_driver_map_geo of req over a 64^3 volume in blocks of 8
 * whose only blocks at or above 100 are those of [24, 40)^3 (voxels),
 * against the same rays cast at boxes (geo_ray): through the bins'
 * corners, and where a bin's corners differ 2x2 inside it. Returns the
 * bins more than 1e-5 off (relative), counts the corner rays meeting the
 * region and the blocks, and the bins on an edge. */
static uint32_t geo_case(const struct rtp_frame_req *req, uint32_t *nbox, uint32_t *nact,
                         uint32_t *nedge)
{
    enum { G = 8, C = B + 1 };
    static float maxs[G * G * G], map[B * B];
    static double corner[C * C];
    for (uint32_t z = 0; z < G; z++)
        for (uint32_t y = 0; y < G; y++)
            for (uint32_t x = 0; x < G; x++) {
                bool in = x >= 3 && x < 5 && y >= 3 && y < 5 && z >= 3 && z < 5;
                maxs[(z * G + y) * G + x] = in ? 150.0f : 99.0f;
            }
    const struct rtp_driver_grid g = {.block = 8, .dims = {G, G, G}, .maxs = maxs};
    const float sp[3] = {1, 1, 1};
    if (!rtp_driver_map_geo(req, sp, &g, 100.0f, map))
        return B * B;
    double f[3], ra[3], ua[3], eye[3], rlo[3], rhi[3], alo[3], ahi[3];
    rtp_driver_ray_basis(req, f, ra, ua);
    for (int i = 0; i < 3; i++) {
        eye[i] = req->eye[i];
        rlo[i] = req->region_origin[i];
        rhi[i] = (double)req->region_origin[i] + req->region_size[i];
        alo[i] = fmax(24, rlo[i]);
        ahi[i] = fmin(40, rhi[i]);
    }
    *nbox = *nact = *nedge = 0;
    for (uint32_t j = 0; j < C; j++)
        for (uint32_t k = 0; k < C; k++)
            corner[j * C + k] = geo_ray(eye, f, ra, ua, rlo, rhi, alo, ahi, 2.0 * k / B - 1,
                                        1 - 2.0 * j / B, nbox, nact);
    double px = (double)req->width * req->height / ((double)B * B);
    uint32_t wrong = 0, nb2 = 0, na2 = 0;
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t k = 0; k < B; k++) {
            const double *c = corner + j * C + k;
            double v = c[0];
            if (c[1] != v || c[C] != v || c[C + 1] != v) {
                (*nedge)++;
                v = 0;
                for (int sy = 0; sy < 2; sy++)
                    for (int sx = 0; sx < 2; sx++)
                        v += geo_ray(eye, f, ra, ua, rlo, rhi, alo, ahi,
                                     2.0 * (k + 0.25 + 0.5 * sx) / B - 1,
                                     1 - 2.0 * (j + 0.25 + 0.5 * sy) / B, &nb2, &na2) /
                             4;
            }
            wrong += fabs(map[j * B + k] - px * v) > 1e-5 * px * v;
        }
    return wrong;
}

/* rtp_driver_map_geo: the view's cost from the loader's max grid (see
 * geo_case), from outside the region, from inside it, and with regions
 * that cut the active blocks or miss them. */
static void geo(void)
{
    struct rtp_frame_req req = {.width = 512, .height = 384, .fov_deg = 30};
    const float eye[3] = {40, 200, 50}, ctr[3] = {32, 32, 32}, up[3] = {0, 0, 1};
    memcpy(req.eye, eye, sizeof eye);
    memcpy(req.center, ctr, sizeof ctr);
    memcpy(req.up, up, sizeof up);
    for (int a = 0; a < 3; a++)
        req.region_size[a] = 64;
    uint32_t nb, na, ne, wrong = geo_case(&req, &nb, &na, &ne);
    tap_ok(wrong == 0 && na > 25 && nb > 4 * na && nb < (B + 1) * (B + 1) && ne > 20,
           "map_geo: each bin its corners' rays' cost, or 2x2 rays' on %u edge bins: %u corner "
           "rays meet the region, %u the active blocks (%u bins wrong)",
           ne, nb, na, wrong);
    req.region_size[2] = 32; /* z in [0, 32): half the active blocks */
    uint32_t na2;
    wrong = geo_case(&req, &nb, &na2, &ne);
    tap_ok(wrong == 0 && na2 > 0 && na2 < na,
           "map_geo: a region holding half the active blocks: %u rays meet them (%u bins wrong)",
           na2, wrong);
    req.region_size[2] = 20; /* none of them */
    wrong = geo_case(&req, &nb, &na2, &ne);
    tap_ok(wrong == 0 && na2 == 0 && nb > 0,
           "map_geo: a region beside the active blocks: none met, %u the region (%u bins wrong)",
           nb, wrong);
    req.region_size[2] = 64;
    req.region_origin[1] = 44; /* y in [44, 64): before them, which lie behind */
    req.region_size[1] = 20;
    wrong = geo_case(&req, &nb, &na2, &ne);
    tap_ok(wrong == 0 && na2 == 0 && nb > 0,
           "map_geo: a region before the active blocks: none met, %u the region (%u bins wrong)",
           nb, wrong);
    req.region_origin[1] = 0;
    req.region_size[1] = 64;
    const float in_eye[3] = {10, 63, 55}; /* inside the region, the blocks ahead */
    memcpy(req.eye, in_eye, sizeof in_eye);
    wrong = geo_case(&req, &nb, &na2, &ne);
    tap_ok(wrong == 0 && nb == (B + 1) * (B + 1) && na2 > 0,
           "map_geo: the eye inside the region: every ray meets it, %u the blocks (%u bins wrong)",
           na2, wrong);
    static float map[B * B];
    map[0] = -1;
    const struct rtp_driver_grid empty = {.block = 8, .dims = {8, 8, 8}, .maxs = NULL};
    const float sp[3] = {1, 1, 1};
    tap_ok(!rtp_driver_map_geo(&req, sp, &empty, 100, map) && map[0] == -1,
           "map_geo: no grid: false, the map untouched");
}

int main(void)
{
    kd();
    prior();
    geo();
    bricks_kd();
    tiles(128, 128);
    tiles(800, 600);
    tiles(17, 9);
    const uint32_t o0[3] = {0, 0, 0}, c64[3] = {64, 64, 64}, nc[3] = {64, 48, 40};
    const uint32_t o1[3] = {10, 5, 3}, s1[3] = {40, 30, 20};
    const float iso[3] = {1, 1, 1}, aniso[3] = {0.5f, 0.5f, 3.0f};
    bricks(o0, c64, iso);
    bricks(o0, nc, iso);
    bricks(o1, s1, aniso);
    struct rtp_assign a[8];
    const uint32_t tiny[3] = {2, 2, 1};
    struct rtp_diag d = {{0}};
    int rc = rtp_driver_bricks(5, o0, tiny, iso, a, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "2x2x1"), "5 bricks of a 2x2x1 region: %s", d.msg);
    rc = rtp_driver_tiles(5, 2, 2, a, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "2x2"), "5 tiles of a 2x2 image: %s", d.msg);
    /* 4 bricks of the non-cubic volume: halves along x, then y (longest) */
    rtp_driver_bricks(4, o0, nc, iso, a, &d);
    tap_ok(a[0].box[3] == 32 && a[0].box[4] == 24 && a[0].box[5] == 40 && a[3].box[0] == 32 &&
               a[3].box[1] == 24,
           "4 bricks of 64x48x40: 32x24x40 each (first %ux%ux%u, last at %u,%u,%u)", a[0].box[3],
           a[0].box[4], a[0].box[5], a[3].box[0], a[3].box[1], a[3].box[2]);
    return tap_done();
}
