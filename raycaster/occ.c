/* raycaster/occ: occlusion culling in object space (raycaster/README.md,
 * "Occlusion"): the loader's coarse min grid of the whole volume, its
 * blocks wholly above the frame's isovalue, and the pass that rasterizes
 * their exposed faces (inset) in front of the brick into a per-pixel far
 * limit, so a rear brick marches no ray whose hit would lose the depth test. */
#include <assert.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/render_int.h"

/* The inset (voxels): a ray through the inset face passes through the
 * cube of half-width OCC_INSET around its crossing inside the block, a
 * chord of at least 2 x 0.6 steps, so it holds a sample; 0.1 voxel more
 * absorbs the rasterizer's snapping (1/256 pixel on llvmpipe, 0.01 voxel
 * for the head phantom at 128^2) */
static double occ_inset(float step)
{
    return 0.6 * step + 0.1;
}

void rtp_rc_set_occ(struct rtp_rc *rc, bool on)
{
    assert(rc);
    rc->no_occ = !on;
}

void rtp_rc_set_occ_count(struct rtp_rc *rc, bool on)
{
    assert(rc);
    rc->occ_count = on;
}

bool rtp_rc_occ_has(const struct rtp_rc *rc, uint64_t generation)
{
    assert(rc);
    return rc->occ_have && rc->occ_gen == generation;
}

int rtp_rc_occ_set(struct rtp_rc *rc, const struct rtp_occ_grid *g, struct rtp_diag *diag)
{
    assert(rc && g);
    rc->occ_have = false;
    rc->occ_key_valid = false;
    if (!rc->have_brick || memcmp(g->sizes, rc->vsizes, sizeof g->sizes) != 0)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "OCC_GRID: sizes %ux%ux%u, but the volume is %ux%ux%u", g->sizes[0],
                            g->sizes[1], g->sizes[2], rc->vsizes[0], rc->vsizes[1], rc->vsizes[2]);
    size_t n = (size_t)g->dims[0] * g->dims[1] * g->dims[2];
    if (rtp_grow((void **)&rc->occ_min, &rc->occ_min_cap, n * sizeof(float)) ||
        rtp_grow((void **)&rc->occ_above, &rc->occ_above_cap, n))
        return rtp_diag_set(diag, RTP_ENOMEM, "OCC_GRID: out of memory for %zu blocks", n);
    for (size_t i = 0; i < n; i++) {
        const uint8_t *p = g->values + 4 * i;
        uint32_t bits =
            (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
        memcpy(&rc->occ_min[i], &bits, 4);
    }
    rc->occ_block = g->block;
    memcpy(rc->occ_dims, g->dims, sizeof rc->occ_dims);
    memcpy(rc->occ_sizes, g->sizes, sizeof rc->occ_sizes);
    rc->occ_absmax = g->absmax;
    rc->occ_gen = g->generation;
    rc->occ_have = true;
    return 0;
}

void rtp_rc_occ_free(struct rtp_rc *rc)
{
    struct rtp_gl *gl = &rc->gl;
    if (rc->occ_prog.id)
        gl->DeleteProgram(rc->occ_prog.id);
    gl->DeleteTextures(1, &rc->occ_quad_tex);
    rtp_rc_dtarget_free(rc, &rc->occt);
    free(rc->occ_min);
    free(rc->occ_above);
    free(rc->occ_quads);
    free(rc->occ_vis);
    free(rc->occ_rb);
}

/* The blocks wholly above iso_tex inside the region (each clipped to it
 * and still thicker than the inset on both sides), then the faces of those
 * that may lie in front of the owned box towards a block that is not: a
 * block wholly beyond the box's far face on an axis where the eye is
 * before its near face (or inside the box) is met only after the ray
 * entered the box, and its faces cannot cull. */
