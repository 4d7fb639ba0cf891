/* loader/quantize: turns a volume as read into the served voxels — U8
 * quantized over the data range or a window, or the original precision as
 * U8/U16/F32 — and the served-value histogram. Two passes over the source
 * (range, then a table lookup per voxel), each split over the CPUs. */
#include <assert.h>
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <setjmp.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "loader/ld.h"
#include "loader/loader.h"

/* Voxels per chunk between progress reports and stop checks; small enough
 * that a chunk's served bytes are still in cache for the histogram. */
#define CHUNK ((uint64_t)1 << 18)
/* Volumes from this many voxels on are split over the CPUs. */
#define PARALLEL_MIN ((uint64_t)1 << 24)

/* Integer types are handled through a "key": the stored word with the sign
 * bit flipped for signed types, so keys order like values and key = value
 * + 128 (or + 32768). */
static int32_t key_bias(enum rtp_voxel t)
{
    return t == RTP_VOXEL_I8 ? 128 : t == RTP_VOXEL_I16 ? 32768 : 0;
}

/* The range loops vectorize; AVX2 halves their time where the CPU has it
 * (one binary, the variant picked at load time). */
#define RANGE_CLONES __attribute__((target_clones("avx2", "default")))

RANGE_CLONES static void key_range8(const uint8_t *p, uint64_t n, uint8_t flip, uint32_t *lo,
                                    uint32_t *hi)
{
    uint8_t a = 255, b = 0;
    for (uint64_t i = 0; i < n; i++) {
        uint8_t k = p[i] ^ flip;
        a = k < a ? k : a;
        b = k > b ? k : b;
    }
    *lo = a < *lo ? a : *lo;
    *hi = b > *hi ? b : *hi;
}

RANGE_CLONES static void key_range16(const uint8_t *p, uint64_t n, bool be, uint16_t flip,
                                     uint32_t *lo, uint32_t *hi)
{
    uint16_t a = 65535, b = 0;
    if (be) {
        for (uint64_t i = 0; i < n; i++) {
            uint16_t k = rtp_ld16(p + 2 * i, true) ^ flip;
            a = k < a ? k : a;
            b = k > b ? k : b;
        }
    } else {
        for (uint64_t i = 0; i < n; i++) {
            uint16_t k = rtp_ld16(p + 2 * i, false) ^ flip;
            a = k < a ? k : a;
            b = k > b ? k : b;
        }
    }
    *lo = a < *lo ? a : *lo;
    *hi = b > *hi ? b : *hi;
}

RANGE_CLONES static void f32_range(const uint8_t *p, uint64_t n, bool be, float *lo, float *hi,
                                   uint64_t *bad)
{
    float a = *lo, b = *hi;
    uint64_t nb = 0;
    for (uint64_t i = 0; i < n; i++) {
        float f = rtp_ldf(p + 4 * i, be);
        if (!isfinite(f)) {
            nb++;
            continue;
        }
        a = f < a ? f : a;
        b = f > b ? f : b;
    }
    *lo = a;
    *hi = b;
    *bad += nb;
}

/* Helpers for the served value and its histogram bin. */
static inline uint8_t quant(double x, double lo, double hi)
{
    double t = (x - lo) * 255.0 / (hi - lo);
    if (!(t > 0.0))
        return 0;
    if (t >= 255.0)
        return 255;
    return (uint8_t)floor(t + 0.5);
}

/* Histogram bin of an integer served value s over [lo, hi]. */
static inline uint32_t ibin(uint32_t s, uint32_t lo, uint32_t hi)
{
    if (s <= lo)
        return 0;
    uint64_t b = (uint64_t)(s - lo) * RTP_LOADER_HIST_BINS / ((uint64_t)hi - lo + 1);
    return b >= RTP_LOADER_HIST_BINS ? RTP_LOADER_HIST_BINS - 1 : (uint32_t)b;
}

static inline uint32_t fbin(double s, double lo, double hi)
{
    if (!(hi > lo))
        return 0;
    double b = (s - lo) / (hi - lo) * RTP_LOADER_HIST_BINS;
    if (!(b > 0.0))
        return 0;
    return b >= RTP_LOADER_HIST_BINS - 1 ? RTP_LOADER_HIST_BINS - 1 : (uint32_t)b;
}

