/* loader/volume: reading a volume file — format detection, dispatch to the
 * format readers (volume_int.h), the seed's raw format and plain raw (mapped
 * read-only, never copied). Every size is checked against the file. */
#include <assert.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "loader/volume_int.h"

/* Programs without GDCM link no volume_dicom.o: the reader is then NULL. */
#pragma weak rtp_volume_read_dicom

enum rtp_volume_format rtp_volume_format_parse(const char *s)
{
    static const char *names[RTP_VOLUME_FORMAT_COUNT] = {"auto",  "seed", "raw",  "nrrd",
                                                         "nifti", "meta", "dicom"};
    if (!s)
        return RTP_VOLUME_FORMAT_COUNT;
    for (int i = 0; i < RTP_VOLUME_FORMAT_COUNT; i++)
        if (strcmp(s, names[i]) == 0)
            return (enum rtp_volume_format)i;
    return RTP_VOLUME_FORMAT_COUNT;
}

static bool ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    return n >= m && strcasecmp(s + n - m, suffix) == 0;
}

enum rtp_volume_format rtp_volume_detect(const char *path)
{
    if (ends_with(path, ".nrrd") || ends_with(path, ".nhdr"))
        return RTP_VOLUME_FORMAT_NRRD;
    if (ends_with(path, ".nii") || ends_with(path, ".nii.gz") || ends_with(path, ".hdr") ||
        ends_with(path, ".hdr.gz"))
        return RTP_VOLUME_FORMAT_NIFTI;
    if (ends_with(path, ".mha") || ends_with(path, ".mhd"))
        return RTP_VOLUME_FORMAT_META;
    struct stat st;
    if ((stat(path, &st) == 0 && S_ISDIR(st.st_mode)) || ends_with(path, ".dcm") ||
        rtp_volume_is_dicom(path))
        return RTP_VOLUME_FORMAT_DICOM;
    uint8_t m[4] = {0};
    int fd = -1;
    struct rtp_diag ignored;
    if (rtp_volume_open(path, NULL, &fd, NULL, &ignored) == 0) {
        ssize_t n = read(fd, m, sizeof m);
        close(fd);
        if (n == 4 && memcmp(m, "NRRD", 4) == 0)
            return RTP_VOLUME_FORMAT_NRRD;
        if (n == 4) {
            uint32_t le =
                (uint32_t)m[0] | (uint32_t)m[1] << 8 | (uint32_t)m[2] << 16 | (uint32_t)m[3] << 24;
            uint32_t be =
                (uint32_t)m[3] | (uint32_t)m[2] << 8 | (uint32_t)m[1] << 16 | (uint32_t)m[0] << 24;
            if (le == 348 || le == 540 || be == 348 || be == 540)
                return RTP_VOLUME_FORMAT_NIFTI;
        }
    }
    return RTP_VOLUME_FORMAT_SEED;
}

/* Checks sizes against the limits; names the field. */
static int check_sizes(const char *path, const char *field, const uint64_t s[3],
                       struct rtp_diag *diag)
{
    for (int i = 0; i < 3; i++)
        if (s[i] == 0 || s[i] > RTP_VOLUME_DIM_MAX)
            return rtp_diag_set(diag, RTP_ERANGE,
                                "%s: %s %llux%llux%llu: %c size %llu is "
                                "outside 1..%d",
                                path, field, (unsigned long long)s[0], (unsigned long long)s[1],
                                (unsigned long long)s[2], "xyz"[i], (unsigned long long)s[i],
                                RTP_VOLUME_DIM_MAX);
    return 0;
}

static int file_size(const char *path, uint64_t *size, struct rtp_diag *diag)
{
    return rtp_volume_open(path, NULL, NULL, size, diag);
}

/* Checks that the file holds exactly (or at least, when !exact) the bytes
 * the header asks for after offset. */
static int check_bytes(const char *path, const uint32_t s[3], enum rtp_voxel type, uint64_t offset,
                       uint64_t fsize, bool exact, struct rtp_diag *diag)
{
    char b1[32], b2[32];
    uint64_t need = (uint64_t)s[0] * s[1] * s[2] * rtp_voxel_size(type);
    uint64_t have = fsize > offset ? fsize - offset : 0;
    if (have < need)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: sizes %ux%ux%u of %s need %s but the file "
                            "holds %s after its %llu-byte header (truncated)",
                            path, s[0], s[1], s[2], rtp_voxel_name(type),
                            rtp_volume_bytes_str(need, b1), rtp_volume_bytes_str(have, b2),
                            (unsigned long long)offset);
    if (exact && have > need)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: sizes %ux%ux%u of %s need %llu bytes but the "
                            "file holds %llu after its %llu-byte header",
                            path, s[0], s[1], s[2], rtp_voxel_name(type), (unsigned long long)need,
                            (unsigned long long)have, (unsigned long long)offset);
    return 0;
}

