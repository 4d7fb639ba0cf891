/* tests/loader/test_volume: every reader on files this test writes itself
 * (seed raw, plain raw, NRRD through Teem, NIfTI-1/-2 through nifticlib),
 * and corrupt or truncated versions of each, which must fail cleanly. */
#include <float.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>
#include <zlib.h>

#include <nifti2_io.h>
#include <teem/nrrd.h>

#include "loader/loader.h"
#include "tests/loader/util.h"
#include "tests/tap.h"

#define X 5
#define Y 4
#define Z 3
#define N (X * Y * Z)

static struct rtp_volume vol;
static struct rtp_diag diag;

static int rd(const char *path, const struct rtp_volume_read_opts *o)
{
    rtp_volume_free(&vol);
    memset(&diag, 0, sizeof diag);
    return rtp_volume_read(path, o, &vol, &diag);
}

static bool sizes_are(uint32_t x, uint32_t y, uint32_t z)
{
    return vol.sizes[0] == x && vol.sizes[1] == y && vol.sizes[2] == z;
}

static bool spacing_is(float x, float y, float z)
{
    return fabsf(vol.spacing[0] - x) < 1e-6f && fabsf(vol.spacing[1] - y) < 1e-6f &&
           fabsf(vol.spacing[2] - z) < 1e-6f;
}

/* value(i) for voxel i = x + X*(y + Y*z): distinct, spans signs. */
static double val(int i, bool sgn)
{
    return sgn ? i * 37 - 1000 : i * 37;
}

static bool values_ok(bool sgn)
{
    int bad = 0;
    for (int z = 0; z < Z; z++)
        for (int y = 0; y < Y; y++)
            for (int x = 0; x < X; x++) {
                int i = x + X * (y + Y * z);
                if (rtp_volume_at(&vol, (uint32_t)x, (uint32_t)y, (uint32_t)z) != val(i, sgn))
                    bad++;
            }
    if (bad)
        printf("# %d voxels differ\n", bad);
    return bad == 0;
}

static void fill16(uint8_t *b, bool sgn, bool be)
{
    for (int i = 0; i < N; i++) {
        uint16_t w = (uint16_t)(int)val(i, sgn);
        b[2 * i + (be ? 1 : 0)] = (uint8_t)(w & 0xff);
        b[2 * i + (be ? 0 : 1)] = (uint8_t)(w >> 8);
    }
}

