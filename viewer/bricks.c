/* viewer/bricks: object space's balanced brick split, pure. A kd tree of
 * the region whose cuts lie along the recent views (the axis whose cut
 * plane the views see least of) and divide a cost map of the volume in the
 * ranks' ratio; the map learns where a frame's cost lies from the hits of
 * its picture, scaled brick by brick to what each rank measured. */
#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "viewer/driver.h"

enum { VB = RTP_DRIVER_VMAP_BINS };

/* A cut chosen afresh (its last plane off its share) keeps the last
 * split's axis unless another one's plane is seen this much less
 * (projected area x view weight): a flip makes every rank below the cut
 * fetch a new brick, and near ties are common (the 256x256x128 head
 * phantom from the default view, RTP_VIEW_DIR: the planes across x and
 * across z are seen exactly alike). */
#define AXIS_KEEP 0.7

/* A cut stays where it was while neither side's predicted cost is more
 * than this over its share: moving it costs both sides a new brick (big
 * bricks keep their planes anyway, BIG_VOXELS), and the same rank's cpu_ms
 * varies by 5-10 % from frame to frame on shared cores. At 15 % the head's
 * orbit at 4 ranks settled with one side 9.4 % over its share for good
 * (ranks of 14.4 and 18.4 ms beside each other), the MRI brain's 14 %. At
 * 6 %, -r 4 -t object, 512^2, 16 frames: busiest rank 39.8 -> 35.4 ms a
 * frame on the MRI brain, 18.95 -> 18.77 on the head (2 runs each), 10
 * brick fetches, not 8; -r 8: head 13.7 -> 12.5 ms (19 fetches either
 * way), MRI 25.3 -> 25.6 (24 fetches, not 16). */
#define PLANE_TOL 0.06

/* After a plane moved, no plane moves for this many splits (one hold for
 * the whole split): with 2 frames in flight the next split is sized
 * before any frame of the new one is measured, and the MRI brain's root
 * plane at 4 ranks, moving on each split, swung between voxels 61 and 74
 * every frame (33 brick fetches in 16 frames); 8 ranks of the head with
 * each cut on its own hold fetched 30 bricks in 15 frames, and the
 * fetches' uploads and skip grids made W(8) 4.35. Within a split every
 * plane off its share may move: with one plane per split (the nearest
 * the root) 4 ranks needed 3 moves 3 splits apart, 9 of 16 frames
 * unbalanced; all at once, busiest/mean over the orbit went 1.22 -> 1.10
 * (MRI, 4 ranks), 1.45 -> 1.22 (head, 8), 1.58 -> 1.22 (MRI, 8), with 20
 * -> 16 brick fetches at 8 ranks. */
#define PLANE_HOLD 2

/* Bricks of more voxels than this (a 512^3 volume's at 4 ranks and fewer)
 * keep the axis and plane of the last split wherever the axis is still
 * allowed: a new one costs seconds to map, upload and classify (the 512^3
 * u16 head at -r 2: about 1 s of the first image's 1.47 s; 1024^3 at -r 4:
 * 518 MiB per rank), more than a better balance wins back in an orbit. */
#define BIG_VOXELS (16.0 * 1024 * 1024)

/* Planes scored within this of the least count as tied. */
#define TIE 0.05

/* A cut's plane follows the cost map only across an axis that every
 * recent view looks across (|d_axis| at most this for all of them): along
 * a view, which side costs more turns with the view (front and back trade
 * places on an orbit), and moving the plane after it makes both sides fetch
 * a new brick every frame (the 256x256x128 head, 4 ranks, a 16-frame orbit:
 * 40 brick fetches, each 30-80 ms of the rank's CPU). Elsewhere the plane
 * halves the voxels. */
#define ACROSS 0.5

/* Slabs thinner than this (voxels) only where nothing else fits: each
 * brick also holds ghost voxels on both sides (ceil(step) + 2). (Without
 * view weights the longest axis is cut, as rtp_driver_bricks does, and no
 * brick gets that thin before the region runs out.) */
#define MIN_THICK 8u

/* The voxel range [lo, hi) of the volume along one axis that bin i covers,
 * as a real interval. */
static void bin_range(uint32_t vsize, uint32_t i, double *lo, double *hi)
{
    *lo = (double)vsize * i / VB;
    *hi = (double)vsize * (i + 1) / VB;
}

/* The share of bin i (along an axis of vsize voxels) inside [a, b). */
static double bin_share(uint32_t vsize, uint32_t i, double a, double b)
{
    double lo, hi;
    bin_range(vsize, i, &lo, &hi);
    double l = a > lo ? a : lo, h = b < hi ? b : hi;
    return h > l ? (h - l) / (hi - lo) : 0;
}

