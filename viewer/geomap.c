/* viewer/geomap: the screen-space cost maps of a view from its geometry,
 * pure. Rays through each bin of the image meet the region's box, and
 * maybe a block the surface may pass through; what a pixel costs follows
 * from which: from the box alone (rtp_driver_map_prior) or with the
 * loader's coarse max grid (rtp_driver_map_geo in viewer/driver.h). */
#include <assert.h>
#include <math.h>

#include "viewer/driver.h"

/* req's region box in world units (voxels times spacing). */
static void region_box(const struct rtp_frame_req *req, const float spacing[3], double lo[3],
                       double hi[3])
{
    for (int i = 0; i < 3; i++) {
        lo[i] = (double)req->region_origin[i] * spacing[i];
        hi[i] = ((double)req->region_origin[i] + req->region_size[i]) * spacing[i];
    }
}

/* Where the ray eye + t d, t >= 0, lies in the box lo..hi: [*t0, *t1),
 * false where it misses (a direction under 1e-30 along an axis counts as
 * parallel to it). */
static bool clip_ray(const double eye[3], const double d[3], const double lo[3], const double hi[3],
                     double *t0, double *t1)
{
    double a = 0, b = INFINITY;
    for (int i = 0; i < 3; i++) {
        if (fabs(d[i]) < 1e-30) {
            if (eye[i] < lo[i] || eye[i] > hi[i])
                return false;
            continue;
        }
        double ta = (lo[i] - eye[i]) / d[i], tb = (hi[i] - eye[i]) / d[i];
        a = fmax(a, fmin(ta, tb));
        b = fmin(b, fmax(ta, tb));
    }
    *t0 = a;
    *t1 = b;
    return b > a;
}

/* Whether the ray eye + t dir, t in [t0, t1), meets a block of g whose max
 * is at or above thr: a 3-D DDA over the blocks (world size block x
 * spacing per axis) from the ray's point at t0, which lies in the volume. */
static bool meets_active(const struct rtp_driver_grid *g, const float spacing[3],
                         const double eye[3], const double dir[3], double t0, double t1, float thr)
{
    long c[3], step[3];
    double tmax[3], tdel[3];
    for (int i = 0; i < 3; i++) {
        double bw = (double)g->block * spacing[i];
        /* a hair inside: a ray entering at a block boundary starts in the
         * block past it */
        double p = eye[i] + (t0 + 1e-6 * (t1 - t0)) * dir[i];
        long ci = (long)floor(p / bw);
        if (ci < 0)
            ci = 0;
        if (ci >= (long)g->dims[i])
            ci = (long)g->dims[i] - 1;
        c[i] = ci;
        if (dir[i] > 0) {
            step[i] = 1;
            tmax[i] = ((double)(ci + 1) * bw - eye[i]) / dir[i];
            tdel[i] = bw / dir[i];
        } else if (dir[i] < 0) {
            step[i] = -1;
            tmax[i] = ((double)ci * bw - eye[i]) / dir[i];
            tdel[i] = -bw / dir[i];
        } else {
            step[i] = 0;
            tmax[i] = tdel[i] = INFINITY;
        }
    }
    double t = t0;
    while (t < t1) {
        size_t b = ((size_t)c[2] * g->dims[1] + (size_t)c[1]) * g->dims[0] + (size_t)c[0];
        if (g->maxs[b] >= thr)
            return true;
        int a = tmax[0] < tmax[1] ? (tmax[0] < tmax[2] ? 0 : 2) : (tmax[1] < tmax[2] ? 1 : 2);
        t = tmax[a];
        c[a] += step[a];
        if (c[a] < 0 || c[a] >= (long)g->dims[a])
            return false;
        tmax[a] += tdel[a];
    }
    return false;
}

/* The cost of the ray of ndc (nx, ny): RTP_DRIVER_GEO_PX, plus
 * RTP_DRIVER_GEO_BOX where it meets the box [lo, hi], plus
 * RTP_DRIVER_GEO_ACTIVE where inside it it meets an active block. */
