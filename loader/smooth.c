/* loader/smooth: --smooth SIGMA, a separable Gaussian applied once to the
 * volume as read, before it is converted into the served voxels: three
 * passes (x, y, z) over a float copy, each split into slabs over threads.
 * Every voxel is summed in the same order whatever the slabs, so the
 * thread count never changes a bit of the result. */
#include <assert.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "loader/ld.h"
#include "loader/loader.h"

#define MAX_THREADS 64

/* The tap loops vectorize; AVX2 (without FMA: the same roundings as the
 * default build) where the CPU has it, as quantize.c's range loops. */
#define TAP_CLONES __attribute__((target_clones("avx2", "default")))

/* One axis's kernel: taps w[0..2r], w[r] the centre, normalized. */
struct kernel {
    uint32_t r;
    float *w;
};

enum pass { PASS_X, PASS_Y, PASS_Z, PASS_STORE };

struct smooth_job {
    const struct rtp_volume *v; /* the source (PASS_X reads it) */
    float *f;                   /* the float copy, x fastest */
    uint8_t *out;               /* PASS_STORE: the voxels in out_type */
    const struct kernel *k;     /* this pass's axis */
    float *scratch;             /* this worker's */
    /* control: worker 0 reports progress over [p0, p1] */
    volatile int *stop;
    void (*progress)(void *, double);
    void *user;
    double p0, p1;
    enum rtp_voxel out_type;
    enum pass pass;
    uint32_t begin, end; /* slab: z (PASS_X, PASS_Y, PASS_STORE) or y (PASS_Z) */
    float fill;          /* f32 sources: what a NaN or inf becomes */
    bool stopped;
};

static inline uint32_t clampi(int64_t i, uint32_t n)
{
    return i < 0 ? 0 : i >= (int64_t)n ? n - 1 : (uint32_t)i;
}

/* n stored values of v from index i as floats (byte order applied): the
 * type is switched on once per row. */
static void load_row(const struct rtp_volume *v, uint64_t i, uint32_t n, float fill, float *dst)
{
    const uint8_t *p = v->data + i * rtp_voxel_size(v->type);
    bool be = v->big_endian;
    switch (v->type) {
    case RTP_VOXEL_U8:
        for (uint32_t k = 0; k < n; k++)
            dst[k] = p[k];
        break;
    case RTP_VOXEL_I8:
        for (uint32_t k = 0; k < n; k++)
            dst[k] = (int8_t)p[k];
        break;
    case RTP_VOXEL_U16:
    case RTP_VOXEL_I16: {
        bool sgn = v->type == RTP_VOXEL_I16;
        for (uint32_t k = 0; k < n; k++) {
            uint16_t w = rtp_ld16(p + 2 * k, be);
            dst[k] = sgn ? (float)(int16_t)w : (float)w;
        }
        break;
    }
    default:
        for (uint32_t k = 0; k < n; k++) {
            float x = rtp_ldf(p + 4 * k, be);
            dst[k] = isfinite(x) ? x : fill;
        }
        break;
    }
}

/* out[i] = sum_k w[k] in[i + k - r] for i in [0, n), in[] padded by r on
 * both sides; k runs in the same order for every i. */
TAP_CLONES static void conv_line(const float *in, float *out, uint32_t n, const struct kernel *k)
{
    for (uint32_t i = 0; i < n; i++)
        out[i] = 0.0f;
    for (uint32_t t = 0; t <= 2 * k->r; t++) {
        float w = k->w[t];
        const float *s = in + t;
        for (uint32_t i = 0; i < n; i++)
            out[i] += w * s[i];
    }
}

/* out = sum_t w[t] rows[clamp(j + t - r)], rows nx floats apart; the rows
 * are read from src (a copy), so out may be the original. */
TAP_CLONES static void conv_rows(const float *src, size_t stride, uint32_t nrows, uint32_t j,
                                 float *out, uint32_t nx, const struct kernel *k)
{
    for (uint32_t x = 0; x < nx; x++)
        out[x] = 0.0f;
    for (uint32_t t = 0; t <= 2 * k->r; t++) {
        float w = k->w[t];
        const float *s = src + (size_t)clampi((int64_t)j + t - k->r, nrows) * stride;
        for (uint32_t x = 0; x < nx; x++)
            out[x] += w * s[x];
    }
}

