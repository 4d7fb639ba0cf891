/* rtp-phantom's writers: the seed's raw format, plain raw, NRRD (attached
 * or detached, raw or gzip), NIfTI-1 (nifticlib) and MetaImage (attached,
 * detached or a LIST of slices; raw or zlib). Every file is written
 * to a temporary name in the same folder and renamed into place, by slabs. */
#include "tools/phantom/phantom_tool.h"

#include <assert.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <nifti2_io.h>

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "rtp-phantom writes little-endian voxels from memory as they are"
#endif

static bool ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    return n > m && strcmp(s + n - m, suffix) == 0;
}

enum rtp_phantom_format rtp_phantom_format_of(const char *path)
{
    if (!path)
        return RTP_PFMT_UNKNOWN;
    if (ends_with(path, ".dat"))
        return RTP_PFMT_DAT;
    if (ends_with(path, ".raw"))
        return RTP_PFMT_RAW;
    if (ends_with(path, ".nrrd"))
        return RTP_PFMT_NRRD;
    if (ends_with(path, ".nhdr"))
        return RTP_PFMT_NHDR;
    if (ends_with(path, ".nii.gz"))
        return RTP_PFMT_NIIGZ;
    if (ends_with(path, ".nii"))
        return RTP_PFMT_NII;
    if (ends_with(path, ".mha"))
        return RTP_PFMT_MHA;
    if (ends_with(path, ".mhd"))
        return RTP_PFMT_MHD;
    if (ends_with(path, ".dcm"))
        return RTP_PFMT_DCM;
    if (ends_with(path, "/"))
        return RTP_PFMT_DICOM;
    return RTP_PFMT_UNKNOWN;
}

/* ---- atomic files ------------------------------------------------------ */

struct afile {
    char tmp[4096];
    const char *path;
    int fd;
    gzFile gz;
};

/* Opens a temporary file beside path; suffix (may be "") ends its name. */
static int afile_open(struct afile *f, const char *path, const char *suffix, struct rtp_diag *diag)
{
    f->path = path;
    f->gz = NULL;
    f->fd = -1;
    int n = snprintf(f->tmp, sizeof f->tmp, "%s.tmp-XXXXXX%s", path, suffix);
    if (n < 0 || (size_t)n >= sizeof f->tmp)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: path too long", path);
    f->fd = mkstemps(f->tmp, (int)strlen(suffix));
    if (f->fd < 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot create %s: %s", path, f->tmp,
                            strerror(errno));
    if (fchmod(f->fd, 0644) < 0) {
        /* harmless: the file keeps mkstemp's 0600 */
    }
    return 0;
}

static int afile_gzip(struct afile *f, struct rtp_diag *diag)
{
    int fd2 = dup(f->fd);
    if (fd2 < 0)
        return rtp_diag_set(diag, RTP_ESYS, "%s: dup: %s", f->path, strerror(errno));
    f->gz = gzdopen(fd2, "wb6");
    if (!f->gz) {
        close(fd2);
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: gzdopen failed", f->path);
    }
    return 0;
}

static int afile_write(struct afile *f, const void *buf, size_t len, struct rtp_diag *diag)
{
    const uint8_t *p = buf;
    while (len > 0) {
        size_t chunk = len > ((size_t)1 << 30) ? ((size_t)1 << 30) : len;
        if (f->gz) {
            int w = gzwrite(f->gz, p, (unsigned)chunk);
            if (w <= 0)
                return rtp_diag_set(diag, RTP_EIO, "%s: gzip write failed", f->path);
            chunk = (size_t)w;
        } else {
            ssize_t w = write(f->fd, p, chunk);
            if (w < 0 && errno == EINTR)
                continue;
            if (w <= 0)
                return rtp_diag_set(diag, RTP_EIO, "%s: write: %s", f->path,
                                    w < 0 ? strerror(errno) : "no progress");
            chunk = (size_t)w;
        }
        p += chunk;
        len -= chunk;
    }
    return 0;
}

