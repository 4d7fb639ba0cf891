/* loader/volume_nrrd: NRRD through Teem. The header is read first (no data)
 * and checked against the data file's size; raw data is then mapped
 * directly, gzip'd data inflated with zlib into one buffer of exactly the
 * header's size (Teem leaks its gzip state on a corrupt stream). */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <teem/nrrd.h>

#include "loader/volume_int.h"

/* Takes Teem's innermost reason into diag: biff lists one message per
 * line, "[nrrd] function: text", outermost first. */
static int teem_err(struct rtp_diag *diag, int code, const char *path, const char *what)
{
    char *err = biffGetDone(NRRD);
    const char *reason = "no reason given";
    if (err) {
        size_t n = strlen(err);
        while (n && (err[n - 1] == '\n' || err[n - 1] == ' '))
            err[--n] = 0;
        char *line = strrchr(err, '\n');
        line = line ? line + 1 : err;
        char *p = strstr(line, "] ");
        if (p)
            line = p + 2;
        p = strstr(line, ": ");
        if (p && p[2])
            line = p + 2;
        for (p = line; *p; p++)
            if (*p == '\t')
                *p = ' ';
        reason = line;
    }
    rtp_diag_set(diag, code, "%s: %s: %s", path, what, reason);
    free(err);
    return code;
}

/* Bounds on a NRRD header, checked by prescan before Teem parses it: Teem
 * searches its key/value pairs and comments linearly per line, so nrrdLoad
 * took 2.4 s for 20 000 key/value lines and 8.1 s for 200 000 comment lines
 * (Debian's Teem 1.12, measured with rtp-loader --info), deaf to SIGTERM.
 * Real headers have tens of lines (DWI: a few hundred gradient keys). */
#define NRRD_LINES_MAX 4096
#define NRRD_LINE_MAX 65536
#define NRRD_HEADER_MAX (4u << 20)

/* Checks the sizes field's numbers (Teem reads 2^64+1 as 1). */
static int check_sizes_field(const char *path, const char *v, struct rtp_diag *diag)
{
    int axis = 0;
    for (const char *p = v; *p;) {
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p)
            break;
        const char *t = p;
        uint64_t n = 0;
        bool big = false;
        while (isdigit((unsigned char)*p)) {
            if (n > RTP_VOLUME_DIM_MAX)
                big = true;
            else
                n = n * 10 + (uint64_t)(*p - '0');
            p++;
        }
        int len = 0;
        while (t[len] && t[len] != ' ' && t[len] != '\t')
            len++;
        if (p == t || (*p && *p != ' ' && *p != '\t'))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: sizes '%s': axis %d size '%.*s' is not a "
                                "number",
                                path, v, axis, len > 40 ? 40 : len, t);
        if (big || n == 0 || n > RTP_VOLUME_DIM_MAX)
            return rtp_diag_set(diag, RTP_ERANGE,
                                "%s: sizes '%.80s': axis %d size %.*s is "
                                "outside 1..%d",
                                path, v, axis, len > 40 ? 40 : len, t, RTP_VOLUME_DIM_MAX);
        axis++;
    }
    return 0;
}

/* Refuses a detached data file that is not a regular file (a FIFO would
 * block Teem's open). Lists and patterns are left to Teem: more than one
 * file is refused after the header anyway. */
static int check_data_file(const char *path, const char *v, struct rtp_diag *diag)
{
    if (strcmp(v, "LIST") == 0 || strpbrk(v, " \t"))
        return 0;
    if (strcmp(v, "-") == 0)
        return rtp_diag_set(diag, RTP_EUNSUP, "%s: data file '-' (standard input) unsupported",
                            path);
    char full[2 * RTP_STR_MAX + 8];
    const char *slash = strrchr(path, '/');
    if (v[0] == '/' || !slash)
        snprintf(full, sizeof full, "%s", v);
    else
        snprintf(full, sizeof full, "%.*s/%s", (int)(slash - path), path, v);
    char who[RTP_STR_MAX + 16];
    snprintf(who, sizeof who, "%s: data file", path);
    return rtp_volume_open(full, who, NULL, NULL, diag);
}

/* Reads the header (up to its blank line, or the whole .nhdr) with the
 * bounds above, polling o->stop, and checks the fields Teem would accept
 * wrongly (sizes) or block on (data file). */
