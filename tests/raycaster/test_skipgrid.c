/* tests/raycaster/test_skipgrid: the skip grid's per-isovalue classification
 * against brute force on a random brick: each block's class matches its
 * min-max range, and each inactive block's distance is the exact Chebyshev
 * distance (in blocks, capped at 63) to the nearest active block. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

int main(void)
{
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