static void store(uint8_t *dst, enum rtp_voxel t, const float *f, size_t n)
{
    switch (t) {
    case RTP_VOXEL_U8:
        for (size_t i = 0; i < n; i++)
            dst[i] = (uint8_t)fminf(fmaxf(nearbyintf(f[i]), 0.0f), 255.0f);
        break;
    case RTP_VOXEL_I8:
        for (size_t i = 0; i < n; i++)
            dst[i] = (uint8_t)(int8_t)fminf(fmaxf(nearbyintf(f[i]), -128.0f), 127.0f);
        break;
    case RTP_VOXEL_U16:
    case RTP_VOXEL_I16: {
        float lo = t == RTP_VOXEL_U16 ? 0.0f : -32768.0f,
              hi = t == RTP_VOXEL_U16 ? 65535.0f : 32767.0f;
        for (size_t i = 0; i < n; i++) {
            int32_t s = (int32_t)fminf(fmaxf(nearbyintf(f[i]), lo), hi);
            uint16_t w = (uint16_t)s;
            dst[2 * i] = (uint8_t)w;
            dst[2 * i + 1] = (uint8_t)(w >> 8);
        }
        break;
    }
    default:
        assert(!"store: not an integer type");
    }
}

static void *job_run(void *arg)
{
    struct smooth_job *j = arg;
    const uint32_t nx = j->v->sizes[0], ny = j->v->sizes[1], nz = j->v->sizes[2];
    const size_t slice = (size_t)nx * ny;
    for (uint32_t s = j->begin; s < j->end; s++) {
        switch (j->pass) {
        case PASS_X: { /* s = z */
            uint32_t r = j->k ? j->k->r : 0;
            float *pad = j->scratch;
            for (uint32_t y = 0; y < ny; y++) {
                uint64_t row = (uint64_t)s * slice + (uint64_t)y * nx;
                float *dst = j->f + row;
                if (!j->k) {
                    load_row(j->v, row, nx, j->fill, dst);
                    continue;
                }
                load_row(j->v, row, nx, j->fill, pad + r);
                for (uint32_t x = 0; x < r; x++) { /* edges replicated */
                    pad[x] = pad[r];
                    pad[r + nx + x] = pad[r + nx - 1];
                }
                conv_line(pad, dst, nx, j->k);
            }
            break;
        }
        case PASS_Y: { /* s = z: the slice is copied, then rows written back */
            float *plane = j->f + (size_t)s * slice;
            memcpy(j->scratch, plane, slice * sizeof(float));
            for (uint32_t y = 0; y < ny; y++)
                conv_rows(j->scratch, nx, ny, y, plane + (size_t)y * nx, nx, j->k);
            break;
        }
        case PASS_Z: { /* s = y: the xz plane is gathered, then rows written back */
            for (uint32_t z = 0; z < nz; z++)
                memcpy(j->scratch + (size_t)z * nx, j->f + (size_t)z * slice + (size_t)s * nx,
                       nx * sizeof(float));
            for (uint32_t z = 0; z < nz; z++)
                conv_rows(j->scratch, nx, nz, z, j->f + (size_t)z * slice + (size_t)s * nx, nx,
                          j->k);
            break;
        }
        case PASS_STORE: {
            size_t vs = rtp_voxel_size(j->out_type);
            store(j->out + (size_t)s * slice * vs, j->out_type, j->f + (size_t)s * slice, slice);
            break;
        }
        }
        if (j->stop && *j->stop) {
            j->stopped = true;
            break;
        }
        if (j->progress)
            j->progress(j->user, j->p0 + (j->p1 - j->p0) * (double)(s + 1 - j->begin) /
                                             (double)(j->end - j->begin));
    }
    return NULL;
}

/* Runs one pass over slabs [0, n) on nt workers (worker 0 in the caller;
 * a thread that does not start is run here afterwards). Returns true when
 * a worker saw stop. */