static int prescan(const char *path, const struct rtp_volume_read_opts *o, struct rtp_diag *diag)
{
    int fd = -1;
    int rc = rtp_volume_open(path, NULL, &fd, NULL, diag);
    if (rc)
        return rc;
    char *line = malloc(NRRD_LINE_MAX + 1);
    uint8_t *buf = malloc(1 << 16);
    if (!line || !buf) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory", path);
        goto out_free;
    }
    size_t len = 0, total = 0;
    unsigned lines = 0;
    bool done = false;
    while (!done) {
        if (o && o->stop && *o->stop) {
            rc = rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", path);
            goto out_free;
        }
        ssize_t n = read(fd, buf, 1 << 16);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            rc = rtp_diag_set(diag, RTP_EIO, "%s: read: %s", path, strerror(errno));
            goto out_free;
        }
        bool eof = n == 0;
        for (ssize_t i = 0; i <= n && !done; i++) {
            bool end = i == n ? eof && len > 0 : buf[i] == '\n';
            if (i == n && !end)
                break;
            if (!end) {
                if (len >= NRRD_LINE_MAX) {
                    rc = rtp_diag_set(diag, RTP_ERANGE,
                                      "%s: header line %u is longer than %d bytes: refused", path,
                                      lines + 1, NRRD_LINE_MAX);
                    goto out_free;
                }
                line[len++] = (char)buf[i];
                continue;
            }
            if (len && line[len - 1] == '\r')
                len--;
            line[len] = 0;
            total += len + 1;
            if (++lines > NRRD_LINES_MAX || total > NRRD_HEADER_MAX) {
                rc = rtp_diag_set(diag, RTP_ERANGE,
                                  "%s: header has more than %d lines or %u bytes (fields, "
                                  "key/value pairs, comments): refused",
                                  path, NRRD_LINES_MAX, NRRD_HEADER_MAX);
                goto out_free;
            }
            if (len == 0 && lines > 1) {
                done = true; /* the blank line before attached data */
                break;
            }
            char *colon = strstr(line, ": ");
            if (line[0] != '#' && colon && !(colon > line && colon[-1] == ':')) {
                *colon = 0;
                const char *v = colon + 2;
                while (*v == ' ')
                    v++;
                if (strcmp(line, "sizes") == 0)
                    rc = check_sizes_field(path, v, diag);
                else if (strcmp(line, "data file") == 0 || strcmp(line, "datafile") == 0)
                    rc = check_data_file(path, v, diag);
                if (rc)
                    goto out_free;
            }
            len = 0;
        }
        if (eof)
            break;
    }
out_free:
    free(line);
    free(buf);
    close(fd);
    return rc;
}

/* Closes the data file Teem kept open for us, then frees the state. */
static void nio_free(NrrdIoState **nio)
{
    if (!*nio)
        return;
    if ((*nio)->dataFile) {
        fclose((*nio)->dataFile);
        (*nio)->dataFile = NULL;
    }
    nrrdIoStateNix(*nio);
    *nio = NULL;
}

static enum rtp_voxel voxel_of(int t)
{
    switch (t) {
    case nrrdTypeUChar:
        return RTP_VOXEL_U8;
    case nrrdTypeChar:
        return RTP_VOXEL_I8;
    case nrrdTypeUShort:
        return RTP_VOXEL_U16;
    case nrrdTypeShort:
        return RTP_VOXEL_I16;
    case nrrdTypeFloat:
        return RTP_VOXEL_F32;
    default:
        return RTP_VOXEL_UNKNOWN;
    }
}