/* Tables of the integer path, indexed by key: the quantized value and the
 * bin of a 16-bit served value. Static: one conversion at a time; the
 * workers only read them. */
static uint8_t lut_q8[65536];
static uint8_t lut_bin[65536];

#define MAX_THREADS 8

enum job_kind { JOB_RANGE, JOB_CONVERT };

/* One worker's share of a pass: voxels [begin, end). */
struct job {
    const struct rtp_volume *v;
    uint64_t begin, end;
    /* convert */
    void *dst;
    double wlo, whi; /* f32 quantize window (data units) */
    double hlo, hhi; /* histogram range (served units) */
    /* range results */
    uint64_t bad;
    uint32_t klo, khi;
    float flo, fhi;
    /* convert results: bins (16-bit and f32) or served bytes (8-bit) */
    uint64_t hist[RTP_LOADER_HIST_BINS];
    /* control */
    volatile int *stop;
    void (*progress)(void *, double);
    void *user;
    double p0, p1; /* progress span of this pass */
    enum job_kind kind;
    bool quantize;
    bool release; /* convert: drop the source's pages once converted */
    bool stopped;
    bool faulted;       /* SIGBUS: a mapping lost its pages (file truncated) */
    uintptr_t fault_at; /* the faulting address */
};

/* SIGBUS while a pass reads the input's mapping (the file was truncated
 * under us) or writes the segment: the faulting thread jumps back to its
 * job_run, which reports it, instead of the process dying with no message
 * and leaving its segment. Chosen over read()ing the input into a buffer:
 * that would double the memory of a big uncompressed volume (the mapping
 * costs none: MAP_PRIVATE pages are the page cache's). Thread-local: each
 * worker faults on its own pages. */
static _Thread_local sigjmp_buf *bus_jmp;
static _Thread_local uintptr_t bus_addr;

static void on_sigbus(int sig, siginfo_t *si, void *uc)
{
    (void)uc;
    if (!bus_jmp) {
        /* not ours: the default action, when the instruction re-faults */
        signal(sig, SIG_DFL);
        return;
    }
    bus_addr = (uintptr_t)si->si_addr;
    siglongjmp(*bus_jmp, 1);
}

static void sigbus_once(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_sigaction = on_sigbus;
    sa.sa_flags = SA_SIGINFO;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGBUS, &sa, NULL);
}

static void sigbus_install(void)
{
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_once(&once, sigbus_once);
}

static void range_chunk(struct job *j, const uint8_t *p, uint64_t m)
{
    const struct rtp_volume *v = j->v;
    switch (v->type) {
    case RTP_VOXEL_U8:
    case RTP_VOXEL_I8:
        key_range8(p, m, v->type == RTP_VOXEL_I8 ? 0x80 : 0, &j->klo, &j->khi);
        break;
    case RTP_VOXEL_U16:
    case RTP_VOXEL_I16:
        key_range16(p, m, v->big_endian, v->type == RTP_VOXEL_I16 ? 0x8000 : 0, &j->klo, &j->khi);
        break;
    default:
        f32_range(p, m, v->big_endian, &j->flo, &j->fhi, &j->bad);
        break;
    }
}

static void hist_bytes(const uint8_t *q, uint64_t m, uint64_t acc[256])
{
    uint32_t h[4][256];
    memset(h, 0, sizeof h);
    uint64_t i = 0;
    for (; i + 4 <= m; i += 4) {
        h[0][q[i]]++;
        h[1][q[i + 1]]++;
        h[2][q[i + 2]]++;
        h[3][q[i + 3]]++;
    }
    for (; i < m; i++)
        h[0][q[i]]++;
    for (int b = 0; b < 256; b++)
        acc[b] += (uint64_t)h[0][b] + h[1][b] + h[2][b] + h[3][b];
}

