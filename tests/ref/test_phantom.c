/* Tests of the phantoms (values where the truth is known, converters,
 * bad descriptions) and of rtp-phantom: every format it writes is parsed
 * back (own parsers for .dat, .raw, .nrrd, .nii; Teem and nifticlib as a
 * second reader) and compared byte for byte; bad flags are refused. */
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nifti2_io.h>
#include <teem/nrrd.h>

#include "tests/tap.h"
#include "tools/phantom/phantom.h"

static char tmpdir[4096], bindir[4096];

/* ---- the phantoms themselves ------------------------------------------ */

static double at(const struct rtp_phantom_truth *t, double x, double y, double z)
{
    double p[3] = {x, y, z};
    return rtp_phantom_eval(t, p);
}

static void test_values(void)
{
    struct rtp_diag diag = {{0}};
    struct rtp_phantom_truth t;
    struct rtp_phantom_desc sph = {.kind = RTP_PHANTOM_SPHERE};
    rtp_phantom_truth(&sph, &t, &diag);
    tap_ok(t.sizes[0] == 64 && t.radius == 0.3 * 64 && t.center[0] == 32 && t.edge == 3.0 &&
               t.iso == 0.5,
           "sphere defaults: 64^3, R = 0.3 L, centre of the box, edge 3");
    tap_ok(at(&t, 32, 32, 32) > 0.99 && at(&t, 1, 1, 1) < 0.01 &&
               fabs(at(&t, 32 + t.radius, 32, 32) - 0.5) < 1e-12,
           "sphere: 1 inside, 0 outside, exactly 0.5 at radius R");
    struct rtp_phantom_desc tor = {.kind = RTP_PHANTOM_TORUS, .radius = 20, .tube = 6};
    rtp_phantom_truth(&tor, &t, &diag);
    tap_ok(fabs(at(&t, 32 + 26, 32, 32) - 0.5) < 1e-12 &&
               fabs(at(&t, 32 + 14, 32, 32) - 0.5) < 1e-12 &&
               fabs(at(&t, 32, 32 + 20, 38) - 0.5) < 1e-12 && at(&t, 32 + 20, 32, 32) > 0.9 &&
               at(&t, 32, 32, 32) < 0.01,
           "torus: 0.5 at the outer/inner equator and top, 1 on the tube "
           "circle, 0 in the hole");
    struct rtp_phantom_desc sh = {.kind = RTP_PHANTOM_SHELLS};
    rtp_phantom_truth(&sh, &t, &diag);
    bool shells_ok = t.nshells == 3;
    for (uint32_t k = 0; k < t.nshells; k++) {
        shells_ok = shells_ok && fabs(at(&t, 32 + t.up[k], 32, 32) - 0.5) < 1e-9;
        shells_ok = shells_ok && fabs(at(&t, 32, 32 + t.down[k], 32) - 0.5) < 1e-9;
        /* rising inward at up[k], outward at down[k] */
        shells_ok = shells_ok && at(&t, 32 + t.up[k] - 0.1, 32, 32) > 0.5 &&
                    at(&t, 32 + t.down[k] + 0.1, 32, 32) > 0.5;
    }
    tap_ok(shells_ok, "shells: 3 shells, 0.5 at every listed radius, with the "
                      "stated slope direction");
    struct rtp_phantom_desc ml = {.kind = RTP_PHANTOM_ML, .sizes = {41, 41, 41}};
    rtp_phantom_truth(&ml, &t, &diag);
    /* node-centred: voxel 20 is the origin of [-1,1]^3 */
    tap_ok(fabs(at(&t, 20.5, 20.5, 20.5) - 0.6) < 1e-12 &&
               fabs(at(&t, 0.5, 20.5, 0.5) -
                    (2.0 + 0.25 * (1 + cos(2 * M_PI * 6 * cos(M_PI / 2)))) / 2.5) < 1e-12,
           "Marschner-Lobb: 0.6 at the origin, standard formula at (-1,0,-1)");
    struct rtp_phantom_desc hd = {.kind = RTP_PHANTOM_HEAD};
    rtp_phantom_truth(&hd, &t, &diag);
    double cx = 128, cy = 128, cz = 64, ax = 0.78 * 128;
    tap_ok(t.sizes[0] == 256 && t.sizes[2] == 128 && t.iso == RTP_HEAD_ISO_SKIN,
           "head defaults: 256x256x128, iso = skin");
    double brain = at(&t, cx, cy - 40, cz), air = at(&t, 2, 2, 2);
    double bone = at(&t, cx + 0.88 * ax, cy, cz);
    double bonez = at(&t, cx, cy, cz + 0.88 * 0.86 * 64);
    double skin = at(&t, cx + 0.965 * ax, cy, cz);
    double vent = at(&t, cx + 0.13 * ax, cy + 0.05 * 0.9 * 128, cz + 0.1 * 0.86 * 64);
    double eye = at(&t, cx + 0.33 * ax, cy + 0.74 * 0.9 * 128, cz + 0.15 * 0.86 * 64);
    double nose = at(&t, cx, cy + 1.02 * 0.9 * 128, cz - 0.12 * 0.86 * 64);
    tap_ok(fabs(nose - RTP_HEAD_SKIN) < 5,
           "head: a nose of soft tissue in "
           "front of the skin ellipsoid (%.0f)",
           nose);
    tap_ok(fabs(brain - RTP_HEAD_BRAIN) < 1 && air < 1 && fabs(bone - RTP_HEAD_BONE) < 60 &&
               fabs(bonez - RTP_HEAD_BONE) < 150 && fabs(skin - RTP_HEAD_SKIN) < 60 &&
               fabs(vent - RTP_HEAD_CSF) < 1 && fabs(eye - RTP_HEAD_EYE) < 1,
           "head: brain %.0f, air %.0f, skull %.0f (%.0f on top), skin %.0f, "
           "ventricle %.0f, eye %.0f",
           brain, air, bone, bonez, skin, vent, eye);
    /* crossing the skin and skull isovalues along +x, in order */
    int nskin = 0, nskull = 0;
    double prev = at(&t, 255.5, cy, cz);
    for (int i = 510; i >= 2 * (int)cx; i--) {
        double v = at(&t, 0.5 * i, cy, cz);
        nskin += prev < RTP_HEAD_ISO_SKIN && v >= RTP_HEAD_ISO_SKIN;
        nskull += prev < RTP_HEAD_ISO_SKULL && v >= RTP_HEAD_ISO_SKULL;
        prev = v;
    }
    tap_ok(nskin == 1 && nskull == 1, "head: one skin and one skull crossing "
                                      "from the side to the centre");
}

