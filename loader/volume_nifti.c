/* loader/volume_nifti: NIfTI-1 and NIfTI-2 (.nii, .nii.gz, .hdr/.img)
 * through nifticlib. The header is read alone and checked against the
 * image file; uncompressed data is mapped, gzip'd data inflated with zlib
 * into one buffer of exactly the header's size. */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#include <nifti2_io.h>
#include <zlib.h>

#include "loader/volume_int.h"

/* sizeof_hdr of a (possibly gzip'd) header file: 348, 540 or 0. */
static int header_size(const char *path)
{
    uint8_t b[4];
    gzFile g = gzopen(path, "rb");
    if (!g)
        return 0;
    int n = gzread(g, b, 4);
    gzclose(g);
    if (n != 4)
        return 0;
    uint32_t le =
        (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
    uint32_t be = __builtin_bswap32(le);
    return le == 540 || be == 540 ? 540 : le == 348 || be == 348 ? 348 : 0;
}

/* Bounds on pixdim[1..3] (absolute; 0 means "unknown" and reads as 1):
 * outside them the box in world units is degenerate or overflows. */
#define PIXDIM_MIN 1e-6
#define PIXDIM_MAX 1e6

/* Fields of a raw header in host order (swap: the file's order differs). */
static uint64_t rd_u(const uint8_t *h, size_t off, size_t n, bool swap)
{
    uint64_t v = 0;
    for (size_t i = 0; i < n; i++)
        v |= (uint64_t)h[off + (swap ? n - 1 - i : i)] << (8 * i);
    return v;
}
static int64_t rd_i16(const uint8_t *h, size_t off, bool swap)
{
    return (int16_t)(uint16_t)rd_u(h, off, 2, swap);
}
static int64_t rd_i64(const uint8_t *h, size_t off, bool swap)
{
    return (int64_t)rd_u(h, off, 8, swap);
}
static double rd_f32(const uint8_t *h, size_t off, bool swap)
{
    uint32_t u = (uint32_t)rd_u(h, off, 4, swap);
    float f;
    memcpy(&f, &u, 4);
    return f;
}
static double rd_f64(const uint8_t *h, size_t off, bool swap)
{
    uint64_t u = rd_u(h, off, 8, swap);
    double f;
    memcpy(&f, &u, 8);
    return f;
}

/* What the raw header says, before nifticlib reads (and "fixes") it:
 * nifticlib turns dims <= 0 into 1, takes an unknown magic for ANALYZE 7.5
 * and casts vox_offset NaN to an integer. */
struct raw_hdr {
    double vox_offset;
};

/* The magic for messages: up to its NUL, '?' for what is not printable. */
static void magic_str(const char *mg, char m[5])
{
    int i = 0;
    for (; i < 4 && mg[i]; i++)
        m[i] = mg[i] >= 0x20 && mg[i] < 0x7f ? mg[i] : '?';
    m[i] = 0;
}

static int check_raw(const char *path, struct raw_hdr *rh, struct rtp_diag *diag)
{
    uint8_t h[540];
    memset(h, 0, sizeof h);
    gzFile g = gzopen(path, "rb"); /* plain or gzip'd; a regular file */
    if (!g)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot open: %s", path, strerror(errno));
    int n = gzread(g, h, sizeof h);
    gzclose(g);
    if (n < 4)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: %d bytes, too short for a NIfTI header", path,
                            n < 0 ? 0 : n);
    uint32_t le = (uint32_t)rd_u(h, 0, 4, false);
    uint32_t be = __builtin_bswap32(le);
    int v = le == 348 || be == 348 ? 1 : le == 540 || be == 540 ? 2 : 0;
    if (v == 0)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: sizeof_hdr %u is not a NIfTI-1/-2 header (348 or 540)", path, le);
    bool swap = le != 348 && le != 540;
    if (n < (v == 1 ? 348 : 540))
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: header holds %d of its %d bytes (truncated)",
                            path, n, v == 1 ? 348 : 540);
    const char *mg = (const char *)h +
                     (v == 1 ? offsetof(nifti_1_header, magic) : offsetof(nifti_2_header, magic));
    bool analyze = false;
    if (v == 1 && !(memcmp(mg, "n+1", 4) == 0 || memcmp(mg, "ni1", 4) == 0)) {
        size_t pl = strlen(path);
        bool hdr = (pl > 4 && strcasecmp(path + pl - 4, ".hdr") == 0) ||
                   (pl > 7 && strcasecmp(path + pl - 7, ".hdr.gz") == 0);
        /* ANALYZE 7.5 has no magic (its smin there, 0 in practice) */
        analyze = hdr && memcmp(mg, "\0\0\0\0", 4) == 0;
        if (!analyze) {
            char m[5];
            magic_str(mg, m);
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: magic '%s' is not n+1 or ni1 (nor ANALYZE 7.5's zeros in "
                                "a .hdr)",
                                path, m);
        }
    }
    if (v == 2 && !(memcmp(mg, "n+2", 4) == 0 || memcmp(mg, "ni2", 4) == 0)) {
        char m[5];
        magic_str(mg, m);
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: magic '%s' is not n+2 or ni2", path, m);
    }
    int64_t dim[8];
    double pix[8], slope, inter;
    for (int i = 0; i < 8; i++) {
        if (v == 1) {
            dim[i] = rd_i16(h, offsetof(nifti_1_header, dim) + 2 * (size_t)i, swap);
            pix[i] = rd_f32(h, offsetof(nifti_1_header, pixdim) + 4 * (size_t)i, swap);
        } else {
            dim[i] = rd_i64(h, offsetof(nifti_2_header, dim) + 8 * (size_t)i, swap);
            pix[i] = rd_f64(h, offsetof(nifti_2_header, pixdim) + 8 * (size_t)i, swap);
        }
    }
    if (v == 1) {
        rh->vox_offset = rd_f32(h, offsetof(nifti_1_header, vox_offset), swap);
        slope = rd_f32(h, offsetof(nifti_1_header, scl_slope), swap);
        inter = rd_f32(h, offsetof(nifti_1_header, scl_inter), swap);
    } else {
        rh->vox_offset = (double)rd_i64(h, offsetof(nifti_2_header, vox_offset), swap);
        slope = rd_f64(h, offsetof(nifti_2_header, scl_slope), swap);
        inter = rd_f64(h, offsetof(nifti_2_header, scl_inter), swap);
    }
    if (dim[0] < 1 || dim[0] > 7)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: dim[0] %lld is outside 1..7", path,
                            (long long)dim[0]);
    for (int i = 1; i <= dim[0]; i++)
        if (dim[i] < 1 || (i <= 3 && dim[i] > RTP_VOLUME_DIM_MAX))
            return rtp_diag_set(diag, RTP_ERANGE, "%s: dim[%d] %lld is outside 1..%d", path, i,
                                (long long)dim[i], i <= 3 ? RTP_VOLUME_DIM_MAX : INT32_MAX);
    for (int i = 1; i <= 3 && i <= dim[0]; i++) {
        double a = fabs(pix[i]);
        if (!isfinite(pix[i]) || (a != 0.0 && (a < PIXDIM_MIN || a > PIXDIM_MAX)))
            return rtp_diag_set(diag, RTP_ERANGE,
                                "%s: pixdim[%d] %g is not a voxel spacing (0, or %g..%g in "
                                "absolute value)",
                                path, i, pix[i], PIXDIM_MIN, PIXDIM_MAX);
    }
    if (!isfinite(rh->vox_offset) || rh->vox_offset < 0)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: vox_offset %g is not a byte offset", path,
                            rh->vox_offset);
    if (!analyze && (!isfinite(slope) || !isfinite(inter)))
        return rtp_diag_set(diag, RTP_ERANGE, "%s: scl_slope %g scl_inter %g: not finite", path,
                            slope, inter);
    return 0;
}

