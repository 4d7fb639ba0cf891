/* loader/volume_meta: MetaImage (ITK's .mha with attached voxels, .mhd with
 * a detached file, a LIST or a numbered pattern of slice files), natively:
 * a bounded text header of "Key = Value" lines, every field checked, voxels
 * mapped (raw) or inflated with zlib (CompressedData); u32/i32/f64 converted. */
#include <assert.h>
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include "loader/volume_int.h"

/* Bounds on the header, read before anything else: ITK writes about 15
 * lines; a LIST header adds one name per slice (16384 slices of a 60-byte
 * name is 1 MiB). Parsing is linear, so the bounds only cap memory. */
#define META_HEADER_MAX (2u << 20)
#define META_LINE_MAX 4096

/* The element types of MetaIO's MET_ValueEnumType that map to voxels. */
struct met_type {
    const char *name;
    size_t size;
    enum rtp_voxel type; /* served as is; UNKNOWN: converted */
    char conv;           /* converted from: 'u' u32, 'i' i32, 'd' f64 */
};

static const struct met_type met_types[] = {
    {"MET_UCHAR", 1, RTP_VOXEL_U8, 0},      {"MET_CHAR", 1, RTP_VOXEL_I8, 0},
    {"MET_USHORT", 2, RTP_VOXEL_U16, 0},    {"MET_SHORT", 2, RTP_VOXEL_I16, 0},
    {"MET_FLOAT", 4, RTP_VOXEL_F32, 0},     {"MET_UINT", 4, RTP_VOXEL_UNKNOWN, 'u'},
    {"MET_INT", 4, RTP_VOXEL_UNKNOWN, 'i'}, {"MET_DOUBLE", 8, RTP_VOXEL_UNKNOWN, 'd'},
};

enum meta_data { META_DATA_NONE = 0, META_DATA_LOCAL, META_DATA_FILE, META_DATA_LIST };

/* The header as parsed; -1 / 0 mean "not given" where noted. */
struct meta_hdr {
    long ndims; /* 0: not given */
    uint64_t dims[3];
    int ndim_tokens;           /* numbers in DimSize */
    const struct met_type *et; /* NULL: not given */
    double spacing[3], esize[3];
    bool have_spacing, have_esize;
    int binary;            /* -1 not given, else 0/1 */
    int msb;               /* -1 not given (little-endian) */
    int msb2;              /* ElementByteOrderMSB, -1 not given */
    int compressed;        /* -1 not given */
    long long csize;       /* CompressedDataSize, -1 not given */
    long long header_size; /* HeaderSize: 0 not given, -1 at the end */
    long channels;         /* 0: not given */
    enum meta_data data;
    const char *datafile; /* FILE: the name (in the header buffer) */
    uint64_t data_off;    /* LOCAL: first byte after the header */
    const char **list;    /* LIST: dims[2] names (in the buffer) */
    char *names;          /* a pattern's names, which list points into */
    uint32_t nlist;
};

/* "yes" for True/true/1, "no" for False/false/0, else -1. */
static int parse_bool(const char *v)
{
    if (strcasecmp(v, "True") == 0 || strcmp(v, "1") == 0)
        return 1;
    if (strcasecmp(v, "False") == 0 || strcmp(v, "0") == 0)
        return 0;
    return -1;
}

/* Up to max numbers of v into out; returns their count, or -1 when a token
 * is not a finite number. */
static int parse_doubles(const char *v, double *out, int max)
{
    int n = 0;
    const char *p = v;
    for (;;) {
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p)
            return n;
        char *end;
        errno = 0;
        double d = strtod(p, &end);
        if (end == p || (*end && *end != ' ' && *end != '\t') || !isfinite(d) || errno == ERANGE)
            return -1;
        if (n < max)
            out[n] = d;
        n++;
        p = end;
    }
}

/* A whole decimal integer (optional '-') in [lo, hi]; false otherwise. */
static bool parse_int(const char *v, long long lo, long long hi, long long *out)
{
    char *end;
    errno = 0;
    long long x = strtoll(v, &end, 10);
    if (end == v || *end || errno == ERANGE || x < lo || x > hi)
        return false;
    *out = x;
    return true;
}

/* Checks that name, from ElementDataFile or a LIST, stays inside the
 * header's folder, and builds dir/name into full. */