static float ray_cost(const struct rtp_driver_grid *g, const float spacing[3], const double eye[3],
                      const double f[3], const double ra[3], const double ua[3], const double lo[3],
                      const double hi[3], double nx, double ny, float thr)
{
    double d[3], t0, t1;
    for (int i = 0; i < 3; i++)
        d[i] = f[i] + nx * ra[i] + ny * ua[i];
    if (!clip_ray(eye, d, lo, hi, &t0, &t1))
        return RTP_DRIVER_GEO_PX;
    if (!meets_active(g, spacing, eye, d, t0, t1, thr))
        return RTP_DRIVER_GEO_PX + RTP_DRIVER_GEO_BOX;
    return RTP_DRIVER_GEO_PX + RTP_DRIVER_GEO_BOX + RTP_DRIVER_GEO_ACTIVE;
}

void rtp_driver_map_prior(const struct rtp_frame_req *req, const float spacing[3], float hit_cost,
                          float *map)
{
    enum { B = RTP_DRIVER_MAP_BINS };
    assert(req && spacing && map);
    double f[3], ra[3], ua[3], lo[3], hi[3], eye[3];
    float px = (float)((double)req->width * req->height / (B * B));
    bool inside = true;
    region_box(req, spacing, lo, hi);
    for (int i = 0; i < 3; i++) {
        eye[i] = req->eye[i];
        inside = inside && eye[i] >= lo[i] && eye[i] <= hi[i];
    }
    for (size_t i = 0; i < (size_t)B * B; i++)
        map[i] = px;
    if (inside || !rtp_driver_ray_basis(req, f, ra, ua))
        return;
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t k = 0; k < B; k++) {
            double nx = 2.0 * (k + 0.5) / B - 1, ny = 1 - 2.0 * (j + 0.5) / B, d[3], t0, t1;
            for (int i = 0; i < 3; i++)
                d[i] = f[i] + nx * ra[i] + ny * ua[i];
            if (clip_ray(eye, d, lo, hi, &t0, &t1))
                map[j * B + k] = px * hit_cost;
        }
}

bool rtp_driver_map_geo(const struct rtp_frame_req *req, const float spacing[3],
                        const struct rtp_driver_grid *g, float thr, float *map)
{
    enum { B = RTP_DRIVER_MAP_BINS, C = RTP_DRIVER_MAP_BINS + 1 };
    assert(req && spacing && g && map);
    double f[3], ra[3], ua[3], lo[3], hi[3], eye[3];
    if (!g->maxs || !g->block || !g->dims[0] || !g->dims[1] || !g->dims[2] || !isfinite(thr) ||
        !rtp_driver_ray_basis(req, f, ra, ua))
        return false;
    region_box(req, spacing, lo, hi);
    for (int i = 0; i < 3; i++)
        eye[i] = req->eye[i];
    /* the rays through the bins' corners, each shared by up to 4 bins */
    static_assert(C * C * sizeof(float) <= 20000, "the corners are kept on the stack");
    float corner[C * C];
    for (uint32_t j = 0; j < C; j++)
        for (uint32_t k = 0; k < C; k++)
            corner[j * C + k] =
                ray_cost(g, spacing, eye, f, ra, ua, lo, hi, 2.0 * k / B - 1, 1 - 2.0 * j / B, thr);
    /* a bin whose corners agree costs theirs a pixel; one on an edge (of
     * the box or of the active blocks) the mean of 2 x 2 rays inside it */
    double px = (double)req->width * req->height / ((double)B * B);
    for (uint32_t j = 0; j < B; j++)
        for (uint32_t k = 0; k < B; k++) {
            const float *c = corner + j * C + k;
            double v = c[0];
            if (c[1] != c[0] || c[C] != c[0] || c[C + 1] != c[0]) {
                v = 0;
                for (uint32_t s = 0; s < 4; s++)
                    v += ray_cost(g, spacing, eye, f, ra, ua, lo, hi,
                                  2.0 * (k + 0.25 + 0.5 * (s & 1)) / B - 1,
                                  1 - 2.0 * (j + 0.25 + 0.5 * (s >> 1)) / B, thr);
                v /= 4;
            }
            map[j * B + k] = (float)(px * v);
        }
    return true;
}