static void test_seed(void)
{
    uint8_t b8[N], b16[2 * N];
    for (int i = 0; i < N; i++)
        b8[i] = (uint8_t)(i * 37);
    const char *p8 = tu_path("s8.raw"), *p16 = tu_path("s16.raw");
    tu_write_seed(p8, X, Y, Z, 8, b8);
    /* 8-bit values i*37 wrap: compare against the bytes themselves */
    tap_ok(rd(p8, NULL) == 0 && sizes_are(X, Y, Z) && vol.type == RTP_VOXEL_U8 &&
               spacing_is(1, 1, 1) && strcmp(vol.format, "seed-raw") == 0,
           "seed raw 8 bit: sizes 5x4x3, u8, spacing 1");
    tap_ok(rtp_volume_at(&vol, 1, 2, 1) == b8[1 + X * (2 + Y * 1)] &&
               rtp_volume_at(&vol, 4, 3, 2) == b8[N - 1],
           "seed raw 8 bit: voxel values");
    fill16(b16, true, false);
    tu_write_seed(p16, X, Y, Z, 16, b16);
    struct rtp_volume_read_opts so = {.is_signed = true};
    tap_ok(rd(p16, &so) == 0 && vol.type == RTP_VOXEL_I16 && values_ok(true),
           "seed raw 16 bit --signed: i16 voxel values");
    double r[2];
    tap_ok(rtp_volume_range(&vol, r, NULL, &diag) == 0 && r[0] == -1000 && r[1] == val(N - 1, true),
           "seed raw 16 bit signed: range -1000..%g", val(N - 1, true));
    fill16(b16, false, false);
    tu_write_seed(p16, X, Y, Z, 16, b16);
    tap_ok(rd(p16, NULL) == 0 && vol.type == RTP_VOXEL_U16 && values_ok(false),
           "seed raw 16 bit unsigned: u16 voxel values");
    struct rtp_volume_read_opts sp = {.spacing = {0.5f, 2, 3}};
    tap_ok(rd(p16, &sp) == 0 && spacing_is(0.5f, 2, 3), "--spacing overrides the seed's 1,1,1");

    /* corrupt: truncated data, extra data, short header, bits, sizes */
    size_t len;
    uint8_t *f = tu_read(p16, &len);
    const char *pc = tu_path("bad.raw");
    tu_write(pc, f, len - 1);
    tap_ok(rd(pc, NULL) == RTP_EFORMAT && tu_diag_has(&diag, pc, "5x4x3", "truncated", TU_END),
           "seed raw truncated by 1 byte: EFORMAT naming file and sizes");
    tu_write(pc, f, 5);
    tap_ok(rd(pc, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "7 bytes", TU_END),
           "seed raw shorter than its header: EFORMAT");
    uint8_t *g = malloc(len + 10);
    memcpy(g, f, len);
    memset(g + len, 0, 10);
    tu_write(pc, g, len + 10);
    tap_ok(rd(pc, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "need 120", TU_END),
           "seed raw with trailing bytes: EFORMAT");
    g[6] = 12;
    tu_write(pc, g, len);
    tap_ok(rd(pc, NULL) == RTP_EUNSUP && tu_diag_has(&diag, "bits per voxel 12", TU_END),
           "seed raw 12 bits per voxel: EUNSUP naming the value");
    g[6] = 16;
    g[2] = 0;
    g[3] = 0;
    tu_write(pc, g, len);
    tap_ok(rd(pc, NULL) == RTP_ERANGE && tu_diag_has(&diag, "y size 0", TU_END),
           "seed raw y size 0: ERANGE");
    g[2] = 0x01;
    g[3] = 0x40; /* 16385 */
    tu_write(pc, g, len);
    tap_ok(rd(pc, NULL) == RTP_ERANGE && tu_diag_has(&diag, "16385", TU_END),
           "seed raw y size 16385 > limit: ERANGE");
    g[2] = 0x00;
    g[3] = 0x40; /* 16384 x: needs far more than the file */
    g[0] = 0x00;
    g[1] = 0x40;
    tu_write(pc, g, len);
    tap_ok(rd(pc, NULL) == RTP_EFORMAT &&
               tu_diag_has(&diag, "16384x16384x3", "GiB", "120 bytes", TU_END),
           "seed raw sizes beyond the file: need .. GiB but holds .. bytes");
    tap_ok(rd(tu_path("missing.raw"), NULL) == RTP_EIO && tu_diag_has(&diag, "missing.raw", TU_END),
           "missing file: EIO naming it");
    free(f);
    free(g);
}

static void test_raw(void)
{
    uint8_t b[16 + 4 * N];
    memset(b, 0xee, 16);
    fill16(b + 16, false, true);
    const char *p = tu_path("plain.bin");
    tu_write(p, b, 16 + 2 * N);
    struct rtp_volume_read_opts o = {.format = RTP_VOLUME_FORMAT_RAW,
                                     .raw_sizes = {X, Y, Z},
                                     .raw_type = RTP_VOXEL_U16,
                                     .raw_big_endian = true,
                                     .raw_skip = 16};
    tap_ok(rd(p, &o) == 0 && vol.big_endian && values_ok(false) && strcmp(vol.format, "raw") == 0,
           "plain raw u16 big endian, --skip 16: values");
    fill16(b + 16, true, false);
    tu_write(p, b, 16 + 2 * N);
    o.raw_type = RTP_VOXEL_I16;
    o.raw_big_endian = false;
    tap_ok(rd(p, &o) == 0 && !vol.big_endian && values_ok(true),
           "plain raw i16 little endian: values");
    for (int i = 0; i < N; i++) {
        float fv = (float)val(i, true) * 0.25f;
        uint32_t w;
        memcpy(&w, &fv, 4);
        for (int k = 0; k < 4; k++)
            b[4 * i + k] = (uint8_t)(w >> (8 * (3 - k)));
    }
    tu_write(p, b, 4 * N);
    struct rtp_volume_read_opts of = {
        .raw_sizes = {X, Y, Z}, .raw_type = RTP_VOXEL_F32, .raw_big_endian = true};
    tap_ok(rd(p, &of) == 0 && vol.type == RTP_VOXEL_F32 &&
               rtp_volume_at(&vol, 2, 1, 1) == val(2 + X * (1 + Y), true) * 0.25,
           "plain raw f32 big endian (format implied by --raw-sizes)");
    tu_write(p, b, 4 * N - 2);
    tap_ok(rd(p, &of) == RTP_EFORMAT && tu_diag_has(&diag, "truncated", TU_END),
           "plain raw f32 truncated: EFORMAT");
    of.raw_skip = 1000;
    tap_ok(rd(p, &of) == RTP_EFORMAT, "plain raw --skip beyond the file");
    struct rtp_volume_read_opts on = {.format = RTP_VOLUME_FORMAT_RAW};
    tap_ok(rd(p, &on) == RTP_EINVAL && tu_diag_has(&diag, "--raw-sizes", TU_END),
           "plain raw without sizes: EINVAL naming --raw-sizes");
}

