/* tests/bench/raycaster_bench: frames per second of the in-process ray
 * caster on the 256x256x128 head phantom (u8 and u16) and on a NIfTI file
 * (ch2) if given: shading, filter, skipping; fetches per pixel; where the
 * time goes; new-isovalue latency; peak RSS of a fresh render process. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nifti2_io.h>

#include "compositor/compositor.h"
#include "raycaster/raycaster.h"
#include "tools/phantom/phantom.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

struct vol {
    const char *name;
    enum rtp_voxel type;
    uint32_t sizes[3];
    float spacing[3];
    void *vox;
    double scale, offset, iso, iso2;
};

/* CPU time of the whole process (every llvmpipe thread), ms: less
 * sensitive than wall time to other work on a shared machine. */
static double cpu_ms(void)
{
    struct rusage r;
    getrusage(RUSAGE_SELF, &r);
    return (double)r.ru_utime.tv_sec * 1e3 + r.ru_utime.tv_usec / 1e3 +
           (double)r.ru_stime.tv_sec * 1e3 + r.ru_stime.tv_usec / 1e3;
}

static struct rtp_rc *make_rc_defines(bool count, const char *defines)
{
    struct rtp_rc_desc d;
    struct rtp_diag diag = {{0}};
    struct rtp_rc *rc;
    memset(&d, 0, sizeof d);
    d.count_fetches = count;
    d.defines = defines;
    rc = rtp_rc_create(&d, &diag);
    if (!rc) {
        fprintf(stderr, "rc-bench: %s\n", diag.msg);
        exit(1);
    }
    return rc;
}

static struct rtp_rc *make_rc(bool count)
{
    return make_rc_defines(count, NULL);
}

/* the eye's distance from the centre over the largest extent (--causes:
 * RC_CAUSES_DIST, e.g. 1.96 for rtp-snap's orbit, whose head is smaller) */
static double view_dist = 1.25;

static void frame(struct rtp_frame_req *fr, const struct vol *v, uint32_t w, uint32_t h,
                  double angle, enum rtp_shade shade, enum rtp_filter filter, bool skip, double iso)
{
    double c[3], ext = 0;
    memset(fr, 0, sizeof *fr);
    for (int a = 0; a < 3; a++) {
        c[a] = 0.5 * v->sizes[a] * v->spacing[a];
        ext = fmax(ext, 2 * c[a]);
        fr->center[a] = (float)c[a];
    }
    /* front view (+y, where the phantom's face is), turning about z;
     * the head fills most of the image */
    double dist = view_dist * ext;
    fr->eye[0] = (float)(c[0] + dist * sin(angle));
    fr->eye[1] = (float)(c[1] + dist * cos(angle));
    fr->eye[2] = (float)(c[2] + 0.25 * dist);
    fr->up[2] = 1.0f;
    fr->fov_deg = 40.0f;
    fr->width = w;
    fr->height = h;
    rtp_frame_req_one_surface(fr, (float)iso);
    fr->nth = 1;
    fr->shade = (uint8_t)shade;
    fr->filter = (uint8_t)filter;
    fr->decomp = RTP_DECOMP_SCREEN;
    fr->flags = skip ? 0 : RTP_FRAME_NO_SKIP;
    fr->step = 0.5f;
    memcpy(fr->region_size, v->sizes, sizeof fr->region_size);
    fr->nassign = 1;
    fr->assign[0].box[2] = w;
    fr->assign[0].box[3] = h;
}

static int upload(struct rtp_rc *rc, const struct vol *v)
{
    struct rtp_rc_brick b = {
        .voxels = v->vox, .type = v->type, .scale = v->scale, .offset = v->offset};
    memcpy(b.size, v->sizes, sizeof b.size);
    memcpy(b.inner_size, v->sizes, sizeof b.inner_size);
    memcpy(b.volume_sizes, v->sizes, sizeof b.volume_sizes);
    memcpy(b.spacing, v->spacing, sizeof b.spacing);
    int r = rtp_rc_upload(rc, &b, &rdiag);
    if (r)
        fprintf(stderr, "rc-bench: upload %s: %s\n", v->name, rdiag.msg);
    return r;
}

static void bench_case(struct rtp_rc *rc, struct rtp_rc *rcc, const struct vol *v, uint32_t size,
                       const char *label, enum rtp_shade shade, enum rtp_filter filter, bool skip,
                       int nframes)
{
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    double render = 0, readback = 0, fpp = 0, cpu = 0, best = 1e30;
    int n = 0;
    frame(&fr, v, size, size, 0.0, shade, filter, skip, v->iso);
    if (rtp_rc_render(rc, &fr, NULL, &out, &rdiag)) { /* warm-up, grid upload */
        fprintf(stderr, "rc-bench: %s\n", rdiag.msg);
        return;
    }
    for (int i = 0; i < nframes; i++) {
        frame(&fr, v, size, size, 0.05 * i, shade, filter, skip, v->iso);
        double c0 = cpu_ms();
        if (rtp_rc_render(rc, &fr, NULL, &out, &rdiag))
            break;
        cpu += cpu_ms() - c0;
        best = fmin(best, out.ms_render + out.ms_skip + out.ms_readback);
        render += out.ms_render + out.ms_skip;
        readback += out.ms_readback;
        n++;
    }
    if (rcc) {
        frame(&fr, v, size, size, 0.0, shade, filter, skip, v->iso);
        if (rtp_rc_render(rcc, &fr, NULL, &out, &rdiag) == 0)
            fpp = out.fetches_per_pixel;
    }
    if (n == 0)
        return;
    render /= n;
    readback /= n;
    cpu /= n;
    printf("| %-10s | %4u^2 | %-22s | %5.1f | %5.1f | %8.1f | %6.2f | %7.1f | "
           "%5.1f | %7.1f |\n",
           v->name, size, label, 1000.0 / (render + readback), 1000.0 / best, render, readback, cpu,
           2000.0 / cpu, fpp);
    fflush(stdout);
}

static void iso_latency(struct rtp_rc *rc, const struct vol *v, uint32_t size)
{
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    double worst = 0, sum = 0, skip = 0;
    int n = 0;
    for (int i = 0; i < 6; i++) {
        double iso = i % 2 ? v->iso2 : v->iso;
        frame(&fr, v, size, size, 0.0, RTP_SHADE_PHONG, RTP_FILTER_CUBIC, true,
              iso + 1e-3 * i * fabs(v->iso)); /* every one new */
        uint64_t t0 = rtp_now_us();
        if (rtp_rc_render(rc, &fr, NULL, &out, &rdiag))
            return;
        double ms = (double)(rtp_now_us() - t0) / 1000.0;
        if (i == 0)
            continue;
        worst = fmax(worst, ms);
        sum += ms;
        skip += out.ms_skip;
        n++;
    }
    printf("%s %u^2: new isovalue -> new image: mean %.1f ms, worst %.1f ms "
           "(of which classification + grid upload %.1f ms)\n",
           v->name, size, sum / n, worst, skip / n);
}

static void *head(enum rtp_voxel type, struct vol *v)
{
    struct rtp_phantom_desc pd;
    struct rtp_phantom_truth t;
    struct rtp_diag diag = {{0}};
    float *f;
    size_t n;
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_HEAD;
    f = rtp_phantom_make(&pd, &t, &diag);
    if (!f) {
        fprintf(stderr, "rc-bench: phantom: %s\n", diag.msg);
        exit(1);
    }
    memset(v, 0, sizeof *v);
    v->type = type;
    for (int a = 0; a < 3; a++) {
        v->sizes[a] = t.sizes[a];
        v->spacing[a] = (float)t.spacing[a];
    }
    n = (size_t)v->sizes[0] * v->sizes[1] * v->sizes[2];
    v->vox = malloc(n * rtp_voxel_size(type));
    if (!v->vox || rtp_phantom_convert(f, n, type, t.lo, t.hi, v->vox))
        exit(1);
    v->scale = (t.hi - t.lo) / (type == RTP_VOXEL_U8 ? 255.0 : 65535.0);
    v->offset = t.lo;
    v->iso = RTP_HEAD_ISO_SKIN;
    v->iso2 = RTP_HEAD_ISO_SKULL;
    v->name = type == RTP_VOXEL_U8 ? "head u8" : "head u16";
    free(f);
    return v->vox;
}