/* The first and one-past-last bins overlapping [a, b) voxels. */
static void bin_span(uint32_t vsize, double a, double b, uint32_t *i0, uint32_t *i1)
{
    double s = (double)VB / vsize;
    long l = (long)floor(a * s), h = (long)ceil(b * s);
    *i0 = l < 0 ? 0 : l > VB ? VB : (uint32_t)l;
    *i1 = h < 0 ? 0 : h > VB ? VB : (uint32_t)h;
}

/* The map's cost inside box o/s (voxels), bins uniform inside. */
static double box_cost(const float *map, const uint32_t vs[3], const double o[3], const double s[3])
{
    uint32_t i0[3], i1[3];
    for (int a = 0; a < 3; a++)
        bin_span(vs[a], o[a], o[a] + s[a], &i0[a], &i1[a]);
    double sum = 0;
    for (uint32_t k = i0[2]; k < i1[2]; k++) {
        double wk = bin_share(vs[2], k, o[2], o[2] + s[2]);
        for (uint32_t j = i0[1]; j < i1[1]; j++) {
            double wj = wk * bin_share(vs[1], j, o[1], o[1] + s[1]);
            for (uint32_t i = i0[0]; i < i1[0]; i++)
                sum += map[((size_t)k * VB + j) * VB + i] * wj *
                       bin_share(vs[0], i, o[0], o[0] + s[0]);
        }
    }
    return sum;
}

struct bkd {
    const float *sp, *view, *map;
    const uint32_t *vs;
    const struct rtp_driver_bcut *prev;
    struct rtp_assign *out;
    struct rtp_driver_bcut *cuts;
    uint32_t nout, ncut;
    bool hold; /* some cut of prev moved in the last PLANE_HOLD splits */
};

/* The plane's projected area as the views see it: the box's cross-section
 * across axis a (world units) times the largest |d_a| of the view directions;
 * with uniform weights the least is the longest axis. */
static double plane_score(const struct bkd *c, const uint32_t s[3], int a)
{
    double area = 1;
    for (int b = 0; b < 3; b++)
        if (b != a)
            area *= s[b] * (double)c->sp[b];
    return area * (c->view ? c->view[a] : 1.0);
}

/* The cost of box o/s with the slab [o_a, x) along axis a, as a fraction
 * of the whole box's (0 without a map). */
static double left_share(const struct bkd *c, const uint32_t o[3], const uint32_t s[3], int a,
                         double x, double total)
{
    double bo[3] = {o[0], o[1], o[2]}, bs[3] = {s[0], s[1], s[2]};
    bs[a] = x - o[a];
    return total > 0 ? box_cost(c->map, c->vs, bo, bs) / total : 0;
}

/* Where along axis a the map's cost of box o/s reaches share t, by
 * bisection on the voxel planes (the cost is monotone in the plane). */
static uint32_t plane_at(const struct bkd *c, const uint32_t o[3], const uint32_t s[3], int a,
                         double t, double total)
{
    uint32_t lo = o[a], hi = o[a] + s[a];
    while (hi - lo > 1) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (left_share(c, o, s, a, mid, total) < t)
            lo = mid;
        else
            hi = mid;
    }
    double fl = left_share(c, o, s, a, lo, total), fh = left_share(c, o, s, a, hi, total);
    return t - fl <= fh - t ? lo : hi;
}

/* Whether a cut with the share f of its box's cost on the low side, for
 * the share `share` wanted there, leaves neither side PLANE_TOL over. */
static bool fits_share(double f, double share)
{
    return f <= share * (1 + PLANE_TOL) && 1 - f <= (1 - share) * (1 + PLANE_TOL);
}

/* The planes [*pmin, *pmax] a cut of box o/s across axis ax may take
 * with nl of its n bricks on the low side: each side keeps MIN_THICK
 * (thick) per brick where the box is that long, so its own cuts can stay
 * across the same axis (a plane moved by the cost left 5 ranks of the
 * 64^3 head a 2-brick side 15 voxels thick, cut along the view:
 * tests/pipeline/balance.sh); else thick, else a voxel (the sides' cuts
 * may go along other axes). False where no plane fits. */