/* Flushes, closes and renames into place (ok) or removes the temp file. */
static int afile_close(struct afile *f, bool ok, struct rtp_diag *diag)
{
    int rc = 0;
    if (f->gz) {
        if (gzclose(f->gz) != Z_OK && ok)
            rc = rtp_diag_set(diag, RTP_EIO, "%s: gzip close failed", f->path);
        f->gz = NULL;
    }
    if (f->fd >= 0) {
        if (close(f->fd) < 0 && ok && rc == 0)
            rc = rtp_diag_set(diag, RTP_EIO, "%s: close: %s", f->path, strerror(errno));
        f->fd = -1;
    }
    if (ok && rc == 0 && rename(f->tmp, f->path) < 0)
        rc =
            rtp_diag_set(diag, RTP_EIO, "%s: rename from %s: %s", f->path, f->tmp, strerror(errno));
    if (!ok || rc < 0)
        unlink(f->tmp);
    return rc;
}

/* ---- slabs ------------------------------------------------------------ */

/* A volume is generated and written by slabs of whole z-slices, so a 1024^3
 * u16 file (2 GiB) needs about 24 MiB of memory rather than 4 GiB of floats
 * plus 2 GiB of voxels; a slab's rows are split over threads. */
#define SLAB_BYTES ((size_t)16 << 20)

struct gen {
    const struct rtp_phantom_truth *t;
    enum rtp_voxel type;
    double lo, hi;
    unsigned nthreads;
    uint32_t slab_nz; /* z-slices per slab */
    float *f;         /* slab_nz slices of floats */
    void *vox;        /* the same converted (f for f32) */
};

struct fill_job {
    const struct rtp_phantom_truth *t;
    uint32_t z0, nz, j0, nj;
    float *out;
};

static void *fill_thread(void *arg)
{
    struct fill_job *j = arg;
    for (uint32_t k = 0; k < j->nz; k++)
        rtp_phantom_fill(j->t, j->z0 + k, 1, j->j0, j->nj,
                         j->out + (size_t)k * j->t->sizes[0] * j->t->sizes[1]);
    return NULL;
}

static int gen_init(struct gen *g, const struct rtp_phantom_truth *t, enum rtp_voxel type,
                    double lo, double hi, unsigned nthreads, const char *path,
                    struct rtp_diag *diag)
{
    memset(g, 0, sizeof *g);
    g->t = t;
    g->type = type;
    g->lo = lo;
    g->hi = hi;
    g->nthreads = nthreads ? nthreads : 1;
    if (g->nthreads > t->sizes[1])
        g->nthreads = t->sizes[1];
    assert(t->sizes[0] && t->sizes[1] && t->sizes[2]); /* checked by the callers */
    size_t slice = (size_t)t->sizes[0] * t->sizes[1];
    size_t nz = SLAB_BYTES / (slice * sizeof(float));
    g->slab_nz = (uint32_t)(nz < 1 ? 1 : nz > t->sizes[2] ? t->sizes[2] : nz);
    size_t n = slice * g->slab_nz;
    g->f = malloc(n * sizeof *g->f);
    g->vox = type == RTP_VOXEL_F32 ? (void *)g->f : malloc(n * rtp_voxel_size(type));
    if (!g->f || !g->vox) {
        if (g->vox != (void *)g->f)
            free(g->vox);
        free(g->f);
        g->f = NULL;
        g->vox = NULL;
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: %zu voxels of slab", path, n);
    }
    return 0;
}

static void gen_free(struct gen *g)
{
    if (g->vox != (void *)g->f)
        free(g->vox);
    free(g->f);
    g->f = NULL;
    g->vox = NULL;
}

/* Generates slices z0..z0+nz-1 into g->vox; returns its byte count or a
 * negative RTP_E* code. */
static int gen_slab(struct gen *g, uint32_t z0, uint32_t nz, size_t *nbytes, const char *path,
                    struct rtp_diag *diag)
{
    const struct rtp_phantom_truth *t = g->t;
    struct fill_job jobs[RTP_PHANTOM_THREADS_MAX];
    pthread_t tid[RTP_PHANTOM_THREADS_MAX];
    unsigned started = 0;
    uint32_t ny = t->sizes[1];
    for (unsigned i = 0; i < g->nthreads; i++) {
        uint32_t a = (uint32_t)((uint64_t)ny * i / g->nthreads);
        uint32_t b = (uint32_t)((uint64_t)ny * (i + 1) / g->nthreads);
        jobs[i] = (struct fill_job){t, z0, nz, a, b - a, g->f};
    }
    for (unsigned i = 1; i < g->nthreads; i++) {
        if (pthread_create(&tid[i], NULL, fill_thread, &jobs[i]) != 0)
            break;
        started = i;
    }
    /* rows no thread took are done here */
    for (unsigned i = started + 1; i < g->nthreads; i++)
        fill_thread(&jobs[i]);
    fill_thread(&jobs[0]);
    for (unsigned i = 1; i <= started; i++)
        pthread_join(tid[i], NULL);
    size_t n = (size_t)t->sizes[0] * ny * nz;
    *nbytes = n * rtp_voxel_size(g->type);
    if (g->type == RTP_VOXEL_F32)
        return 0;
    int rc = rtp_phantom_convert(g->f, n, g->type, g->lo, g->hi, g->vox);
    if (rc < 0)
        return rtp_diag_set(diag, rc, "%s: convert to %s", path, rtp_voxel_name(g->type));
    return 0;
}