/* Writes a NRRD with Teem: gzip or raw, attached (.nrrd) or .nhdr. */
static int save_nrrd(const char *path, void *data, int type, bool gz)
{
    Nrrd *n = nrrdNew();
    NrrdIoState *nio = nrrdIoStateNew();
    int rc = -1;
    if (nrrdWrap_va(n, data, type, 3, (size_t)X, (size_t)Y, (size_t)Z))
        goto out;
    nrrdAxisInfoSet_va(n, nrrdAxisInfoSpacing, 0.5, 1.5, 2.5);
    nio->encoding = gz ? nrrdEncodingGzip : nrrdEncodingRaw;
    rc = nrrdSave(path, n, nio) ? -1 : 0;
out:
    if (rc)
        free(biffGetDone(NRRD));
    nrrdIoStateNix(nio);
    nrrdNix(n);
    return rc;
}

static void test_nrrd(void)
{
    int16_t s16[N];
    for (int i = 0; i < N; i++)
        s16[i] = (int16_t)val(i, true);
    const char *names[4] = {"a.nrrd", "b.nrrd", "c.nhdr", "d.nhdr"};
    for (int k = 0; k < 4; k++) {
        bool gz = k & 1;
        const char *p = tu_path(names[k]);
        tap_ok(save_nrrd(p, s16, nrrdTypeShort, gz) == 0, "Teem writes %s", names[k]);
        tap_ok(rd(p, NULL) == 0 && sizes_are(X, Y, Z) && vol.type == RTP_VOXEL_I16 &&
                   spacing_is(0.5f, 1.5f, 2.5f) && values_ok(true) &&
                   strcmp(vol.format, "nrrd") == 0,
               "NRRD %s %s: sizes, i16, spacing 0.5 1.5 2.5, values", gz ? "gzip" : "raw",
               k >= 2 ? "detached" : "attached");
    }
    /* space directions instead of spacings */
    char hdr[512];
    int hl = snprintf(hdr, sizeof hdr,
                      "NRRD0004\ntype: short\ndimension: 3\nspace: RAS\n"
                      "sizes: %d %d %d\nspace directions: (0,0.75,0) "
                      "(2,0,0) (0,0,-3)\nendian: little\nencoding: raw\n\n",
                      X, Y, Z);
    uint8_t buf[1024];
    memcpy(buf, hdr, (size_t)hl);
    memcpy(buf + hl, s16, sizeof s16);
    const char *ps = tu_path("dir.nrrd");
    tu_write(ps, buf, (size_t)hl + sizeof s16);
    tap_ok(rd(ps, NULL) == 0 && spacing_is(0.75f, 2, 3) && values_ok(true),
           "NRRD space directions give spacing 0.75 2 3");
    tu_write(ps, buf, (size_t)hl + sizeof s16 - 3);
    tap_ok(rd(ps, NULL) == RTP_EFORMAT && tu_diag_has(&diag, ps, "truncated", TU_END),
           "NRRD raw truncated: EFORMAT");
    hl = snprintf(hdr, sizeof hdr,
                  "NRRD0004\ntype: short\ndimension: 3\nsizes: 512 512 4096\n"
                  "endian: little\nencoding: raw\n\n");
    tu_write(ps, hdr, (size_t)hl);
    tap_ok(rd(ps, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "512x512x4096", "2.0 GiB", TU_END),
           "NRRD sizes 512x512x4096 need 2.0 GiB: EFORMAT");
    hl = snprintf(hdr, sizeof hdr,
                  "NRRD0004\ntype: short\ndimension: 3\nsizes: 512 512 4096\n"
                  "endian: little\nencoding: gzip\n\n");
    memcpy(buf, hdr, (size_t)hl);
    memset(buf + hl, 0, 20);
    tu_write(ps, buf, (size_t)hl + 20);
    tap_ok(rd(ps, NULL) == RTP_ERANGE && tu_diag_has(&diag, "inflates to at most", TU_END),
           "NRRD gzip claiming 2 GiB from 20 bytes: ERANGE before allocating");
    hl = snprintf(hdr, sizeof hdr,
                  "NRRD0004\ntype: double\ndimension: 3\nsizes: 2 2 2\n"
                  "endian: little\nencoding: raw\n\n");
    memcpy(buf, hdr, (size_t)hl);
    tu_write(ps, buf, (size_t)hl + 64);
    tap_ok(rd(ps, NULL) == RTP_EUNSUP && tu_diag_has(&diag, "double", TU_END),
           "NRRD type double: EUNSUP naming it");
    hl = snprintf(hdr, sizeof hdr,
                  "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 0 2\n"
                  "endian: little\nencoding: raw\n\n");
    tu_write(ps, hdr, (size_t)hl);
    tap_ok(rd(ps, NULL) != 0, "NRRD size 0 refused");
    tu_write(ps, "P5\n2 2\n255\nabcd", 15);
    tap_ok(rd(ps, NULL) == RTP_EFORMAT && tu_diag_has(&diag, ps, "first line 'P5?2 2?25'", TU_END),
           "a PNM named .nrrd: EFORMAT naming the magic (Teem never sees it)");
    tu_write(ps, "NRRD0004\ntype: short\ndimens", 28);
    tap_ok(rd(ps, NULL) == RTP_EFORMAT && tu_diag_has(&diag, ps, TU_END),
           "NRRD with a cut header: EFORMAT naming the file");
    /* gzip: truncated and corrupted streams */
    size_t len;
    uint8_t *f = tu_read(tu_path("b.nrrd"), &len);
    const char *pb = tu_path("bad.nrrd");
    tu_write(pb, f, len - 12);
    tap_ok(rd(pb, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "gzip", TU_END),
           "NRRD gzip stream cut short: EFORMAT");
    for (size_t i = len - 30; i < len - 8; i++)
        f[i] ^= 0x5a;
    tu_write(pb, f, len);
    tap_ok(rd(pb, NULL) == RTP_EFORMAT, "NRRD gzip stream corrupted: EFORMAT");
    free(f);
    /* detached header whose data file went missing */
    const char *pd = tu_path("e.nhdr");
    save_nrrd(pd, s16, nrrdTypeShort, false);
    char raw[600];
    snprintf(raw, sizeof raw, "%s", pd);
    strcpy(raw + strlen(raw) - 5, ".raw");
    tap_ok(unlink(raw) == 0 && rd(pd, NULL) == RTP_EIO &&
               tu_diag_has(&diag, pd, "data file", "No such file", TU_END),
           "NRRD detached header without its data file: EIO naming both files");
}