static int build_faces(struct rtp_rc *rc, float iso_tex, const uint32_t region[6],
                       const uint32_t obox[6], const int side[3], double inset)
{
    size_t gx = rc->occ_dims[0], gy = rc->occ_dims[1], gz = rc->occ_dims[2], sz = gx * gy;
    uint32_t B = rc->occ_block;
    /* strictly above with a margin: the filters' weights sum to 1 only up
     * to rounding, which moves a sample by ulps of the largest value */
    double thr = (double)iso_tex + 1e-4 * (double)rc->occ_absmax * rc->norm;
    for (size_t z = 0, i = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++)
            for (size_t x = 0; x < gx; x++, i++) {
                size_t b[3] = {x, y, z};
                bool ok = (double)rc->occ_min[i] * rc->norm > thr;
                for (int a = 0; a < 3 && ok; a++) {
                    double lo = fmax((double)b[a] * B, region[a]);
                    double hi = fmin((double)(b[a] + 1) * B, (double)region[a] + region[3 + a]);
                    ok = hi - lo > 2.0 * inset + 0.01;
                }
                rc->occ_above[i] = ok;
            }
    struct rtp_rc_runs runs;
    rc->occ_nquads = 0;
    if (rtp_rc_runs_begin(rc, &runs, &rc->occ_quads, &rc->occ_quads_cap, rc->occ_dims))
        return RTP_ENOMEM;
    for (size_t z = 0, i = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++)
            for (size_t x = 0; x < gx; x++, i++) {
                if (!rc->occ_above[i])
                    continue;
                size_t b[3] = {x, y, z};
                bool skip = false, inside = true;
                for (int a = 0; a < 3; a++) {
                    uint64_t lo = (uint64_t)b[a] * B, hi = lo + B;
                    skip = skip || (side[a] <= 0 && lo >= (uint64_t)obox[a] + obox[3 + a]) ||
                           (side[a] > 0 && hi <= obox[a]);
                    inside = inside && lo >= obox[a] && hi <= (uint64_t)obox[a] + obox[3 + a];
                }
                if (skip || inside)
                    continue;
                const bool exposed[6] = {
                    x == 0 || !rc->occ_above[i - 1],  x + 1 == gx || !rc->occ_above[i + 1],
                    y == 0 || !rc->occ_above[i - gx], y + 1 == gy || !rc->occ_above[i + gx],
                    z == 0 || !rc->occ_above[i - sz], z + 1 == gz || !rc->occ_above[i + sz],
                };
                for (uint32_t f = 0; f < 6; f++)
                    if (exposed[f] && rtp_rc_runs_add(&runs, i, x, y, z, f))
                        return RTP_ENOMEM;
            }
    rc->occ_nquads = runs.n;
    return 0;
}

/* Whether the segment from e to p meets the closed box lo..hi (voxels). */
static bool seg_meets(const double e[3], const double p[3], const double lo[3], const double hi[3])
{
    double t0 = 0.0, t1 = 1.0;
    for (int a = 0; a < 3; a++) {
        double d = p[a] - e[a];
        if (d == 0.0) {
            if (e[a] < lo[a] || e[a] > hi[a])
                return false;
            continue;
        }
        double ta = (lo[a] - e[a]) / d, tb = (hi[a] - e[a]) / d;
        t0 = fmax(t0, fmin(ta, tb));
        t1 = fmin(t1, fmax(ta, tb));
        if (t0 > t1)
            return false;
    }
    return true;
}

/* The runs of rc->occ_quads that may cull for the eye e (voxels) into
 * rc->occ_vis; returns how many, or SIZE_MAX without memory. A ray through
 * a point P of a face whose segment from the eye meets the owned box has
 * entered the box before P, so P's limit (its distance plus the margin)
 * lies past the box's entry and culls nothing. The points whose segment
 * meets a convex box form a convex set (the box's shadow), so a run's
 * rectangle lies in it when its 4 corners do: such a run is left out.
 * Leaving one out only raises the limit where it was the nearest, which
 * culled nothing there; the rays beyond it stop at their first sample in
 * the solid anyway (RTP_FIRST_STOP). The balanced slabs' nearest brick
 * drew 52-92 occluder runs a frame, every one in its shadow, and culled
 * no ray (RTP_RC_OCC_COUNT), yet paid the occluder and reject passes. */