static bool run_pass(const struct smooth_job *t, uint32_t n, int nt, float *const scratch[])
{
    assert(nt >= 1 && nt <= MAX_THREADS);
    struct smooth_job jobs[MAX_THREADS];
    pthread_t th[MAX_THREADS];
    bool started[MAX_THREADS] = {false};
    int w = 0;
    do { /* at least worker 0 */
        jobs[w] = *t;
        jobs[w].begin = (uint32_t)((uint64_t)n * (uint64_t)w / (uint64_t)nt);
        jobs[w].end = (uint32_t)((uint64_t)n * (uint64_t)(w + 1) / (uint64_t)nt);
        jobs[w].scratch = scratch[w];
        if (w > 0)
            jobs[w].progress = NULL;
    } while (++w < nt);
    for (w = 1; w < nt; w++)
        started[w] = pthread_create(&th[w], NULL, job_run, &jobs[w]) == 0;
    job_run(&jobs[0]);
    bool stopped = jobs[0].stopped;
    for (w = 1; w < nt; w++) {
        if (started[w])
            pthread_join(th[w], NULL);
        else
            job_run(&jobs[w]);
        stopped = stopped || jobs[w].stopped;
    }
    return stopped;
}

/* The kernel of sigma voxels over a line of n voxels: radius ceil(3 sigma),
 * except that taps beyond n - 1 on either side always read the clamped edge
 * voxel, so they are folded into the outermost tap kept (exact, and an
 * absurd sigma costs at most 2n - 1 taps). */
static int kernel_make(struct kernel *k, double sigma, uint32_t n)
{
    uint32_t r = (uint32_t)ceil(3.0 * sigma);
    uint32_t re = r < n - 1 ? r : n - 1;
    double *g = malloc((2 * (size_t)r + 1) * sizeof *g);
    k->w = malloc((2 * (size_t)re + 1) * sizeof *k->w);
    if (!g || !k->w) {
        free(g);
        return RTP_ENOMEM;
    }
    double sum = 0;
    for (uint32_t t = 0; t <= 2 * r; t++) {
        double d = (double)t - (double)r;
        g[t] = exp(-d * d / (2.0 * sigma * sigma));
        sum += g[t];
    }
    for (uint32_t t = 0; t <= 2 * re; t++)
        k->w[t] = 0.0f;
    for (uint32_t t = 0; t <= 2 * r; t++) {
        int64_t d = (int64_t)t - r;
        int64_t dc = d < -(int64_t)re ? -(int64_t)re : d > (int64_t)re ? (int64_t)re : d;
        k->w[dc + re] += (float)(g[t] / sum);
    }
    k->r = re;
    free(g);
    return 0;
}