/* ch2.nii.gz: read with nifticlib, quantized to u8 over its range. */
static bool nifti(const char *path, struct vol *v)
{
    nifti_image *nim = nifti_image_read(path, 1);
    size_t n;
    double lo = INFINITY, hi = -INFINITY;
    if (!nim || nim->ndim < 3) {
        fprintf(stderr, "rc-bench: %s: not a 3D NIfTI volume\n", path);
        return false;
    }
    memset(v, 0, sizeof *v);
    v->name = "ch2 u8";
    v->type = RTP_VOXEL_U8;
    v->sizes[0] = (uint32_t)nim->nx;
    v->sizes[1] = (uint32_t)nim->ny;
    v->sizes[2] = (uint32_t)nim->nz;
    v->spacing[0] = nim->dx > 0 ? (float)nim->dx : 1.0f;
    v->spacing[1] = nim->dy > 0 ? (float)nim->dy : 1.0f;
    v->spacing[2] = nim->dz > 0 ? (float)nim->dz : 1.0f;
    n = (size_t)nim->nx * nim->ny * nim->nz;
    double *tmp = malloc(n * sizeof(double));
    v->vox = malloc(n);
    if (!tmp || !v->vox)
        exit(1);
    for (size_t i = 0; i < n; i++) {
        double x;
        switch (nim->datatype) {
        case DT_UINT8:
            x = ((uint8_t *)nim->data)[i];
            break;
        case DT_INT16:
            x = ((int16_t *)nim->data)[i];
            break;
        case DT_UINT16:
            x = ((uint16_t *)nim->data)[i];
            break;
        case DT_FLOAT32:
            x = ((float *)nim->data)[i];
            break;
        default:
            x = 0;
            break;
        }
        tmp[i] = x;
        lo = fmin(lo, x);
        hi = fmax(hi, x);
    }
    if (!(hi > lo))
        hi = lo + 1;
    for (size_t i = 0; i < n; i++)
        ((uint8_t *)v->vox)[i] = (uint8_t)lround((tmp[i] - lo) / (hi - lo) * 255.0);
    v->scale = (hi - lo) / 255.0;
    v->offset = lo;
    v->iso = lo + 0.30 * (hi - lo);
    v->iso2 = lo + 0.45 * (hi - lo);
    free(tmp);
    nifti_image_free(nim);
    return true;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* ---- --split: N framelets against one whole image ------------------------ */

/* n tiles of w x h as the driver cuts them (viewer/driver.h): round(sqrt(n))
 * rows, the first n % rows rows one tile wider. */
static void split_tiles(uint32_t n, uint32_t w, uint32_t h, struct rtp_assign *out)
{
    uint32_t rows = (uint32_t)lround(sqrt((double)n)), k = 0;
    for (uint32_t r = 0; r < rows; r++) {
        uint32_t cols = n / rows + (r < n % rows), y0 = h * r / rows, y1 = h * (r + 1) / rows;
        for (uint32_t c = 0; c < cols; c++, k++) {
            uint32_t x0 = w * c / cols, x1 = w * (c + 1) / cols;
            out[k] = (struct rtp_assign){k, {x0, y0, x1 - x0, y1 - y0, 0, 0}};
        }
    }
}

/* n bricks of the box by recursive bisection along its longest world axis,
 * n/2 : n - n/2 at the proportional voxel plane (as the driver does). */
static void split_bricks(uint32_t n, const uint32_t o[3], const uint32_t sz[3], const float sp[3],
                         struct rtp_assign *out, uint32_t *k)
{
    if (n == 1) {
        out[*k] = (struct rtp_assign){*k, {o[0], o[1], o[2], sz[0], sz[1], sz[2]}};
        (*k)++;
        return;
    }
    int a = 0;
    for (int i = 1; i < 3; i++)
        if (sz[i] * sp[i] > sz[a] * sp[a])
            a = i;
    uint32_t nl = n / 2, cut = (uint32_t)((uint64_t)sz[a] * nl / n);
    uint32_t o2[3] = {o[0], o[1], o[2]}, s1[3] = {sz[0], sz[1], sz[2]},
             s2[3] = {sz[0], sz[1], sz[2]};
    s1[a] = cut;
    o2[a] = o[a] + cut;
    s2[a] = sz[a] - cut;
    split_bricks(nl, o, s1, sp, out, k);
    split_bricks(n - nl, o2, s2, sp, out, k);
}

/* The loader's OCC_GRID of v by its definition (docs/PROTOCOL.md): blocks
 * of max(8, ceil(largest size / 64)), the min over [b B - 2, (b+1) B + 1]
 * per axis clamped; *le is allocated (little-endian host). */
static void occ_grid(const struct vol *v, struct rtp_occ_grid *g, uint8_t **le)
{
    uint32_t m = v->sizes[0] > v->sizes[1] ? v->sizes[0] : v->sizes[1];
    m = m > v->sizes[2] ? m : v->sizes[2];
    uint32_t B = (m + 63) / 64 < 8 ? 8 : (m + 63) / 64;
    const char *eb = getenv("RC_OCC_BLOCK"); /* measurements of other sizes */
    if (eb && atoi(eb) > 0)
        B = (uint32_t)atoi(eb);
    memset(g, 0, sizeof *g);
    g->block = B;
    for (int a = 0; a < 3; a++) {
        g->sizes[a] = v->sizes[a];
        g->dims[a] = (v->sizes[a] + B - 1) / B;
    }
    size_t n = (size_t)g->dims[0] * g->dims[1] * g->dims[2], nx = v->sizes[0], ny = v->sizes[1];
    float *mins = malloc(n * 4), amax = 0;
    for (uint32_t bz = 0, i = 0; mins && bz < g->dims[2]; bz++)
        for (uint32_t by = 0; by < g->dims[1]; by++)
            for (uint32_t bx = 0; bx < g->dims[0]; bx++, i++) {
                uint32_t b[3] = {bx, by, bz}, lo[3], hi[3];
                for (int a = 0; a < 3; a++) {
                    lo[a] = b[a] * B >= 2 ? b[a] * B - 2 : 0;
                    hi[a] =
                        (b[a] + 1) * B + 1 < v->sizes[a] - 1 ? (b[a] + 1) * B + 1 : v->sizes[a] - 1;
                }
                float mn = INFINITY;
                for (uint32_t z = lo[2]; z <= hi[2]; z++)
                    for (uint32_t y = lo[1]; y <= hi[1]; y++)
                        for (uint32_t x = lo[0]; x <= hi[0]; x++) {
                            size_t k = (z * ny + y) * nx + x;
                            float f = v->type == RTP_VOXEL_U8    ? ((const uint8_t *)v->vox)[k]
                                      : v->type == RTP_VOXEL_U16 ? ((const uint16_t *)v->vox)[k]
                                      : v->type == RTP_VOXEL_I16 ? ((const int16_t *)v->vox)[k]
                                                                 : ((const float *)v->vox)[k];
                            mn = f < mn ? f : mn;
                            amax = fabsf(f) > amax ? fabsf(f) : amax;
                        }
                mins[i] = mn;
            }
    g->absmax = amax;
    g->values = (const uint8_t *)mins;
    *le = (uint8_t *)mins;
}

/* Uploads brick box (origin, size) of v with ghost voxels, clamped. */
static int upload_brick(struct rtp_rc *rc, const struct vol *v, const uint32_t box[6],
                        uint32_t ghost)
{
    size_t vs = rtp_voxel_size(v->type);
    struct rtp_rc_brick b = {.type = v->type, .scale = v->scale, .offset = v->offset};
    for (int a = 0; a < 3; a++) {
        uint32_t lo = box[a] > ghost ? box[a] - ghost : 0;
        uint32_t hi = box[a] + box[3 + a] + ghost;
        b.origin[a] = lo;
        b.size[a] = (hi < v->sizes[a] ? hi : v->sizes[a]) - lo;
        b.inner_origin[a] = box[a];
        b.inner_size[a] = box[3 + a];
    }
    b.stride_y = (size_t)v->sizes[0] * vs;
    b.stride_z = b.stride_y * v->sizes[1];
    b.voxels = (const uint8_t *)v->vox + b.origin[2] * b.stride_z + b.origin[1] * b.stride_y +
               b.origin[0] * vs;
    memcpy(b.volume_sizes, v->sizes, sizeof b.volume_sizes);
    memcpy(b.spacing, v->spacing, sizeof b.spacing);
    int r = rtp_rc_upload(rc, &b, &rdiag);
    if (r)
        fprintf(stderr, "rc-bench: upload brick: %s\n", rdiag.msg);
    return r;
}

/* One framelet set of a frame: CPU ms summed over the n framelets (each on
 * its renderer: rcs[b] for bricks, rcs[0] for every tile); share gets the
 * framelets' pixel shares summed, *mx the largest, *ne the empty ones. */
static double split_frame(struct rtp_rc **rcs, const struct vol *v, uint32_t size, bool object,
                          const struct rtp_assign *as, uint32_t n, bool footprint, int i,
                          double *share, double *mx, uint32_t *ne)
{
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    double cpu = 0;
    for (uint32_t b = 0; b < n; b++) {
        frame(&fr, v, size, size, 0.05 * i, RTP_SHADE_PHONG, RTP_FILTER_CUBIC, true, v->iso);
        fr.nassign = 0; /* the assign is passed on its own */
        if (object)
            fr.decomp = RTP_DECOMP_OBJECT;
        const struct rtp_assign *a = object && !footprint ? NULL : &as[b];
        double c0 = cpu_ms();
        if (rtp_rc_render(rcs[object ? b : 0], &fr, a, &out, &rdiag)) {
            fprintf(stderr, "rc-bench: %s\n", rdiag.msg);
            return -1;
        }
        cpu += cpu_ms() - c0;
        if (getenv("RC_SPLIT_COUNT") && object)
            fprintf(stderr,
                    "frame %d brick %u: occ %d faces %zu ms %.2f culled %u of %u marched, render "
                    "%.1f\n",
                    i, b, out.occ, out.occ_faces, out.ms_occ, out.occ_culled, out.pixels,
                    out.ms_render);
        double sh = (double)out.w * out.h / ((double)size * size);
        *share += sh;
        *mx = fmax(*mx, sh);
        *ne += out.w == 0;
    }
    return cpu;
}

/* One row of --split: per frame the whole image on rcw and the n
 * framelets, interleaved (the load of a shared machine hits both alike):
 * mean CPU ms per frame summed over the framelets, the median of the
 * per-frame ratio to the whole image, and the framelets' pixel shares.
 * Tiles share rcw; each brick has its own renderer holding it. */
static void split_row(struct rtp_rc *rcw, const struct vol *v, uint32_t size, bool object,
                      uint32_t n, bool footprint, int nframes, const struct rtp_occ_grid *occ)
{
    struct rtp_assign as[RTP_ASSIGN_MAX];
    struct rtp_rc *rcs[RTP_ASSIGN_MAX] = {rcw};
    const uint32_t o[3] = {0, 0, 0};
    double cpu = 0, wcpu = 0, share = 0, mx = 0, ratio[64], d0 = 0;
    uint32_t k = 0, ne = 0;
    int nr = 0;
    if (object) {
        split_bricks(n, o, v->sizes, v->spacing, as, &k);
        for (uint32_t b = 0; b < n; b++)
            if (!(rcs[b] = make_rc(false)) || upload_brick(rcs[b], v, as[b].box, 3) ||
                (occ && rtp_rc_occ_set(rcs[b], occ, &rdiag)))
                goto out;
            else
                rtp_rc_set_occ_count(rcs[b], getenv("RC_SPLIT_COUNT") != NULL);
    } else {
        split_tiles(n, size, size, as);
    }
    struct rtp_assign whole = {0, {0, 0, size, size, 0, 0}};
    uint32_t dn = 0;
    /* warm-up: variants, grids */
    if (split_frame(&rcw, v, size, false, &whole, 1, true, 0, &d0, &d0, &dn) < 0 ||
        split_frame(rcs, v, size, object, as, n, footprint, 0, &d0, &d0, &dn) < 0)
        goto out;
    for (int i = 0; i < nframes && i < 64; i++) {
        double w = split_frame(&rcw, v, size, false, &whole, 1, true, i, &d0, &d0, &dn);
        double c = split_frame(rcs, v, size, object, as, n, footprint, i, &share, &mx, &ne);
        if (w < 0 || c < 0)
            goto out;
        wcpu += w;
        cpu += c;
        ratio[nr++] = c / w;
    }
    qsort(ratio, (size_t)nr, sizeof ratio[0], cmp_double);
    char label[64];
    snprintf(label, sizeof label, "%u %s%s%s", n, object ? "bricks" : "tiles",
             object && !footprint ? " whole image" : "", occ ? " occlusion" : "");
    printf("| %-24s | %7.1f | %7.1f | %6.2f | %5.1f %% | %5.1f %% | %5.1f %% | %u |\n", label,
           cpu / nr, wcpu / nr, nr ? ratio[nr / 2] : 0.0, 100.0 * share / ((double)n * nr),
           100.0 * mx, 100.0 * share / nr, ne);
    fflush(stdout);
out:
    if (object)
        for (uint32_t b = 0; b < n; b++)
            rtp_rc_destroy(&rcs[b]);
}

/* --split: the head at size^2 (Phong, cubic, skipping) as 4 and 8 tiles,
 * 1, 4 and 8 bricks with footprints and 4 and 8 without, each against one
 * whole image rendered frame by frame alongside. */
static void split_bench(const struct vol *v, uint32_t size, int nframes)
{
    struct rtp_rc *rc = make_rc(false);
    const char *np = getenv("RC_SPLIT_NOPROXY"); /* where the tiles' overhead goes */
    rtp_rc_set_proxy(rc, !(np && *np));
    printf("%s %u^2, phong cubic skip%s, %d frames; cpu ms: process CPU per frame summed over "
           "its framelets; whole: the whole image's, frame by frame alongside; x whole: median "
           "per-frame ratio; share: a framelet's pixels / the image's (mean, max, sum)\n",
           v->name, size, np && *np ? " noproxy" : "", nframes);
    printf("| %-24s | cpu ms  | whole   | x whole | share   | max     | sum     | empty |\n",
           "framelets");
    printf("|---|---|---|---|---|---|---|---|\n");
    /* RC_SPLIT_OCC=1: only the bricks with occlusion culling and without */
    const char *oc = getenv("RC_SPLIT_OCC");
    bool occ_only = oc && *oc;
    struct rtp_occ_grid g;
    uint8_t *le = NULL;
    occ_grid(v, &g, &le);
    if (upload(rc, v) == 0) {
        for (uint32_t n = 4; n <= 8 && !occ_only; n += 4)
            split_row(rc, v, size, false, n, true, nframes, NULL);
        split_row(rc, v, size, true, 1, true, nframes, NULL);
        for (uint32_t n = 4; n <= 8; n += 4) {
            split_row(rc, v, size, true, n, true, nframes, NULL);
            if (le)
                split_row(rc, v, size, true, n, true, nframes, &g);
            if (!occ_only)
                split_row(rc, v, size, true, n, false, nframes, NULL);
        }
    }
    free(le);
    rtp_rc_destroy(&rc);
}

/* ---- --causes: where a framelet's CPU goes beyond its rays ------------- */

/* the shader variants of --causes (rtp_rc_desc.defines, raycast.frag) */
enum { CV_OLD, CV_STOP, CV_EMPTY, CV_NOHIT, CV_STATS, CV_STATS_STOP, CV_NODRAW, CV_NUM };
static const char *const cv_name[CV_NUM] = {"old march",   "first stop", "discard at once",
                                            "no hit work", "stats",      "stats stop",
                                            "no shader"};
static const char *const cv_def[CV_NUM] = {
    "#define RTP_NO_FIRST_STOP 1\n",
    NULL,
    "#define RTP_EMPTY 1\n",
    "#define RTP_NO_FIRST_STOP 1\n#define RTP_NO_HIT_WORK 1\n",
    "#define RTP_NO_FIRST_STOP 1\n#define RTP_STATS 1\n",
    "#define RTP_STATS 1\n",
    "#define RTP_EMPTY 1\n#define RTP_EMPTY_RETURN 1\n"};

/* What the RTP_STATS rays of one framelet did, summed. */
struct cstats {
    double rays, culled, ev, evd, sk, skd, lip, pre, above, dead, hits, lost, lostfar;
};

/* Sums out's RTP_STATS channels; whole (the whole image's depth, size^2)
 * says which hits lose the compositor's depth test. */
static void cstats_add(const struct rtp_rc_out *o, const float *whole, uint32_t size,
                       struct cstats *s)
{
    for (uint32_t j = 0; j < o->h; j++)
        for (uint32_t i = 0; i < o->w; i++) {
            size_t p = (size_t)j * o->w + i;
            uint32_t y, z;
            memcpy(&y, &o->curv[2 * p], 4);
            memcpy(&z, &o->curv[2 * p + 1], 4);
            const uint8_t *c = o->bgr + 3 * p;
            uint32_t pre = c[0] | (uint32_t)c[1] << 8 | (uint32_t)c[2] << 16, fl = z >> 24;
            if (y == 0 && z == 0 && pre == 0)
                continue; /* rejected before the shader (early z) or missed */
            s->rays++;
            s->culled += (fl & 8u) != 0;
            s->ev += y & 0xffff;
            s->evd += y >> 16;
            s->sk += z & 0xff;
            s->skd += z >> 8 & 0xff;
            s->lip += z >> 16 & 0xff;
            s->pre += pre;
            s->above += (fl & 1u) != 0;
            s->dead += (fl & 4u) != 0;
            if (fl & 2u) {
                float d = o->depth[p], w = whole[(size_t)(o->y + j) * size + o->x + i];
                s->hits++;
                s->lost += !(d <= w);                       /* another brick's nearer hit wins */
                s->lostfar += !(d <= w + 1e-3f * fabsf(w)); /* by more than rounding */
            }
        }
}

static void cstats_print(const char *label, const struct cstats *s, int nf)
{
    printf("| %-14s | %6.0f | %6.0f | %5.1f | %5.1f | %5.1f | %5.1f | %4.1f | %4.1f | %6.0f | "
           "%6.0f | %6.0f | %6.0f | %6.0f |\n",
           label, s->rays / nf, s->culled / nf, s->ev / fmax(s->rays, 1), s->evd / fmax(s->rays, 1),
           s->sk / fmax(s->rays, 1), s->skd / fmax(s->rays, 1), s->lip / fmax(s->rays, 1),
           s->pre / fmax(s->rays, 1), s->above / nf, s->dead / nf, s->hits / nf, s->lost / nf,
           s->lostfar / nf);
}

/* One framelet's stage times into t (--causes): the proxy pass, the
 * occluder pass, the rest of the render, read-back (ms), wall since w0,
 * pixels, proxy and occluder faces. */
static void stage_add(double *t, const struct rtp_rc_out *out, uint64_t w0)
{
    t[0] += out->ms_proxy;
    t[1] += out->ms_occ;
    t[2] += out->ms_render - out->ms_proxy - out->ms_occ;
    t[3] += out->ms_readback;
    t[4] += (double)(rtp_now_us() - w0) / 1000.0;
    t[5] += (double)out->w * out->h;
    t[6] += (double)out->proxy_faces;
    t[7] += (double)out->occ_faces;
}

/* The framelets' median CPU summed (sum, per variant) against the whole
 * image's (w), part by part: the march and its hits (first stop less
 * discard at once), the shader's dispatch and the code it runs outside its
 * loops under an empty mask (discard at once less no shader), and the
 * passes, clears, read-back and a trivial shader's dispatch (no shader).
 * The first part's ratio is what the sum would be if the other two cost
 * nothing, as on a GPU they cost little (not measured here); the other two
 * are llvmpipe's price per fragment and per framelet. */
static void causes_ratios(const double *sum, const double *w, uint32_t n, bool tiles)
{
    const double parts[3][2] = {
        {sum[CV_STOP] - sum[CV_EMPTY], w[CV_STOP] - w[CV_EMPTY]},
        {sum[CV_EMPTY] - sum[CV_NODRAW], w[CV_EMPTY] - w[CV_NODRAW]},
        {sum[CV_NODRAW], w[CV_NODRAW]},
    };
    const char *name[3] = {"march and hits", "shader dispatch, straight-line code",
                           "passes, clears, read-back"};
    printf("\n%u %s against the whole image, CPU ms (sum / whole = ratio):", n,
           tiles ? "tiles" : "bricks");
    for (int k = 0; k < 3; k++)
        printf(" %s %.1f / %.1f = %.2f;", name[k], parts[k][0], parts[k][1],
               parts[k][1] > 0 ? parts[k][0] / parts[k][1] : 0.0);
    printf(" all %.1f / %.1f = %.2f\n", sum[CV_STOP], w[CV_STOP],
           w[CV_STOP] > 0 ? sum[CV_STOP] / w[CV_STOP] : 0.0);
}

/* --causes N: N bricks with occlusion culling (or, RC_CAUSES_TILES=1, N
 * tiles) rendered frame by frame beside one whole image, each framelet by
 * every variant above: median CPU ms per framelet and variant, and the
 * RTP_STATS counters per framelet. */
static int causes_bench(const struct vol *v, uint32_t size, uint32_t n, int nframes)
{
    int rc = 1;
    const char *ct = getenv("RC_CAUSES_TILES");
    bool tiles = ct && *ct;
    struct rtp_assign as[RTP_ASSIGN_MAX], whole = {0, {0, 0, size, size, 0, 0}};
    struct rtp_rc *rw[CV_NUM] = {0}, *rb[CV_NUM][RTP_ASSIGN_MAX] = {{0}};
    const uint32_t o[3] = {0, 0, 0};
    struct rtp_occ_grid g;
    uint8_t *le = NULL;
    uint32_t k = 0;
    static double c[CV_NUM][RTP_ASSIGN_MAX + 1][64];
    struct cstats st[2][RTP_ASSIGN_MAX + 1];
    double nlost[2][2] = {{0}}; /* hits behind the whole image's, equal to it */
    /* [empty, first stop][framelet]: wall ms of the proxy pass, the
     * occluder pass, clears + draw, read-back, the whole call; pixels,
     * proxy and occluder faces */
    static double stage[2][RTP_ASSIGN_MAX + 1][8];
    memset(stage, 0, sizeof stage);
    float *wd = malloc((size_t)size * size * sizeof(float));
    const char *al = getenv("RC_CAUSES_ALIGN");
    memset(st, 0, sizeof st);
    if (nframes > 64)
        nframes = 64;
    occ_grid(v, &g, &le);
    if (tiles)
        split_tiles(n, size, size, as);
    else
        split_bricks(n, o, v->sizes, v->spacing, as, &k);
    /* RC_CAUSES_BOXES="x,y,z,w,h,d/..." (n of them): the bricks as given,
     * e.g. the balanced split a pipeline run printed (RTP_RC_VERBOSE) */
    const char *bx = getenv("RC_CAUSES_BOXES");
    for (uint32_t b = 0; bx && *bx && !tiles && b < n; b++) {
        uint32_t *bb = as[b].box;
        int used = 0;
        if (sscanf(bx, "%u,%u,%u,%u,%u,%u%n", &bb[0], &bb[1], &bb[2], &bb[3], &bb[4], &bb[5],
                   &used) != 6) {
            fprintf(stderr, "rc-bench: RC_CAUSES_BOXES: brick %u of %u unreadable at \"%s\"\n", b,
                    n, bx);
            free(wd);
            return 1;
        }
        bx += used + (bx[used] == '/');
    }
    const char *dv = getenv("RC_CAUSES_DIST");
    if (dv && *dv) {
        char *end;
        double d = strtod(dv, &end);
        if (*end || !(d >= 0.6 && d <= 100)) {
            fprintf(stderr,
                    "rc-bench: RC_CAUSES_DIST \"%s\": want a distance over the volume's "
                    "largest extent in [0.6, 100]\n",
                    dv);
            free(wd);
            return 1;
        }
        view_dist = d;
    }
    /* RC_CAUSES_DEFS: GLSL lines added to every variant's (A/B runs) */
    const char *extra = getenv("RC_CAUSES_DEFS");
    static char defs[CV_NUM][512];
    for (int cv = 0; cv < CV_NUM; cv++)
        snprintf(defs[cv], sizeof defs[cv], "%s%s", extra ? extra : "",
                 cv_def[cv] ? cv_def[cv] : "");
    for (int cv = 0; cv < CV_NUM; cv++) {
        rw[cv] = make_rc_defines(false, *defs[cv] ? defs[cv] : NULL);
        if (upload(rw[cv], v))
            goto out;
        rtp_rc_set_proxy(rw[cv], !getenv("RC_CAUSES_NOPROXY"));
        for (uint32_t b = 0; b < n && !tiles; b++) {
            uint32_t gh = 3;
            rb[cv][b] = make_rc_defines(false, *defs[cv] ? defs[cv] : NULL);
            /* RC_CAUSES_ALIGN=1 (4 bricks: cuts at 128): a ghost of 5 puts
             * the delivered origin, where the brick's skip grid starts, on
             * the whole volume's blocks of 3 */
            if (al && *al)
                gh = 5;
            if (upload_brick(rb[cv][b], v, as[b].box, gh) ||
                (!getenv("RC_CAUSES_NOOCC") && rtp_rc_occ_set(rb[cv][b], &g, &rdiag)))
                goto out;
            /* RC_CAUSES_NOPROXY, RC_CAUSES_NOOCC: where the fixed cost goes */
            rtp_rc_set_proxy(rb[cv][b], !getenv("RC_CAUSES_NOPROXY"));
        }
    }
    for (int i = -1; i < nframes; i++) { /* -1: warm-up */
        struct rtp_frame_req fr;
        struct rtp_rc_out out;
        int f = i < 0 ? 0 : i;
        frame(&fr, v, size, size, 0.05 * f, RTP_SHADE_PHONG, RTP_FILTER_CUBIC, true, v->iso);
        fr.nassign = 0;
        for (int cv = 0; cv < CV_NUM; cv++) {
            /* the old march first (its depth judges the others' hits); the
             * others' order rotates, so that the machine's load hits each
             * alike */
            int kk = cv == 0 ? CV_OLD : 1 + (cv - 1 + f) % (CV_NUM - 1);
            double c0 = cpu_ms();
            uint64_t w0 = rtp_now_us();
            fr.decomp = RTP_DECOMP_SCREEN;
            if (rtp_rc_render(rw[kk], &fr, &whole, &out, &rdiag))
                goto fail;
            if (i >= 0)
                c[kk][n][i] = cpu_ms() - c0;
            if (i >= 0 && (kk == CV_EMPTY || kk == CV_STOP)) {
                stage_add(stage[kk == CV_STOP][n], &out, w0);
            }
            if (kk == CV_OLD)
                memcpy(wd, out.depth, (size_t)size * size * sizeof(float));
            if (i >= 0 && (kk == CV_STATS || kk == CV_STATS_STOP))
                cstats_add(&out, wd, size, &st[kk - CV_STATS][n]);
        }
        for (int cv = 0; cv < CV_NUM; cv++) {
            int kk = (cv + f) % CV_NUM;
            for (uint32_t b = 0; b < n; b++) {
                fr.decomp = tiles ? RTP_DECOMP_SCREEN : RTP_DECOMP_OBJECT;
                double c0 = cpu_ms();
                uint64_t w0 = rtp_now_us();
                if (rtp_rc_render(tiles ? rw[kk] : rb[kk][b], &fr, &as[b], &out, &rdiag))
                    goto fail;
                if (i >= 0)
                    c[kk][b][i] = cpu_ms() - c0;
                if (i >= 0 && (kk == CV_EMPTY || kk == CV_STOP)) {
                    stage_add(stage[kk == CV_STOP][b], &out, w0);
                }
                if (i >= 0 && (kk == CV_OLD || kk == CV_STOP))
                    for (uint32_t j = 0; j < out.h; j++)
                        for (uint32_t x = 0; x < out.w; x++) {
                            float d = out.depth[(size_t)j * out.w + x];
                            float w = wd[(size_t)(out.y + j) * size + out.x + x];
                            nlost[kk][0] += isfinite(d) && !(d <= w);
                            nlost[kk][1] += isfinite(d) && d == w;
                        }
                if (i >= 0 && (kk == CV_STATS || kk == CV_STATS_STOP))
                    cstats_add(&out, wd, size, &st[kk - CV_STATS][b]);
            }
        }
    }
    printf("%s %u^2, %u %s%s, %d frames: median CPU ms per framelet and variant\n", v->name, size,
           n, tiles ? "tiles" : "bricks with occlusion culling", al && *al ? " (aligned)" : "",
           nframes);
    printf("| framelet | %s | %s | %s | %s | %s | %s | %s |\n|---|---|---|---|---|---|---|---|\n",
           cv_name[0], cv_name[1], cv_name[2], cv_name[3], cv_name[4], cv_name[5], cv_name[6]);
    double sum[CV_NUM] = {0}, whole_ms[CV_NUM] = {0};
    for (uint32_t b = 0; b <= n; b++) {
        char label[32];
        snprintf(label, sizeof label, b == n ? "whole" : "%u", b);
        printf("| %-8s |", label);
        for (int cv = 0; cv < CV_NUM; cv++) {
            qsort(c[cv][b], (size_t)nframes, sizeof(double), cmp_double);
            double m = c[cv][b][nframes / 2];
            if (b < n)
                sum[cv] += m;
            else
                whole_ms[cv] = m;
            printf(" %6.1f |", m);
        }
        printf("\n");
    }
    printf("| sum      |");
    for (int cv = 0; cv < CV_NUM; cv++)
        printf(" %6.1f |", sum[cv]);
    causes_ratios(sum, whole_ms, n, tiles);
    for (int e = 0; e < 2; e++) {
        printf("\n%s, wall ms per frame: | framelet | pixels | proxy pass | occluder pass | "
               "clears + draw | read-back | rest of the call | call | proxy faces | occluder faces "
               "|\n",
               e ? "first stop" : "empty");
        for (uint32_t b = 0; b <= n; b++) {
            const double *t = stage[e][b];
            printf("| %-8s%s | %7.0f | %5.2f | %5.2f | %6.2f | %5.2f | %5.2f | %6.2f | %6.0f | "
                   "%6.0f |\n",
                   b == n ? "whole" : "", b == n ? "" : (char[]){(char)('0' + b % 10), 0},
                   t[5] / nframes, t[0] / nframes, t[1] / nframes, t[2] / nframes, t[3] / nframes,
                   (t[4] - t[0] - t[1] - t[2] - t[3]) / nframes, t[4] / nframes, t[6] / nframes,
                   t[7] / nframes);
        }
    }
    printf("\nhits per frame behind the whole image's / equal to it, all bricks: old march %.0f / "
           "%.0f, first stop %.0f / %.0f\n",
           nlost[0][0] / nframes, nlost[0][1] / nframes, nlost[1][0] / nframes,
           nlost[1][1] / nframes);
    printf("\nper framelet and frame: rays shaded (not rejected by early z), culled by the "
           "occluder; per ray: evaluations, of them after the first non-owned sample at or above "
           "the isovalue (dead), skip iterations, dead ones, Lipschitz jumps, evaluations before "
           "the owned box; rays whose march starts at or above the isovalue, rays with a dead "
           "part, hits, hits that lose the depth test\n");
    for (int s = 0; s < 2; s++) {
        printf("%s:\n| framelet | rays | culled | ev | ev dead | skip | skip dead | lip | pre | "
               "start above | dead | hits | lost | lost by > 1e-3 "
               "|\n|---|---|---|---|---|---|---|---|---|"
               "---|---|---|---|---|\n",
               s ? "first stop" : "old march");
        for (uint32_t b = 0; b <= n; b++) {
            char label[32];
            snprintf(label, sizeof label, b == n ? "whole" : "%u", b);
            cstats_print(label, &st[s][b], nframes);
        }
    }
    rc = 0;
    goto out;
fail:
    fprintf(stderr, "rc-bench: %s\n", rdiag.msg);
out:
    for (int cv = 0; cv < CV_NUM; cv++) {
        rtp_rc_destroy(&rw[cv]);
        for (uint32_t b = 0; b < n; b++)
            rtp_rc_destroy(&rb[cv][b]);
    }
    free(le);
    free(wd);
    return rc;
}

/* How far two renderings of the same frame are apart. */
struct ab_diff {
    size_t ndiff, npx;  /* pixels whose colour or depth bits differ */
    size_t nmask;       /* hit in one, no hit in the other */
    size_t nboth, nfar; /* hit in both; depths more than 1e-3 apart */
    double sum_dd, max_dd;
    int max_dc; /* largest colour channel difference */
};

static void ab_compare(const struct rtp_rc_out *a, const struct rtp_rc_out *b, struct ab_diff *d)
{
    size_t n = (size_t)a->w * a->h;
    d->npx += n;
    for (size_t p = 0; p < n; p++) {
        float da = a->depth[p], db = b->depth[p];
        d->ndiff +=
            memcmp(a->bgr + 3 * p, b->bgr + 3 * p, 3) != 0 || memcmp(&da, &db, sizeof da) != 0;
        d->nmask += isfinite(da) != isfinite(db);
        if (isfinite(da) && isfinite(db)) {
            double e = fabs((double)da - db);
            d->nboth++;
            d->nfar += e > 1e-3;
            d->sum_dd += e;
            d->max_dd = e > d->max_dd ? e : d->max_dd;
        }
        for (int ch = 0; ch < 3; ch++) {
            int e = abs((int)a->bgr[3 * p + ch] - (int)b->bgr[3 * p + ch]);
            d->max_dc = e > d->max_dc ? e : d->max_dc;
        }
    }
}

/* A/B: the same frames alternately on two renderers (A: the defines of
 * RC_AB_A, none by default; B: proxy off when defines is empty or
 * RC_AB_NOPROXY is set; the extra GLSL defines), so that both see the same
 * machine load; median and best CPU ms per frame, and how far the pixels
 * are apart. */
static void ab(const struct vol *v, const char *defines, enum rtp_shade shade, int nframes)
{
    const char *adef = getenv("RC_AB_A");
    if (adef && !*adef)
        adef = NULL;
    struct rtp_rc *r[2] = {make_rc_defines(false, adef),
                           make_rc_defines(false, *defines ? defines : NULL)};
    struct rtp_frame_req fr;
    struct rtp_rc_out out, o2[2];
    double c[2][64];
    struct ab_diff d = {0};
    if (nframes > 64)
        nframes = 64;
    if (!*defines || getenv("RC_AB_NOPROXY"))
        rtp_rc_set_proxy(r[1], false);
    for (int k = 0; k < 2; k++) {
        if (upload(r[k], v))
            exit(1);
        frame(&fr, v, 512, 512, 0.0, shade, RTP_FILTER_CUBIC, true, v->iso);
        rtp_rc_render(r[k], &fr, NULL, &out, &rdiag);
    }
    for (int i = 0; i < nframes; i++) {
        for (int k = 0; k < 2; k++) {
            int kk = i % 2 ? 1 - k : k;
            frame(&fr, v, 512, 512, 0.05 * i, shade, RTP_FILTER_CUBIC, true, v->iso);
            double c0 = cpu_ms();
            if (rtp_rc_render(r[kk], &fr, NULL, &o2[kk], &rdiag))
                exit(1);
            c[kk][i] = cpu_ms() - c0;
            out = o2[kk];
            if (getenv("RC_AB_VERBOSE"))
                fprintf(stderr, "%c: cpu %.1f render %.1f read %.1f ms\n", 'A' + kk, c[kk][i],
                        out.ms_render, out.ms_readback);
        }
        /* both outputs stay valid until each renderer's next frame; for
         * a change that should keep every pixel, ndiff must be 0 */
        ab_compare(&o2[0], &o2[1], &d);
    }
    printf("A/B pixels differing (colour or depth bits): %zu of %zu\n", d.ndiff, d.npx);
    printf("A/B hit in one only: %zu; depth |A - B| over %zu common hits: mean %.3g, "
           "max %.3g, %zu above 1e-3; largest colour difference %d/255\n",
           d.nmask, d.nboth, d.nboth ? d.sum_dd / (double)d.nboth : 0.0, d.max_dd, d.nfar,
           d.max_dc);
    for (int k = 0; k < 2; k++) {
        qsort(c[k], (size_t)nframes, sizeof(double), cmp_double);
        printf("%s %s: cpu ms/frame median %.1f, best %.1f\n", k ? "B" : "A",
               k      ? (*defines ? defines : "(no proxy)")
               : adef ? adef
                      : "(default)",
               c[k][nframes / 2], c[k][0]);
        rtp_rc_destroy(&r[k]);
    }
}

static long status_kb(const char *key)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = -1;
    size_t n = strlen(key);
    if (!f)
        return -1;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, key, n) == 0 && sscanf(line + n, ": %ld", &kb) == 1)
            break;
    fclose(f);
    return kb;
}