static int data_path(const char *path, const char *name, char *full, size_t cap,
                     struct rtp_diag *diag)
{
    if (name[0] == '/')
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "%s: ElementDataFile '%.60s' is absolute: want a name relative to "
                            "the header's folder",
                            path, name);
    for (const char *p = name; *p;) {
        size_t n = strcspn(p, "/");
        if (n == 2 && p[0] == '.' && p[1] == '.')
            return rtp_diag_set(diag, RTP_EUNSUP,
                                "%s: ElementDataFile '%.60s' leaves the header's folder "
                                "('..'): refused",
                                path, name);
        p += n;
        while (*p == '/')
            p++;
    }
    const char *slash = strrchr(path, '/');
    int n = slash ? snprintf(full, cap, "%.*s/%s", (int)(slash - path), path, name)
                  : snprintf(full, cap, "%s", name);
    if (n < 0 || (size_t)n >= cap)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: ElementDataFile '%.60s': path too long", path,
                            name);
    return 0;
}

/* Trims spaces and tabs at both ends, in place. */
static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n && (s[n - 1] == ' ' || s[n - 1] == '\t'))
        s[--n] = 0;
    return s;
}

/* One "Key = Value" line into h; line numbers count from 1. */
static int parse_field(const char *path, unsigned lno, const char *key, const char *v,
                       struct meta_hdr *h, struct rtp_diag *diag)
{
    double d[4];
    long long x;
    int n;
    if (strcasecmp(key, "ObjectType") == 0) {
        if (strcasecmp(v, "Image") != 0)
            return rtp_diag_set(diag, RTP_EUNSUP, "%s: ObjectType '%.40s' unsupported: want Image",
                                path, v);
    } else if (strcasecmp(key, "NDims") == 0) {
        if (h->ndims)
            goto twice;
        if (!parse_int(v, 1, 16, &x))
            return rtp_diag_set(diag, RTP_EFORMAT, "%s: NDims '%.40s' is not a number in 1..16",
                                path, v);
        if (x != 3)
            return rtp_diag_set(diag, RTP_EUNSUP,
                                "%s: NDims %lld unsupported: want 3 (a volume of voxels)", path, x);
        h->ndims = (long)x;
    } else if (strcasecmp(key, "DimSize") == 0) {
        if (h->ndim_tokens)
            goto twice;
        const char *p = v;
        for (;;) {
            while (*p == ' ' || *p == '\t')
                p++;
            if (!*p)
                break;
            const char *t = p;
            uint64_t s = 0;
            while (*p >= '0' && *p <= '9' && s <= RTP_VOLUME_DIM_MAX)
                s = s * 10 + (uint64_t)(*p++ - '0');
            int tl = (int)strcspn(t, " \t");
            if (p == t || (*p && *p != ' ' && *p != '\t' && !(*p >= '0' && *p <= '9')))
                return rtp_diag_set(diag, RTP_EFORMAT,
                                    "%s: DimSize '%.60s': '%.*s' is not a number", path, v,
                                    tl > 20 ? 20 : tl, t);
            if (s == 0 || s > RTP_VOLUME_DIM_MAX)
                return rtp_diag_set(diag, RTP_ERANGE,
                                    "%s: DimSize '%.60s': axis %d size %.*s is outside 1..%d", path,
                                    v, h->ndim_tokens, tl > 20 ? 20 : tl, t, RTP_VOLUME_DIM_MAX);
            if (h->ndim_tokens < 3)
                h->dims[h->ndim_tokens] = s;
            if (++h->ndim_tokens > 3)
                return rtp_diag_set(diag, RTP_EUNSUP, "%s: DimSize '%.60s' has more than 3 sizes",
                                    path, v);
        }
        if (h->ndim_tokens == 0)
            return rtp_diag_set(diag, RTP_EFORMAT, "%s: DimSize is empty", path);
    } else if (strcasecmp(key, "ElementType") == 0) {
        if (h->et)
            goto twice;
        for (size_t i = 0; i < sizeof met_types / sizeof met_types[0]; i++)
            if (strcmp(v, met_types[i].name) == 0)
                h->et = &met_types[i];
        if (!h->et)
            return rtp_diag_set(diag, RTP_EUNSUP,
                                "%s: ElementType '%.40s' unsupported: want MET_UCHAR, MET_CHAR, "
                                "MET_USHORT, MET_SHORT, MET_FLOAT, MET_UINT, MET_INT or MET_DOUBLE",
                                path, v);
    } else if (strcasecmp(key, "ElementSpacing") == 0 || strcasecmp(key, "ElementSize") == 0) {
        bool sp = strcasecmp(key, "ElementSpacing") == 0;
        if (sp ? h->have_spacing : h->have_esize)
            goto twice;
        n = parse_doubles(v, d, 4);
        if (n != 3)
            return rtp_diag_set(diag, RTP_EFORMAT, "%s: %s '%.60s': want 3 numbers", path, key, v);
        for (int i = 0; i < 3; i++)
            if (!(d[i] > 0))
                return rtp_diag_set(diag, RTP_ERANGE, "%s: %s '%.60s': %c %g is not positive", path,
                                    key, v, "xyz"[i], d[i]);
        memcpy(sp ? h->spacing : h->esize, d, 3 * sizeof d[0]);
        *(sp ? &h->have_spacing : &h->have_esize) = true;
    } else if (strcasecmp(key, "BinaryData") == 0 ||
               strcasecmp(key, "BinaryDataByteOrderMSB") == 0 ||
               strcasecmp(key, "ElementByteOrderMSB") == 0 ||
               strcasecmp(key, "CompressedData") == 0) {
        int *dst = strcasecmp(key, "BinaryData") == 0               ? &h->binary
                   : strcasecmp(key, "BinaryDataByteOrderMSB") == 0 ? &h->msb
                   : strcasecmp(key, "ElementByteOrderMSB") == 0    ? &h->msb2
                                                                    : &h->compressed;
        if (*dst >= 0)
            goto twice;
        if ((*dst = parse_bool(v)) < 0)
            return rtp_diag_set(diag, RTP_EFORMAT, "%s: %s '%.40s': want True or False", path, key,
                                v);
    } else if (strcasecmp(key, "CompressedDataSize") == 0) {
        if (h->csize >= 0)
            goto twice;
        if (!parse_int(v, 1, INT64_MAX, &h->csize))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: CompressedDataSize '%.40s' is not a byte count > 0", path, v);
    } else if (strcasecmp(key, "HeaderSize") == 0) {
        if (h->header_size)
            goto twice;
        if (!parse_int(v, -1, INT64_MAX, &h->header_size))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: HeaderSize '%.40s' is not -1 or a byte count", path, v);
    } else if (strcasecmp(key, "ElementNumberOfChannels") == 0) {
        if (h->channels)
            goto twice;
        if (!parse_int(v, 1, 1 << 20, &x))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: ElementNumberOfChannels '%.40s' is not a count > 0", path, v);
        if (x != 1)
            return rtp_diag_set(diag, RTP_EUNSUP,
                                "%s: ElementNumberOfChannels %lld unsupported: want 1 (one value "
                                "per voxel; RGB or vectors are not isosurfaces)",
                                path, x);
        h->channels = (long)x;
    }
    /* other keys (Offset, TransformMatrix, AnatomicalOrientation, ...) are
     * not needed for voxels and spacing */
    (void)lno;
    return 0;
twice:
    return rtp_diag_set(diag, RTP_EFORMAT, "%s: line %u: %s given twice", path, lno, key);
}