static bool cut_range(const uint32_t o[3], const uint32_t s[3], uint32_t n, uint32_t nl,
                      uint32_t thick, int ax, uint32_t *pmin, uint32_t *pmax)
{
    uint32_t ml = 1, mr = 1;
    if (s[ax] >= n * thick) {
        ml = nl * thick;
        mr = (n - nl) * thick;
    } else if (s[ax] >= 2 * thick) {
        ml = mr = thick;
    }
    *pmin = o[ax] + ml;
    *pmax = o[ax] + s[ax] - mr;
    return *pmin <= *pmax;
}

static int bkd_split(struct bkd *c, const uint32_t o[3], const uint32_t s[3], uint32_t n,
                     bool use_prev, struct rtp_diag *diag)
{
    if (n == 1) {
        struct rtp_assign *a = &c->out[c->nout];
        memset(a, 0, sizeof *a);
        a->rank = c->nout++;
        for (int i = 0; i < 3; i++) {
            a->box[i] = o[i];
            a->box[3 + i] = s[i];
        }
        return 0;
    }
    uint32_t node = c->ncut++, nl = n / 2;
    /* the axes a cut may take: both sides at least MIN_THICK thick, or,
     * where no axis is that long, any with a voxel per brick */
    uint32_t thick = c->view ? MIN_THICK : 1;
    bool big = (double)s[0] * s[1] * s[2] / n > BIG_VOXELS;
    const struct rtp_driver_bcut *pv = c->prev && use_prev ? &c->prev[node] : NULL;
    int ax = -1;
    double best = INFINITY;
    /* ok: the axes this cut may take; fit: those its size allows, before
     * the views narrow ok (a kept cut needs only that) */
    bool ok[3], fit[3] = {false, false, false};
    if (!c->view) {
        /* rtp_driver_bricks' axis: the longest (world), the lowest on a tie */
        for (int a = 0; a < 3; a++)
            if (s[a] * (double)c->sp[a] > best * (1 + 1e-9) || ax < 0) {
                best = s[a] * (double)c->sp[a];
                ax = a;
            }
    } else {
        bool any = false;
        for (int a = 0; a < 3; a++)
            any |= ok[a] = s[a] >= 2 * thick && s[a] >= n;
        for (int a = 0; a < 3 && !any; a++)
            any |= ok[a] = s[a] >= 2;
        memcpy(fit, ok, sizeof fit);
        if (!any)
            return rtp_diag_set(diag, RTP_EINVAL, "region %ux%ux%u is too small for %u bricks",
                                s[0], s[1], s[2], n);
        /* an axis that every recent view looks across first: its plane can
         * follow the cost and stays put while the view turns */
        bool across[3], any_across = false;
        for (int a = 0; a < 3; a++)
            any_across |= across[a] = ok[a] && c->view[a] <= ACROSS;
        for (int a = 0; a < 3 && any_across; a++)
            ok[a] = across[a];
        /* within TIE of the least, the axis the views look more across:
         * its plane stays across as the view turns (the 512^3 cube from
         * RTP_VIEW_DIR: x and z tie in its halves, and z is the orbit's) */
        for (int a = 0; a < 3; a++)
            if (ok[a] && plane_score(c, s, a) < best)
                best = plane_score(c, s, a);
        for (int a = 0; a < 3; a++)
            if (ok[a] && plane_score(c, s, a) <= best * (1 + TIE) &&
                (ax < 0 || c->view[a] < c->view[ax]))
                ax = a;
        best = plane_score(c, s, ax);
        if (pv && pv->axis < 3 && pv->axis != ax && ok[pv->axis] &&
            (big || best >= AXIS_KEEP * plane_score(c, s, pv->axis)))
            ax = pv->axis;
    }
    /* The last split's cut stays, axis and plane, while it still divides
     * the map's cost within PLANE_TOL (or planes hold, or the bricks are
     * big), even where the views now favour another axis or no longer
     * look across its own: a new axis or plane here makes every rank below
     * fetch a new brick, and a slow orbit (200 frames of 1.8 deg) turns the
     * favourite axis every few dozen frames. There, at 4 ranks: the head
     * 204 -> 142 fetches (3 runs each), busiest rank 19.3 -> 18.9 ms; the
     * MRI brain 146 -> 52 fetches, busiest/mean 1.115 -> 1.078 (2 runs).
     * Only a cut off its share is chosen afresh, with AXIS_KEEP. */
    double share = (double)nl / n, all = 0;
    if (c->map) {
        double bo[3] = {o[0], o[1], o[2]}, bs[3] = {s[0], s[1], s[2]};
        all = box_cost(c->map, c->vs, bo, bs);
    }
    uint32_t pmin, pmax, at;
    bool keep = pv && pv->axis < 3 && fit[pv->axis] && all > 0 &&
                cut_range(o, s, n, nl, thick, pv->axis, &pmin, &pmax) && pv->at >= pmin &&
                pv->at <= pmax &&
                (c->hold || big || fits_share(left_share(c, o, s, pv->axis, pv->at, all), share));
    if (keep)
        ax = pv->axis;
    cut_range(o, s, n, nl, thick, ax, &pmin, &pmax);
    /* the map places the plane only across an axis the views look across */
    double total = !c->view || c->view[ax] <= ACROSS ? all : 0;
    if (keep) {
        at = pv->at;
    } else if (total > 0) {
        at = plane_at(c, o, s, ax, share, total);
        if (pv && pv->axis == ax && pv->at >= pmin && pv->at <= pmax) {
            bool fits = fits_share(left_share(c, o, s, ax, pv->at, total), share);
            if (fits || big || c->hold || (at > pv->at ? at - pv->at : pv->at - at) < 2)
                at = pv->at;
        }
    } else {
        at = o[ax] + (uint32_t)llround((double)s[ax] * nl / n);
    }
    if (pmin > pmax || (!c->view && !c->map && (at <= o[ax] || at >= o[ax] + s[ax])))
        return rtp_diag_set(diag, RTP_EINVAL, "region %ux%ux%u is too small for %u bricks", s[0],
                            s[1], s[2], n);
    /* a new axis here re-cuts everything below: the last split's cuts
     * there were made in other boxes */
    use_prev = pv && pv->axis == ax;
    at = at < pmin ? pmin : at > pmax ? pmax : at;
    if (c->cuts) {
        c->cuts[node].at = at;
        c->cuts[node].axis = (uint8_t)ax;
        c->cuts[node].age =
            pv && pv->axis == ax && pv->at == at && pv->age < UINT16_MAX ? pv->age + 1 : 0;
    }
    uint32_t o2[3] = {o[0], o[1], o[2]}, s1[3] = {s[0], s[1], s[2]}, s2[3] = {s[0], s[1], s[2]};
    s1[ax] = at - o[ax];
    o2[ax] = at;
    s2[ax] = o[ax] + s[ax] - at;
    int rc = bkd_split(c, o, s1, nl, use_prev, diag);
    return rc ? rc : bkd_split(c, o2, s2, n - nl, use_prev, diag);
}