static size_t visible_runs(struct rtp_rc *rc, const double e[3], const uint32_t region[6],
                           const uint32_t obox[6], double inset)
{
    size_t gx = rc->occ_dims[0], gy = rc->occ_dims[1], n = 0;
    double B = rc->occ_block, blo[3], bhi[3], rlo[3], rhi[3];
    for (int a = 0; a < 3; a++) {
        blo[a] = obox[a];
        bhi[a] = (double)obox[a] + obox[3 + a];
        rlo[a] = region[a];
        rhi[a] = (double)region[a] + region[3 + a];
    }
    if (rtp_grow((void **)&rc->occ_vis, &rc->occ_vis_cap, rtp_rc_runs_bytes(rc->occ_nquads)))
        return SIZE_MAX;
    for (size_t q = 0; q < rc->occ_nquads; q++) {
        uint32_t code = rc->occ_quads[2 * q], len = rc->occ_quads[2 * q + 1];
        uint32_t f = code & 7u;
        size_t i = code >> 3;
        size_t bx = i % gx, by = i / gx % gy, bz = i / gx / gy;
        double b[3] = {(double)bx, (double)by, (double)bz};
        int axis = (int)(f >> 1), a1 = axis == 2 ? 0 : axis + 1, a2 = axis == 0 ? 2 : axis - 1;
        int along = axis == 0 ? 1 : 0; /* as proxy.vert decodes a run */
        double lo[3], hi[3];
        for (int a = 0; a < 3; a++) {
            double b1 = b[a] + 1.0 + (a == along ? len - 1.0 : 0.0);
            lo[a] = fmax(b[a] * B, rlo[a]) + inset;
            hi[a] = fmin(b1 * B, rhi[a]) - inset;
        }
        double p[3];
        p[axis] = f & 1u ? hi[axis] : lo[axis];
        bool shadowed = true;
        for (int c = 0; c < 4 && shadowed; c++) {
            p[a1] = c & 1 ? hi[a1] : lo[a1];
            p[a2] = c & 2 ? hi[a2] : lo[a2];
            shadowed = seg_meets(e, p, blo, bhi);
        }
        if (!shadowed || rc->occ_keep_shadowed) {
            rc->occ_vis[2 * n] = code;
            rc->occ_vis[2 * n + 1] = len;
            n++;
        }
    }
    return n;
}

int rtp_rc_occ_ready(struct rtp_rc *rc, const struct rtp_frame_req *req, struct rtp_diag *diag)
{
    if (!rc->occ_prog.id) {
        int r = rtp_rc_prog_build(rc, "proxy.vert", "proxy.frag", 0, &rc->occ_prog, diag);
        if (r)
            return r;
    }
    return rtp_rc_dtarget_grow(rc, &rc->occt, 6, req->width, req->height, "occluder", diag);
}

