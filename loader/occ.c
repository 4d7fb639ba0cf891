/* loader/occ: the coarse min and max grids of the whole served volume that
 * OCC_GRID carries (docs/PROTOCOL.md): per block of B voxels the min and
 * the max over the block widened by the cubic filter's support, so a
 * raycaster can prove that a ray has crossed the isovalue before it reaches
 * a brick behind (mins), and the driver can tell the blocks a ray may hit
 * the surface in before it is rendered (maxes). */
#include <assert.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "loader/loader.h"

void rtp_occ_free(struct rtp_occ *o)
{
    if (!o)
        return;
    free(o->mins_le);
    free(o->maxs_le);
    memset(o, 0, sizeof *o);
}

uint32_t rtp_occ_block_for(const uint32_t sizes[3])
{
    uint32_t m = sizes[0] > sizes[1] ? sizes[0] : sizes[1];
    m = m > sizes[2] ? m : sizes[2];
    uint32_t b = (m + RTP_OCC_TARGET_DIM - 1) / RTP_OCC_TARGET_DIM;
    return b < RTP_OCC_BLOCK_MIN ? RTP_OCC_BLOCK_MIN : b;
}

/* The voxels block b's min covers along an axis of n: [b B - 2, (b+1) B + 1]
 * clamped, the raycaster's skip grid's (raycaster/skip.c): a point of the
 * closed block has its cubic support there. */
static inline uint32_t lo_of(uint32_t b, uint32_t B)
{
    return b * B >= 2 ? b * B - 2 : 0;
}

static inline uint32_t hi_of(uint32_t b, uint32_t B, uint32_t n)
{
    uint64_t h = (uint64_t)(b + 1) * B + 1;
    return h < n - 1 ? (uint32_t)h : n - 1;
}

/* One slice's block minima and maxima (x and y reduced) in the voxels'
 * own type: the rows of each block row's widened y range are min'ed and
 * max'ed element-wise into two rows (whole rows vectorize: pminuw, pmaxuw
 * and friends), then those rows per widened x range. Each voxel is read
 * (B + 3) / B times. */
#define SLICE_MINMAX(NAME, T)                                                                      \
    static void NAME(const uint8_t *slice, size_t sy, uint32_t nx, uint32_t ny, uint32_t B,        \
                     uint32_t gx, uint32_t gy, void *scratch, float *out_min, float *out_max)      \
    {                                                                                              \
        T *r = scratch; /* NOLINT(bugprone-macro-parentheses): T is a type */                      \
        T *q = r + nx;  /* NOLINT(bugprone-macro-parentheses) */                                   \
        for (uint32_t by = 0; by < gy; by++) {                                                     \
            uint32_t a = lo_of(by, B), e = hi_of(by, B, ny);                                       \
            memcpy(r, slice + a * sy, nx * sizeof(T));                                             \
            memcpy(q, slice + a * sy, nx * sizeof(T));                                             \
            for (uint32_t y = a + 1; y <= e; y++) {                                                \
                const T *v = (const T *)(const void *)(slice + y * sy);                            \
                for (uint32_t x = 0; x < nx; x++) {                                                \
                    r[x] = v[x] < r[x] ? v[x] : r[x];                                              \
                    q[x] = v[x] > q[x] ? v[x] : q[x];                                              \
                }                                                                                  \
            }                                                                                      \
            for (uint32_t bx = 0; bx < gx; bx++) {                                                 \
                uint32_t xa = lo_of(bx, B), xe = hi_of(bx, B, nx);                                 \
                T m = r[xa], M = q[xa];                                                            \
                for (uint32_t x = xa + 1; x <= xe; x++) {                                          \
                    m = r[x] < m ? r[x] : m;                                                       \
                    M = q[x] > M ? q[x] : M;                                                       \
                }                                                                                  \
                out_min[(size_t)by * gx + bx] = (float)m;                                          \
                out_max[(size_t)by * gx + bx] = (float)M;                                          \
            }                                                                                      \
        }                                                                                          \
    }
