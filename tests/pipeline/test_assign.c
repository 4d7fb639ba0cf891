/* test-pipeline-assign: the driver's assignment tables — tiles cover the image once,
 * bricks partition the region once (origin offsets, non-cubic sizes,
 * anisotropic spacing), ranks 0..n-1, sizes balanced; too many parts for a
 * tiny image or region is an error naming the sizes; the cost-weighted
 * split (rtp_driver_split): monotone, covering, no empty strip, equal cost
 * shares, damping bounds, convergence on a skewed cost without oscillation. */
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

/* A cost density over [0, 1): a bump in the middle plus background, like a
 * head filling the centre of the screen. Cost of [a, b) by midpoint sums. */
static double dens(double x)
{
    double d = (x - 0.55) / 0.15;
    return 0.05 + exp(-d * d);
}
static double cost_of(double a, double b)
{
    double s = 0;
    int n = 200;
    for (int i = 0; i < n; i++)
        s += dens(a + (b - a) * (i + 0.5) / n) * (b - a) / n;
    return s;
}

static bool valid(const uint32_t *b, uint32_t n, uint32_t len)
{
    if (b[0] != 0 || b[n] != len)
        return false;
    for (uint32_t k = 0; k < n; k++)
        if (b[k + 1] <= b[k])
            return false;
    return true;
}