/* MetaIO's numbered slice files, "NAME%03d.raw MIN MAX [STEP]": one file
 * for each number from MIN to MAX by STEP, DimSize[2] of them. The names
 * are made here (the pattern is never a printf format): one conversion,
 * %d with an optional 0 flag and a width up to 16. */
static int parse_pattern(const char *path, const char *v, struct meta_hdr *h, struct rtp_diag *diag)
{
    char pat[META_LINE_MAX + 1];
    long long num[3] = {0, 0, 1};
    int n = 0;
    const char *p = v;
    size_t pl = strcspn(p, " \t");
    memcpy(pat, p, pl);
    pat[pl] = 0;
    p += pl;
    for (;;) {
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p)
            break;
        char tok[32];
        size_t tl = strcspn(p, " \t");
        if (n == 3 || tl >= sizeof tok)
            goto bad;
        memcpy(tok, p, tl);
        tok[tl] = 0;
        if (!parse_int(tok, -1000000000, 1000000000, &num[n++]))
            goto bad;
        p += tl;
    }
    const char *pc = strchr(pat, '%');
    if (!pc)
        goto bad;
    const char *q = pc + 1;
    bool zero = *q == '0';
    q += zero;
    int width = 0;
    while (*q >= '0' && *q <= '9' && width <= 16)
        width = width * 10 + (*q++ - '0');
    if (n < 2 || *q != 'd' || width > 16 || strchr(q, '%') || num[2] <= 0 || num[1] < num[0])
        goto bad;
    if (h->ndim_tokens != 3)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: ElementDataFile pattern before DimSize has 3 sizes", path);
    long long count = (num[1] - num[0]) / num[2] + 1;
    if (count != (long long)h->dims[2])
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: ElementDataFile '%.60s' names %lld files but DimSize wants %llu "
                            "slices",
                            path, v, count, (unsigned long long)h->dims[2]);
    size_t each = strlen(pat) + 32;
    h->nlist = (uint32_t)count;
    h->list = calloc(h->nlist, sizeof *h->list);
    h->names = malloc(h->nlist * each);
    if (!h->list || !h->names)
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory", path);
    for (uint32_t i = 0; i < h->nlist; i++) {
        char digits[24];
        long long k = num[0] + (long long)i * num[2];
        snprintf(digits, sizeof digits, "%lld", k < 0 ? -k : k);
        int pad = width - (int)strlen(digits) - (k < 0);
        char *out = h->names + i * each;
        size_t o = 0;
        memcpy(out, pat, (size_t)(pc - pat));
        o += (size_t)(pc - pat);
        if (k < 0 && zero)
            out[o++] = '-';
        for (; pad > 0; pad--)
            out[o++] = zero ? '0' : ' ';
        if (k < 0 && !zero)
            out[o++] = '-';
        strcpy(out + o, digits);
        strcat(out + o, q + 1);
        h->list[i] = out;
    }
    h->data = META_DATA_LIST;
    return 0;