/* Where the voxels go: an atomic file (raw or gzip) or nifticlib's stream. */
struct sink {
    struct afile f;
    znzFile zf;
    z_stream *z;     /* MetaImage CompressedData: a zlib stream into f */
    uint64_t zbytes; /* compressed bytes written */
};

/* Deflates len bytes (flush: Z_NO_FLUSH or Z_FINISH) into s->f. */
static int sink_deflate(struct sink *s, const void *buf, size_t len, int flush,
                        struct rtp_diag *diag)
{
    uint8_t out[1 << 16];
    s->z->next_in = (Bytef *)buf; /* zlib reads next_in only */
    s->z->avail_in = (uInt)len;
    int zr;
    do {
        s->z->next_out = out;
        s->z->avail_out = sizeof out;
        zr = deflate(s->z, flush);
        if (zr == Z_STREAM_ERROR)
            return rtp_diag_set(diag, RTP_EIO, "%s: deflate failed", s->f.path);
        size_t n = sizeof out - s->z->avail_out;
        s->zbytes += n;
        int rc = afile_write(&s->f, out, n, diag);
        if (rc < 0)
            return rc;
    } while (s->z->avail_out == 0 || (flush == Z_FINISH && zr != Z_STREAM_END));
    return 0;
}

static int sink_write(struct sink *s, const void *buf, size_t len, struct rtp_diag *diag)
{
    if (s->z) {
        const uint8_t *p = buf;
        while (len > 0) {
            size_t chunk = len > ((size_t)1 << 30) ? ((size_t)1 << 30) : len;
            int rc = sink_deflate(s, p, chunk, Z_NO_FLUSH, diag);
            if (rc < 0)
                return rc;
            p += chunk;
            len -= chunk;
        }
        return 0;
    }
    if (!s->zf)
        return afile_write(&s->f, buf, len, diag);
    const uint8_t *p = buf;
    while (len > 0) {
        size_t chunk = len > ((size_t)1 << 30) ? ((size_t)1 << 30) : len;
        if (znzwrite(p, 1, chunk, s->zf) != chunk)
            return rtp_diag_set(diag, RTP_EIO, "%s: write of %zu voxel bytes to %s failed",
                                s->f.path, chunk, s->f.tmp);
        p += chunk;
        len -= chunk;
    }
    return 0;
}

/* Every slab of g into s. */
static int write_voxels(struct gen *g, struct sink *s, struct rtp_diag *diag)
{
    for (uint32_t z0 = 0; z0 < g->t->sizes[2]; z0 += g->slab_nz) {
        uint32_t nz = g->t->sizes[2] - z0 < g->slab_nz ? g->t->sizes[2] - z0 : g->slab_nz;
        size_t nb;
        int rc = gen_slab(g, z0, nz, &nb, s->f.path, diag);
        if (rc == 0)
            rc = sink_write(s, g->vox, nb, diag);
        if (rc < 0)
            return rc;
    }
    return 0;
}

/* ---- formats ----------------------------------------------------------- */