int rtp_driver_bricks_kd(uint32_t n, const uint32_t origin[3], const uint32_t size[3],
                         const float spacing[3], const uint32_t vsize[3], const float *map,
                         const float view[3], const struct rtp_driver_bcut *prev,
                         struct rtp_assign *out, struct rtp_driver_bcut *cuts,
                         struct rtp_diag *diag)
{
    assert(out && spacing && (!map || vsize));
    if (n < 1 || n > RTP_ASSIGN_MAX)
        return rtp_diag_set(diag, RTP_ERANGE, "%u bricks: want 1..%u", n, RTP_ASSIGN_MAX);
    if ((uint64_t)size[0] * size[1] * size[2] < n)
        return rtp_diag_set(diag, RTP_EINVAL, "region %ux%ux%u is too small for %u bricks", size[0],
                            size[1], size[2], n);
    float *fm = NULL;
    if (map) {
        /* The floor: a bin measured at 0 ms still has rays marching
         * through it (2 % of the mean, as the screen kd's); a map of zeros
         * is no measurement. */
        double total = 0;
        for (size_t i = 0; i < (size_t)VB * VB * VB; i++)
            total += isfinite(map[i]) && map[i] > 0 ? map[i] : 0;
        if (total > 0) {
            fm = malloc((size_t)VB * VB * VB * sizeof *fm);
            if (!fm)
                return rtp_diag_set(diag, RTP_ENOMEM, "no memory for the brick cost map");
            float fl = (float)(0.02 * total / ((double)VB * VB * VB));
            for (size_t i = 0; i < (size_t)VB * VB * VB; i++)
                fm[i] = isfinite(map[i]) && map[i] > fl ? map[i] : fl;
        }
    }
    struct bkd c = {.sp = spacing,
                    .view = view,
                    .map = fm,
                    .vs = vsize,
                    .prev = prev,
                    .out = out,
                    .cuts = cuts};
    for (uint32_t k = 0; prev && k + 1 < n; k++)
        c.hold |= prev[k].age < PLANE_HOLD;
    int rc = bkd_split(&c, origin, size, n, true, diag);
    free(fm);
    return rc;
}