SLICE_MINMAX(slice_u8, uint8_t)
SLICE_MINMAX(slice_i8, int8_t)
SLICE_MINMAX(slice_u16, uint16_t)
SLICE_MINMAX(slice_i16, int16_t)
SLICE_MINMAX(slice_f32, float)
#undef SLICE_MINMAX

typedef void slice_fn(const uint8_t *, size_t, uint32_t, uint32_t, uint32_t, uint32_t, uint32_t,
                      void *, float *, float *);

struct occ_job {
    const uint8_t *vox;
    size_t vs;
    slice_fn *fn;
    float *slice_min, *slice_max; /* sizes[2] x dims[1] x dims[0]: x and y reduced */
    uint32_t sizes[3], B, dims[3];
    uint32_t z0, z1; /* the slices this job reduces */
    int fail;
};

static void *occ_run(void *arg)
{
    struct occ_job *j = arg;
    uint32_t nx = j->sizes[0], ny = j->sizes[1], gx = j->dims[0], gy = j->dims[1];
    void *scratch = malloc(2 * (size_t)nx * j->vs);
    if (!scratch) {
        j->fail = RTP_ENOMEM;
        return NULL;
    }
    size_t sy = (size_t)nx * j->vs, sz = sy * ny;
    for (uint32_t z = j->z0; z < j->z1; z++)
        j->fn(j->vox + z * sz, sy, nx, ny, j->B, gx, gy, scratch,
              j->slice_min + (size_t)z * gy * gx, j->slice_max + (size_t)z * gy * gx);
    free(scratch);
    return NULL;
}

#define OCC_THREADS_MAX 16

/* v as the wire's little-endian f32 at d */
static void put_le(uint8_t *d, float v)
{
    uint32_t bits;
    memcpy(&bits, &v, 4);
    d[0] = (uint8_t)bits;
    d[1] = (uint8_t)(bits >> 8);
    d[2] = (uint8_t)(bits >> 16);
    d[3] = (uint8_t)(bits >> 24);
}