static int read_seed(const char *path, const struct rtp_volume_read_opts *o, struct rtp_volume *out,
                     struct rtp_diag *diag)
{
    uint64_t fsize = 0;
    int rc = file_size(path, &fsize, diag);
    if (rc)
        return rc;
    if (fsize < 7)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: file holds %llu bytes, less than the seed "
                            "raw header (7 bytes)",
                            path, (unsigned long long)fsize);
    uint8_t h[7];
    int fd = -1;
    rc = rtp_volume_open(path, NULL, &fd, NULL, diag);
    if (rc)
        return rc;
    ssize_t got = pread(fd, h, 7, 0);
    close(fd);
    if (got != 7)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot read the header", path);
    uint64_t s[3];
    for (int i = 0; i < 3; i++)
        s[i] = (uint64_t)h[2 * i] | (uint64_t)h[2 * i + 1] << 8;
    rc = check_sizes(path, "sizes", s, diag);
    if (rc)
        return rc;
    if (h[6] != 8 && h[6] != 16)
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "%s: bits per voxel %u (byte 6) unsupported: want "
                            "8 or 16",
                            path, h[6]);
    for (int i = 0; i < 3; i++)
        out->sizes[i] = (uint32_t)s[i];
    if (h[6] == 8)
        out->type = o->is_signed ? RTP_VOXEL_I8 : RTP_VOXEL_U8;
    else
        out->type = o->is_signed ? RTP_VOXEL_I16 : RTP_VOXEL_U16;
    rc = check_bytes(path, out->sizes, out->type, 7, fsize, true, diag);
    if (rc)
        return rc;
    snprintf(out->format, sizeof out->format, "seed-raw");
    out->big_endian = false;
    return rtp_volume_map(path, 7, rtp_volume_count(out) * rtp_voxel_size(out->type), out, diag);
}