/* A fresh process that reads a raw u8/u16 file, uploads it, frees it and
 * renders a few frames: the peak RSS of one raycaster. */
static int rss_child(const char *path, const char *type, uint32_t X, uint32_t Y, uint32_t Z,
                     uint32_t size)
{
    struct vol v;
    FILE *f = fopen(path, "rb");
    memset(&v, 0, sizeof v);
    v.type = strcmp(type, "u8") == 0 ? RTP_VOXEL_U8 : RTP_VOXEL_U16;
    v.sizes[0] = X;
    v.sizes[1] = Y;
    v.sizes[2] = Z;
    v.spacing[0] = v.spacing[1] = v.spacing[2] = 1.0f;
    size_t n = (size_t)X * Y * Z * rtp_voxel_size(v.type);
    v.vox = malloc(n);
    if (!f || !v.vox || fread(v.vox, 1, n, f) != n) {
        fprintf(stderr, "rc-bench: %s: cannot read %zu bytes\n", path, n);
        free(v.vox);
        if (f)
            fclose(f);
        return 1;
    }
    fclose(f);
    v.scale = 4095.0 / (v.type == RTP_VOXEL_U8 ? 255.0 : 65535.0);
    v.iso = RTP_HEAD_ISO_SKIN;
    v.name = type;
    long base = status_kb("VmRSS");
    long anon0 = status_kb("RssAnon");
    struct rtp_rc *rc = make_rc(false);
    long anon1 = status_kb("RssAnon");
    if (upload(rc, &v))
        return 1;
    free(v.vox);
    long anon2 = status_kb("RssAnon"), anon3 = anon2;
    struct rtp_frame_req fr;
    struct rtp_rc_out out;
    for (int i = 0; i < 3; i++) {
        frame(&fr, &v, size, size, 0.1 * i, i == 2 ? RTP_SHADE_CURV_RAW : RTP_SHADE_PHONG,
              RTP_FILTER_CUBIC, true, v.iso);
        if (rtp_rc_render(rc, &fr, NULL, &out, &rdiag))
            return 1;
        if (i == 0)
            anon3 = status_kb("RssAnon");
    }
    printf("private RSS (RssAnon) growth: context + first programs %.1f MB, "
           "brick + grids %.1f MB, first frame %.1f MB, two more frames "
           "%.1f MB\n",
           (double)(anon1 - anon0) / 1024.0, (double)(anon2 - anon1) / 1024.0,
           (double)(anon3 - anon2) / 1024.0, (double)(status_kb("RssAnon") - anon3) / 1024.0);
    const char *nocache = getenv("MESA_SHADER_CACHE_DISABLE");
    printf("peak RSS of one renderer (%s volume %ux%ux%u, %u^2, phong + "
           "curv-raw, shader cache %s): VmHWM %.1f MB (RssAnon %.1f MB private, RssFile "
           "%.1f MB shared libraries; %.1f MB resident before the GL "
           "context)\n",
           type, X, Y, Z, size, nocache && strcmp(nocache, "true") == 0 ? "off" : "on",
           (double)status_kb("VmHWM") / 1024.0, (double)status_kb("RssAnon") / 1024.0,
           (double)status_kb("RssFile") / 1024.0, (double)base / 1024.0);
    rtp_rc_destroy(&rc);
    return 0;
}