int rtp_volume_smooth(struct rtp_volume *v, double sigma, enum rtp_voxel out_type, int threads,
                      struct rtp_smoothed *info, void (*progress)(void *user, double fraction),
                      void *user, volatile int *stop, struct rtp_diag *diag)
{
    assert(v && v->data && info && diag);
    assert(out_type == RTP_VOXEL_F32 || out_type == v->type);
    assert(threads >= 0);
    const uint32_t *n = v->sizes;
    struct kernel k[3] = {{0, NULL}, {0, NULL}, {0, NULL}};
    float *f = NULL, *scratch[MAX_THREADS] = {NULL};
    uint8_t *out = NULL;
    int rc = 0;
    memset(info, 0, sizeof *info);
    uint64_t t0 = rtp_now_us();

    double extent = 0;
    for (int a = 0; a < 3; a++)
        extent = fmax(extent, (double)n[a] * v->spacing[a]);
    if (!(sigma >= 0) || !isfinite(sigma) || sigma > extent)
        return rtp_diag_set(diag, RTP_EINVAL,
                            "--smooth %g: want 0 (off) up to the volume's largest extent %g "
                            "(%s: %ux%ux%u at spacing %g,%g,%g)",
                            sigma, extent, v->source, n[0], n[1], n[2], (double)v->spacing[0],
                            (double)v->spacing[1], (double)v->spacing[2]);
    if (rtp_voxel_size(v->type) == 0)
        return rtp_diag_set(diag, RTP_EUNSUP, "%s: voxel type %d", v->source, (int)v->type);
    uint64_t count = rtp_volume_count(v);
    int nt = threads > 0 ? threads : (int)sysconf(_SC_NPROCESSORS_ONLN);
    nt = nt < 1 ? 1 : nt > MAX_THREADS ? MAX_THREADS : nt;
    info->threads = nt;
    bool active[3];
    for (int a = 0; a < 3; a++) {
        double sv = sigma / v->spacing[a];
        active[a] = sv >= RTP_SMOOTH_MIN_VOXELS && n[a] > 1;
        if (!active[a])
            continue;
        info->sigma_vox[a] = sv;
        if (kernel_make(&k[a], sv, n[a]) != 0) {
            rc = rtp_diag_set(diag, RTP_ENOMEM, "--smooth %g: no memory for the kernel", sigma);
            goto out_free;
        }
        info->radius[a] = k[a].r;
    }
    if (!active[0] && !active[1] && !active[2])
        goto out_free; /* nothing to do: v untouched */

    char b[32];
    f = malloc(count * sizeof *f);
    if (!f) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: --smooth needs %s for a float copy", v->source,
                          rtp_volume_bytes_str(count * sizeof *f, b));
        goto out_free;
    }
    size_t sc = (size_t)n[0] * n[1];
    sc = sc > (size_t)n[0] * n[2] ? sc : (size_t)n[0] * n[2];
    sc = sc > (size_t)n[0] + 2 * k[0].r ? sc : (size_t)n[0] + 2 * k[0].r;
    for (int w = 0; w < nt; w++)
        if (!(scratch[w] = malloc(sc * sizeof(float)))) {
            rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: --smooth: no memory for %d threads' rows",
                              v->source, nt);
            goto out_free;
        }
    float fill = 0;
    if (v->type == RTP_VOXEL_F32) {
        /* NaN and inf would spread over the kernel: they become the finite
         * minimum first, the value the served U8 gives them anyway */
        double r[2];
        rc = rtp_volume_range(v, r, NULL, diag);
        if (rc)
            goto out_free;
        fill = (float)r[0];
    }
    if (out_type != RTP_VOXEL_F32 && !(out = malloc(count * rtp_voxel_size(out_type)))) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: --smooth: no memory for the result", v->source);
        goto out_free;
    }

    struct smooth_job t = {.v = v,
                           .f = f,
                           .out = out,
                           .out_type = out_type,
                           .fill = fill,
                           .stop = stop,
                           .progress = progress,
                           .user = user};
    int npass = 1 + active[1] + active[2] + (out != NULL);
    int ip = 0;
    struct {
        enum pass p;
        bool on;
        const struct kernel *k;
        uint32_t slabs;
    } passes[4] = {{PASS_X, true, active[0] ? &k[0] : NULL, n[2]},
                   {PASS_Y, active[1], &k[1], n[2]},
                   {PASS_Z, active[2], &k[2], n[1]},
                   {PASS_STORE, out != NULL, NULL, n[2]}};
    for (int p = 0; p < 4; p++) {
        if (!passes[p].on)
            continue;
        t.pass = passes[p].p;
        t.k = passes[p].k;
        t.p0 = (double)ip / npass;
        t.p1 = (double)(ip + 1) / npass;
        ip++;
        if (run_pass(&t, passes[p].slabs, nt, scratch)) {
            rc = rtp_diag_set(diag, RTP_EINTR, "%s: interrupted while smoothing", v->source);
            goto out_free;
        }
    }

    /* v now holds the result: the file's mapping (or copy) is let go */
    rtp_volume_free(v);
    if (out) {
        v->heap_ = out;
        v->nbytes = count * rtp_voxel_size(out_type);
        out = NULL;
    } else {
        v->heap_ = f;
        v->nbytes = count * sizeof *f;
        f = NULL;
    }
    v->data = v->heap_;
    v->type = out_type;
    v->big_endian = false;
    info->ms = (double)(rtp_now_us() - t0) / 1000.0;

out_free:
    for (int w = 0; w < MAX_THREADS; w++)
        free(scratch[w]);
    for (int a = 0; a < 3; a++)
        free(k[a].w);
    free(out);
    free(f);
    return rc;
}
