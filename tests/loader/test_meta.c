/* tests/loader/test_meta: the MetaImage reader on files this test writes
 * itself — every element type in both byte orders, zlib and gzip data,
 * .mhd with a detached file, HeaderSize, LIST slices — malformed headers
 * one field at a time, and rtp-phantom's .mha/.mhd against its NRRD. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include "loader/loader.h"
#include "tests/loader/util.h"
#include "tests/tap.h"

#define X 5
#define Y 4
#define Z 3
#define N (X * Y * Z)

static struct rtp_volume vol;
static struct rtp_diag diag;

static int rd(const char *path)
{
    rtp_volume_free(&vol);
    memset(&diag, 0, sizeof diag);
    return rtp_volume_read(path, NULL, &vol, &diag);
}

/* value(i) for voxel i = x + X*(y + Y*z), per element type: distinct,
 * signed types span signs, "big" ones need more than 16 bits. */
static double val(int i, const char *et)
{
    if (strcmp(et, "MET_UCHAR") == 0)
        return i * 4;
    if (strcmp(et, "MET_CHAR") == 0)
        return i * 4 - 120;
    if (strcmp(et, "MET_USHORT") == 0 || strcmp(et, "MET_UINT") == 0)
        return i * 1000;
    if (strcmp(et, "MET_SHORT") == 0 || strcmp(et, "MET_INT") == 0)
        return i * 500 - 20000;
    if (strcmp(et, "MET_INT+") == 0)
        return i * 100000 - 3000000;
    return i * 0.25 - 7.5; /* MET_FLOAT, MET_DOUBLE */
}

/* The voxels of et (MET_INT+: MET_INT with big values) in one byte order. */
static size_t voxels(const char *et, bool msb, uint8_t *out)
{
    size_t vs = strstr(et, "CHAR") ? 1 : strstr(et, "SHORT") ? 2 : strstr(et, "DOUBLE") ? 8 : 4;
    for (int i = 0; i < N; i++) {
        double v = val(i, et);
        uint64_t u;
        if (strcmp(et, "MET_FLOAT") == 0) {
            float f = (float)v;
            uint32_t w;
            memcpy(&w, &f, 4);
            u = w;
        } else if (strcmp(et, "MET_DOUBLE") == 0) {
            memcpy(&u, &v, 8);
        } else {
            u = (uint64_t)(int64_t)v;
        }
        for (size_t k = 0; k < vs; k++)
            out[i * vs + (msb ? vs - 1 - k : k)] = (uint8_t)(u >> (8 * k));
    }
    return N * vs;
}

static bool values_ok(const char *et)
{
    int bad = 0;
    for (int z = 0; z < Z; z++)
        for (int y = 0; y < Y; y++)
            for (int x = 0; x < X; x++) {
                int i = x + X * (y + Y * z);
                double got = rtp_volume_at(&vol, (uint32_t)x, (uint32_t)y, (uint32_t)z);
                if (fabs(got - val(i, et)) > 1e-9 * fabs(val(i, et)))
                    bad++;
            }
    if (bad)
        printf("# %d voxels differ\n", bad);
    return bad == 0;
}

/* A header: the default lines, each key of over (pairs, NULL-ended) with
 * its value instead (NULL: the line left out); extra lines before
 * ElementDataFile. */
static const char *base_keys[][2] = {
    {"ObjectType", "Image"},         {"NDims", "3"},
    {"BinaryData", "True"},          {"BinaryDataByteOrderMSB", "False"},
    {"CompressedData", "False"},     {"TransformMatrix", "1 0 0 0 1 0 0 0 1"},
    {"ElementSpacing", "0.5 1.5 2"}, {"DimSize", "5 4 3"},
    {"ElementType", "MET_SHORT"},    {"ElementDataFile", "LOCAL"},
};