/* The surfaces of a --surfaces case: skin over skull (opacities; 0: not
 * shown). */
static void set_surfaces(struct rtp_frame_req *fr, float skin, float skull)
{
    fr->nsurf = 0;
    memset(fr->surf, 0, sizeof fr->surf);
    const float a[2] = {skin, skull};
    const double iso[2] = {RTP_HEAD_ISO_SKIN, RTP_HEAD_ISO_SKULL};
    for (int i = 0; i < 2; i++)
        if (a[i] > 0) {
            struct rtp_surface *s = &fr->surf[fr->nsurf];
            s->iso = (float)iso[i];
            memcpy(s->rgb, rtp_surf_palette[i ? 0 : 1], sizeof s->rgb);
            s->opacity = a[i];
            fr->nsurf++;
        }
}

static double composite_ms_seen;
static int comp_emit(void *user, const struct rtp_frame *f)
{
    (void)user;
    composite_ms_seen = f->composite_ms;
    return 0;
}

/* --surfaces: the bench of several surfaces on the head: CPU ms per
 * frame (median over an orbit) of skull alone, skin alone (opaque) and skin
 * 0.3 over skull 1, in screen space and with 4 bricks (the sum over the
 * bricks' framelets), and the compositor core's merge + blend time of the
 * 4 bricks' framelets. */