static void convert_chunk(struct job *j, uint64_t i, uint64_t m)
{
    const struct rtp_volume *v = j->v;
    bool be = v->big_endian;
    uint16_t flip = v->type == RTP_VOXEL_I16 ? 0x8000 : v->type == RTP_VOXEL_I8 ? 0x80 : 0;
    switch (v->type) {
    case RTP_VOXEL_U16:
    case RTP_VOXEL_I16: {
        const uint8_t *p = v->data + 2 * i;
        if (j->quantize) {
            uint8_t *q = (uint8_t *)j->dst + i;
            if (be)
                for (uint64_t k = 0; k < m; k++)
                    q[k] = lut_q8[rtp_ld16(p + 2 * k, true) ^ flip];
            else
                for (uint64_t k = 0; k < m; k++)
                    q[k] = lut_q8[rtp_ld16(p + 2 * k, false) ^ flip];
            hist_bytes(q, m, j->hist);
        } else {
            uint16_t *q = (uint16_t *)j->dst + i;
            uint32_t h[4][RTP_LOADER_HIST_BINS];
            memset(h, 0, sizeof h);
            for (uint64_t k = 0; k < m; k++) {
                uint16_t key = rtp_ld16(p + 2 * k, be) ^ flip;
                q[k] = key;
                h[k & 3][lut_bin[key]]++;
            }
            for (int b = 0; b < RTP_LOADER_HIST_BINS; b++)
                j->hist[b] += (uint64_t)h[0][b] + h[1][b] + h[2][b] + h[3][b];
        }
        break;
    }
    case RTP_VOXEL_U8:
    case RTP_VOXEL_I8: {
        const uint8_t *p = v->data + i;
        uint8_t *q = (uint8_t *)j->dst + i;
        if (j->quantize)
            for (uint64_t k = 0; k < m; k++)
                q[k] = lut_q8[(uint8_t)(p[k] ^ flip)];
        else
            for (uint64_t k = 0; k < m; k++)
                q[k] = (uint8_t)(p[k] ^ flip);
        hist_bytes(q, m, j->hist);
        break;
    }
    default: {
        const uint8_t *p = v->data + 4 * i;
        if (j->quantize) {
            uint8_t *q = (uint8_t *)j->dst + i;
            for (uint64_t k = 0; k < m; k++) {
                float f = rtp_ldf(p + 4 * k, be);
                double d = v->slope * f + v->inter;
                q[k] = isfinite(f) ? quant(d, j->wlo, j->whi) : 0;
            }
            hist_bytes(q, m, j->hist);
        } else {
            float *q = (float *)j->dst + i;
            for (uint64_t k = 0; k < m; k++) {
                float f = rtp_ldf(p + 4 * k, be);
                q[k] = f;
                if (isfinite(f))
                    j->hist[fbin(f, j->hlo, j->hhi)]++;
            }
        }
        break;
    }
    }
}

/* Below this a volume keeps its pages: they are few, and a small heap
 * buffer may share its pages with the allocator's own data. */
#define RELEASE_MIN ((uint64_t)64 << 20)

/* The whole pages inside [p, p + n) go back to the kernel (a file
 * mapping's stay in the page cache; a heap buffer's read as zero): the
 * chunk was converted, nobody reads it again. */
static void release_pages(const uint8_t *p, uint64_t n)
{
    uintptr_t page = (uintptr_t)sysconf(_SC_PAGESIZE);
    const uint8_t *a = p + (page - (uintptr_t)p % page) % page,
                  *b = p + n - (uintptr_t)(p + n) % page;
    if (b > a)
        madvise((void *)a, (size_t)(b - a), MADV_DONTNEED);
}