static void test_convert_and_errors(void)
{
    const float src[6] = {-1.0f, 0.0f, 0.5f, 0.25f, 1.0f, 2.0f};
    uint8_t u8[6];
    uint16_t u16[6];
    int16_t i16[6];
    float f32[6];
    rtp_phantom_convert(src, 6, RTP_VOXEL_U8, 0, 1, u8);
    rtp_phantom_convert(src, 6, RTP_VOXEL_U16, 0, 1, u16);
    rtp_phantom_convert(src, 6, RTP_VOXEL_I16, 0, 1, i16);
    rtp_phantom_convert(src, 6, RTP_VOXEL_F32, 0, 1, f32);
    tap_ok(u8[0] == 0 && u8[1] == 0 && u8[2] == 128 && u8[3] == 64 && u8[4] == 255 && u8[5] == 255,
           "convert u8: round((v-lo)/(hi-lo)*255), clamped");
    tap_ok(u16[2] == 32768 && u16[4] == 65535 && i16[4] == 32767 && i16[0] == 0 &&
               f32[2] == src[2] && f32[5] == src[5],
           "convert u16, i16 (to [0, 32767]), f32 copy");
    tap_ok(rtp_phantom_convert(src, 6, RTP_VOXEL_I8, 0, 1, u8) == RTP_EINVAL &&
               rtp_phantom_convert(src, 6, RTP_VOXEL_U8, 1, 1, u8) == RTP_EINVAL,
           "convert refuses i8 and an empty range");
    struct rtp_diag diag = {{0}};
    struct rtp_phantom_truth t;
    struct rtp_phantom_desc bad = {.kind = RTP_PHANTOM_TORUS, .radius = 5, .tube = 6};
    tap_ok(rtp_phantom_truth(&bad, &t, &diag) == RTP_EINVAL && strstr(diag.msg, "tube 6"),
           "torus with tube >= ring radius refused: %s", diag.msg);
    struct rtp_phantom_desc bad2 = {.kind = RTP_PHANTOM_SPHERE, .sizes = {64, 0, 64}};
    tap_ok(rtp_phantom_make(&bad2, &t, &diag) == NULL && strstr(diag.msg, "sizes[1] = 0"),
           "zero size refused: %s", diag.msg);
    struct rtp_phantom_desc bad3 = {.kind = RTP_PHANTOM_SHELLS, .nshells = 9};
    tap_ok(rtp_phantom_truth(&bad3, &t, &diag) == RTP_EINVAL && strstr(diag.msg, "nshells = 9"),
           "9 shells refused: %s", diag.msg);
    struct rtp_phantom_desc bad4 = {.kind = (enum rtp_phantom_kind)77};
    tap_ok(rtp_phantom_truth(&bad4, &t, &diag) == RTP_EINVAL, "unknown kind refused: %s", diag.msg);
    struct rtp_phantom_desc d1 = {.kind = RTP_PHANTOM_HEAD, .sizes = {32, 32, 16}};
    float *a = rtp_phantom_make(&d1, &t, &diag);
    float *b = rtp_phantom_make(&d1, &t, &diag);
    bool same = a && b;
    for (size_t i = 0; same && i < 32 * 32 * 16; i++)
        same = a[i] == b[i];
    tap_ok(same, "phantoms are deterministic");
    free(a);
    free(b);
}