/* nifticlib 3.0's nifti_image_write drops the header of a single-file
 * NIfTI-2 (it writes the voxels over it), so NIfTI-2 is written by hand
 * from the standard's layout (540-byte header, 4 extension bytes). */
static int save_nifti2(const char *path, int dt, const void *data, size_t vs, double slope,
                       double inter)
{
    uint8_t h[544 + 8 * N];
    memset(h, 0, sizeof h);
    int32_t i32 = 540;
    memcpy(h, &i32, 4);
    static const uint8_t magic[8] = {'n', '+', '2', 0, '\r', '\n', 032, '\n'};
    memcpy(h + 4, magic, sizeof magic);
    int16_t i16 = (int16_t)dt;
    memcpy(h + 12, &i16, 2);
    i16 = (int16_t)(8 * vs);
    memcpy(h + 14, &i16, 2);
    int64_t dim[8] = {3, X, Y, Z, 1, 1, 1, 1};
    memcpy(h + 16, dim, sizeof dim);
    double pix[8] = {1, 0.8, 1.25, 3.0, 1, 1, 1, 1};
    memcpy(h + 104, pix, sizeof pix);
    int64_t off = 544;
    memcpy(h + 168, &off, 8);
    memcpy(h + 176, &slope, 8);
    memcpy(h + 184, &inter, 8);
    memcpy(h + 544, data, N * vs);
    size_t len = 544 + N * vs;
    size_t n = strlen(path);
    if (n > 3 && strcmp(path + n - 3, ".gz") == 0) {
        gzFile g = gzopen(path, "wb");
        if (!g)
            return -1;
        gzwrite(g, h, (unsigned)len);
        return gzclose(g) == Z_OK ? 0 : -1;
    }
    return tu_write(path, h, len);
}

static int save_nifti(const char *path, int dt, const void *data, size_t vs, int ftype,
                      double slope, double inter)
{
    if (ftype == NIFTI_FTYPE_NIFTI2_1)
        return save_nifti2(path, dt, data, vs, slope, inter);
    int64_t dims[8] = {3, X, Y, Z, 1, 1, 1, 1};
    nifti_image *nim = nifti_make_new_nim(dims, dt, 1);
    if (!nim)
        return -1;
    memcpy(nim->data, data, N * vs);
    nim->dx = nim->pixdim[1] = 0.8;
    nim->dy = nim->pixdim[2] = 1.25;
    nim->dz = nim->pixdim[3] = 3.0;
    nim->scl_slope = slope;
    nim->scl_inter = inter;
    if (nifti_set_filenames(nim, path, 0, 1)) {
        nifti_image_free(nim);
        return -1;
    }
    nim->nifti_type = ftype;
    nifti_image_write(nim);
    nifti_image_free(nim);
    return access(path, R_OK);
}