bad:
    return rtp_diag_set(diag, RTP_EUNSUP,
                        "%s: ElementDataFile '%.60s': want a name pattern with one %%d (width "
                        "up to 16), then MIN MAX [STEP > 0]",
                        path, v);
}

/* Splits buf[0..len) into lines and parses them up to ElementDataFile (and
 * its LIST names). buf is modified: names point into it. */
static int parse_header(const char *path, char *buf, size_t len, bool more, struct meta_hdr *h,
                        struct rtp_diag *diag)
{
    size_t pos = 0;
    unsigned lno = 0;
    while (h->data == META_DATA_NONE) {
        if (pos >= len)
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: no ElementDataFile line in the first %zu bytes (the header "
                                "ends with it)",
                                path, len);
        char *nl = memchr(buf + pos, '\n', len - pos);
        size_t l = nl ? (size_t)(nl - (buf + pos)) : len - pos;
        lno++;
        if (l > META_LINE_MAX)
            return rtp_diag_set(diag, RTP_ERANGE, "%s: header line %u is longer than %d bytes",
                                path, lno, META_LINE_MAX);
        char *line = buf + pos;
        pos += l + (nl ? 1 : 0);
        line[l] = 0;
        if (l && line[l - 1] == '\r')
            line[--l] = 0;
        if (!nl && more)
            return rtp_diag_set(diag, RTP_ERANGE,
                                "%s: header is longer than %u bytes (no ElementDataFile in them): "
                                "refused",
                                path, META_HEADER_MAX);
        if (memchr(line, 0, l))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: header line %u is not text (no ElementDataFile before it)",
                                path, lno);
        char *s = trim(line);
        if (!*s)
            continue;
        char *eq = strchr(s, '=');
        if (!eq)
            return rtp_diag_set(diag, RTP_EFORMAT, "%s: header line %u '%.40s' is not Key = Value",
                                path, lno, s);
        *eq = 0;
        char *key = trim(s), *v = trim(eq + 1);
        if (strcasecmp(key, "ElementDataFile") != 0) {
            int rc = parse_field(path, lno, key, v, h, diag);
            if (rc)
                return rc;
            continue;
        }
        if (strcmp(v, "LOCAL") == 0) {
            if (!nl)
                return rtp_diag_set(diag, RTP_EFORMAT,
                                    "%s: ElementDataFile = LOCAL ends the file: no voxels", path);
            h->data = META_DATA_LOCAL;
            h->data_off = pos;
        } else if (strncmp(v, "LIST", 4) == 0 && (v[4] == 0 || v[4] == ' ' || v[4] == '\t')) {
            const char *dim = trim(v + 4);
            if (*dim && strcasecmp(dim, "2D") != 0 && strcmp(dim, "2") != 0)
                return rtp_diag_set(diag, RTP_EUNSUP,
                                    "%s: ElementDataFile = LIST %.20s unsupported: want LIST or "
                                    "LIST 2D (one file per slice)",
                                    path, dim);
            if (h->ndim_tokens != 3)
                return rtp_diag_set(diag, RTP_EFORMAT,
                                    "%s: ElementDataFile = LIST before DimSize has 3 sizes", path);
            h->data = META_DATA_LIST;
            h->nlist = (uint32_t)h->dims[2];
            h->list = calloc(h->nlist, sizeof *h->list);
            if (!h->list)
                return rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory", path);
            for (uint32_t i = 0; i < h->nlist; i++) {
                char *name = NULL;
                while (!name) {
                    if (pos >= len)
                        return rtp_diag_set(diag, RTP_EFORMAT,
                                            "%s: ElementDataFile = LIST names %u files but "
                                            "DimSize wants %u slices",
                                            path, i, h->nlist);
                    nl = memchr(buf + pos, '\n', len - pos);
                    l = nl ? (size_t)(nl - (buf + pos)) : len - pos;
                    lno++;
                    if (l > META_LINE_MAX)
                        return rtp_diag_set(diag, RTP_ERANGE,
                                            "%s: header line %u is longer than %d bytes", path, lno,
                                            META_LINE_MAX);
                    if (!nl && more)
                        return rtp_diag_set(diag, RTP_ERANGE,
                                            "%s: header is longer than %u bytes (in its LIST): "
                                            "refused",
                                            path, META_HEADER_MAX);
                    line = buf + pos;
                    pos += l + (nl ? 1 : 0);
                    line[l] = 0;
                    if (memchr(line, 0, l))
                        return rtp_diag_set(diag, RTP_EFORMAT,
                                            "%s: header line %u (a LIST name) is not text", path,
                                            lno);
                    name = trim(line);
                    size_t nn = strlen(name);
                    if (nn && name[nn - 1] == '\r')
                        name[--nn] = 0;
                    if (!*name)
                        name = NULL;
                }
                h->list[i] = name;
            }
        } else if (strchr(v, '%')) {
            return parse_pattern(path, v, h, diag);
        } else if (!*v) {
            return rtp_diag_set(diag, RTP_EFORMAT, "%s: ElementDataFile is empty", path);
        } else {
            h->data = META_DATA_FILE;
            h->datafile = v;
        }
    }
    return 0;
}