int rtp_rc_occ_draw(struct rtp_rc *rc, const struct rtp_rc_view *v, const struct rtp_frame_req *req,
                    float iso_tex, const uint32_t region[6], const uint32_t obox[6], uint32_t x,
                    uint32_t y, uint32_t w, uint32_t h, bool *used, float *margin, size_t *nfaces,
                    struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    int r;
    assert(rc && v && req && region && obox && used && margin && nfaces);
    *used = false;
    *nfaces = 0;
    if (rc->no_occ || !rc->occ_have)
        return 0;
    double inset = occ_inset(req->step);
    int side[3];
    double lo[3], hi[3], d2 = 0.0, far2 = 0.0, ra2 = 0.0, ua2 = 0.0, diag2 = 0.0, maxsp = 0.0;
    for (int a = 0; a < 3; a++) {
        double s = rc->spacing[a], e = v->eye[a] / s;
        side[a] = e < obox[a] ? -1 : e > (double)obox[a] + obox[3 + a] ? 1 : 0;
        lo[a] = region[a] * s;
        hi[a] = ((double)region[a] + region[3 + a]) * s;
        double dd = v->eye[a] < lo[a]   ? lo[a] - v->eye[a]
                    : v->eye[a] > hi[a] ? v->eye[a] - hi[a]
                                        : 0;
        double g = fmax(fabs(v->eye[a] - lo[a]), fabs(v->eye[a] - hi[a]));
        d2 += dd * dd;
        far2 += g * g;
        diag2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
        ra2 += v->ra[a] * v->ra[a];
        ua2 += v->ua[a] * v->ua[a];
        maxsp = fmax(maxsp, s);
    }
    /* the eye inside the region: faces nearer than a thousandth of its
     * diagonal are clipped (they only cull less) */
    d2 = fmax(d2, 1e-6 * diag2);
    bool same = rc->occ_key_valid && rc->occ_key_iso == iso_tex &&
                memcmp(rc->occ_key_box, region, 6 * sizeof *region) == 0 &&
                memcmp(rc->occ_key_box + 6, obox, 6 * sizeof *obox) == 0 &&
                memcmp(rc->occ_key_side, side, sizeof side) == 0;
    if (!same) {
        rc->occ_key_valid = false; /* until the faces are whole */
        if (build_faces(rc, iso_tex, region, obox, side, inset))
            return rtp_diag_set(diag, RTP_ENOMEM, "occluder faces: out of memory");
        rc->occ_key_valid = true;
        rc->occ_key_iso = iso_tex;
        memcpy(rc->occ_key_box, region, 6 * sizeof *region);
        memcpy(rc->occ_key_box + 6, obox, 6 * sizeof *obox);
        memcpy(rc->occ_key_side, side, sizeof side);
    }
    const double ev[3] = {v->eye[0] / rc->spacing[0], v->eye[1] / rc->spacing[1],
                          v->eye[2] / rc->spacing[2]};
    size_t nvis = visible_runs(rc, ev, region, obox, inset);
    if (nvis == SIZE_MAX)
        return rtp_diag_set(diag, RTP_ENOMEM, "occluder faces: out of memory");
    if (nvis == 0)
        return 0;
    if (!rc->occ_quad_tex)
        gl->GenTextures(1, &rc->occ_quad_tex);
    rtp_rc_quads_upload(rc, rc->occ_quad_tex, rc->occ_vis, nvis);
    if ((r = rtp_rc_occ_ready(rc, req, diag)))
        return r;
    GLfloat m[16];
    double row[4][4];
    rtp_rc_projection(v, req, x, y, w, h, d2, far2, ra2, ua2, m, row);
    const struct rtp_rc_faces f = {
        .prog = &rc->occ_prog,
        .quads = rc->occ_quad_tex,
        .nfaces = nvis,
        .gdim = rc->occ_dims,
        .block = (float)rc->occ_block,
        .eps = (float)-inset,
        .vrlo = {(float)region[0], (float)region[1], (float)region[2]},
        .vrhi = {(float)(region[0] + region[3]), (float)(region[1] + region[4]),
                 (float)(region[2] + region[5])},
        .front = GL_CW,
        .what = "occluder",
    };
    if ((r = rtp_rc_faces_draw(rc, &rc->occt, &f, req, v->eye, w, h, m, diag)))
        return r;
    /* the sample the inset guarantees lies within a cube half-diagonal
     * (sqrt 3 inset voxels) of the face along the ray; plus float rounding
     * of distances */
    *margin = (float)(2.0 * inset * maxsp + 1e-5 * sqrt(far2));
    *nfaces = nvis;
    *used = true;
    return 0;
}