static void test_nifti(void)
{
    nifti_set_debug_level(0);
    int16_t s16[N];
    for (int i = 0; i < N; i++)
        s16[i] = (int16_t)val(i, true);
    const char *names[4] = {"a.nii", "b.nii.gz", "c.nii", "d.nii.gz"};
    for (int k = 0; k < 4; k++) {
        int ft = k < 2 ? NIFTI_FTYPE_NIFTI1_1 : NIFTI_FTYPE_NIFTI2_1;
        const char *p = tu_path(names[k]);
        tap_ok(save_nifti(p, DT_INT16, s16, 2, ft, 2.0, -10.0) == 0, "write %s (NIfTI-%d)",
               names[k], k < 2 ? 1 : 2);
        double r[2];
        tap_ok(rd(p, NULL) == 0 && sizes_are(X, Y, Z) && vol.type == RTP_VOXEL_I16 &&
                   spacing_is(0.8f, 1.25f, 3.0f) && values_ok(true) &&
                   strcmp(vol.format, k < 2 ? "nifti1" : "nifti2") == 0,
               "%s: sizes, i16, spacing 0.8 1.25 3, values, format %s", names[k],
               k < 2 ? "nifti1" : "nifti2");
        tap_ok(rtp_volume_range(&vol, r, NULL, &diag) == 0 && r[0] == 2.0 * -1000 - 10 &&
                   r[1] == 2.0 * val(N - 1, true) - 10,
               "%s: range honours scl_slope 2, scl_inter -10", names[k]);
    }
    uint8_t u8[N];
    for (int i = 0; i < N; i++)
        u8[i] = (uint8_t)i;
    const char *pu = tu_path("u8.nii");
    save_nifti(pu, DT_UINT8, u8, 1, NIFTI_FTYPE_NIFTI1_1, 0, 0);
    tap_ok(rd(pu, NULL) == 0 && vol.type == RTP_VOXEL_U8 && vol.slope == 1 &&
               rtp_volume_at(&vol, 4, 3, 2) == N - 1,
           "NIfTI-1 uint8 with scl_slope 0 (no scaling)");
    double f64[N] = {0};
    const char *pf = tu_path("f64.nii");
    save_nifti(pf, DT_FLOAT64, f64, 8, NIFTI_FTYPE_NIFTI1_1, 0, 0);
    tap_ok(rd(pf, NULL) == RTP_EUNSUP && tu_diag_has(&diag, "datatype 64", TU_END),
           "NIfTI float64: EUNSUP naming the datatype");

    size_t len;
    uint8_t *f = tu_read(tu_path("a.nii"), &len);
    const char *pb = tu_path("bad.nii");
    tu_write(pb, f, len - 5);
    tap_ok(rd(pb, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "truncated", TU_END),
           "NIfTI-1 .nii truncated: EFORMAT");
    uint8_t *g = malloc(len);
    memcpy(g, f, len);
    g[42] = 0x00; /* dim[1] = 16384 + 16384 = 0x8000: negative */
    g[43] = 0x80;
    tu_write(pb, g, len);
    tap_ok(rd(pb, NULL) != 0, "NIfTI-1 dim[1] -32768 refused");
    g[42] = 0x00; /* dim[1] = dim[2] = 0x3000 = 12288 */
    g[43] = 0x30;
    g[44] = 0x00;
    g[45] = 0x30;
    tu_write(pb, g, len);
    tap_ok(rd(pb, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "864 MiB", "truncated", TU_END),
           "NIfTI-1 dims 12288x12288x3 beyond the file: EFORMAT");
    /* the same header gzip'd: capped by deflate's ratio before loading */
    const char *pz = tu_path("big.nii.gz");
    gzFile gzf = gzopen(pz, "wb");
    gzwrite(gzf, g, (unsigned)len);
    gzclose(gzf);
    tap_ok(rd(pz, NULL) == RTP_ERANGE && tu_diag_has(&diag, "inflates to at most", TU_END),
           "NIfTI .nii.gz claiming 864 MiB: ERANGE before allocating");
    free(g);
    free(f);
    f = tu_read(tu_path("b.nii.gz"), &len);
    const char *pg = tu_path("bad.nii.gz");
    tu_write(pg, f, len - 20);
    tap_ok(rd(pg, NULL) == RTP_EFORMAT && tu_diag_has(&diag, "gzip", TU_END),
           "NIfTI .nii.gz cut short: EFORMAT");
    free(f);
    tu_write(pb, "this is not a NIfTI header at all", 33);
    tap_ok(rd(pb, NULL) == RTP_EFORMAT && tu_diag_has(&diag, pb, TU_END),
           "garbage .nii: EFORMAT naming the file");
}