static void surfaces_bench(const struct vol *v, uint32_t size, int nframes)
{
    struct rtp_rc *rc = make_rc(false);
    static const struct {
        const char *name;
        float skin, skull;
    } cs[3] = {
        {"skull alone", 0, 1}, {"skin alone (opaque)", 1, 0}, {"skin 0.3 over skull 1", 0.3f, 1}};
    double med[2][3], cmp_ms[3] = {0}, cmp_cpu[3] = {0};
    if (upload(rc, v))
        exit(1);
    uint32_t half[3] = {v->sizes[0] / 2, v->sizes[1] / 2, v->sizes[2]};
    printf("%s %u^2, phong cubic skip, %d frames: cpu ms per frame, median\n", v->name, size,
           nframes);
    for (int obj = 0; obj < 2; obj++)
        for (int c = 0; c < 3; c++) {
            double t[64] = {0};
            int n = nframes < 1 ? 1 : nframes > 64 ? 64 : nframes;
            /* one compositor for the case, as rtp-compositor keeps its slots
             * (and their lists) from frame to frame: a fresh one per frame
             * measured the first touch of 64 MiB of lists at 1024^2 */
            struct rtp_comp comp;
            if (obj)
                rtp_comp_init(&comp, comp_emit, NULL);
            for (int i = -1; i < n; i++) { /* -1: warm-up (programs, grid) */
                struct rtp_frame_req fr;
                struct rtp_rc_out out;
                frame(&fr, v, size, size, 0.05 * (i < 0 ? 0 : i), RTP_SHADE_PHONG, RTP_FILTER_CUBIC,
                      true, RTP_HEAD_ISO_SKIN);
                set_surfaces(&fr, cs[c].skin, cs[c].skull);
                fr.frame_id = (uint64_t)i + 1;
                if (obj) {
                    fr.decomp = RTP_DECOMP_OBJECT;
                    fr.nassign = 4;
                    for (uint32_t b = 0; b < 4; b++) {
                        fr.assign[b].rank = b;
                        uint32_t o[3] = {(b & 1) * half[0], (b >> 1) * half[1], 0};
                        for (int a = 0; a < 3; a++) {
                            fr.assign[b].box[a] = o[a];
                            fr.assign[b].box[3 + a] = o[a] ? v->sizes[a] - o[a] : half[a];
                        }
                    }
                }
                double ccpu = 0, c2 = cpu_ms();
                if (obj)
                    rtp_comp_add_req(&comp, &fr, rtp_now_us(), &rdiag);
                ccpu += cpu_ms() - c2;
                double c0 = cpu_ms();
                for (uint32_t b = 0; b < (obj ? 4u : 1u); b++) {
                    if (rtp_rc_render(rc, &fr, obj ? &fr.assign[b] : NULL, &out, &rdiag)) {
                        fprintf(stderr, "rc-bench: %s\n", rdiag.msg);
                        exit(1);
                    }
                    if (obj) {
                        struct rtp_framelet fl;
                        rtp_rc_framelet(&out, &fr, b, &fl);
                        double c1 = cpu_ms();
                        rtp_comp_add_framelet(&comp, &fl, rtp_now_us(), &rdiag);
                        c0 += cpu_ms() - c1; /* the merge is not the raycaster's */
                        ccpu += cpu_ms() - c1;
                    }
                }
                if (i >= 0)
                    t[i] = cpu_ms() - c0;
                if (obj) {
                    if (i >= 0) {
                        cmp_ms[c] += composite_ms_seen / n;
                        cmp_cpu[c] += ccpu / n;
                    }
                }
            }
            if (obj)
                rtp_comp_fini(&comp);
            qsort(t, (size_t)n, sizeof(double), cmp_double);
            med[obj][c] = t[n / 2];
        }
    printf("| case | screen cpu ms | x skull | 4 bricks cpu ms (sum) | x skull | composite ms "
           "(4 framelets, wall, mean) | composite cpu ms |\n");
    printf("|---|---|---|---|---|---|---|\n");
    for (int c = 0; c < 3; c++)
        printf("| %s | %.1f | %.2f | %.1f | %.2f | %.2f | %.2f |\n", cs[c].name, med[0][c],
               med[0][c] / med[0][0], med[1][c], med[1][c] / med[1][0], cmp_ms[c], cmp_cpu[c]);
    rtp_rc_destroy(&rc);
}