/* Checks the fields against each other once the header is read. */
static int check_header(const char *path, struct meta_hdr *h, struct rtp_diag *diag)
{
    if (!h->ndims)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: NDims missing (before ElementDataFile)", path);
    if (h->ndim_tokens == 0)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: DimSize missing (before ElementDataFile)",
                            path);
    if (h->ndim_tokens != 3)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: DimSize has %d sizes but NDims is 3", path,
                            h->ndim_tokens);
    if (!h->et)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: ElementType missing (before ElementDataFile)",
                            path);
    if (h->binary != 1)
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "%s: BinaryData %s unsupported: want BinaryData = True (text voxels "
                            "are not read)",
                            path, h->binary == 0 ? "False" : "missing (MetaIO's default: False)");
    if (h->msb >= 0 && h->msb2 >= 0 && h->msb != h->msb2)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: BinaryDataByteOrderMSB %s and ElementByteOrderMSB %s disagree",
                            path, h->msb ? "True" : "False", h->msb2 ? "True" : "False");
    if (h->msb < 0)
        h->msb = h->msb2 > 0;
    if (h->compressed < 0)
        h->compressed = 0;
    if (h->csize >= 0 && !h->compressed)
        h->csize = -1; /* ITK writes it only with CompressedData; harmless */
    if (h->compressed && h->header_size == -1)
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "%s: HeaderSize -1 with CompressedData = True unsupported (the "
                            "stream's start is unknown)",
                            path);
    if (h->compressed && h->data == META_DATA_LIST && h->csize >= 0)
        h->csize = -1; /* a whole slice file each */
    return 0;
}

/* Inflates a zlib or gzip stream of csize bytes at off of fd into dst
 * (exactly need bytes). who names the file. */