static int read_raw(const char *path, const struct rtp_volume_read_opts *o, struct rtp_volume *out,
                    struct rtp_diag *diag)
{
    uint64_t fsize = 0;
    uint64_t s[3] = {o->raw_sizes[0], o->raw_sizes[1], o->raw_sizes[2]};
    if (s[0] == 0 && s[1] == 0 && s[2] == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: plain raw needs --raw-sizes XxYxZ", path);
    int rc = check_sizes(path, "--raw-sizes", s, diag);
    if (rc)
        return rc;
    if (rtp_voxel_size(o->raw_type) == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: plain raw needs --type u8|i8|u16|i16|f32", path);
    rc = file_size(path, &fsize, diag);
    if (rc)
        return rc;
    for (int i = 0; i < 3; i++)
        out->sizes[i] = o->raw_sizes[i];
    out->type = o->raw_type;
    rc = check_bytes(path, out->sizes, out->type, o->raw_skip, fsize, false, diag);
    if (rc)
        return rc;
    snprintf(out->format, sizeof out->format, "raw");
    out->big_endian = o->raw_big_endian && rtp_voxel_size(out->type) > 1;
    return rtp_volume_map(path, o->raw_skip, rtp_volume_count(out) * rtp_voxel_size(out->type), out,
                          diag);
}

int rtp_volume_read(const char *path, const struct rtp_volume_read_opts *opts,
                    struct rtp_volume *out, struct rtp_diag *diag)
{
    assert(path && out);
    static const struct rtp_volume_read_opts defaults;
    const struct rtp_volume_read_opts *o = opts ? opts : &defaults;
    memset(out, 0, sizeof *out);
    snprintf(out->source, sizeof out->source, "%s", path);
    out->spacing[0] = out->spacing[1] = out->spacing[2] = 1.0f;
    out->slope = 1.0;
    out->inter = 0.0;
    enum rtp_volume_format fmt = o->format;
    struct stat st;
    /* a DICOM series is a folder (the reader checks each file it opens);
     * a folder named like another format is refused as one */
    bool dir = stat(path, &st) == 0 && S_ISDIR(st.st_mode);
    if (dir && fmt == RTP_VOLUME_FORMAT_UNKNOWN && !o->raw_sizes[0] &&
        rtp_volume_detect(path) == RTP_VOLUME_FORMAT_DICOM)
        fmt = RTP_VOLUME_FORMAT_DICOM;
    int rc = 0;
    /* before any library opens it: a FIFO would block there forever, and
     * "permission denied" is clearer than a reader's "not a header" */
    if (!(dir && fmt == RTP_VOLUME_FORMAT_DICOM))
        rc = rtp_volume_open(path, NULL, NULL, NULL, diag);
    if (rc)
        goto out_free;
    if (fmt == RTP_VOLUME_FORMAT_UNKNOWN)
        fmt = o->raw_sizes[0] ? RTP_VOLUME_FORMAT_RAW : rtp_volume_detect(path);
    switch (fmt) {
    case RTP_VOLUME_FORMAT_SEED:
        rc = read_seed(path, o, out, diag);
        break;
    case RTP_VOLUME_FORMAT_RAW:
        rc = read_raw(path, o, out, diag);
        break;
    case RTP_VOLUME_FORMAT_NRRD:
        rc = rtp_volume_read_nrrd(path, o, out, diag);
        break;
    case RTP_VOLUME_FORMAT_NIFTI:
        rc = rtp_volume_read_nifti(path, o, out, diag);
        break;
    case RTP_VOLUME_FORMAT_META:
        rc = rtp_volume_read_meta(path, o, out, diag);
        break;
    case RTP_VOLUME_FORMAT_DICOM:
        if (rtp_volume_read_dicom)
            rc = rtp_volume_read_dicom(path, o, out, diag);
        else
            rc = rtp_diag_set(diag, RTP_EUNSUP,
                              "%s: DICOM: this program is built without GDCM (rtp-loader "
                              "has it)",
                              path);
        break;
    default:
        rc = rtp_diag_set(diag, RTP_EINVAL, "%s: unknown format %d", path, (int)fmt);
        break;
    }
    if (rc)
        goto out_free;
    if (o->spacing[0] > 0 && o->spacing[1] > 0 && o->spacing[2] > 0)
        memcpy(out->spacing, o->spacing, sizeof out->spacing);
    for (int i = 0; i < 3; i++)
        if (!(out->spacing[i] > 0) || !isfinite(out->spacing[i])) {
            rc = rtp_diag_set(diag, RTP_ERANGE, "%s: spacing %c %g is not a positive number", path,
                              "xyz"[i], (double)out -> spacing[i]);
            goto out_free;
        }
    if (!isfinite(out->slope) || out->slope == 0.0 || !isfinite(out->inter)) {
        rc = rtp_diag_set(diag, RTP_ERANGE, "%s: value scaling slope %g inter %g unusable", path,
                          out->slope, out->inter);
        goto out_free;
    }
    return 0;
out_free:
    rtp_volume_free(out);
    return rc;
}

bool rtp_volume_is_dicom(const char *path)
{
    uint8_t m[4] = {0};
    int fd = -1;
    struct rtp_diag ignored;
    if (rtp_volume_open(path, NULL, &fd, NULL, &ignored) != 0)
        return false;
    ssize_t n = pread(fd, m, sizeof m, 128);
    close(fd);
    return n == 4 && memcmp(m, "DICM", 4) == 0;
}

double rtp_volume_at(const struct rtp_volume *v, uint32_t x, uint32_t y, uint32_t z)
{
    assert(v && v->data && x < v->sizes[0] && y < v->sizes[1] && z < v->sizes[2]);
    size_t vs = rtp_voxel_size(v->type);
    uint64_t i = ((uint64_t)z * v->sizes[1] + y) * v->sizes[0] + x;
    const uint8_t *p = v->data + i * vs;
    uint8_t b[4] = {0, 0, 0, 0};
    for (size_t k = 0; k < vs; k++)
        b[k] = v->big_endian ? p[vs - 1 - k] : p[k];
    switch (v->type) {
    case RTP_VOXEL_U8:
        return b[0];
    case RTP_VOXEL_I8:
        return (int8_t)b[0];
    case RTP_VOXEL_U16:
        return (uint16_t)(b[0] | b[1] << 8);
    case RTP_VOXEL_I16:
        return (int16_t)(uint16_t)(b[0] | b[1] << 8);
    case RTP_VOXEL_F32: {
        uint32_t u =
            (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
        float f;
        memcpy(&f, &u, 4);
        return f;
    }
    default:
        return 0.0;
    }
}