static void *job_run(void *arg)
{
    struct job *const j = arg;
    size_t vs = rtp_voxel_size(j->v->type);
    sigjmp_buf jb;
    if (sigsetjmp(jb, 1)) {
        bus_jmp = NULL;
        j->faulted = true;
        j->fault_at = bus_addr;
        return NULL;
    }
    bus_jmp = &jb;
    for (uint64_t i = j->begin; i < j->end; i += CHUNK) {
        uint64_t m = j->end - i < CHUNK ? j->end - i : CHUNK;
        if (j->kind == JOB_RANGE)
            range_chunk(j, j->v->data + i * vs, m);
        else {
            size_t ds = j->quantize ? 1 : vs;
            /* the chunk's pages of dst (the segment's already, from
             * posix_fallocate) mapped in one call */
            rtp_prefault((uint8_t *)j->dst + i * ds, m * ds, true);
            convert_chunk(j, i, m);
            if (j->release)
                release_pages(j->v->data + i * vs, m * vs);
        }
        if (j->stop && *j->stop) {
            j->stopped = true;
            break;
        }
        if (j->progress)
            j->progress(j->user, j->p0 + (j->p1 - j->p0) * (double)(i + m - j->begin) /
                                             (double)(j->end - j->begin));
    }
    bus_jmp = NULL;
    return NULL;
}

/* The error for a job that took SIGBUS: on the input's mapping (the file
 * shrank while it was read) or on dst (the segment could not hold it). */
static int fault_error(const struct rtp_volume *v, const struct job *j, const void *dst,
                       uint64_t dst_len, struct rtp_diag *diag)
{
    uintptr_t a = j->fault_at, d0 = (uintptr_t)v->data, s0 = (uintptr_t)dst;
    if (a >= d0 && a - d0 < v->nbytes)
        return rtp_diag_set(diag, RTP_EIO,
                            "%s: the file shrank while it was read (SIGBUS at byte %llu of its "
                            "%llu data bytes): was it truncated or rewritten?",
                            v->source, (unsigned long long)(a - d0), (unsigned long long)v->nbytes);
    if (dst && a >= s0 && a - s0 < dst_len)
        return rtp_diag_set(diag, RTP_ESHM,
                            "%s: SIGBUS writing the served voxels at byte %llu of %llu: the "
                            "shared-memory segment lost its pages (shrunk, or /dev/shm full)",
                            v->source, (unsigned long long)(a - s0), (unsigned long long)dst_len);
    return rtp_diag_set(diag, RTP_EIO, "%s: SIGBUS at %#llx while converting", v->source,
                        (unsigned long long)a);
}

/* Threads for n voxels: one per CPU (at most MAX_THREADS), one for small
 * volumes. */
static int thread_count(uint64_t n)
{
    long c = sysconf(_SC_NPROCESSORS_ONLN);
    if (n < PARALLEL_MIN || c < 2)
        return 1;
    return c > MAX_THREADS ? MAX_THREADS : (int)c;
}

/* Splits [0, n) over the jobs (template t), runs them, and leaves the
 * results in jobs[0..count). Returns the number of jobs. Worker 0 runs in
 * the caller and reports progress; a failed thread start just means fewer
 * threads. */
static int run_jobs(const struct job *t, uint64_t n, struct job jobs[])
{
    int nt = thread_count(n);
    sigbus_install();
    pthread_t th[MAX_THREADS];
    bool started[MAX_THREADS] = {false};
    uint64_t per = (n / (uint64_t)nt + CHUNK - 1) / CHUNK * CHUNK;
    for (int k = 0; k < nt; k++) {
        jobs[k] = *t;
        jobs[k].begin = (uint64_t)k * per < n ? (uint64_t)k * per : n;
        jobs[k].end = (uint64_t)(k + 1) * per < n && k + 1 < nt ? (uint64_t)(k + 1) * per : n;
        if (k > 0)
            jobs[k].progress = NULL;
    }
    for (int k = 1; k < nt; k++)
        started[k] = pthread_create(&th[k], NULL, job_run, &jobs[k]) == 0;
    job_run(&jobs[0]);
    for (int k = 1; k < nt; k++) {
        if (started[k])
            pthread_join(th[k], NULL);
        else
            job_run(&jobs[k]);
    }
    return nt;
}