static int inflate_at(int fd, const char *who, uint64_t off, uint64_t csize, uint8_t *dst,
                      uint64_t need, const struct rtp_volume_read_opts *o, uint64_t done,
                      uint64_t total, struct rtp_diag *diag)
{
    char b1[32], b2[32];
    int rc = 0;
    z_stream zs;
    memset(&zs, 0, sizeof zs);
    /* 15 + 32: zlib (what MetaIO writes) or gzip, detected by the header */
    if (inflateInit2(&zs, 15 + 32) != Z_OK)
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: cannot start inflating", who);
    uint8_t *in = malloc(1u << 17);
    if (!in) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory", who);
        goto out_end;
    }
    uint64_t got = 0, read_ = 0;
    int zr = Z_OK;
    while (got < need && zr != Z_STREAM_END) {
        if (zs.avail_in == 0) {
            if (read_ >= csize)
                break;
            size_t want = csize - read_ > (1u << 17) ? (1u << 17) : (size_t)(csize - read_);
            ssize_t n = pread(fd, in, want, (off_t)(off + read_));
            if (n < 0 && errno == EINTR)
                continue;
            if (n < 0) {
                rc = rtp_diag_set(diag, RTP_EIO, "%s: read: %s", who, strerror(errno));
                goto out_free;
            }
            if (n == 0)
                break;
            read_ += (uint64_t)n;
            zs.next_in = in;
            zs.avail_in = (uInt)n;
        }
        uint64_t room = need - got;
        zs.next_out = dst + got;
        zs.avail_out = room > (1u << 24) ? (1u << 24) : (uInt)room;
        uInt before = zs.avail_out;
        zr = inflate(&zs, Z_NO_FLUSH);
        got += before - zs.avail_out;
        if (zr != Z_OK && zr != Z_STREAM_END && zr != Z_BUF_ERROR) {
            rc = rtp_diag_set(diag, RTP_EFORMAT,
                              "%s: CompressedData corrupt (zlib: %s) after %llu of %llu bytes", who,
                              zs.msg ? zs.msg : zError(zr), (unsigned long long)got,
                              (unsigned long long)need);
            goto out_free;
        }
        if (o->progress && total)
            o->progress(o->progress_user, (double)(done + got) / (double)total);
        if (o->stop && *o->stop) {
            rc = rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", who);
            goto out_free;
        }
    }
    if (got != need)
        rc = rtp_diag_set(diag, RTP_EFORMAT,
                          "%s: CompressedData inflates to %s but DimSize needs %s (truncated)", who,
                          rtp_volume_bytes_str(got, b1), rtp_volume_bytes_str(need, b2));
out_free:
    free(in);
out_end:
    inflateEnd(&zs);
    return rc;
}

/* Where need bytes of voxels lie in a data file of fsize bytes (who names
 * it; start: the default offset): checks HeaderSize, CompressedDataSize
 * and the sizes against the file, before anything is allocated. */
static int locate(const char *who, uint64_t fsize, uint64_t start, const struct meta_hdr *h,
                  uint64_t need, uint64_t *off_out, uint64_t *csize_out, struct rtp_diag *diag)
{
    char b1[32], b2[32], b3[32];
    uint64_t off = start;
    if (h->header_size > 0)
        off = (uint64_t)h->header_size;
    else if (h->header_size == -1)
        off = fsize >= need ? fsize - need : 0;
    if (off > fsize)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: HeaderSize %lld is beyond the file's %llu bytes (truncated)", who,
                            h->header_size, (unsigned long long)fsize);
    uint64_t have = fsize - off;
    *off_out = off;
    if (h->compressed) {
        uint64_t csize = h->csize >= 0 ? (uint64_t)h->csize : have;
        if (csize > have)
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: CompressedDataSize %s but the file holds %s after offset "
                                "%llu (truncated)",
                                who, rtp_volume_bytes_str(csize, b1),
                                rtp_volume_bytes_str(have, b2), (unsigned long long)off);
        if (need > rtp_volume_gzip_cap(csize))
            return rtp_diag_set(diag, RTP_ERANGE,
                                "%s: DimSize needs %s but %s of CompressedData inflate to at most "
                                "%s",
                                who, rtp_volume_bytes_str(need, b1),
                                rtp_volume_bytes_str(csize, b2),
                                rtp_volume_bytes_str(rtp_volume_gzip_cap(csize), b3));
        *csize_out = csize;
        return 0;
    }
    if (have < need)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: DimSize %llux%llux%llu of %s needs %s but the file holds %s "
                            "after offset %llu (truncated)",
                            who, (unsigned long long)h->dims[0], (unsigned long long)h->dims[1],
                            (unsigned long long)h->dims[2], h->et->name,
                            rtp_volume_bytes_str(need, b1), rtp_volume_bytes_str(have, b2),
                            (unsigned long long)off);
    return 0;
}

/* Puts need bytes of one data file (fd, who names it) into out (mapped,
 * when dst is NULL) or dst (read or inflated); done and total: progress. */
static int read_data_file(const char *who, int fd, uint64_t fsize, uint64_t start,
                          const struct meta_hdr *h, uint64_t need, uint8_t *dst,
                          const struct rtp_volume_read_opts *o, uint64_t done, uint64_t total,
                          struct rtp_volume *out, struct rtp_diag *diag)
{
    uint64_t off = 0, csize = 0;
    int rc = locate(who, fsize, start, h, need, &off, &csize, diag);
    if (rc)
        return rc;
    if (h->compressed)
        return inflate_at(fd, who, off, csize, dst, need, o, done, total, diag);
    if (!dst)
        return rtp_volume_map_fd(fd, who, off, need, out, diag);
    for (uint64_t got = 0; got < need;) {
        size_t want = need - got > (1u << 24) ? (1u << 24) : (size_t)(need - got);
        ssize_t n = pread(fd, dst + got, want, (off_t)(off + got));
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return rtp_diag_set(diag, RTP_EIO, "%s: read: %s", who,
                                n < 0 ? strerror(errno) : "file shrank while read");
        got += (uint64_t)n;
    }
    if (o->progress && total)
        o->progress(o->progress_user, (double)(done + need) / (double)total);
    if (o->stop && *o->stop)
        return rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", who);
    return 0;
}

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "elem() reads little-endian elements as they are"
#endif

