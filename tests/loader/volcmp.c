/* loader-volcmp: reads two volumes through rtp_volume_read (any formats,
 * DICOM included) and compares sizes, spacing, every voxel's data value and
 * the served bytes (8-bit quantized and full precision; with --values the
 * types may differ and only the 8-bit served bytes are compared). Prints "same" and
 * exits 0, or names the first difference and exits 1; 2 when one cannot be
 * read. tests/loader/dicom.sh uses it for "same voxels as the NRRD". */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "loader/loader.h"

static int served_cmp(const struct rtp_volume *a, const struct rtp_volume *b, bool keep)
{
    struct rtp_serve_opts so = {.keep_type = keep};
    enum rtp_voxel ta = rtp_served_type(a, &so), tb = rtp_served_type(b, &so);
    if (ta != tb) {
        printf("served type %s vs %s (-q %s)\n", rtp_voxel_name(ta), rtp_voxel_name(tb),
               keep ? "false" : "true");
        return 1;
    }
    size_t n = rtp_volume_count(a) * rtp_voxel_size(ta);
    uint8_t *da = malloc(n), *db = malloc(n);
    struct rtp_served sa, sb;
    struct rtp_diag diag = {{0}};
    int rc = 2;
    if (!da || !db)
        goto out_free;
    if (rtp_volume_serve(a, &so, da, &sa, NULL, NULL, NULL, &diag) ||
        rtp_volume_serve(b, &so, db, &sb, NULL, NULL, NULL, &diag)) {
        printf("serve: %s\n", diag.msg);
        goto out_free;
    }
    rc = memcmp(da, db, n) != 0;
    if (rc)
        printf("served bytes differ (-q %s)\n", keep ? "false" : "true");
out_free:
    free(da);
    free(db);
    return rc;
}

int main(int argc, char **argv)
{
    bool values_only = argc == 4 && strcmp(argv[1], "--values") == 0;
    if (values_only) {
        argv++;
        argc--;
    }
    if (argc != 3) {
        fprintf(stderr, "usage: loader-volcmp [--values] A B\n");
        return 2;
    }
    struct rtp_volume a, b;
    struct rtp_diag diag = {{0}};
    int rc = 2;
    if (rtp_volume_read(argv[1], NULL, &a, &diag)) {
        fprintf(stderr, "loader-volcmp: %s\n", diag.msg);
        return 2;
    }
    if (rtp_volume_read(argv[2], NULL, &b, &diag)) {
        fprintf(stderr, "loader-volcmp: %s\n", diag.msg);
        goto out_a;
    }
    rc = 1;
    if (memcmp(a.sizes, b.sizes, sizeof a.sizes) != 0) {
        printf("sizes %ux%ux%u vs %ux%ux%u\n", a.sizes[0], a.sizes[1], a.sizes[2], b.sizes[0],
               b.sizes[1], b.sizes[2]);
        goto out_b;
    }
    for (int i = 0; i < 3; i++)
        if (fabsf(a.spacing[i] - b.spacing[i]) > 1e-5f * b.spacing[i]) {
            printf("spacing %c %g vs %g\n", "xyz"[i], (double)a.spacing[i], (double)b.spacing[i]);
            goto out_b;
        }
    for (uint32_t z = 0; z < a.sizes[2]; z++)
        for (uint32_t y = 0; y < a.sizes[1]; y++)
            for (uint32_t x = 0; x < a.sizes[0]; x++) {
                double va = a.slope * rtp_volume_at(&a, x, y, z) + a.inter;
                double vb = b.slope * rtp_volume_at(&b, x, y, z) + b.inter;
                if (va != vb) {
                    printf("voxel %u,%u,%u: %.9g vs %.9g\n", x, y, z, va, vb);
                    goto out_b;
                }
            }
    if (values_only) {
        /* the same data values in other types: the 8-bit served bytes */
        rc = served_cmp(&a, &b, false);
        if (rc == 0)
            printf("same\n");
        goto out_b;
    }
    if (a.type != b.type) {
        printf("type %s vs %s\n", rtp_voxel_name(a.type), rtp_voxel_name(b.type));
        goto out_b;
    }
    rc = served_cmp(&a, &b, false);
    if (rc == 0)
        rc = served_cmp(&a, &b, true);
    if (rc == 0)
        printf("same\n");
out_b:
    rtp_volume_free(&b);
out_a:
    rtp_volume_free(&a);
    return rc;
}