/* Stored-unit range; for integer types also the key range. */
static int stored_range(const struct rtp_volume *v, double r[2], uint32_t key[2],
                        uint64_t *nonfinite, void (*progress)(void *, double), void *user,
                        volatile int *stop, struct rtp_diag *diag)
{
    static struct job jobs[MAX_THREADS];
    uint64_t n = rtp_volume_count(v);
    if (rtp_voxel_size(v->type) == 0)
        return rtp_diag_set(diag, RTP_EUNSUP, "%s: voxel type %d", v->source, (int)v->type);
    struct job t = {.v = v,
                    .kind = JOB_RANGE,
                    .klo = UINT32_MAX,
                    .khi = 0,
                    .flo = INFINITY,
                    .fhi = -INFINITY,
                    .stop = stop,
                    .progress = progress,
                    .user = user,
                    .p0 = 0,
                    .p1 = 0.5};
    int nt = run_jobs(&t, n, jobs);
    uint32_t klo = UINT32_MAX, khi = 0;
    float flo = INFINITY, fhi = -INFINITY;
    uint64_t bad = 0;
    for (int k = 0; k < nt; k++)
        if (jobs[k].faulted)
            return fault_error(v, &jobs[k], NULL, 0, diag);
    for (int k = 0; k < nt; k++) {
        if (jobs[k].stopped)
            return rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", v->source);
        klo = jobs[k].klo < klo ? jobs[k].klo : klo;
        khi = jobs[k].khi > khi ? jobs[k].khi : khi;
        flo = jobs[k].flo < flo ? jobs[k].flo : flo;
        fhi = jobs[k].fhi > fhi ? jobs[k].fhi : fhi;
        bad += jobs[k].bad;
    }
    if (nonfinite)
        *nonfinite = bad;
    if (v->type == RTP_VOXEL_F32) {
        if (!(flo <= fhi))
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: all %llu float voxels are NaN or "
                                "infinite",
                                v->source, (unsigned long long)n);
        r[0] = flo;
        r[1] = fhi;
        key[0] = key[1] = 0;
    } else {
        int32_t bias = key_bias(v->type);
        r[0] = (double)((int32_t)klo - bias);
        r[1] = (double)((int32_t)khi - bias);
        key[0] = klo;
        key[1] = khi;
    }
    return 0;
}

/* The data range (stored range r scaled by slope and inter) must be float:
 * the viewer's isovalue and the raycasters' value mapping are floats, and a
 * NIfTI scl_slope of 3e38 would otherwise surface frames later as "iso is
 * not finite". */
static int scaled_range(const struct rtp_volume *v, const double r[2], double out[2],
                        struct rtp_diag *diag)
{
    double a = v->slope * r[0] + v->inter, b = v->slope * r[1] + v->inter;
    out[0] = a < b ? a : b;
    out[1] = a < b ? b : a;
    if (fabs(a) <= FLT_MAX && fabs(b) <= FLT_MAX)
        return 0;
    return rtp_diag_set(diag, RTP_ERANGE,
                        "%s: scl_slope %g scl_inter %g scale the stored range %g..%g to "
                        "%g..%g, beyond a float's +-%g",
                        v->source, v->slope, v->inter, r[0], r[1], out[0], out[1], (double)FLT_MAX);
}

int rtp_volume_range(const struct rtp_volume *v, double range[2], uint64_t *nonfinite,
                     struct rtp_diag *diag)
{
    assert(v && range);
    uint32_t key[2] = {0, 0};
    double r[2] = {0, 0};
    int rc = stored_range(v, r, key, nonfinite, NULL, NULL, NULL, diag);
    if (rc)
        return rc;
    return scaled_range(v, r, range, diag);
}

enum rtp_voxel rtp_served_type(const struct rtp_volume *v, const struct rtp_serve_opts *opts)
{
    assert(v && opts);
    if (!opts->keep_type)
        return RTP_VOXEL_U8;
    switch (v->type) {
    case RTP_VOXEL_U8:
    case RTP_VOXEL_I8:
        return RTP_VOXEL_U8;
    case RTP_VOXEL_U16:
    case RTP_VOXEL_I16:
        return RTP_VOXEL_U16;
    default:
        return RTP_VOXEL_F32;
    }
}