/* Element i of src (a converted type, msb: big-endian) as a double; one
 * load and at most one swap each: rtp-loader --load-only of a 512x512x400
 * MET_INT .mha took 1.45 s with a byte loop here, 0.83 s so (the same
 * voxels as MET_SHORT: 0.25 s; 2 cores, warm cache). */
static inline double elem(const uint8_t *src, uint64_t i, char conv, bool msb)
{
    if (conv == 'd') {
        uint64_t u;
        memcpy(&u, src + 8 * i, 8);
        if (msb)
            u = __builtin_bswap64(u);
        double d;
        memcpy(&d, &u, 8);
        return d;
    }
    uint32_t u;
    memcpy(&u, src + 4 * i, 4);
    if (msb)
        u = __builtin_bswap32(u);
    return conv == 'u' ? (double)u : (double)(int32_t)u;
}

/* Converts MET_UINT / MET_INT / MET_DOUBLE voxels of out into a new
 * little-endian buffer: integers into u16 or i16 when every value fits
 * (exact), else f32; doubles into f32. Says so in out->note. */
static int convert(const char *path, const struct met_type *et, bool msb, struct rtp_volume *out,
                   struct rtp_diag *diag)
{
    uint64_t n = rtp_volume_count(out);
    const uint8_t *src = out->data;
    bool is_double = et->conv == 'd';
    double lo = INFINITY, hi = -INFINITY;
    uint64_t inexact = 0;
    for (uint64_t i = 0; i < n; i++) {
        double v = elem(src, i, et->conv, msb);
        if (v < lo)
            lo = v;
        if (v > hi)
            hi = v;
    }
    enum rtp_voxel t = RTP_VOXEL_F32;
    if (!is_double && lo >= 0 && hi <= 65535)
        t = RTP_VOXEL_U16;
    else if (!is_double && lo >= -32768 && hi <= 32767)
        t = RTP_VOXEL_I16;
    size_t vs = rtp_voxel_size(t);
    uint8_t *dst = malloc(n ? (size_t)(n * vs) : 1);
    if (!dst)
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: no memory to convert %s", path, et->name);
    for (uint64_t i = 0; i < n; i++) {
        double v = elem(src, i, et->conv, msb);
        uint32_t u;
        if (t == RTP_VOXEL_F32) {
            /* beyond a float's range the cast is undefined: infinity */
            float f = fabs(v) > FLT_MAX && isfinite(v) ? (float)copysign(INFINITY, v) : (float)v;
            if ((double)f != v && !isnan(v))
                inexact++;
            memcpy(&u, &f, 4);
        } else {
            u = (uint32_t)(int32_t)v;
        }
        for (size_t k = 0; k < vs; k++)
            dst[i * vs + k] = (uint8_t)(u >> (8 * k));
    }
    rtp_volume_free(out);
    out->heap_ = dst;
    out->data = dst;
    out->nbytes = n * vs;
    out->type = t;
    out->big_endian = false;
    if (t != RTP_VOXEL_F32)
        snprintf(out->note, sizeof out->note,
                 "%s: ElementType %s converted to %s (values %.0f..%.0f fit exactly)", path,
                 et->name, rtp_voxel_name(t), lo, hi);
    else
        snprintf(out->note, sizeof out->note,
                 "%s: ElementType %s converted to f32 (values %.9g..%.9g; %llu of %llu voxels "
                 "rounded)",
                 path, et->name, lo, hi, (unsigned long long)inexact, (unsigned long long)n);
    return 0;
}