static size_t headerv(char *buf, size_t cap, const char *const *over, const char *extra)
{
    size_t n = 0;
    for (size_t i = 0; i < sizeof base_keys / sizeof base_keys[0]; i++) {
        const char *k = base_keys[i][0], *v = base_keys[i][1];
        bool drop = false;
        for (const char *const *o = over; o && *o; o += 2)
            if (strcmp(k, o[0]) == 0) {
                v = o[1];
                drop = !v;
            }
        if (drop)
            continue;
        if (strcmp(k, "ElementDataFile") == 0 && extra)
            n += (size_t)snprintf(buf + n, cap - n, "%s", extra);
        n += (size_t)snprintf(buf + n, cap - n, "%s = %s\n", k, v);
    }
    return n;
}

/* headerv with one key changed (key NULL: none). */
static size_t header(char *buf, size_t cap, const char *key, const char *value, const char *extra)
{
    const char *over[] = {key, value, NULL};
    return headerv(buf, cap, key ? over : NULL, extra);
}

/* Writes a header of headerv and len bytes of data to path. */
static int write_mhav(const char *path, const char *const *over, const char *extra,
                      const uint8_t *data, size_t len)
{
    static char buf[1 << 16];
    size_t n = headerv(buf, sizeof buf, over, extra);
    memcpy(buf + n, data, len);
    return tu_write(path, buf, n + len);
}

/* Writes header (one key changed) + voxels of et to path. */
static int write_mha(const char *path, const char *key, const char *value, const char *extra,
                     const uint8_t *data, size_t len)
{
    static char buf[1 << 16];
    size_t n = header(buf, sizeof buf, key, value, extra);
    memcpy(buf + n, data, len);
    return tu_write(path, buf, n + len);
}

static void test_types(void)
{
    static const char *ets[] = {"MET_UCHAR", "MET_CHAR", "MET_USHORT", "MET_SHORT",
                                "MET_FLOAT", "MET_UINT", "MET_INT",    "MET_DOUBLE"};
    static const enum rtp_voxel want[] = {RTP_VOXEL_U8,  RTP_VOXEL_I8,  RTP_VOXEL_U16,
                                          RTP_VOXEL_I16, RTP_VOXEL_F32, RTP_VOXEL_U16,
                                          RTP_VOXEL_I16, RTP_VOXEL_F32};
    uint8_t d[N * 8];
    const char *p = tu_path("types.mha");
    for (int msb = 0; msb < 2; msb++)
        for (size_t t = 0; t < sizeof ets / sizeof ets[0]; t++) {
            size_t len = voxels(ets[t], msb, d);
            /* MSB from either key (ITK writes both) */
            const char *over[] = {"ElementType", ets[t], "BinaryDataByteOrderMSB",
                                  msb ? (t % 2 ? "True" : NULL) : "False", NULL};
            write_mhav(p, over, msb && t % 2 == 0 ? "ElementByteOrderMSB = True\n" : NULL, d, len);
            int rc = rd(p);
            bool conv = t >= 5; /* MET_UINT, MET_INT, MET_DOUBLE */
            tap_ok(rc == 0 && vol.type == want[t] && vol.sizes[0] == X && vol.sizes[1] == Y &&
                       vol.sizes[2] == Z && values_ok(ets[t]) &&
                       (conv ? strstr(vol.note, "converted") != NULL : vol.note[0] == 0),
                   "%s %s: read as %s, every voxel right%s (%s)", ets[t], msb ? "MSB" : "LSB",
                   rtp_voxel_name(want[t]), conv ? ", with a note" : "", rc ? diag.msg : vol.note);
        }
    /* i32 beyond 16 bits: f32, exact below 2^24 */
    size_t len = voxels("MET_INT+", false, d);
    write_mha(p, "ElementType", "MET_INT", NULL, d, len);
    int rc = rd(p);
    tap_ok(rc == 0 && vol.type == RTP_VOXEL_F32 && values_ok("MET_INT+") &&
               strstr(vol.note, "converted to f32") && strstr(vol.note, "0 of 60 voxels rounded"),
           "MET_INT beyond 16 bits: f32, exact, the note says so (%s)", rc ? diag.msg : vol.note);
    /* a double that float cannot hold exactly is counted */
    len = voxels("MET_DOUBLE", false, d);
    double third = 1.0 / 3.0;
    memcpy(d, &third, 8);
    write_mha(p, "ElementType", "MET_DOUBLE", NULL, d, len);
    rc = rd(p);
    tap_ok(rc == 0 && strstr(vol.note, "1 of 60 voxels rounded"),
           "MET_DOUBLE 1/3: the note counts 1 rounded voxel (%s)", rc ? diag.msg : vol.note);
    double huge = -1e300;
    memcpy(d + 8, &huge, 8);
    write_mha(p, "ElementType", "MET_DOUBLE", NULL, d, len);
    rc = rd(p);
    tap_ok(rc == 0 && isinf(rtp_volume_at(&vol, 1, 0, 0)) && rtp_volume_at(&vol, 1, 0, 0) < 0 &&
               strstr(vol.note, "2 of 60 voxels rounded"),
           "MET_DOUBLE -1e300: -inf in f32, counted (%s)", rc ? diag.msg : vol.note);
    /* spacing: ElementSpacing, ElementSize as fallback */
    len = voxels("MET_SHORT", false, d);
    write_mha(p, NULL, NULL, NULL, d, len);
    rc = rd(p);
    tap_ok(rc == 0 && vol.spacing[0] == 0.5f && vol.spacing[1] == 1.5f && vol.spacing[2] == 2.0f &&
               strcmp(vol.format, "metaimage") == 0,
           "ElementSpacing 0.5 1.5 2 read, format metaimage");
    write_mha(p, "ElementSpacing", NULL, "ElementSize = 3 2 1\n", d, len);
    rc = rd(p);
    tap_ok(rc == 0 && vol.spacing[0] == 3.0f && vol.spacing[1] == 2.0f && vol.spacing[2] == 1.0f,
           "ElementSize stands in for a missing ElementSpacing");
    write_mha(p, NULL, NULL, "ElementSize = 3 2 1\n", d, len);
    rc = rd(p);
    tap_ok(rc == 0 && vol.spacing[0] == 0.5f, "ElementSpacing wins over ElementSize");
    /* unknown keys and CRLF line ends */
    write_mha(p, NULL, NULL, "AnatomicalOrientation = RAI\r\nSomethingNew = 7\r\n", d, len);
    rc = rd(p);
    tap_ok(rc == 0 && values_ok("MET_SHORT"), "unknown keys ignored, CRLF accepted");
}