int rtp_volume_serve(const struct rtp_volume *v, const struct rtp_serve_opts *opts, void *dst,
                     struct rtp_served *s, void (*progress)(void *user, double fraction),
                     void *user, volatile int *stop, struct rtp_diag *diag)
{
    assert(v && opts && dst && s);
    static struct job jobs[MAX_THREADS];
    double r[2] = {0, 0};
    uint32_t key[2] = {0, 0};
    memset(s, 0, sizeof *s);
    int rc = stored_range(v, r, key, &s->nonfinite, progress, user, stop, diag);
    if (rc)
        return rc;
    /* range in data units; the window arrives in data units too */
    rc = scaled_range(v, r, s->range, diag);
    if (rc)
        return rc;
    s->type = rtp_served_type(v, opts);
    s->bits = (uint8_t)(8 * rtp_voxel_size(s->type));
    bool quantize = !opts->keep_type;
    /* [wlo, whi]: the mapped interval, in data units (slope applied) */
    double wlo = opts->window ? opts->window_lo : s->range[0];
    double whi = opts->window ? opts->window_hi : s->range[1];
    if (quantize) {
        s->offset = wlo;
        s->scale = whi > wlo ? (whi - wlo) / 255.0 : 1.0;
    } else {
        s->scale = v->slope;
        s->offset = v->inter - v->slope * key_bias(v->type);
    }
    if (v->type != RTP_VOXEL_F32) {
        int32_t bias = key_bias(v->type);
        bool wide = rtp_voxel_size(v->type) == 2;
        uint32_t e0, e1;
        /* only keys in [key[0], key[1]] occur: fill just those */
        if (quantize) {
            for (uint32_t k = key[0]; k <= key[1]; k++) {
                double d = v->slope * (double)((int32_t)k - bias) + v->inter;
                lut_q8[k] = quant(d, wlo, whi);
            }
            /* served is monotonic in the key: extremes at the ends */
            e0 = lut_q8[key[0]];
            e1 = lut_q8[key[1]];
        } else {
            e0 = key[0];
            e1 = key[1];
        }
        s->hist_lo = e0 < e1 ? e0 : e1;
        s->hist_hi = e0 < e1 ? e1 : e0;
        if (!quantize && wide)
            for (uint32_t k = key[0]; k <= key[1]; k++)
                lut_bin[k] = (uint8_t)ibin(k, (uint32_t)s->hist_lo, (uint32_t)s->hist_hi);
    } else {
        double e0 = r[0], e1 = r[1];
        if (quantize) {
            e0 = quant(v->slope * r[0] + v->inter, wlo, whi);
            e1 = quant(v->slope * r[1] + v->inter, wlo, whi);
        }
        s->hist_lo = e0 < e1 ? e0 : e1;
        s->hist_hi = e0 < e1 ? e1 : e0;
    }
    struct job t = {.v = v,
                    .kind = JOB_CONVERT,
                    .dst = dst,
                    .quantize = quantize,
                    .wlo = wlo,
                    .whi = whi,
                    .hlo = s->hist_lo,
                    .hhi = s->hist_hi,
                    .stop = stop,
                    .progress = progress,
                    .user = user,
                    .p0 = 0.5,
                    .p1 = 1,
                    .release = opts->release_source && v->nbytes >= RELEASE_MIN};
    int nt = run_jobs(&t, rtp_volume_count(v), jobs);
    uint64_t acc[RTP_LOADER_HIST_BINS] = {0};
    /* 8-bit served values were counted per value: fold them into bins */
    bool per_value = s->type == RTP_VOXEL_U8;
    for (int k = 0; k < nt; k++)
        if (jobs[k].faulted)
            return fault_error(v, &jobs[k], dst, rtp_volume_count(v) * rtp_voxel_size(s->type),
                               diag);
    for (int k = 0; k < nt; k++) {
        if (jobs[k].stopped)
            return rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", v->source);
        for (uint32_t i = 0; i < RTP_LOADER_HIST_BINS; i++)
            acc[per_value ? ibin(i, (uint32_t)s->hist_lo, (uint32_t)s->hist_hi) : i] +=
                jobs[k].hist[i];
    }
    for (int i = 0; i < RTP_LOADER_HIST_BINS; i++)
        s->hist[i] = acc[i] > UINT32_MAX ? UINT32_MAX : (uint32_t)acc[i];
    return 0;
}