static int write_dat(const char *path, const struct rtp_phantom_truth *t, struct gen *g,
                     struct rtp_diag *diag)
{
    uint8_t hdr[7];
    for (int a = 0; a < 3; a++) {
        if (t->sizes[a] > 65535)
            return rtp_diag_set(diag, RTP_EINVAL,
                                "%s: sizes[%d] = %u does not fit the seed "
                                "format's u16",
                                path, a, t->sizes[a]);
        hdr[2 * a] = (uint8_t)(t->sizes[a] & 0xff);
        hdr[2 * a + 1] = (uint8_t)(t->sizes[a] >> 8);
    }
    hdr[6] = g->type == RTP_VOXEL_U8 ? 8 : 16;
    struct sink s = {.zf = NULL};
    int rc = afile_open(&s.f, path, "", diag);
    if (rc < 0)
        return rc;
    rc = afile_write(&s.f, hdr, sizeof hdr, diag);
    if (rc == 0)
        rc = write_voxels(g, &s, diag);
    int rc2 = afile_close(&s.f, rc == 0, diag);
    return rc < 0 ? rc : rc2;
}

/* path gets the voxels of g (g NULL: the len bytes of buf), raw or gzip. */
static int write_raw(const char *path, struct gen *g, const void *buf, size_t len, bool gzip,
                     struct rtp_diag *diag)
{
    struct sink s = {.zf = NULL};
    int rc = afile_open(&s.f, path, "", diag);
    if (rc < 0)
        return rc;
    if (gzip)
        rc = afile_gzip(&s.f, diag);
    if (rc == 0)
        rc = g ? write_voxels(g, &s, diag) : afile_write(&s.f, buf, len, diag);
    int rc2 = afile_close(&s.f, rc == 0, diag);
    return rc < 0 ? rc : rc2;
}

static const char *nrrd_type(enum rtp_voxel type)
{
    switch (type) {
    case RTP_VOXEL_U8:
        return "uchar";
    case RTP_VOXEL_U16:
        return "ushort";
    case RTP_VOXEL_I16:
        return "short";
    case RTP_VOXEL_F32:
        return "float";
    default:
        return NULL;
    }
}

static int nrrd_header(char *buf, size_t cap, const struct rtp_phantom_truth *t,
                       enum rtp_voxel type, bool gzip, const char *datafile)
{
    int n = snprintf(buf, cap,
                     "NRRD0004\n"
                     "# rtp-phantom %s\n"
                     "type: %s\n"
                     "dimension: 3\n"
                     "sizes: %u %u %u\n"
                     "spacings: %.17g %.17g %.17g\n"
                     "centers: cell cell cell\n"
                     "%s"
                     "encoding: %s\n"
                     "%s%s%s"
                     "\n",
                     rtp_phantom_kind_name(t->kind), nrrd_type(type), t->sizes[0], t->sizes[1],
                     t->sizes[2], t->spacing[0], t->spacing[1], t->spacing[2],
                     rtp_voxel_size(type) > 1 ? "endian: little\n" : "", gzip ? "gzip" : "raw",
                     datafile ? "data file: " : "", datafile ? datafile : "", datafile ? "\n" : "");
    return n < 0 || (size_t)n >= cap ? -1 : n;
}