/* zlib (what MetaIO writes) and gzip streams, with and without a size. */
static void test_compressed(void)
{
    uint8_t d[N * 8], z[N * 8 + 64];
    size_t len = voxels("MET_SHORT", false, d);
    uLongf zl = sizeof z;
    compress2(z, &zl, d, len, 6);
    char size[64];
    snprintf(size, sizeof size, "CompressedDataSize = %lu\n", (unsigned long)zl);
    const char *p = tu_path("z.mha");
    write_mha(p, "CompressedData", "True", size, z, zl);
    int rc = rd(p);
    tap_ok(rc == 0 && vol.type == RTP_VOXEL_I16 && values_ok("MET_SHORT"),
           "CompressedData zlib with CompressedDataSize: every voxel right (%s)",
           rc ? diag.msg : "");
    write_mha(p, "CompressedData", "True", NULL, z, zl);
    rc = rd(p);
    tap_ok(rc == 0 && values_ok("MET_SHORT"), "CompressedData without CompressedDataSize");
    /* MSB i32 compressed: conversion after inflating */
    len = voxels("MET_INT", true, d);
    zl = sizeof z;
    compress2(z, &zl, d, len, 6);
    const char *over[] = {
        "ElementType", "MET_INT", "CompressedData", "True", "BinaryDataByteOrderMSB", "True", NULL};
    write_mhav(p, over, NULL, z, zl);
    rc = rd(p);
    tap_ok(rc == 0 && vol.type == RTP_VOXEL_I16 && values_ok("MET_INT"),
           "MET_INT MSB compressed: inflated, then converted to i16 (%s)", rc ? diag.msg : "");
    /* gzip instead of zlib */
    len = voxels("MET_SHORT", false, d);
    const char *g = tu_path("g.gz");
    gzFile gf = gzopen(g, "wb");
    gzwrite(gf, d, (unsigned)len);
    gzclose(gf);
    size_t gl = 0;
    uint8_t *gb = tu_read(g, &gl);
    write_mha(p, "CompressedData", "True", NULL, gb, gl);
    rc = rd(p);
    tap_ok(rc == 0 && values_ok("MET_SHORT"), "CompressedData as a gzip stream also read");
    /* corrupt and short streams */
    gb[gl / 2] ^= 0x55;
    gb[gl / 2 + 1] ^= 0x55;
    write_mha(p, "CompressedData", "True", NULL, gb, gl);
    rc = rd(p);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "z.mha", "CompressedData", TU_END),
           "corrupt CompressedData: EFORMAT naming the file (%s)", diag.msg);
    free(gb);
    write_mha(p, "CompressedData", "True", size, z, zl / 2);
    rc = rd(p);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "CompressedDataSize", "truncated", TU_END),
           "CompressedDataSize beyond the file: truncated (%s)", diag.msg);
    write_mha(p, "CompressedData", "True", NULL, z, zl / 2);
    rc = rd(p);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "inflates to", "120 bytes", TU_END),
           "half a stream: both sizes named (%s)", diag.msg);
    write_mha(p, "CompressedData", "True", NULL, d, len);
    rc = rd(p);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "CompressedData", TU_END),
           "CompressedData = True over raw voxels: EFORMAT (%s)", diag.msg);
    const char *huge[] = {"DimSize", "16384 16384 16384", "CompressedData", "True", NULL};
    write_mhav(p, huge, NULL, z, zl);
    rc = rd(p);
    tap_ok(rc == RTP_ERANGE && tu_diag_has(&diag, "inflate to at most", TU_END),
           "DimSize past deflate's ratio: ERANGE before any allocation (%s)", diag.msg);
}