/* ---- rtp-phantom files ------------------------------------------------- */

static uint8_t *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    *len = 0;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *buf = malloc(n > 0 ? (size_t)n : 1);
    *len = fread(buf, 1, (size_t)n, f);
    fclose(f);
    return buf;
}

/* Runs rtp-phantom with args; stderr to tmpdir/err.txt. Returns status. */
static int run(const char *args)
{
    char cmd[16384];
    snprintf(cmd, sizeof cmd,
             "cd '%s' && '%s/rtp-phantom' %s >out.txt "
             "2>err.txt",
             tmpdir, bindir, args);
    int st = system(cmd);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

static bool err_has(const char *needle)
{
    char p[4200];
    size_t n;
    snprintf(p, sizeof p, "%s/err.txt", tmpdir);
    uint8_t *b = slurp(p, &n);
    if (!b)
        return false;
    bool has = memmem(b, n, needle, strlen(needle)) != NULL;
    free(b);
    return has;
}

/* Expected voxels: the phantom converted as rtp-phantom does. */
static void *expect(const struct rtp_phantom_desc *pd, enum rtp_voxel type, double lo, double hi,
                    size_t *nbytes)
{
    struct rtp_diag diag = {{0}};
    struct rtp_phantom_truth t;
    float *v = rtp_phantom_make(pd, &t, &diag);
    size_t n = (size_t)t.sizes[0] * t.sizes[1] * t.sizes[2];
    *nbytes = n * rtp_voxel_size(type);
    void *out = malloc(*nbytes);
    rtp_phantom_convert(v, n, type, lo, hi, out);
    free(v);
    return out;
}

static char *path_of(const char *name)
{
    static char p[4200];
    snprintf(p, sizeof p, "%s/%s", tmpdir, name);
    return p;
}

static void test_dat_raw(void)
{
    struct rtp_phantom_desc pd = {.kind = RTP_PHANTOM_SPHERE, .sizes = {20, 18, 300}};
    size_t nb, len;
    void *want = expect(&pd, RTP_VOXEL_U16, 0, 1, &nb);
    int rc = run("--kind sphere --sizes 20x18x300 --type u16 --out a.dat");
    uint8_t *b = slurp(path_of("a.dat"), &len);
    tap_ok(rc == 0 && b && len == 7 + nb && b[0] == 20 && b[1] == 0 && b[2] == 18 && b[3] == 0 &&
               b[4] == (300 & 255) && b[5] == (300 >> 8) && b[6] == 16 &&
               memcmp(b + 7, want, nb) == 0,
           ".dat u16: 3 x u16 LE sizes, bits 16, voxels x fastest (%zu "
           "bytes)",
           len);
    free(b);
    free(want);
    struct rtp_phantom_desc pd8 = {.kind = RTP_PHANTOM_TORUS, .sizes = {24, 24, 12}};
    want = expect(&pd8, RTP_VOXEL_U8, 0, 1, &nb);
    rc = run("--kind torus --sizes 24x24x12 --type u8 --out b.dat");
    b = slurp(path_of("b.dat"), &len);
    tap_ok(rc == 0 && b && len == 7 + nb && b[6] == 8 && memcmp(b + 7, want, nb) == 0,
           ".dat u8: bits 8, voxels match");
    free(b);
    free(want);
    struct rtp_phantom_desc ph = {.kind = RTP_PHANTOM_HEAD, .sizes = {32, 30, 16}};
    want = expect(&ph, RTP_VOXEL_I16, 0, 32767, &nb);
    rc = run("--kind head --sizes 32x30x16 --type i16 --out c.raw");
    b = slurp(path_of("c.raw"), &len);
    int16_t v0;
    memcpy(&v0, want, 2);
    tap_ok(rc == 0 && b && len == nb && memcmp(b, want, nb) == 0,
           ".raw i16 head: exactly the voxels, CT values as they are");
    free(b);
    free(want);
    /* 5.2M voxels: several 16 MiB slabs of floats, rows over 3 threads,
     * a last slab shorter than the others */
    struct rtp_phantom_desc pb = {.kind = RTP_PHANTOM_HEAD, .sizes = {256, 256, 79}};
    void *big = expect(&pb, RTP_VOXEL_U16, 0, 65535, &nb);
    rc = run("--kind head --sizes 256x256x79 --threads 3 --out e.dat");
    b = slurp(path_of("e.dat"), &len);
    tap_ok(rc == 0 && b && len == 7 + nb && memcmp(b + 7, big, nb) == 0,
           ".dat u16 head 256x256x79 by slabs over 3 threads: the voxels of one pass");
    free(b);
    free(big);
    tap_ok(run("--kind sphere --threads 0 --out f.raw") != 0 &&
               run("--kind sphere --threads 65 --out f.raw") != 0,
           "--threads 0 and 65 refused");
    want = expect(&ph, RTP_VOXEL_F32, 0, 1, &nb);
    rc = run("--kind head --sizes 32x30x16 --type f32 --out d.raw");
    b = slurp(path_of("d.raw"), &len);
    tap_ok(rc == 0 && b && len == nb && memcmp(b, want, nb) == 0, ".raw f32 head: raw floats");
    free(b);
    free(want);
}

static bool nrrd_check(const char *name, const void *want, size_t nb, int ntype, const double sp[3],
                       const size_t sz[3])
{
    Nrrd *n = nrrdNew();
    bool ok = nrrdLoad(n, path_of(name), NULL) == 0;
    if (!ok) {
        char *e = biffGetDone(NRRD);
        printf("# %s: %s\n", name, e);
        free(e);
    }
    ok = ok && n->type == ntype && n->dim == 3 && nrrdElementNumber(n) * nrrdElementSize(n) == nb &&
         memcmp(n->data, want, nb) == 0;
    for (int a = 0; ok && a < 3; a++)
        ok = n->axis[a].size == sz[a] && n->axis[a].spacing == sp[a];
    nrrdNuke(n);
    return ok;
}

static void test_nrrd(void)
{
    struct rtp_phantom_desc pd = {
        .kind = RTP_PHANTOM_ML, .sizes = {21, 19, 17}, .spacing = {0.5, 0.75, 1.25}};
    const double sp[3] = {0.5, 0.75, 1.25};
    const size_t sz[3] = {21, 19, 17};
    size_t nb, len;
    void *want = expect(&pd, RTP_VOXEL_U16, 0, 1, &nb);
    int rc = run("--kind ml --sizes 21x19x17 --spacing 0.5,0.75,1.25 "
                 "--out m.nrrd");
    /* own parse: text header, blank line, then the raw voxels */
    uint8_t *b = slurp(path_of("m.nrrd"), &len);
    bool own = false;
    if (b && len > nb) {
        char *hdr = strndup((char *)b, len - nb);
        own = strncmp(hdr, "NRRD0004\n", 9) == 0 && strstr(hdr, "\ntype: ushort\n") &&
              strstr(hdr, "\nsizes: 21 19 17\n") && strstr(hdr, "\nspacings: 0.5 0.75 1.25\n") &&
              strstr(hdr, "\nendian: little\n") && strstr(hdr, "\nencoding: raw\n") &&
              strcmp(hdr + strlen(hdr) - 2, "\n\n") == 0 && memcmp(b + len - nb, want, nb) == 0;
        free(hdr);
    }
    free(b);
    tap_ok(rc == 0 && own, ".nrrd raw: header fields, blank line, voxels "
                           "(own parser)");
    tap_ok(nrrd_check("m.nrrd", want, nb, nrrdTypeUShort, sp, sz),
           ".nrrd raw: Teem reads type, sizes, spacings, voxels");
    rc = run("--kind ml --sizes 21x19x17 --spacing 0.5,0.75,1.25 --gzip "
             "--out mz.nrrd");
    tap_ok(rc == 0 && nrrd_check("mz.nrrd", want, nb, nrrdTypeUShort, sp, sz),
           ".nrrd gzip: Teem reads the same voxels");
    free(want);
    want = expect(&pd, RTP_VOXEL_F32, 0, 1, &nb);
    rc = run("--kind ml --sizes 21x19x17 --spacing 0.5,0.75,1.25 "
             "--type f32 --out h.nhdr");
    b = slurp(path_of("h.raw"), &len);
    tap_ok(rc == 0 && b && len == nb && memcmp(b, want, nb) == 0 &&
               nrrd_check("h.nhdr", want, nb, nrrdTypeFloat, sp, sz),
           ".nhdr: detached h.raw holds the floats; Teem reads them");
    free(b);
    rc = run("--kind ml --sizes 21x19x17 --spacing 0.5,0.75,1.25 "
             "--type f32 --gzip --out hz.nhdr");
    struct stat st;
    tap_ok(rc == 0 && stat(path_of("hz.raw.gz"), &st) == 0 &&
               nrrd_check("hz.nhdr", want, nb, nrrdTypeFloat, sp, sz),
           ".nhdr gzip: detached hz.raw.gz; Teem reads it");
    free(want);
}

static void test_nifti(void)
{
    struct rtp_phantom_desc pd = {
        .kind = RTP_PHANTOM_SHELLS, .sizes = {22, 20, 18}, .spacing = {1.0, 1.5, 2.0}};
    size_t nb, len;
    void *want = expect(&pd, RTP_VOXEL_I16, 0, 1, &nb);
    int rc = run("--kind shells --sizes 22x20x18 --spacing 1,1.5,2 "
                 "--type i16 --out s.nii");
    uint8_t *b = slurp(path_of("s.nii"), &len);
    bool own = false;
    if (b && len >= 352 + nb) {
        int32_t hsz;
        int16_t dim[8], dtype;
        float vox, pix[8];
        memcpy(&hsz, b, 4);
        memcpy(dim, b + 40, 16);
        memcpy(&dtype, b + 70, 2);
        memcpy(pix, b + 76, 32);
        memcpy(&vox, b + 108, 4);
        own = hsz == 348 && dim[0] == 3 && dim[1] == 22 && dim[2] == 20 && dim[3] == 18 &&
              dtype == 4 /* DT_INT16 */ && pix[1] == 1.0f && pix[2] == 1.5f && pix[3] == 2.0f &&
              vox == 352.0f && memcmp(b + 344, "n+1", 4) == 0 &&
              memcmp(b + (size_t)vox, want, nb) == 0;
    }
    free(b);
    tap_ok(rc == 0 && own, ".nii i16: NIfTI-1 header (348, dims, DT_INT16, "
                           "pixdim, vox_offset 352, n+1) and voxels (own parser)");
    rc = run("--kind shells --sizes 22x20x18 --spacing 1,1.5,2 --type i16 "
             "--out sz.nii.gz");
    nifti_image *nim = rc == 0 ? nifti_image_read(path_of("sz.nii.gz"), 1) : NULL;
    tap_ok(nim && nim->nx == 22 && nim->ny == 20 && nim->nz == 18 && nim->datatype == DT_INT16 &&
               nim->dz == 2.0 && nim->nifti_type == NIFTI_FTYPE_NIFTI1_1 &&
               memcmp(nim->data, want, nb) == 0,
           ".nii.gz: nifticlib reads a NIfTI-1 with the same voxels");
    if (nim)
        nifti_image_free(nim);
    free(want);
}

static void test_bad_flags(void)
{
    struct {
        const char *args, *needle, *what;
    } cases[] = {
        {"--kind cube --out x.nrrd", "--kind 'cube'", "unknown kind"},
        {"--kind sphere --sizes 64x64 --out x.nrrd", "--sizes '64x64'", "two sizes"},
        {"--kind sphere --sizes 1x64x64 --out x.nrrd", "sizes[0] = 1", "a size of 1"},
        {"--kind sphere --type u32 --out x.nrrd", "--type 'u32'", "bad type"},
        {"--kind sphere --type f32 --out x.dat", ".dat", "f32 in .dat"},
        {"--kind sphere --spacing 1,0,1 --out x.nrrd", "--spacing '1,0,1'", "zero spacing"},
        {"--kind sphere --out x.png", "x.png: unknown extension", "unknown extension"},
        {"--kind sphere --gzip --out x.raw", "--gzip", "--gzip on .raw"},
        {"--kind sphere --range 1,0 --out x.nrrd", "--range '1,0'", "empty range"},
        {"--kind shells --shells 12 --out x.nrrd", "--shells '12'", "12 shells"},
        {"--kind torus --radius 5 --tube 9 --out x.nrrd", "tube 9", "tube wider than the ring"},
        {"--kind sphere", "--out is required", "no --out"},
        {"--out x.nrrd", "--kind is required", "no --kind"},
        {"--kind sphere --out x.nrrd --frobnicate", "--frobnicate", "unknown option"},
        {"--kind sphere --out x.nrrd extra", "'extra'", "stray argument"},
        {"--kind sphere --out nodir/x.nrrd", "nodir/x.nrrd", "missing folder"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        int rc = run(cases[i].args);
        tap_ok(rc != 0 && err_has(cases[i].needle), "refuses %s (exit %d, message names '%s')",
               cases[i].what, rc, cases[i].needle);
    }
    struct stat st;
    tap_ok(stat(path_of("x.nrrd"), &st) != 0 && stat(path_of("x.dat"), &st) != 0,
           "no output file after refusals");
    /* no temporary file left behind by any run */
    DIR *d = opendir(tmpdir);
    int tmps = 0;
    struct dirent *e;
    while (d && (e = readdir(d)))
        tmps += strstr(e->d_name, ".tmp-") != NULL;
    if (d)
        closedir(d);
    tap_ok(d && tmps == 0, "no temporary files left (%d)", tmps);
    int rc = run("--help");
    char p[4200];
    size_t n;
    snprintf(p, sizeof p, "%s/out.txt", tmpdir);
    uint8_t *b = slurp(p, &n);
    tap_ok(rc == 0 && b && n > 200 && memmem(b, n, "--spacing", 9),
           "--help prints the flags and exits 0");
    free(b);
}

static void rm_rf(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char p[8300];
    while (d && (e = readdir(d))) {
        if (e->d_name[0] == '.' && (!e->d_name[1] || (e->d_name[1] == '.' && !e->d_name[2])))
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    if (d)
        closedir(d);
    rmdir(dir);
}

int main(void)
{
    test_values();
    test_convert_and_errors();
    const char *bin = getenv("RTP_BIN"), *tmp = getenv("RTP_TMP");
    snprintf(bindir, sizeof bindir, "%s", bin ? bin : "bin");
    snprintf(tmpdir, sizeof tmpdir, "%s/phantom-XXXXXX", tmp ? tmp : "/tmp");
    if (!tap_ok(mkdtemp(tmpdir) != NULL, "scratch folder %s", tmpdir))
        return tap_done();
    char *abs = realpath(bindir, NULL); /* run() changes folder */
    if (abs) {
        snprintf(bindir, sizeof bindir, "%s", abs);
        free(abs);
    }
    test_dat_raw();
    test_nrrd();
    test_nifti();
    test_bad_flags();
    rm_rf(tmpdir);
    return tap_done();
}