static void test_detect(void)
{
    tap_ok(rtp_volume_detect(tu_path("a.nrrd")) == RTP_VOLUME_FORMAT_NRRD &&
               rtp_volume_detect(tu_path("b.nii.gz")) == RTP_VOLUME_FORMAT_NIFTI &&
               rtp_volume_detect(tu_path("s8.raw")) == RTP_VOLUME_FORMAT_SEED,
           "auto format from the extension");
    size_t len;
    uint8_t *f = tu_read(tu_path("a.nrrd"), &len);
    tu_write(tu_path("nrrd.dat"), f, len);
    free(f);
    f = tu_read(tu_path("c.nii"), &len);
    tu_write(tu_path("nifti2.dat"), f, len);
    free(f);
    tap_ok(rtp_volume_detect(tu_path("nrrd.dat")) == RTP_VOLUME_FORMAT_NRRD &&
               rtp_volume_detect(tu_path("nifti2.dat")) == RTP_VOLUME_FORMAT_NIFTI,
           "auto format from the magic (NRRD, sizeof_hdr 540)");
    tap_ok(rtp_volume_format_parse("nifti") == RTP_VOLUME_FORMAT_NIFTI &&
               rtp_volume_format_parse("auto") == RTP_VOLUME_FORMAT_UNKNOWN &&
               rtp_volume_format_parse("dicom") == RTP_VOLUME_FORMAT_DICOM &&
               rtp_volume_format_parse("bogus") == RTP_VOLUME_FORMAT_COUNT,
           "--format names");
}

/* A copy of a.nii (NIfTI-1, i16, slope 2) with n bytes at off replaced. */
static int nifti_patch(const char *name, size_t off, const void *bytes, size_t n)
{
    size_t len;
    uint8_t *f = tu_read(tu_path("a.nii"), &len);
    if (!f || off + n > len)
        return -1;
    memcpy(f + off, bytes, n);
    int rc = tu_write(tu_path(name), f, len);
    free(f);
    return rc;
}

static int nifti_i16(const char *name, size_t off, int16_t v)
{
    return nifti_patch(name, off, &v, 2);
}

static int nifti_f32(const char *name, size_t off, float v)
{
    return nifti_patch(name, off, &v, 4);
}

/* Headers that lie: every out-of-range or non-finite field is refused
 * naming the file, the field and the value (issue 13). NIfTI-1 offsets:
 * dim 40, pixdim 76, vox_offset 108, scl_slope 112, scl_inter 116, magic
 * 344. */