static bool g_main_only; /* --main: the target case only (u8, phong cubic skip) */

static void run_volume(const struct vol *v, const uint32_t *sizes, int nsizes, int nframes)
{
    struct rtp_rc *rc = make_rc(false), *rcc = make_rc(true);
    struct rtp_rc_out out;
    if (upload(rc, v) || upload(rcc, v))
        exit(1);
    struct rtp_frame_req fr;
    frame(&fr, v, 64, 64, 0, RTP_SHADE_PHONG, RTP_FILTER_CUBIC, true, v->iso);
    rtp_rc_render(rc, &fr, NULL, &out, &rdiag);
    printf("%s %ux%ux%u (%s): texture upload %.1f ms, min-max grid build "
           "%.1f ms\n",
           v->name, v->sizes[0], v->sizes[1], v->sizes[2], rtp_rc_texture_format(rc), out.ms_upload,
           out.ms_grid);
    printf("| volume     | image  | mode                   |   fps | best  "
           "| render ms | read ms |  cpu ms | fps@2 | fetch/px |\n");
    printf("|------------|--------|------------------------|-------|-------"
           "|-----------|---------|---------|-------|----------|\n");
    for (int s = 0; s < nsizes; s++) {
        uint32_t z = sizes[s];
        bench_case(rc, rcc, v, z, "phong cubic skip", RTP_SHADE_PHONG, RTP_FILTER_CUBIC, true,
                   nframes);
        if (g_main_only) {
            rtp_rc_set_proxy(rc, false);
            rtp_rc_set_proxy(rcc, false);
            bench_case(rc, rcc, v, z, "phong cubic skip noproxy", RTP_SHADE_PHONG, RTP_FILTER_CUBIC,
                       true, nframes);
            rtp_rc_set_proxy(rc, true);
            rtp_rc_set_proxy(rcc, true);
            bench_case(rc, rcc, v, z, "phong cubic skip", RTP_SHADE_PHONG, RTP_FILTER_CUBIC, true,
                       nframes);
            bench_case(rc, rcc, v, z, "curv-mean cubic skip", RTP_SHADE_CURV_MEAN, RTP_FILTER_CUBIC,
                       true, nframes);
            continue;
        }
        bench_case(rc, rcc, v, z, "phong cubic noskip", RTP_SHADE_PHONG, RTP_FILTER_CUBIC, false,
                   nframes);
        bench_case(rc, rcc, v, z, "phong trilinear skip", RTP_SHADE_PHONG, RTP_FILTER_TRILINEAR,
                   true, nframes);
        bench_case(rc, rcc, v, z, "phong trilinear noskip", RTP_SHADE_PHONG, RTP_FILTER_TRILINEAR,
                   false, nframes);
        bench_case(rc, rcc, v, z, "curv-mean cubic skip", RTP_SHADE_CURV_MEAN, RTP_FILTER_CUBIC,
                   true, nframes);
        bench_case(rc, rcc, v, z, "curv-raw cubic skip", RTP_SHADE_CURV_RAW, RTP_FILTER_CUBIC, true,
                   nframes);
        bench_case(rc, rcc, v, z, "curv-mean cubic noskip", RTP_SHADE_CURV_MEAN, RTP_FILTER_CUBIC,
                   false, nframes);
    }
    iso_latency(rc, v, sizes[0]);
    rtp_rc_destroy(&rc);
    rtp_rc_destroy(&rcc);
}