static enum rtp_voxel voxel_of(int dt)
{
    switch (dt) {
    case DT_UINT8:
        return RTP_VOXEL_U8;
    case DT_INT8:
        return RTP_VOXEL_I8;
    case DT_UINT16:
        return RTP_VOXEL_U16;
    case DT_INT16:
        return RTP_VOXEL_I16;
    case DT_FLOAT32:
        return RTP_VOXEL_F32;
    default:
        return RTP_VOXEL_UNKNOWN;
    }
}

int rtp_volume_read_nifti(const char *path, const struct rtp_volume_read_opts *o,
                          struct rtp_volume *out, struct rtp_diag *diag)
{
    char b1[32], b2[32], b3[32];
    int rc = 0;
    struct raw_hdr rh = {0};
    nifti_image *nim = NULL;
    rc = check_raw(path, &rh, diag);
    if (rc)
        goto out_free;
    nifti_set_debug_level(0);
    nim = nifti_image_read(path, 0);
    if (!nim) {
        rc = rtp_diag_set(diag, RTP_EFORMAT,
                          "%s: not a readable NIfTI-1/-2 header (sizeof_hdr "
                          "348 or 540, magic n+1/ni1/n+2/ni2)",
                          path);
        goto out_free;
    }
    if (nim->nifti_type == NIFTI_FTYPE_ASCII) {
        rc = rtp_diag_set(diag, RTP_EUNSUP, "%s: ASCII NIfTI unsupported", path);
        goto out_free;
    }
    int64_t d[3] = {nim->nx, nim->ny, nim->nz};
    for (int i = 0; i < 3; i++) {
        if (d[i] < 1 || d[i] > RTP_VOLUME_DIM_MAX) {
            rc = rtp_diag_set(diag, RTP_ERANGE,
                              "%s: dim %lldx%lldx%lld: dim[%d] %lld is "
                              "outside 1..%d",
                              path, (long long)d[0], (long long)d[1], (long long)d[2], i + 1,
                              (long long)d[i], RTP_VOLUME_DIM_MAX);
            goto out_free;
        }
        out->sizes[i] = (uint32_t)d[i];
    }
    int64_t extra[4] = {nim->nt, nim->nu, nim->nv, nim->nw};
    for (int i = 0; i < 4; i++)
        if (extra[i] > 1) {
            rc = rtp_diag_set(diag, RTP_EUNSUP,
                              "%s: dim[%d] %lld unsupported: want a single "
                              "3D volume",
                              path, i + 4, (long long)extra[i]);
            goto out_free;
        }
    out->type = voxel_of(nim->datatype);
    if (out->type == RTP_VOXEL_UNKNOWN || (size_t)nim->nbyper != rtp_voxel_size(out->type)) {
        rc = rtp_diag_set(diag, RTP_EUNSUP,
                          "%s: datatype %d (%s) unsupported: want uint8, "
                          "int8, uint16, int16 or float32",
                          path, nim->datatype, nifti_datatype_string(nim->datatype));
        goto out_free;
    }
    double px[3] = {nim->dx, nim->dy, nim->dz};
    for (int i = 0; i < 3; i++)
        out->spacing[i] = isfinite(px[i]) && px[i] != 0.0 ? (float)fabs(px[i]) : 1.0f;
    if (isfinite(nim->scl_slope) && nim->scl_slope != 0.0) {
        out->slope = nim->scl_slope;
        out->inter = isfinite(nim->scl_inter) ? nim->scl_inter : 0.0;
    }
    const char *iname = nim->iname ? nim->iname : path;
    uint64_t isize = 0;
    char who[RTP_STR_MAX + 16];
    snprintf(who, sizeof who, "%s: image file", path);
    rc = rtp_volume_open(iname, strcmp(iname, path) ? who : NULL, NULL, &isize, diag);
    if (rc)
        goto out_free;
    uint64_t need = rtp_volume_count(out) * rtp_voxel_size(out->type);
    if (nim->iname_offset < 0) {
        rc = rtp_diag_set(diag, RTP_EFORMAT, "%s: vox_offset %lld negative", path,
                          (long long)nim->iname_offset);
        goto out_free;
    }
    if (rh.vox_offset > (double)(nifti_is_gzfile(iname) ? rtp_volume_gzip_cap(isize) : isize)) {
        rc = rtp_diag_set(diag, RTP_EFORMAT, "%s: vox_offset %.0f is past the end of %s (%s)", path,
                          rh.vox_offset, iname, rtp_volume_bytes_str(isize, b1));
        goto out_free;
    }
    if (!nifti_is_gzfile(iname)) {
        out->big_endian = rtp_voxel_size(out->type) > 1 && nim->byteorder == 2 /* MSB_FIRST */;
        rc = rtp_volume_map(iname, (uint64_t)nim->iname_offset, need, out, diag);
        if (rc)
            goto out_free;
    } else {
        if (need > rtp_volume_gzip_cap(isize)) {
            rc = rtp_diag_set(diag, RTP_ERANGE,
                              "%s: dim %ux%ux%u of %s need %s but a gzip "
                              "file of %s inflates to at most %s",
                              path, out->sizes[0], out->sizes[1], out->sizes[2],
                              rtp_voxel_name(out->type), rtp_volume_bytes_str(need, b1),
                              rtp_volume_bytes_str(isize, b2),
                              rtp_volume_bytes_str(rtp_volume_gzip_cap(isize), b3));
            goto out_free;
        }
        rc = rtp_volume_inflate(iname, -1, 0, (uint64_t)nim->iname_offset, need, o, out, diag);
        if (rc)
            goto out_free;
        out->big_endian = rtp_voxel_size(out->type) > 1 && nim->byteorder == 2 /* MSB_FIRST */;
    }
    snprintf(out->format, sizeof out->format, "%s",
             nim->nifti_type == NIFTI_FTYPE_ANALYZE ? "analyze"
             : header_size(path) == 540             ? "nifti2"
                                                    : "nifti1");
out_free:
    if (nim)
        nifti_image_free(nim);
    return rc;
}