int rtp_driver_vmap_update(float *map, const uint32_t vsize[3], const struct rtp_assign *bricks,
                           const float *cost, uint32_t n, struct rtp_diag *diag)
{
    assert(map && vsize && (!n || (bricks && cost)));
    for (uint32_t k = 0; k < n; k++) {
        const uint32_t *b = bricks[k].box;
        for (int a = 0; a < 3; a++)
            if (!b[3 + a] || b[a] > vsize[a] || b[3 + a] > vsize[a] - b[a])
                return rtp_diag_set(diag, RTP_EINVAL,
                                    "brick %u (rank %u) axis %d %u+%u: want a non-empty box "
                                    "inside the volume's %u voxels",
                                    k, bricks[k].rank, a, b[a], b[3 + a], vsize[a]);
    }
    /* each brick's bins are scaled so that their share inside it adds up
     * to its cost (spread evenly when the map predicted nothing there);
     * bins outside every brick keep their value */
    size_t nb = (size_t)VB * VB * VB;
    float *next = calloc(nb, sizeof *next), *cover = calloc(nb, sizeof *cover);
    if (!next || !cover) {
        free(next);
        free(cover);
        return rtp_diag_set(diag, RTP_ENOMEM, "no memory for the brick cost map");
    }
    for (uint32_t k = 0; k < n; k++) {
        const uint32_t *b = bricks[k].box;
        double o[3] = {b[0], b[1], b[2]}, s[3] = {b[3], b[4], b[5]};
        double pred = box_cost(map, vsize, o, s);
        double c = isfinite(cost[k]) && cost[k] > 0 ? cost[k] : 0;
        uint32_t i0[3], i1[3];
        double wsum = 0;
        for (int a = 0; a < 3; a++)
            bin_span(vsize[a], o[a], o[a] + s[a], &i0[a], &i1[a]);
        for (int pass = 0; pass < 2; pass++)
            for (uint32_t z = i0[2]; z < i1[2]; z++)
                for (uint32_t y = i0[1]; y < i1[1]; y++)
                    for (uint32_t x = i0[0]; x < i1[0]; x++) {
                        size_t i = ((size_t)z * VB + y) * VB + x;
                        double w = bin_share(vsize[0], x, o[0], o[0] + s[0]) *
                                   bin_share(vsize[1], y, o[1], o[1] + s[1]) *
                                   bin_share(vsize[2], z, o[2], o[2] + s[2]);
                        if (!pass) {
                            wsum += w;
                            continue;
                        }
                        cover[i] += (float)w;
                        next[i] += (float)(pred > 0 ? map[i] * w * c / pred : c * w / wsum);
                    }
    }
    for (size_t i = 0; i < nb; i++)
        map[i] = next[i] + map[i] * (cover[i] < 1 ? 1 - cover[i] : 0);
    free(next);
    free(cover);
    return 0;
}

void rtp_driver_vmap_model(const uint8_t *depth, const struct rtp_frame_req *req,
                           const float spacing[3], const uint32_t vsize[3], float hit_cost,
                           float *map)
{
    assert(depth && req && spacing && vsize && map);
    memset(map, 0, (size_t)VB * VB * VB * sizeof *map);
    double f[3], ra[3], ua[3];
    if (!rtp_driver_ray_basis(req, f, ra, ua))
        return;
    /* every stride-th pixel each way: about 64k rays of the picture */
    uint32_t stride = 1;
    while ((uint64_t)req->width * req->height / ((uint64_t)stride * stride) > 65536)
        stride++;
    for (uint32_t y = stride / 2; y < req->height; y += stride)
        for (uint32_t x = stride / 2; x < req->width; x += stride) {
            float t;
            memcpy(&t, depth + ((size_t)y * req->width + x) * 4, 4);
            if (!isfinite(t) || t < 0)
                continue;
            double nx = 2.0 * (x + 0.5) / req->width - 1, ny = 1 - 2.0 * (y + 0.5) / req->height;
            double d[3], dl = 0;
            for (int i = 0; i < 3; i++) {
                d[i] = f[i] + nx * ra[i] + ny * ua[i];
                dl += d[i] * d[i];
            }
            size_t idx = 0;
            bool in = true;
            for (int i = 2; i >= 0; i--) {
                double v = (req->eye[i] + t * d[i] / sqrt(dl)) / spacing[i];
                long b = (long)floor(v * VB / vsize[i]);
                in = in && b >= 0 && b < VB;
                idx = idx * VB + (size_t)(b < 0 ? 0 : b >= VB ? VB - 1 : b);
            }
            if (in)
                map[idx] += hit_cost;
        }
}