int main(int argc, char **argv)
{
    uint32_t sizes[2] = {512, 800};
    int nsizes = 2, nframes = 5;
    const char *nii = NULL, *quick = getenv("RTP_BENCH_QUICK");
    struct vol v;

    if (argc >= 8 && strcmp(argv[1], "--rss-child") == 0)
        return rss_child(argv[2], argv[3], (uint32_t)atoi(argv[4]), (uint32_t)atoi(argv[5]),
                         (uint32_t)atoi(argv[6]), (uint32_t)atoi(argv[7]));
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--nifti") == 0 && i + 1 < argc)
            nii = argv[++i];
        else if (strcmp(argv[i], "--frames") == 0 && i + 1 < argc)
            nframes = atoi(argv[++i]);
        else if (strcmp(argv[i], "--only512") == 0)
            nsizes = 1;
        else if (strcmp(argv[i], "--ab") == 0 && i + 1 < argc) {
            head(RTP_VOXEL_U8, &v);
            const char *sh = getenv("RC_AB_SHADE");
            ab(&v, argv[++i], sh && *sh ? RTP_SHADE_CURV_MEAN : RTP_SHADE_PHONG, nframes);
            free(v.vox);
            return 0;
        } else if (strcmp(argv[i], "--split") == 0) {
            if (nii ? !nifti(nii, &v) : !head(RTP_VOXEL_U8, &v))
                return 1;
            split_bench(&v, 512, nframes);
            free(v.vox);
            return 0;
        } else if (strcmp(argv[i], "--causes") == 0 && i + 1 < argc) {
            uint32_t nb = (uint32_t)atoi(argv[++i]);
            if (nb < 1 || nb > RTP_ASSIGN_MAX || !head(RTP_VOXEL_U8, &v))
                return 1;
            int rc = causes_bench(&v, 512, nb, nframes);
            free(v.vox);
            return rc;
        } else if (strcmp(argv[i], "--surfaces") == 0) {
            uint32_t sz = i + 1 < argc && atoi(argv[i + 1]) > 0 ? (uint32_t)atoi(argv[++i]) : 512;
            head(RTP_VOXEL_U8, &v);
            surfaces_bench(&v, sz, nframes);
            free(v.vox);
            return 0;
        } else if (strcmp(argv[i], "--main") == 0)
            g_main_only = true, nsizes = 1;
        else {
            fprintf(
                stderr,
                "usage: rc-bench [--nifti FILE] [--frames N] "
                "[--only512] [--main] [--ab DEFINES] [--split] [--causes N] [--surfaces [SIZE]] | "
                "--rss-child RAW u8|u16 X Y Z "
                "SIZE\n");
            return 2;
        }
    }
    if (quick && *quick)
        nsizes = 1, nframes = 2;
    for (int t = 0; t < 2; t++) { /* u8: what -q true serves; u16: the target volume */
        head(t == 0 ? RTP_VOXEL_U8 : RTP_VOXEL_U16, &v);
        run_volume(&v, sizes, nsizes, nframes);
        {
            /* RSS of a fresh process with this volume: with Mesa's shader
             * cache as it is (warm after the runs above), and for u16 also
             * without it (a first start, or no writable cache) */
            char path[256], cmd[700];
            const char *tmp = getenv("RTP_TMP"), *ty = t == 0 ? "u8" : "u16";
            size_t nb = (size_t)v.sizes[0] * v.sizes[1] * v.sizes[2] * rtp_voxel_size(v.type);
            snprintf(path, sizeof path, "%s/rc-bench-head.%s", tmp && *tmp ? tmp : "/tmp", ty);
            FILE *f = fopen(path, "wb");
            if (f) {
                bool ok = fwrite(v.vox, 1, nb, f) == nb;
                ok = fclose(f) == 0 && ok;
                for (int cold = 0; ok && cold <= t; cold++) {
                    snprintf(cmd, sizeof cmd, "%s'%s' --rss-child '%s' %s %u %u %u 512",
                             cold ? "MESA_SHADER_CACHE_DISABLE=true " : "", argv[0], path, ty,
                             v.sizes[0], v.sizes[1], v.sizes[2]);
                    if (system(cmd) != 0)
                        fprintf(stderr, "rc-bench: RSS child failed\n");
                }
                unlink(path);
            }
        }
        free(v.vox);
    }
    if (nii && !g_main_only) {
        if (nifti(nii, &v)) {
            run_volume(&v, sizes, nsizes, nframes);
            free(v.vox);
        }
    }
    return 0;
}