static void test_hostile_headers(void)
{
    const char *p = tu_path("h.nii");
    static const struct {
        size_t off;
        int16_t v;
        int code;
        const char *want;
    } dims[] = {
        {42, -32, RTP_ERANGE, "dim[1] -32 is outside"},
        {46, 0, RTP_ERANGE, "dim[3] 0 is outside"},
        {40, 0, RTP_EFORMAT, "dim[0] 0 is outside 1..7"},
        {40, 8, RTP_EFORMAT, "dim[0] 8 is outside 1..7"},
    };
    for (size_t i = 0; i < sizeof dims / sizeof dims[0]; i++) {
        nifti_i16("h.nii", dims[i].off, dims[i].v);
        tap_ok(rd(p, NULL) == dims[i].code && tu_diag_has(&diag, p, dims[i].want, TU_END),
               "NIfTI %s refused (%s)", dims[i].want, diag.msg);
    }
    nifti_patch("h.nii", 344, "xx1", 4);
    tap_ok(rd(p, NULL) == RTP_EFORMAT && tu_diag_has(&diag, p, "magic 'xx1'", TU_END),
           "NIfTI magic xx1 refused (%s)", diag.msg);
    static const struct {
        size_t off;
        float v;
        const char *want;
    } fl[] = {
        {108, NAN, "vox_offset nan"},       {108, INFINITY, "vox_offset inf"},
        {108, -16.0f, "vox_offset -16"},    {108, 1e9f, "vox_offset 1000000000 is past the end"},
        {80, NAN, "pixdim[1] nan"},         {84, INFINITY, "pixdim[2] inf"},
        {88, 1e30f, "pixdim[3] 1e+30"},     {112, NAN, "scl_slope nan"},
        {116, -INFINITY, "scl_inter -inf"},
    };
    for (size_t i = 0; i < sizeof fl / sizeof fl[0]; i++) {
        nifti_f32("h.nii", fl[i].off, fl[i].v);
        tap_ok(rd(p, NULL) != 0 && tu_diag_has(&diag, p, fl[i].want, TU_END),
               "NIfTI %s refused (%s)", fl[i].want, diag.msg);
    }
    /* finite but absurd: the scaled range leaves float */
    nifti_f32("h.nii", 112, 3e38f);
    double r[2];
    tap_ok(rd(p, NULL) == 0 && rtp_volume_range(&vol, r, NULL, &diag) == RTP_ERANGE &&
               tu_diag_has(&diag, p, "scl_slope 3e+38", "beyond a float", TU_END),
           "NIfTI scl_slope 3e38: the range is refused at load (%s)", diag.msg);
    /* NIfTI-2: 64-bit dims */
    size_t len;
    uint8_t *f = tu_read(tu_path("c.nii"), &len);
    int64_t d64 = -32;
    memcpy(f + 16 + 8 * 2, &d64, 8);
    const char *p2 = tu_path("h2.nii");
    tu_write(p2, f, len);
    free(f);
    tap_ok(rd(p2, NULL) == RTP_ERANGE && tu_diag_has(&diag, p2, "dim[2] -32", TU_END),
           "NIfTI-2 dim[2] -32 refused (%s)", diag.msg);

    /* NRRD: sizes that overflow, bounds on lines */
    const char *pn = tu_path("h.nrrd");
    char hdr[256];
    int hl = snprintf(hdr, sizeof hdr,
                      "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 18446744073709551617 2 2\n"
                      "encoding: raw\n\n");
    tu_write(pn, hdr, (size_t)hl);
    tap_ok(rd(pn, NULL) == RTP_ERANGE &&
               tu_diag_has(&diag, pn, "axis 0 size 18446744073709551617 is outside", TU_END),
           "NRRD size 2^64+1 refused (%s)", diag.msg);
    size_t cap = 5000 * 16 + 256;
    char *big = malloc(cap);
    size_t n = (size_t)snprintf(big, cap,
                                "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\n"
                                "encoding: raw\n");
    for (int i = 0; i < 5000; i++)
        n += (size_t)snprintf(big + n, cap - n, "k%d:=v\n", i);
    n += (size_t)snprintf(big + n, cap - n, "\n");
    memset(big + n, 0, 8);
    tu_write(pn, big, n + 8);
    free(big);
    tap_ok(rd(pn, NULL) == RTP_ERANGE && tu_diag_has(&diag, pn, "more than 4096 lines", TU_END),
           "NRRD with 5000 key/value lines refused before Teem (%s)", diag.msg);
    size_t ll = 70000;
    big = malloc(ll + 256);
    n = (size_t)snprintf(big, 256, "NRRD0004\ntype: uchar\ndimension: 3\nk:=");
    memset(big + n, 'x', ll);
    n += ll;
    n += (size_t)snprintf(big + n, 256, "\nsizes: 2 2 2\nencoding: raw\n\n");
    tu_write(pn, big, n);
    free(big);
    tap_ok(rd(pn, NULL) == RTP_ERANGE && tu_diag_has(&diag, pn, "line 4 is longer", TU_END),
           "NRRD header line of 70000 bytes refused (%s)", diag.msg);
}

/* Inputs that are not regular files are refused by kind, without blocking
 * (a FIFO blocked open() forever); alarm() turns a hang into a failure. */