/* .mhd + raw, HeaderSize, LIST. */
static void test_detached(void)
{
    uint8_t d[N * 8 + 100];
    size_t len = voxels("MET_USHORT", false, d);
    /* copies: tu_path's buffers are reused after 8 calls */
    char raw[512], h[512];
    snprintf(raw, sizeof raw, "%s", tu_path("det.raw"));
    snprintf(h, sizeof h, "%s", tu_path("det.mhd"));
    const char *rawname = strrchr(raw, '/') + 1;
    tu_write(raw, d, len);
    static char buf[1 << 16];
    const char *over[] = {"ElementDataFile", rawname, "ElementType", "MET_USHORT", NULL};
    headerv(buf, sizeof buf, over, NULL);
    tu_write(h, buf, strlen(buf));
    int rc = rd(h);
    tap_ok(rc == 0 && vol.type == RTP_VOXEL_U16 && values_ok("MET_USHORT"),
           ".mhd + detached raw: every voxel right (%s)", rc ? diag.msg : "");
    /* HeaderSize 100 and -1 */
    memmove(d + 100, d, len);
    memset(d, 0xee, 100);
    tu_write(raw, d, len + 100);
    headerv(buf, sizeof buf, over, "HeaderSize = 100\n");
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == 0 && values_ok("MET_USHORT"), "HeaderSize = 100 skips 100 bytes (%s)",
           rc ? diag.msg : "");
    char *hs = strstr(buf, "HeaderSize = 100");
    memcpy(hs, "HeaderSize =  -1", 16);
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == 0 && values_ok("MET_USHORT"), "HeaderSize = -1: the voxels end the file (%s)",
           rc ? diag.msg : "");
    memcpy(hs, "HeaderSize = 900", 16);
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "HeaderSize 900", "220 bytes", TU_END),
           "HeaderSize past the file: named with the file's size (%s)", diag.msg);
    /* truncated detached file: both sizes */
    tu_write(raw, d + 100, len - 10);
    headerv(buf, sizeof buf, over, NULL);
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, rawname, "needs 120 bytes", "holds 110 bytes",
                                            "truncated", TU_END),
           "short detached file: both sizes named (%s)", diag.msg);
    /* LIST: one file per slice, compressed or not */
    for (int zc = 0; zc < 2; zc++) {
        char names[1024] = "";
        for (int k = 0; k < Z; k++) {
            char nm[32];
            snprintf(nm, sizeof nm, "slice%d.raw", k);
            const char *sp = tu_path(nm);
            const uint8_t *sd = d + 100 + (size_t)k * X * Y * 2;
            if (zc) {
                uint8_t zb[256];
                uLongf zl = sizeof zb;
                compress2(zb, &zl, sd, X * Y * 2, 6);
                tu_write(sp, zb, zl);
            } else {
                tu_write(sp, sd, X * Y * 2);
            }
            strcat(names, strrchr(sp, '/') + 1);
            strcat(names, k == 1 ? "\r\n\n" : "\n");
        }
        const char *lover[] = {
            "ElementDataFile", zc ? "LIST 2D" : "LIST", "ElementType", "MET_USHORT",
            "CompressedData",  zc ? "True" : "False",   NULL};
        headerv(buf, sizeof buf, lover, NULL);
        strcat(buf, names);
        tu_write(h, buf, strlen(buf));
        rc = rd(h);
        tap_ok(rc == 0 && values_ok("MET_USHORT"), "ElementDataFile = %s: %d slice files%s (%s)",
               zc ? "LIST 2D" : "LIST", Z, zc ? ", each zlib" : "", rc ? diag.msg : "");
    }
    /* MetaIO's numbered pattern over the same (zlib) slice files */
    char pat[600];
    const char *s0 = strrchr(tu_path("slice0.raw"), '/') + 1;
    snprintf(pat, sizeof pat, "%.*s%%d.raw 0 2", (int)(strlen(s0) - 5), s0);
    const char *pover[] = {"ElementDataFile", pat,    "ElementType", "MET_USHORT",
                           "CompressedData",  "True", NULL};
    headerv(buf, sizeof buf, pover, NULL);
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == 0 && values_ok("MET_USHORT"), "ElementDataFile = %s: 3 numbered files (%s)", pat,
           rc ? diag.msg : "");
    snprintf(pat, sizeof pat, "%.*s%%02d.raw 0 4 2", (int)(strlen(s0) - 5), s0);
    headerv(buf, sizeof buf, pover, NULL);
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == RTP_EIO && tu_diag_has(&diag, "slice 0", "slice00.raw", TU_END),
           "pattern %%02d from 0 by 2: slice00.raw, named when missing (%s)", diag.msg);
    /* the LIST written last (compressed): headerv below rebuilds it */
    headerv(buf, sizeof buf,
            (const char *[]){"ElementDataFile", "LIST 2D", "ElementType", "MET_USHORT",
                             "CompressedData", "True", NULL},
            NULL);
    for (int k = 0; k < Z; k++) {
        char nm[32];
        snprintf(nm, sizeof nm, "slice%d.raw", k);
        strcat(buf, strrchr(tu_path(nm), '/') + 1);
        strcat(buf, "\n");
    }
    /* a LIST one name short, and one slice file missing */
    *strrchr(buf, '\n') = 0;
    *(strrchr(buf, '\n') + 1) = 0;
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "names 2 files", "wants 3 slices", TU_END),
           "LIST one name short: both counts named (%s)", diag.msg);
    strcat(buf, "nosuch.raw\n");
    tu_write(h, buf, strlen(buf));
    rc = rd(h);
    tap_ok(rc == RTP_EIO && tu_diag_has(&diag, "slice 2", "nosuch.raw", TU_END),
           "LIST slice file missing: slice and name given (%s)", diag.msg);
    /* a FIFO as the data file is refused, never opened */
    const char *fifo = tu_path("fifo.raw");
    unlink(fifo);
    if (mkfifo(fifo, 0600) == 0) {
        header(buf, sizeof buf, "ElementDataFile", strrchr(fifo, '/') + 1, NULL);
        tu_write(h, buf, strlen(buf));
        rc = rd(h);
        tap_ok(rc == RTP_EIO && tu_diag_has(&diag, "FIFO", "refused", TU_END),
               "data file a FIFO: refused without blocking (%s)", diag.msg);
        unlink(fifo);
    }
}