int rtp_volume_read_meta(const char *path, const struct rtp_volume_read_opts *o,
                         struct rtp_volume *out, struct rtp_diag *diag)
{
    char full[4096], who[2 * RTP_STR_MAX + 64];
    struct meta_hdr h;
    memset(&h, 0, sizeof h);
    h.binary = h.msb = h.msb2 = h.compressed = -1;
    h.csize = -1;
    uint64_t fsize = 0;
    int fd = -1, dfd = -1;
    int rc = rtp_volume_open(path, NULL, &fd, &fsize, diag);
    if (rc)
        return rc;
    size_t len = fsize < META_HEADER_MAX ? (size_t)fsize : META_HEADER_MAX;
    char *buf = malloc(len + 1);
    uint8_t *heap = NULL;
    if (!buf) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory", path);
        goto out_close;
    }
    for (size_t got = 0; got < len;) {
        ssize_t n = pread(fd, buf + got, len - got, (off_t)got);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            rc = rtp_diag_set(diag, RTP_EIO, "%s: cannot read the header: %s", path,
                              n < 0 ? strerror(errno) : "file shrank");
            goto out_free;
        }
        got += (size_t)n;
    }
    buf[len] = 0;
    if ((rc = parse_header(path, buf, len, len < fsize, &h, diag)) ||
        (rc = check_header(path, &h, diag)))
        goto out_free;
    assert(h.et && h.dims[2] > 0); /* check_header's */
    for (int i = 0; i < 3; i++) {
        out->sizes[i] = (uint32_t)h.dims[i];
        /* MetaIO: ElementSize stands in for a missing ElementSpacing */
        out->spacing[i] = (float)(h.have_spacing ? h.spacing[i] : h.have_esize ? h.esize[i] : 1.0);
    }
    uint64_t need = rtp_volume_count(out) * h.et->size;
    uint64_t slice = need / h.dims[2], off = 0, csize = 0, usize = fsize;
    bool msb = h.msb > 0 && h.et->size > 1;
    /* every file is checked against the header before the voxels' buffer
     * is allocated: a hostile DimSize costs nothing */
    if (h.data == META_DATA_LIST) {
        for (uint32_t i = 0; i < h.nlist; i++) {
            snprintf(who, sizeof who, "%s: slice %u file", path, i);
            if ((rc = data_path(path, h.list[i], full, sizeof full, diag)) ||
                (rc = rtp_volume_open(full, who, NULL, &usize, diag)))
                goto out_free;
            snprintf(who, sizeof who, "%s: slice %u file %s", path, i, h.list[i]);
            if ((rc = locate(who, usize, 0, &h, slice, &off, &csize, diag)))
                goto out_free;
        }
    } else if (h.data == META_DATA_FILE) {
        snprintf(who, sizeof who, "%s: ElementDataFile", path);
        if ((rc = data_path(path, h.datafile, full, sizeof full, diag)) ||
            (rc = rtp_volume_open(full, who, &dfd, &usize, diag)))
            goto out_free;
        snprintf(who, sizeof who, "%s: ElementDataFile %s", path, h.datafile);
    } else {
        snprintf(who, sizeof who, "%s", path);
    }
    if (h.data != META_DATA_LIST &&
        (rc = locate(who, usize, h.data == META_DATA_LOCAL ? h.data_off : 0, &h, need, &off, &csize,
                     diag)))
        goto out_free;
    if (h.data == META_DATA_LIST || h.compressed) {
        heap = malloc(need ? (size_t)need : 1);
        if (!heap) {
            char b1[32];
            rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: no memory for %s of voxels", path,
                              rtp_volume_bytes_str(need, b1));
            goto out_free;
        }
    }
    if (h.data == META_DATA_LIST) {
        for (uint32_t i = 0; i < h.nlist && !rc; i++) {
            snprintf(who, sizeof who, "%s: slice %u file", path, i);
            if ((rc = data_path(path, h.list[i], full, sizeof full, diag)) ||
                (rc = rtp_volume_open(full, who, &dfd, &usize, diag)))
                break;
            snprintf(who, sizeof who, "%s: slice %u file %s", path, i, h.list[i]);
            rc = read_data_file(who, dfd, usize, 0, &h, slice, heap + i * slice, o, i * slice, need,
                                out, diag);
            close(dfd);
            dfd = -1;
        }
    } else {
        rc = read_data_file(who, h.data == META_DATA_FILE ? dfd : fd, usize,
                            h.data == META_DATA_LOCAL ? h.data_off : 0, &h, need, heap, o, 0, need,
                            out, diag);
    }
    if (rc)
        goto out_free;
    if (heap) {
        out->heap_ = heap;
        out->data = heap;
        out->nbytes = need;
        heap = NULL;
    }
    snprintf(out->format, sizeof out->format, "metaimage");
    if (h.et->type == RTP_VOXEL_UNKNOWN) {
        rc = convert(path, h.et, msb, out, diag);
    } else {
        out->type = h.et->type;
        out->big_endian = msb;
    }
out_free:
    free(heap);
    free(h.list);
    free(h.names);
    free(buf);
    if (dfd >= 0)
        close(dfd);
out_close:
    close(fd);
    return rc;
}