static void test_hostile_files(void)
{
    alarm(20);
    const char *fifo = tu_path("fifo.nii");
    unlink(fifo);
    tap_ok(mkfifo(fifo, 0600) == 0 && rd(fifo, NULL) == RTP_EIO &&
               tu_diag_has(&diag, fifo, "is a FIFO", TU_END),
           "FIFO input refused by kind (%s)", diag.msg);
    const char *fraw = tu_path("fifo.raw");
    unlink(fraw);
    mkfifo(fraw, 0600);
    const char *nh = tu_path("fifo.nhdr");
    char hdr[256];
    int hl = snprintf(hdr, sizeof hdr,
                      "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                      "data file: %s\n",
                      strrchr(fraw, '/') + 1);
    tu_write(nh, hdr, (size_t)hl);
    tap_ok(rd(nh, NULL) == RTP_EIO && tu_diag_has(&diag, nh, "data file", "is a FIFO", TU_END),
           "NRRD detached data file that is a FIFO refused (%s)", diag.msg);
    tap_ok(rd("/dev/null", NULL) == RTP_EIO &&
               tu_diag_has(&diag, "/dev/null", "is a character device", TU_END),
           "character device refused (%s)", diag.msg);
    const char *dir = tu_path("adir.nrrd");
    mkdir(dir, 0700);
    tap_ok(rd(dir, NULL) == RTP_EIO && tu_diag_has(&diag, dir, "is a directory", TU_END),
           "directory refused (%s)", diag.msg);
    rmdir(dir);
    /* a folder is a DICOM series; this program links no GDCM reader */
    dir = tu_path("series");
    mkdir(dir, 0700);
    tap_ok(rd(dir, NULL) == RTP_EUNSUP && tu_diag_has(&diag, dir, "without GDCM", TU_END),
           "a folder without the DICOM reader linked: refused by name (%s)", diag.msg);
    rmdir(dir);
    const char *sp = tu_path("sock.nii");
    unlink(sp);
    int s = socket(AF_UNIX, SOCK_STREAM, 0);
    struct sockaddr_un a = {.sun_family = AF_UNIX};
    snprintf(a.sun_path, sizeof a.sun_path, "%s", sp);
    bool bound = s >= 0 && bind(s, (struct sockaddr *)&a, sizeof a) == 0;
    tap_ok(bound && rd(sp, NULL) == RTP_EIO && tu_diag_has(&diag, sp, "is a socket", TU_END),
           "socket refused (%s)", diag.msg);
    if (s >= 0)
        close(s);
    unlink(sp);
    unlink(fifo);
    unlink(fraw);
    const char *pp = tu_path("noperm.nii");
    size_t len;
    uint8_t *f = tu_read(tu_path("a.nii"), &len);
    tu_write(pp, f, len);
    free(f);
    chmod(pp, 0);
    if (geteuid() == 0)
        printf("ok %d - # SKIP permission denied: root reads a mode-0 file "
               "(tests/loader/hostile.sh runs it as nobody)\n",
               ++tap_count);
    else
        tap_ok(rd(pp, NULL) == RTP_EIO && tu_diag_has(&diag, pp, "permission denied", TU_END) &&
                   !tu_diag_has(&diag, "NIfTI", TU_END),
               "unreadable file: permission denied, not 'not a NIfTI header' (%s)", diag.msg);
    alarm(0);
}

/* Debian's mricron-data brain: --info against nifticlib's own reading. */
static void test_ch2(void)
{
    const char *ch2 = "/usr/share/mricron/templates/ch2.nii.gz";
    const char *bin = getenv("RTP_BIN");
    if (access(ch2, R_OK) != 0 || !bin)
        return;
    nifti_image *nim = nifti_image_read(ch2, 0);
    if (!nim) {
        tap_ok(false, "nifticlib reads the ch2 header");
        return;
    }
    char cmd[1024], line[256];
    snprintf(cmd, sizeof cmd, "%s/rtp-loader --info %s", bin, ch2);
    FILE *p = popen(cmd, "r");
    long sx = -1, sy = -1, sz = -1;
    double dx = -1, dy = -1, dz = -1;
    char fmt[32] = "";
    while (p && fgets(line, sizeof line, p)) {
        sscanf(line, "sizes: %ld %ld %ld", &sx, &sy, &sz);
        sscanf(line, "spacing: %lf %lf %lf", &dx, &dy, &dz);
        sscanf(line, "format: %31s", fmt);
    }
    int rc = p ? pclose(p) : -1;
    tap_ok(rc == 0 && sx == nim->nx && sy == nim->ny && sz == nim->nz,
           "ch2.nii.gz --info sizes %ld %ld %ld match nifticlib", sx, sy, sz);
    tap_ok(fabs(dx - fabs(nim->dx)) < 1e-5 && fabs(dy - fabs(nim->dy)) < 1e-5 &&
               fabs(dz - fabs(nim->dz)) < 1e-5 && strcmp(fmt, "nifti1") == 0,
           "ch2.nii.gz --info spacing %g %g %g and format match", dx, dy, dz);
    nifti_image_free(nim);
}

int main(void)
{
    test_seed();
    test_raw();
    test_nrrd();
    test_nifti();
    test_detect();
    test_hostile_headers();
    test_hostile_files();
    test_ch2();
    rtp_volume_free(&vol);
    tu_cleanup();
    return tap_done();
}