/* One broken field at a time: the code and the words the message has. */
struct bad {
    const char *key, *value, *extra;
    int code;
    const char *has1, *has2;
};

static void test_malformed(void)
{
    static const struct bad cases[] = {
        {"NDims", "2", NULL, RTP_EUNSUP, "NDims 2", "want 3"},
        {"NDims", "three", NULL, RTP_EFORMAT, "NDims 'three'", "number"},
        {"NDims", NULL, NULL, RTP_EFORMAT, "NDims missing", NULL},
        {"DimSize", "5 4", NULL, RTP_EFORMAT, "DimSize has 2 sizes", NULL},
        {"DimSize", "5 4 3 1", NULL, RTP_EUNSUP, "DimSize '5 4 3 1'", "more than 3"},
        {"DimSize", "5 0 3", NULL, RTP_ERANGE, "axis 1 size 0 is", "outside 1..16384"},
        {"DimSize", "5 99999999999999999999999 3", NULL, RTP_ERANGE, "axis 1", "outside"},
        {"DimSize", "5 -4 3", NULL, RTP_EFORMAT, "'-4' is not a number", NULL},
        {"DimSize", "5 4.5 3", NULL, RTP_EFORMAT, "not a number", NULL},
        {"DimSize", NULL, NULL, RTP_EFORMAT, "DimSize missing", NULL},
        {"DimSize", "16384 16384 16384", NULL, RTP_EFORMAT, "needs 8.0 TiB", "holds 120 bytes"},
        {"ElementType", "MET_LONG", NULL, RTP_EUNSUP, "ElementType 'MET_LONG'", "MET_UCHAR"},
        {"ElementType", "MET_UCHAR_ARRAY", NULL, RTP_EUNSUP, "MET_UCHAR_ARRAY", NULL},
        {"ElementType", NULL, NULL, RTP_EFORMAT, "ElementType missing", NULL},
        {"ElementSpacing", "1 0 1", NULL, RTP_ERANGE, "ElementSpacing '1 0 1'", "not positive"},
        {"ElementSpacing", "1 1", NULL, RTP_EFORMAT, "ElementSpacing '1 1'", "3 numbers"},
        {"ElementSpacing", "1 nan 1", NULL, RTP_EFORMAT, "ElementSpacing", "3 numbers"},
        {"ElementSpacing", "1 1e999 1", NULL, RTP_EFORMAT, "ElementSpacing", "3 numbers"},
        {"BinaryData", "False", NULL, RTP_EUNSUP, "BinaryData False", "True"},
        {"BinaryData", NULL, NULL, RTP_EUNSUP, "BinaryData missing", NULL},
        {"BinaryData", "yes", NULL, RTP_EFORMAT, "BinaryData 'yes'", "True or False"},
        {"BinaryDataByteOrderMSB", "False", "ElementByteOrderMSB = True\n", RTP_EFORMAT,
         "ElementByteOrderMSB True", "disagree"},
        {"ObjectType", "Mesh", NULL, RTP_EUNSUP, "ObjectType 'Mesh'", "Image"},
        {"NDims", "3", "ElementNumberOfChannels = 3\n", RTP_EUNSUP, "ElementNumberOfChannels 3",
         NULL},
        {"NDims", "3", "HeaderSize = 4000\n", RTP_EFORMAT, "HeaderSize 4000", "beyond"},
        {"NDims", "3", "HeaderSize = -2\n", RTP_EFORMAT, "HeaderSize '-2'", NULL},
        {"NDims", "3", "CompressedData = True\n", RTP_EFORMAT, "CompressedData given twice", NULL},
        {"CompressedData", "True", "HeaderSize = -1\n", RTP_EUNSUP, "HeaderSize -1", NULL},
        {"NDims", "3", "CompressedDataSize = lots\n", RTP_EFORMAT, "CompressedDataSize 'lots'",
         NULL},
        {"NDims", "3", "NDims = 3\n", RTP_EFORMAT, "line 10: NDims given twice", NULL},
        {"NDims", "3", "just words\n", RTP_EFORMAT, "line 10 'just words'", "Key = Value"},
        {"ElementDataFile", NULL, NULL, RTP_EFORMAT, "no ElementDataFile", NULL},
        {"ElementDataFile", "", NULL, RTP_EFORMAT, "ElementDataFile is empty", NULL},
        {"ElementDataFile", "/etc/passwd", NULL, RTP_EUNSUP, "'/etc/passwd' is absolute", NULL},
        {"ElementDataFile", "../../etc/passwd", NULL, RTP_EUNSUP, "leaves the header's folder",
         NULL},
        {"ElementDataFile", "a/../../x.raw", NULL, RTP_EUNSUP, "leaves the header's folder", NULL},
        {"ElementDataFile", "s%03d.raw 1 3 1", NULL, RTP_EIO, "slice 0 file",
         "s001.raw: cannot open"},
        {"ElementDataFile", "s%03d.raw 1 5", NULL, RTP_EFORMAT, "names 5 files", "DimSize wants 3"},
        {"ElementDataFile", "s%s.raw 1 3", NULL, RTP_EUNSUP, "one %d", NULL},
        {"ElementDataFile", "s%d%d.raw 1 3", NULL, RTP_EUNSUP, "one %d", NULL},
        {"ElementDataFile", "s%99d.raw 1 3", NULL, RTP_EUNSUP, "width up to 16", NULL},
        {"ElementDataFile", "s%d.raw 1", NULL, RTP_EUNSUP, "MIN MAX", NULL},
        {"ElementDataFile", "s%d.raw 3 1", NULL, RTP_EUNSUP, "MIN MAX", NULL},
        {"ElementDataFile", "s%d.raw 1 3 0", NULL, RTP_EUNSUP, "STEP > 0", NULL},
        {"ElementDataFile", "x.raw %d", NULL, RTP_EUNSUP, "one %d", NULL},
        {"ElementDataFile", "../s%d.raw 1 3", NULL, RTP_EUNSUP, "leaves the header's folder", NULL},
        {"ElementDataFile", "LIST 3D", NULL, RTP_EUNSUP, "LIST 3D", NULL},
        {"ElementDataFile", "nosuch.raw", NULL, RTP_EIO, "nosuch.raw", "cannot open"},
    };
    uint8_t d[N * 2];
    size_t len = voxels("MET_SHORT", false, d);
    const char *p = tu_path("bad.mha");
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct bad *b = &cases[i];
        write_mha(p, b->key, b->value, b->extra, d, len);
        int rc = rd(p);
        char extra[128] = "";
        if (b->extra)
            snprintf(extra, sizeof extra, " + %.*s", (int)strcspn(b->extra, "\n"), b->extra);
        tap_ok(rc == b->code && tu_diag_has(&diag, "bad.mha", b->has1, b->has2, TU_END),
               "%s = %s%s: %s (%s)", b->key, b->value ? b->value : "(left out)", extra,
               rtp_strerror(b->code), diag.msg);
    }
    /* truncated attached voxels: both sizes */
    write_mha(p, NULL, NULL, NULL, d, len - 10);
    int rc = rd(p);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "needs 120 bytes", "holds 110 bytes", TU_END),
           "attached voxels 10 bytes short: both sizes named (%s)", diag.msg);
    /* bounds: a long line, a header without end, NUL in the header */
    static char big[(2u << 20) + 4096];
    size_t n = (size_t)snprintf(big, sizeof big, "NDims = 3\nComment = ");
    memset(big + n, 'x', 5000);
    strcpy(big + n + 5000, "\nElementDataFile = LOCAL\n");
    tu_write(p, big, strlen(big));
    rc = rd(p);
    tap_ok(rc == RTP_ERANGE && tu_diag_has(&diag, "line 2", "longer than 4096", TU_END),
           "a 5000-byte line: ERANGE naming the line (%s)", diag.msg);
    n = 0;
    while (n + 32 < sizeof big)
        n += (size_t)snprintf(big + n, sizeof big - n, "Comment = padding padding\n");
    tu_write(p, big, n);
    rc = rd(p);
    tap_ok(rc == RTP_ERANGE && tu_diag_has(&diag, "longer than 2097152 bytes", TU_END),
           "2 MiB of header without ElementDataFile: refused (%s)", diag.msg);
    static const char nul[] = "NDims = 3\nDim\0ize = 5 4 3\nElementDataFile = LOCAL\n";
    tu_write(p, nul, sizeof nul - 1);
    rc = rd(p);
    tap_ok(rc == RTP_EFORMAT && tu_diag_has(&diag, "line 2", "not text", TU_END),
           "NUL inside a header line: EFORMAT (%s)", diag.msg);
}

