/* tests/fuzz/common: the body every volume-format fuzz target runs:
 * the bytes become a scratch file, which is read and converted. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tests/fuzz/fuzz.h"

void rtp_fuzz_volume(const uint8_t *data, size_t size, const char *suffix,
                     const struct rtp_volume_read_opts *opts)
{
    char path[256];
    const char *t = getenv("RTP_TMP");
    snprintf(path, sizeof path, "%s/rtp-fuzz-%d%s", t && *t ? t : "/tmp", (int)getpid(), suffix);
    FILE *f = fopen(path, "wb");
    if (!f)
        return;
    if (size)
        fwrite(data, 1, size, f);
    fclose(f);
    struct rtp_volume v;
    struct rtp_diag d;
    if (rtp_volume_read(path, opts, &v, &d) == 0) {
        struct rtp_serve_opts so = {0};
        size_t vs = rtp_voxel_size(rtp_served_type(&v, &so));
        uint64_t n = rtp_volume_count(&v);
        /* served buffers are at most 4 bytes per voxel */
        void *dst = malloc((size_t)n * 4);
        struct rtp_served s;
        if (dst) {
            rtp_volume_serve(&v, &so, dst, &s, NULL, NULL, NULL, &d);
            so.keep_type = true;
            rtp_volume_serve(&v, &so, dst, &s, NULL, NULL, NULL, &d);
            so.keep_type = false;
            so.window = true;
            so.window_lo = -3;
            so.window_hi = 1000;
            rtp_volume_serve(&v, &so, dst, &s, NULL, NULL, NULL, &d);
        }
        (void)vs;
        free(dst);
    }
    rtp_volume_free(&v);
    unlink(path);
}