int rtp_volume_read_nrrd(const char *path, const struct rtp_volume_read_opts *o,
                         struct rtp_volume *out, struct rtp_diag *diag)
{
    char b1[32], b2[32], b3[32];
    int rc = 0;
    nrrdStateVerboseIO = 0;
    /* Teem would also parse PNM, VTK, text... (and leak on some of their
     * errors): only NRRD files get that far */
    char magic[9] = {0};
    int mfd = -1;
    rc = rtp_volume_open(path, NULL, &mfd, NULL, diag);
    if (rc)
        return rc;
    ssize_t mr = pread(mfd, magic, sizeof magic, 0);
    close(mfd);
    size_t mn = mr > 0 ? (size_t)mr : 0;
    /* the magic alone on the first line (Teem leaks when it is not) */
    bool ok = mn == 9 && memcmp(magic, "NRRD000", 7) == 0 && magic[7] >= '1' && magic[7] <= '9' &&
              (magic[8] == '\n' || magic[8] == '\r');
    for (size_t i = 0; i < mn; i++)
        if (magic[i] < 0x20 || magic[i] > 0x7e)
            magic[i] = '?';
    if (!ok)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: first line '%.*s' is not a NRRD magic "
                            "NRRD0001..NRRD0009",
                            path, (int)mn, mn ? magic : "");
    rc = prescan(path, o, diag);
    if (rc)
        return rc;
    Nrrd *hn = nrrdNew();
    NrrdIoState *nio = nrrdIoStateNew();
    if (!hn || !nio) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory", path);
        goto out_free;
    }
    nio->skipData = AIR_TRUE;
    nio->keepNrrdDataFileOpen = AIR_TRUE;
    if (nrrdLoad(hn, path, nio)) {
        rc = teem_err(diag, RTP_EFORMAT, path, "NRRD header");
        goto out_free;
    }
    if (hn->dim != 3) {
        rc = rtp_diag_set(diag, RTP_EUNSUP, "%s: dimension %u unsupported: want 3", path, hn->dim);
        goto out_free;
    }
    for (unsigned i = 0; i < 3; i++) {
        size_t s = hn->axis[i].size;
        if (s == 0 || s > RTP_VOLUME_DIM_MAX) {
            rc = rtp_diag_set(diag, RTP_ERANGE,
                              "%s: sizes %zux%zux%zu: axis %u size %zu is "
                              "outside 1..%d",
                              path, hn->axis[0].size, hn->axis[1].size, hn->axis[2].size, i, s,
                              RTP_VOLUME_DIM_MAX);
            goto out_free;
        }
        out->sizes[i] = (uint32_t)s;
    }
    out->type = voxel_of(hn->type);
    if (out->type == RTP_VOXEL_UNKNOWN) {
        rc = rtp_diag_set(diag, RTP_EUNSUP,
                          "%s: type %s unsupported: want uchar, signed char, "
                          "ushort, short or float",
                          path, airEnumStr(nrrdType, hn->type));
        goto out_free;
    }
    for (unsigned i = 0; i < 3; i++) {
        double sp = 1.0;
        double vec[NRRD_SPACE_DIM_MAX];
        int st = nrrdSpacingCalculate(hn, i, &sp, vec);
        if (st == nrrdSpacingStatusNone || st == nrrdSpacingStatusUnknown || !isfinite(sp) ||
            sp == 0.0)
            sp = 1.0;
        out->spacing[i] = (float)fabs(sp);
    }
    unsigned nfiles = nio->dataFNArr ? nio->dataFNArr->len : 0;
    if (nfiles > 1 || !nio->dataFile) {
        rc = rtp_diag_set(diag, RTP_EUNSUP, "%s: data in %u files unsupported: want one", path,
                          nfiles);
        goto out_free;
    }
    struct stat st;
    if (fstat(fileno(nio->dataFile), &st) != 0) {
        rc =
            rtp_diag_set(diag, RTP_EIO, "%s: cannot stat the data file: %s", path, strerror(errno));
        goto out_free;
    }
    uint64_t dsize = (uint64_t)st.st_size;
    uint64_t need = rtp_volume_count(out) * rtp_voxel_size(out->type);
    if (nio->encoding == nrrdEncodingRaw) {
        if (nrrdLineSkip(nio->dataFile, nio) || nrrdByteSkip(nio->dataFile, hn, nio)) {
            rc = teem_err(diag, RTP_EFORMAT, path, "NRRD data skip");
            goto out_free;
        }
        long pos = ftell(nio->dataFile);
        if (pos < 0 || (uint64_t)pos > dsize || need > dsize - (uint64_t)pos) {
            rc =
                rtp_diag_set(diag, RTP_EFORMAT,
                             "%s: sizes %ux%ux%u of %s need %s but the data "
                             "file holds %s after offset %ld (truncated)",
                             path, out->sizes[0], out->sizes[1], out->sizes[2],
                             rtp_voxel_name(out->type), rtp_volume_bytes_str(need, b1),
                             rtp_volume_bytes_str(
                                 pos >= 0 && (uint64_t)pos < dsize ? dsize - (uint64_t)pos : 0, b2),
                             pos);
            goto out_free;
        }
        out->big_endian = rtp_voxel_size(out->type) > 1 && nio->endian == airEndianBig;
        rc = rtp_volume_map_fd(fileno(nio->dataFile), path, (uint64_t)pos, need, out, diag);
        if (rc)
            goto out_free;
    } else if (nio->encoding == nrrdEncodingGzip) {
        if (need > rtp_volume_gzip_cap(dsize)) {
            rc = rtp_diag_set(diag, RTP_ERANGE,
                              "%s: sizes %ux%ux%u of %s need %s but a gzip "
                              "stream of %s inflates to at most %s",
                              path, out->sizes[0], out->sizes[1], out->sizes[2],
                              rtp_voxel_name(out->type), rtp_volume_bytes_str(need, b1),
                              rtp_volume_bytes_str(dsize, b2),
                              rtp_volume_bytes_str(rtp_volume_gzip_cap(dsize), b3));
            goto out_free;
        }
        /* line skip counts raw lines before the stream; byte skip counts
         * decompressed bytes (NRRD format spec) */
        if (nrrdLineSkip(nio->dataFile, nio)) {
            rc = teem_err(diag, RTP_EFORMAT, path, "NRRD line skip");
            goto out_free;
        }
        long pos = ftell(nio->dataFile);
        if (pos < 0 || nio->byteSkip < 0) {
            rc = rtp_diag_set(diag, RTP_EUNSUP, "%s: byte skip %ld with gzip unsupported", path,
                              nio->byteSkip);
            goto out_free;
        }
        rc = rtp_volume_inflate(path, fileno(nio->dataFile), (uint64_t)pos, (uint64_t)nio->byteSkip,
                                need, o, out, diag);
        if (rc)
            goto out_free;
        out->big_endian = rtp_voxel_size(out->type) > 1 && nio->endian == airEndianBig;
    } else {
        rc = rtp_diag_set(diag, RTP_EUNSUP, "%s: encoding %s unsupported: want raw or gzip", path,
                          nio->encoding ? nio->encoding->name : "?");
        goto out_free;
    }
    snprintf(out->format, sizeof out->format, "nrrd");
out_free:
    nio_free(&nio);
    if (hn)
        nrrdNix(hn);
    return rc;
}