/* rtp-phantom's MetaImage files hold what its NRRD holds: sizes, spacing,
 * type and the served bytes. */
static void test_phantom(void)
{
    const char *bin = getenv("RTP_BIN");
    if (!bin) {
        printf("ok %d - # SKIP RTP_BIN unset: rtp-phantom not found\n", ++tap_count);
        return;
    }
    static const char *types[] = {"u8", "u16", "i16", "f32"};
    static const char *forms[][2] = {{"p.mha", ""},
                                     {"pz.mha", "--gzip"},
                                     {"p.mhd", ""},
                                     {"pl.mhd", "--list"},
                                     {"plz.mhd", "--list --gzip"}};
    for (size_t t = 0; t < 4; t++) {
        char cmd[2048], nrrd[512];
        snprintf(nrrd, sizeof nrrd, "%s", tu_path("p.nrrd"));
        snprintf(cmd, sizeof cmd,
                 "%s/rtp-phantom --kind torus --sizes 24x20x9 --spacing 0.5,1,1.5 --type %s "
                 "--quiet --out %s",
                 bin, types[t], nrrd);
        if (!tap_ok(system(cmd) == 0, "rtp-phantom %s NRRD written", types[t]))
            continue;
        struct rtp_volume ref;
        struct rtp_diag d2;
        rtp_volume_read(nrrd, NULL, &ref, &d2);
        struct rtp_serve_opts so = {0};
        uint64_t nb = rtp_volume_count(&ref) * 4;
        uint8_t *a = calloc(nb, 1), *b = calloc(nb, 1);
        struct rtp_served sa, sb;
        rtp_volume_serve(&ref, &so, a, &sa, NULL, NULL, NULL, &d2);
        for (size_t f = 0; f < sizeof forms / sizeof forms[0]; f++) {
            char path[512];
            snprintf(path, sizeof path, "%s", tu_path(forms[f][0]));
            snprintf(cmd, sizeof cmd,
                     "%s/rtp-phantom --kind torus --sizes 24x20x9 --spacing 0.5,1,1.5 --type %s "
                     "--quiet %s --out %s",
                     bin, types[t], forms[f][1], path);
            int rc = system(cmd) == 0 ? rd(path) : -1;
            bool same = rc == 0 && vol.type == ref.type && vol.nbytes == ref.nbytes &&
                        memcmp(vol.sizes, ref.sizes, sizeof vol.sizes) == 0 &&
                        memcmp(vol.spacing, ref.spacing, sizeof vol.spacing) == 0 &&
                        vol.big_endian == ref.big_endian &&
                        memcmp(vol.data, ref.data, ref.nbytes) == 0;
            if (same) {
                memset(b, 0, nb);
                rtp_volume_serve(&vol, &so, b, &sb, NULL, NULL, NULL, &d2);
                same = memcmp(a, b, nb) == 0 && sa.range[0] == sb.range[0] &&
                       sa.range[1] == sb.range[1];
            }
            tap_ok(same, "rtp-phantom %s %s%s%s: voxels, spacing and served bytes = NRRD's (%s)",
                   types[t], forms[f][0], *forms[f][1] ? " " : "", forms[f][1], rc ? diag.msg : "");
        }
        free(a);
        free(b);
        rtp_volume_free(&ref);
    }
    /* the slice files the LIST forms made are removed here */
    for (int k = 0; k < 9; k++) {
        char nm[64];
        snprintf(nm, sizeof nm, "pl.%04d.raw", k);
        unlink(tu_path(nm));
        snprintf(nm, sizeof nm, "plz.%04d.zraw", k);
        unlink(tu_path(nm));
    }
    unlink(tu_path("p.raw"));
}

int main(void)
{
    test_types();
    test_compressed();
    test_detached();
    test_malformed();
    test_phantom();
    rtp_volume_free(&vol);
    tu_cleanup();
    return tap_done();
}
