/* test-pipeline-assign: the driver's assignment tables — tiles cover the image once,
 * bricks partition the region once (origin offsets, non-cubic sizes,
 * anisotropic spacing), ranks 0..n-1, sizes balanced; too many parts for a
 * tiny image or region is an error naming the sizes. */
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

int main(void)
{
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
