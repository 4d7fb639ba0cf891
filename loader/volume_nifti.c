/* loader/volume_nifti: NIfTI-1 and NIfTI-2 (.nii, .nii.gz, .hdr/.img)
 * through nifticlib. The header is read alone and checked against the
 * image file; uncompressed data is mapped, gzip'd data inflated with zlib
 * into one buffer of exactly the header's size. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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
    (void)o;
    nifti_set_debug_level(0);
    nifti_image *nim = nifti_image_read(path, 0);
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
    struct stat st;
    if (stat(iname, &st) != 0) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: cannot open the image file %s", path, iname);
        goto out_free;
    }
    uint64_t isize = (uint64_t)st.st_size;
    uint64_t need = rtp_volume_count(out) * rtp_voxel_size(out->type);
    if (nim->iname_offset < 0) {
        rc = rtp_diag_set(diag, RTP_EFORMAT, "%s: vox_offset %lld negative", path,
                          (long long)nim->iname_offset);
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