static int write_nrrd(const char *path, bool detached, const struct rtp_phantom_truth *t,
                      struct gen *g, bool gzip, struct rtp_diag *diag)
{
    char hdr[1024], data[4096];
    int rc = 0;
    if (detached) {
        /* NAME.nhdr -> NAME.raw[.gz], named relative to the header */
        size_t stem = strlen(path) - strlen(".nhdr");
        int n = snprintf(data, sizeof data, "%.*s.raw%s", (int)stem, path, gzip ? ".gz" : "");
        if (n < 0 || (size_t)n >= sizeof data)
            return rtp_diag_set(diag, RTP_EINVAL, "%s: path too long", path);
        const char *dbase = strrchr(data, '/');
        dbase = dbase ? dbase + 1 : data;
        if (nrrd_header(hdr, sizeof hdr, t, g->type, gzip, dbase) < 0)
            return rtp_diag_set(diag, RTP_EINVAL, "%s: header too long", path);
        rc = write_raw(data, g, NULL, 0, gzip, diag);
        if (rc < 0)
            return rc;
        return write_raw(path, NULL, hdr, strlen(hdr), false, diag);
    }
    if (nrrd_header(hdr, sizeof hdr, t, g->type, gzip, NULL) < 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: header too long", path);
    struct sink s = {.zf = NULL};
    rc = afile_open(&s.f, path, "", diag);
    if (rc < 0)
        return rc;
    rc = afile_write(&s.f, hdr, strlen(hdr), diag);
    if (rc == 0 && gzip)
        rc = afile_gzip(&s.f, diag);
    if (rc == 0)
        rc = write_voxels(g, &s, diag);
    int rc2 = afile_close(&s.f, rc == 0, diag);
    return rc < 0 ? rc : rc2;
}

/* nifticlib writes the header and leaves the file open (write_data 2);
 * the voxels follow by slabs through its znz stream. */
static int write_nifti(const char *path, bool gz, const struct rtp_phantom_truth *t, struct gen *g,
                       struct rtp_diag *diag)
{
    enum rtp_voxel type = g->type;
    int dt = type == RTP_VOXEL_U8    ? DT_UINT8
             : type == RTP_VOXEL_U16 ? DT_UINT16
             : type == RTP_VOXEL_I16 ? DT_INT16
                                     : DT_FLOAT32;
    int64_t dims[8] = {3, t->sizes[0], t->sizes[1], t->sizes[2], 1, 1, 1, 1};
    struct sink s = {.zf = NULL};
    int rc = afile_open(&s.f, path, gz ? ".nii.gz" : ".nii", diag);
    if (rc < 0)
        return rc;
    close(s.f.fd); /* nifticlib opens the name itself */
    s.f.fd = -1;
    nifti_image *nim = nifti_make_new_nim(dims, dt, 0);
    if (!nim) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: nifti_make_new_nim failed", path);
        goto out_tmp;
    }
    nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
    nim->dx = nim->pixdim[1] = t->spacing[0];
    nim->dy = nim->pixdim[2] = t->spacing[1];
    nim->dz = nim->pixdim[3] = t->spacing[2];
    nim->xyz_units = NIFTI_UNITS_MM;
    snprintf(nim->descrip, sizeof nim->descrip, "rtp-phantom %s", rtp_phantom_kind_name(t->kind));
    if (nifti_set_filenames(nim, s.f.tmp, 0, 1) != 0) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: nifti_set_filenames(%s) failed", path, s.f.tmp);
        goto out_nim;
    }
    s.zf = nifti_image_write_hdr_img(nim, 2, "wb");
    if (!s.zf) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: nifticlib cannot write the header of %s", path,
                          s.f.tmp);
        goto out_nim;
    }
    rc = write_voxels(g, &s, diag);
    znzclose(s.zf);
    struct stat st;
    size_t want = 352 + (size_t)t->sizes[0] * t->sizes[1] * t->sizes[2] * rtp_voxel_size(type);
    if (rc == 0 &&
        (stat(s.f.tmp, &st) < 0 || (!gz && (size_t)st.st_size != want) || st.st_size == 0))
        rc = rtp_diag_set(diag, RTP_EIO,
                          "%s: nifticlib wrote no complete "
                          "file %s",
                          path, s.f.tmp);
out_nim:
    nifti_image_free(nim);
out_tmp : {
    int rc2 = afile_close(&s.f, rc == 0, diag);
    return rc < 0 ? rc : rc2;
}
}

/* ---- MetaImage --------------------------------------------------------- */

static const char *meta_type(enum rtp_voxel type)
{
    switch (type) {
    case RTP_VOXEL_U8:
        return "MET_UCHAR";
    case RTP_VOXEL_U16:
        return "MET_USHORT";
    case RTP_VOXEL_I16:
        return "MET_SHORT";
    default:
        return "MET_FLOAT";
    }
}