int rtp_occ_build(struct rtp_occ *o, const uint8_t *voxels, enum rtp_voxel type,
                  const uint32_t sizes[3], uint32_t block, int threads, struct rtp_diag *diag)
{
    assert(o && voxels && sizes && block > 0 && block <= RTP_OCC_BLOCK_MAX);
    uint64_t t0 = rtp_now_us();
    struct occ_job jobs[OCC_THREADS_MAX];
    pthread_t th[OCC_THREADS_MAX];
    float *slice_min = NULL, *slice_max = NULL;
    int rc = 0, started = 0;
    rtp_occ_free(o);
    o->block = block;
    uint64_t n = 1;
    for (int a = 0; a < 3; a++) {
        o->dims[a] = (sizes[a] + block - 1) / block;
        n *= o->dims[a];
    }
    if (n > RTP_OCC_CELLS_MAX)
        return rtp_diag_set(diag, RTP_ERANGE, "occlusion grid: %llu blocks of %u, at most %u",
                            (unsigned long long)n, (unsigned)block, (unsigned)RTP_OCC_CELLS_MAX);
    slice_fn *fn = NULL;
    switch (type) {
    case RTP_VOXEL_U8:
        fn = slice_u8;
        break;
    case RTP_VOXEL_I8:
        fn = slice_i8;
        break;
    case RTP_VOXEL_U16:
        fn = slice_u16;
        break;
    case RTP_VOXEL_I16:
        fn = slice_i16;
        break;
    case RTP_VOXEL_F32:
        fn = slice_f32;
        break;
    default:
        return rtp_diag_set(diag, RTP_EUNSUP, "occlusion grid: voxel type %u", (unsigned)type);
    }
    uint32_t gx = o->dims[0], gy = o->dims[1], gz = o->dims[2];
    /* calloc: every element is written by a job, which the analyzer
     * cannot see through the threads */
    slice_min = calloc((size_t)sizes[2] * gy * gx, sizeof *slice_min);
    slice_max = calloc((size_t)sizes[2] * gy * gx, sizeof *slice_max);
    o->mins_le = malloc((size_t)n * 4);
    o->maxs_le = malloc((size_t)n * 4);
    if (!slice_min || !slice_max || !o->mins_le || !o->maxs_le) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "occlusion grid: out of memory");
        goto out_free;
    }
    if (threads <= 0) {
        long nc = sysconf(_SC_NPROCESSORS_ONLN);
        threads = nc > 0 ? (int)nc : 1;
    }
    if (threads > OCC_THREADS_MAX)
        threads = OCC_THREADS_MAX;
    if ((uint32_t)threads > sizes[2])
        threads = (int)sizes[2];
    for (int t = 0; t < threads; t++) {
        jobs[t] = (struct occ_job){
            .vox = voxels,
            .vs = rtp_voxel_size(type),
            .fn = fn,
            .sizes = {sizes[0], sizes[1], sizes[2]},
            .B = block,
            .dims = {gx, gy, gz},
            .z0 = (uint32_t)((uint64_t)sizes[2] * t / threads),
            .z1 = (uint32_t)((uint64_t)sizes[2] * (t + 1) / threads),
            .slice_min = slice_min,
            .slice_max = slice_max,
        };
        if (t == 0 || pthread_create(&th[t], NULL, occ_run, &jobs[t]) != 0)
            continue; /* job 0, and any that cannot start, run here */
        started |= 1 << t;
    }
    for (int t = 0; t < threads; t++)
        if (!(started & 1 << t))
            occ_run(&jobs[t]);
    for (int t = 0; t < threads; t++) {
        if (started & 1 << t)
            pthread_join(th[t], NULL);
        if (jobs[t].fail)
            rc = jobs[t].fail;
    }
    if (rc) {
        rtp_diag_set(diag, rc, "occlusion grid: out of memory");
        goto out_free;
    }
    /* along z, into the wire's little-endian floats */
    size_t plane = (size_t)gy * gx;
    for (uint32_t bz = 0; bz < gz; bz++) {
        uint32_t a = lo_of(bz, block), e = hi_of(bz, block, sizes[2]);
        for (size_t i = 0; i < plane; i++) {
            float m = slice_min[a * plane + i], M = slice_max[a * plane + i];
            for (uint32_t z = a + 1; z <= e; z++) {
                float v = slice_min[z * plane + i], V = slice_max[z * plane + i];
                m = v < m ? v : m;
                M = V > M ? V : M;
            }
            put_le(o->mins_le + 4 * (bz * plane + i), m);
            put_le(o->maxs_le + 4 * (bz * plane + i), M);
        }
    }
    o->ms = (double)(rtp_now_us() - t0) / 1000.0;
    free(slice_min);
    free(slice_max);
    return 0;
out_free:
    free(slice_min);
    free(slice_max);
    rtp_occ_free(o);
    return rc;
}

void rtp_loader_occ(const struct rtp_loader_state *st, const struct rtp_occ_req *req, bool max,
                    struct rtp_msg *reply)
{
    assert(st && req && reply);
    memset(reply, 0, sizeof *reply);
    if (!st->occ || !st->occ->mins_le || !st->occ->maxs_le) {
        reply->type = RTP_MSG_ERROR;
        reply->u.error.code = RTP_EUNSUP;
        reply->u.error.role = RTP_ROLE_LOADER;
        snprintf(reply->u.error.text, sizeof reply->u.error.text,
                 "%s %u: this loader has no occlusion grid", max ? "OCC_MAX_REQ" : "OCC_REQ",
                 (unsigned)req->req_id);
        return;
    }
    reply->type = RTP_MSG_OCC_GRID;
    struct rtp_occ_grid *g = &reply->u.occ_grid;
    g->req_id = req->req_id;
    g->generation = st->generation;
    memcpy(g->sizes, st->info.sizes, sizeof g->sizes);
    g->block = st->occ->block;
    memcpy(g->dims, st->occ->dims, sizeof g->dims);
    /* the served values' largest magnitude, from the data range */
    double a0 = fabs((st->info.range[0] - st->info.offset) / st->info.scale);
    double a1 = fabs((st->info.range[1] - st->info.offset) / st->info.scale);
    g->absmax = (float)(a0 > a1 ? a0 : a1);
    if (!isfinite(g->absmax))
        g->absmax = 0.0f;
    g->values = max ? st->occ->maxs_le : st->occ->mins_le;
}