static void split(void)
{
    struct rtp_diag d = {{0}};
    uint32_t b[17];
    bool ok = true;
    /* no measurement: equal strips */
    for (uint32_t n = 1; n <= 16; n++) {
        ok &= rtp_driver_split(n, 128, NULL, NULL, 0, NULL, 0.3f, b, &d) == 0 && valid(b, n, 128);
        for (uint32_t k = 0; k <= n && ok; k++)
            ok &= b[k] == (uint32_t)lround(128.0 * k / n);
    }
    tap_ok(ok, "split without a measurement: equal strips, n = 1..16");

    /* two strips, the left one 3x the cost: the boundary moves left to
     * where each half costs the same (uniform within each: 1/3 of the way) */
    const float mb2[3] = {0, 0.5f, 1};
    const float c2[2] = {30, 10};
    int rc = rtp_driver_split(2, 120, mb2, c2, 2, NULL, 0, b, &d);
    /* floor 2 % of 40 ms over the axis: 30.4 and 10.4; half of 40.8 */
    double want = 120 * 0.5 * (20.4 / 30.4);
    tap_ok(rc == 0 && fabs((double)b[1] - want) <= 1,
           "2 strips, costs 30:10 -> boundary %u (want %.1f)", b[1], want);

    /* a strip measured at 0 ms still costs the floor: not the whole axis */
    const float c0[2] = {0, 10};
    rc = rtp_driver_split(2, 120, mb2, c0, 2, NULL, 0, b, &d);
    tap_ok(rc == 0 && valid(b, 2, 120) && b[1] < 120 - 1,
           "a 0 ms strip does not take the whole axis (boundary %u of 120)", b[1]);

    /* the profile: a strip's bins add up to its cost; bins that held
     * nothing share it evenly; bins keep their shape inside a strip */
    float pr[4] = {0, 0, 0, 0};
    const float pb[3] = {0, 0.5f, 1}, pc[2] = {8, 2};
    rtp_driver_profile_update(pr, 4, pb, pc, 2, &d);
    ok = pr[0] == 4 && pr[1] == 4 && pr[2] == 1 && pr[3] == 1;
    const float pb2[3] = {0, 0.25f, 1}, pc2[2] = {2, 12};
    rtp_driver_profile_update(pr, 4, pb2, pc2, 2, &d);
    ok &= fabsf(pr[0] - 2) < 1e-5f && fabsf(pr[1] - 8) < 1e-5f && fabsf(pr[2] - 2) < 1e-5f &&
          fabsf(pr[3] - 2) < 1e-5f;
    tap_ok(ok, "profile: 8:2 over halves, then 2:12 over a quarter -> %g %g %g %g (want 2 8 2 2)",
           (double)pr[0], (double)pr[1], (double)pr[2], (double)pr[3]);

    /* damping: the move is (1 - damping) of the way to the target */
    const float prev[3] = {0, 0.5f, 1};
    uint32_t t[3];
    rtp_driver_split(2, 120, mb2, c2, 2, NULL, 0, t, &d);
    rtp_driver_split(2, 120, mb2, c2, 2, prev, 0.3f, b, &d);
    double moved = 60.0 - b[1], full = 60.0 - t[1];
    tap_ok(fabs(moved - 0.7 * full) <= 1 && moved < full,
           "damping 0.3 moves %.0f of %.0f pixels (want 0.7 of it)", moved, full);

    /* garbage costs count as 0; non-monotone boundaries are refused */
    const float cbad[2] = {NAN, -5};
    ok = rtp_driver_split(2, 120, mb2, cbad, 2, NULL, 0, b, &d) == 0 && b[1] == 60;
    tap_ok(ok, "NaN and negative costs: equal strips (boundary %u)", b[1]);
    const float mbad[3] = {0, 0.7f, 0.6f};
    rc = rtp_driver_split(2, 120, mbad, c2, 2, NULL, 0, b, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "boundary"), "non-monotone boundaries: %s", d.msg);
    rc = rtp_driver_split(5, 4, NULL, NULL, 0, NULL, 0, b, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "4 pixels"), "5 strips of 4 pixels: %s", d.msg);

    /* tiny axis: every strip a pixel, none empty, whatever the cost */
    const float mb4[5] = {0, 0.25f, 0.5f, 0.75f, 1};
    const float c4[4] = {1000, 0, 0, 0};
    ok = rtp_driver_split(8, 8, mb4, c4, 4, NULL, 0, b, &d) == 0 && valid(b, 8, 8);
    ok &= rtp_driver_split(16, 17, mb4, c4, 4, NULL, 0, b, &d) == 0 && valid(b, 16, 17);
    tap_ok(ok, "8 strips of 8 pixels, 16 of 17, skewed cost: monotone, covering, none empty");

    /* closed loop on a skewed density: measure each strip's cost, split
     * again. The busiest strip is within 10 % of the mean from the 3rd
     * split on, and the boundaries settle (no oscillation). */
    float bins[RTP_DRIVER_PROFILE_BINS + 1];
    for (uint32_t i = 0; i <= RTP_DRIVER_PROFILE_BINS; i++)
        bins[i] = (float)i / RTP_DRIVER_PROFILE_BINS;
    for (uint32_t n = 2; n <= 8; n *= 2) {
        float mb[9], c[8], pv[9], prof[RTP_DRIVER_PROFILE_BINS] = {0};
        uint32_t len = 512;
        rtp_driver_split(n, len, NULL, NULL, 0, NULL, 0, b, &d);
        double worst_after3 = 0, late_move = 0, prev_move = 1e9;
        bool mono = true, contracting = true;
        for (int it = 0; it < 12; it++) {
            double mx = 0, tot = 0;
            for (uint32_t k = 0; k < n; k++) {
                mb[k] = (float)b[k] / len;
                pv[k] = mb[k];
                c[k] = (float)cost_of((double)b[k] / len, (double)b[k + 1] / len);
                tot += c[k];
                mx = c[k] > mx ? c[k] : mx;
            }
            mb[n] = pv[n] = 1;
            if (it >= 3)
                worst_after3 = fmax(worst_after3, mx / (tot / n));
            uint32_t nb[9];
            rtp_driver_profile_update(prof, RTP_DRIVER_PROFILE_BINS, mb, c, n, &d);
            rtp_driver_split(n, len, bins, prof, RTP_DRIVER_PROFILE_BINS, pv, RTP_DRIVER_DAMPING,
                             nb, &d);
            mono &= valid(nb, n, len);
            double mv = 0; /* the largest boundary move of this frame */
            for (uint32_t k = 1; k < n; k++)
                mv = fmax(mv, fabs((double)nb[k] - b[k]));
            if (mv > 1 && mv > prev_move)
                contracting = false;
            prev_move = mv;
            if (it >= 5)
                late_move = fmax(late_move, mv);
            memcpy(b, nb, (n + 1) * sizeof b[0]);
        }
        tap_ok(mono && worst_after3 <= 1.10,
               "closed loop, %u strips: busiest / mean %.3f from the 3rd frame on (<= 1.10)", n,
               worst_after3);
        tap_ok(contracting && late_move <= 1,
               "closed loop, %u strips: no oscillation (moves shrink; from the 6th frame on at "
               "most %.0f px, want <= 1)",
               n, late_move);
    }
}

int main(void)
{
    split();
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