/* Appends to buf[*n..cap); false when it does not fit. */
static bool put(char *buf, size_t cap, size_t *n, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static bool put(char *buf, size_t cap, size_t *n, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int m = vsnprintf(buf + *n, cap - *n, fmt, ap);
    va_end(ap);
    if (m < 0 || (size_t)m >= cap - *n)
        return false;
    *n += (size_t)m;
    return true;
}

/* The header up to (not including) ElementDataFile's value, as ITK writes
 * it, into buf; its length, or -1 when cap is too small. csize_field: a
 * 20-character CompressedDataSize field at *csize_at, patched once the
 * stream is written. */
static int meta_header(char *buf, size_t cap, const struct rtp_phantom_truth *t,
                       enum rtp_voxel type, bool z, bool csize_field, size_t *csize_at)
{
    size_t n = 0;
    bool ok = put(buf, cap, &n,
                  "ObjectType = Image\n"
                  "NDims = 3\n"
                  "BinaryData = True\n"
                  "BinaryDataByteOrderMSB = False\n"
                  "CompressedData = %s\n",
                  z ? "True" : "False");
    if (ok && z && csize_field) {
        ok = put(buf, cap, &n, "CompressedDataSize = ");
        *csize_at = n;
        ok = ok && put(buf, cap, &n, "%-20s\n", "0");
    }
    ok = ok && put(buf, cap, &n,
                   "TransformMatrix = 1 0 0 0 1 0 0 0 1\n"
                   "Offset = 0 0 0\n"
                   "ElementSpacing = %.17g %.17g %.17g\n"
                   "DimSize = %u %u %u\n"
                   "ElementType = %s\n"
                   "ElementDataFile = ",
                   t->spacing[0], t->spacing[1], t->spacing[2], t->sizes[0], t->sizes[1],
                   t->sizes[2], meta_type(type));
    return ok ? (int)n : -1;
}

/* Ends a zlib stream started on s and frees it. */
static int meta_zfinish(struct sink *s, int rc, struct rtp_diag *diag)
{
    if (rc == 0)
        rc = sink_deflate(s, NULL, 0, Z_FINISH, diag);
    deflateEnd(s->z);
    s->z = NULL;
    return rc;
}

static int meta_zstart(struct sink *s, z_stream *z, struct rtp_diag *diag)
{
    memset(z, 0, sizeof *z);
    if (deflateInit(z, 6) != Z_OK)
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: deflateInit failed", s->f.path);
    s->z = z;
    s->zbytes = 0;
    return 0;
}

/* One data file at path: every voxel of g, or (g NULL) the len bytes of buf. */
static int meta_data_file(const char *path, struct gen *g, const void *buf, size_t len, bool z,
                          struct rtp_diag *diag)
{
    struct sink s = {.zf = NULL};
    z_stream zs;
    int rc = afile_open(&s.f, path, "", diag);
    if (rc < 0)
        return rc;
    if (z && (rc = meta_zstart(&s, &zs, diag)) < 0)
        goto out_close;
    rc = g ? write_voxels(g, &s, diag) : sink_write(&s, buf, len, diag);
    if (z)
        rc = meta_zfinish(&s, rc, diag);
out_close : {
    int rc2 = afile_close(&s.f, rc == 0, diag);
    return rc < 0 ? rc : rc2;
}
}

static int write_meta(const char *path, bool detached, bool list, const struct rtp_phantom_truth *t,
                      struct gen *g, bool z, struct rtp_diag *diag)
{
    char hdr[1024];
    size_t csize_at = 0;
    int rc = 0;
    if (!detached) {
        int n = meta_header(hdr, sizeof hdr, t, g->type, z, true, &csize_at);
        if (n < 0 || (size_t)n + 7 >= sizeof hdr)
            return rtp_diag_set(diag, RTP_EINVAL, "%s: header too long", path);
        strcat(hdr, "LOCAL\n");
        struct sink s = {.zf = NULL};
        z_stream zs;
        rc = afile_open(&s.f, path, "", diag);
        if (rc < 0)
            return rc;
        rc = afile_write(&s.f, hdr, strlen(hdr), diag);
        if (rc == 0 && z)
            rc = meta_zstart(&s, &zs, diag);
        if (rc == 0)
            rc = write_voxels(g, &s, diag);
        if (z && s.z)
            rc = meta_zfinish(&s, rc, diag);
        if (rc == 0 && z) {
            char num[24];
            snprintf(num, sizeof num, "%-20llu", (unsigned long long)s.zbytes);
            if (pwrite(s.f.fd, num, 20, (off_t)csize_at) != 20)
                rc = rtp_diag_set(diag, RTP_EIO, "%s: cannot patch CompressedDataSize: %s", path,
                                  strerror(errno));
        }
        int rc2 = afile_close(&s.f, rc == 0, diag);
        return rc < 0 ? rc : rc2;
    }
    /* NAME.mhd -> NAME.raw / NAME.zraw, or NAME.NNNN.raw per slice */
    size_t stem = strlen(path) - strlen(".mhd");
    const char *slash = strrchr(path, '/');
    size_t base = slash ? (size_t)(slash - path) + 1 : 0;
    const char *ext = z ? "zraw" : "raw";
    char data[4096];
    int n = meta_header(hdr, sizeof hdr, t, g->type, z, false, NULL);
    if (n < 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: header too long", path);
    size_t cap = (size_t)n + 16 + (size_t)t->sizes[2] * (stem - base + 24);
    char *text = malloc(cap);
    if (!text)
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: header of %zu bytes", path, cap);
    memcpy(text, hdr, (size_t)n + 1);
    size_t at = (size_t)n;
    if (!list) {
        snprintf(data, sizeof data, "%.*s.%s", (int)stem, path, ext);
        put(text, cap, &at, "%s\n", data + base);
        rc = meta_data_file(data, g, NULL, 0, z, diag);
    } else {
        put(text, cap, &at, "LIST\n");
        size_t slice = (size_t)t->sizes[0] * t->sizes[1] * rtp_voxel_size(g->type);
        for (uint32_t z0 = 0; z0 < t->sizes[2] && rc == 0; z0 += g->slab_nz) {
            uint32_t nz = t->sizes[2] - z0 < g->slab_nz ? t->sizes[2] - z0 : g->slab_nz;
            size_t nb;
            rc = gen_slab(g, z0, nz, &nb, path, diag);
            for (uint32_t k = 0; k < nz && rc == 0; k++) {
                snprintf(data, sizeof data, "%.*s.%04u.%s", (int)stem, path, z0 + k, ext);
                put(text, cap, &at, "%s\n", data + base);
                rc =
                    meta_data_file(data, NULL, (const uint8_t *)g->vox + k * slice, slice, z, diag);
            }
        }
    }
    if (rc == 0)
        rc = write_raw(path, NULL, text, at, false, diag);
    free(text);
    return rc;
}

/* ---- run --------------------------------------------------------------- */

/* A DICOM series (folder) or multi-frame file through write_dicom.cpp. */
static int write_dicom(const struct rtp_phantom_tool_desc *d, const struct rtp_phantom_truth *t,
                       struct gen *g, bool multiframe, struct rtp_diag *diag)
{
    struct rtp_dicom_write_desc dd = d->dicom;
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", d->out);
    size_t n = strlen(dir);
    while (n > 1 && dir[n - 1] == '/')
        dir[--n] = 0;
    dd.out = dir;
    dd.multiframe = multiframe;
    memcpy(dd.sizes, t->sizes, sizeof dd.sizes);
    dd.type = g->type;
    memcpy(dd.spacing, t->spacing, sizeof dd.spacing);
    struct rtp_dicom_writer *w = rtp_dicom_writer_open(&dd, diag);
    if (!w)
        return RTP_EINVAL;
    int rc = 0;
    size_t slice = (size_t)t->sizes[0] * t->sizes[1] * rtp_voxel_size(g->type);
    for (uint32_t z0 = 0; rc == 0 && z0 < t->sizes[2]; z0 += g->slab_nz) {
        uint32_t nz = t->sizes[2] - z0 < g->slab_nz ? t->sizes[2] - z0 : g->slab_nz;
        size_t nb;
        rc = gen_slab(g, z0, nz, &nb, d->out, diag);
        for (uint32_t k = 0; rc == 0 && k < nz; k++)
            rc = rtp_dicom_writer_slice(w, z0 + k, (const uint8_t *)g->vox + k * slice, diag);
    }
    int rc2 = rtp_dicom_writer_close(&w, rc == 0, rc ? NULL : diag);
    return rc < 0 ? rc : rc2;
}

static unsigned default_threads(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : n > RTP_PHANTOM_THREADS_MAX ? RTP_PHANTOM_THREADS_MAX : (unsigned)n;
}

int rtp_phantom_tool_run(const struct rtp_phantom_tool_desc *d, struct rtp_diag *diag)
{
    enum rtp_voxel type = d->type ? d->type : RTP_VOXEL_U16;
    enum rtp_phantom_format fmt = rtp_phantom_format_of(d->out);
    struct rtp_phantom_truth t;
    int rc;
    if (!d->out)
        return rtp_diag_set(diag, RTP_EINVAL, "--out is required");
    if (fmt == RTP_PFMT_UNKNOWN)
        return rtp_diag_set(diag, RTP_EINVAL,
                            "%s: unknown extension (want .dat, .raw, .nrrd, "
                            ".nhdr, .nii, .nii.gz, .mha, .mhd, .dcm or DIR/)",
                            d->out);
    if (type != RTP_VOXEL_U8 && type != RTP_VOXEL_U16 && type != RTP_VOXEL_I16 &&
        type != RTP_VOXEL_F32)
        return rtp_diag_set(diag, RTP_EINVAL, "--type %s: want u8, u16, i16 or f32",
                            rtp_voxel_name(type) ? rtp_voxel_name(type) : "?");
    if (fmt == RTP_PFMT_DAT && type != RTP_VOXEL_U8 && type != RTP_VOXEL_U16)
        return rtp_diag_set(diag, RTP_EINVAL,
                            "%s: --type %s: the seed's raw format (.dat) "
                            "holds u8 or u16 only",
                            d->out, rtp_voxel_name(type));
    if (d->gzip && fmt != RTP_PFMT_NRRD && fmt != RTP_PFMT_NHDR && fmt != RTP_PFMT_MHA &&
        fmt != RTP_PFMT_MHD)
        return rtp_diag_set(diag, RTP_EINVAL,
                            "%s: --gzip applies to .nrrd, .nhdr, .mha and .mhd (use "
                            ".nii.gz for gzip'd NIfTI)",
                            d->out);
    if (d->list && fmt != RTP_PFMT_MHD)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: --list applies to .mhd only", d->out);
    if (d->threads > RTP_PHANTOM_THREADS_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "--threads %u: want 1..%d", d->threads,
                            RTP_PHANTOM_THREADS_MAX);
    if ((rc = rtp_phantom_truth(&d->phantom, &t, diag)) < 0)
        return rc;
    double lo = t.lo, hi = t.hi;
    if (d->have_range) {
        lo = d->range[0];
        hi = d->range[1];
        if (!(hi > lo) || !isfinite(lo) || !isfinite(hi))
            return rtp_diag_set(diag, RTP_EINVAL, "--range %g,%g: want LO < HI, finite", lo, hi);
    } else if (t.kind == RTP_PHANTOM_HEAD && type == RTP_VOXEL_U16) {
        hi = 65535.0; /* the CT values as they are */
    } else if (t.kind == RTP_PHANTOM_HEAD && type == RTP_VOXEL_I16) {
        hi = 32767.0;
    }
    struct gen g;
    rc = gen_init(&g, &t, type, lo, hi, d->threads ? d->threads : default_threads(), d->out, diag);
    if (rc < 0)
        return rc;
    switch (fmt) {
    case RTP_PFMT_DAT:
        rc = write_dat(d->out, &t, &g, diag);
        break;
    case RTP_PFMT_RAW:
        rc = write_raw(d->out, &g, NULL, 0, false, diag);
        break;
    case RTP_PFMT_NRRD:
    case RTP_PFMT_NHDR:
        rc = write_nrrd(d->out, fmt == RTP_PFMT_NHDR, &t, &g, d->gzip, diag);
        break;
    case RTP_PFMT_MHA:
    case RTP_PFMT_MHD:
        rc = write_meta(d->out, fmt == RTP_PFMT_MHD, d->list, &t, &g, d->gzip, diag);
        break;
    case RTP_PFMT_DICOM:
    case RTP_PFMT_DCM:
        rc = write_dicom(d, &t, &g, fmt == RTP_PFMT_DCM, diag);
        break;
    default:
        rc = write_nifti(d->out, fmt == RTP_PFMT_NIIGZ, &t, &g, diag);
        break;
    }
    if (rc == 0 && !d->quiet) {
        double tmax = type == RTP_VOXEL_U8 ? 255 : type == RTP_VOXEL_U16 ? 65535 : 32767;
        double k = type == RTP_VOXEL_F32 ? 1.0 : tmax / (hi - lo);
        double o = type == RTP_VOXEL_F32 ? 0.0 : lo;
        printf("%s: %s %ux%ux%u %s spacing %g,%g,%g; ", d->out, rtp_phantom_kind_name(t.kind),
               t.sizes[0], t.sizes[1], t.sizes[2], rtp_voxel_name(type), t.spacing[0], t.spacing[1],
               t.spacing[2]);
        if (t.kind == RTP_PHANTOM_HEAD)
            printf("iso skin %g, skull %g (stored units)\n", (RTP_HEAD_ISO_SKIN - o) * k,
                   (RTP_HEAD_ISO_SKULL - o) * k);
        else
            printf("iso %g (stored units)\n", (t.iso - o) * k);
    }
    gen_free(&g);
    return rc;
}
