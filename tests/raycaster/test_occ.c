/* tests/raycaster/test_occ: occlusion culling changes no pixel. Bricks
 * rendered over their footprints with the coarse min grid (built here by
 * its definition, as the loader serves it) and without, merged by nearest
 * depth: the same bytes of colour and depth, for 2, 4 and 8 bricks, cubic
 * and trilinear, u8, u16 and f32, a sub-region, bricks cut by the image
 * border, the eye inside the volume; and the merge matches the whole
 * volume within test_hits' tolerance (bricks round a little differently
 * from one texture, with or without culling). Culling engages (rays culled > 0 where a front
 * brick hides a rear one) and stays off for the n-th crossing and for
 * several surfaces. A culled brick's program is built with its unculled
 * twin. The occluder runs in a brick's shadow, left out, cull no ray: each
 * brick drawn again with them culls as many, and the near slab seen from
 * above draws no occluder pass. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/render_int.h"
#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

static struct rtp_diag rdiag;

#define W 72
#define H 64
#define MAXB 8
#define OCC_B 8

static uint8_t wbgr[W * H * 3], fbgr[RTP_HITS_MAX * W * H * 3];
static float wdep[W * H], fdep[RTP_HITS_MAX * W * H];
/* merged: [0] culling on, [1] off */
static uint8_t mbgr[2][W * H * 3];
static float mdep[2][W * H];
static uint8_t occ_le[4 << 20];
static uint32_t n_engaged;

/* The served value of voxel i as float. */
static float vox_at(const struct rcf_vol *v, size_t i)
{
    switch (v->type) {
    case RTP_VOXEL_U8:
        return ((const uint8_t *)v->vox)[i];
    case RTP_VOXEL_U16:
        return ((const uint16_t *)v->vox)[i];
    case RTP_VOXEL_I16:
        return ((const int16_t *)v->vox)[i];
    default:
        return ((const float *)v->vox)[i];
    }
}

/* OCC_GRID of v by its definition (docs/PROTOCOL.md): per block of OCC_B
 * the min over [b B - 2, (b+1) B + 1] clamped, per axis. */
static void occ_grid(const struct rcf_vol *v, struct rtp_occ_grid *g)
{
    memset(g, 0, sizeof *g);
    g->block = OCC_B;
    g->generation = 1;
    float amax = 0;
    for (int a = 0; a < 3; a++) {
        g->sizes[a] = v->sizes[a];
        g->dims[a] = (v->sizes[a] + OCC_B - 1) / OCC_B;
    }
    size_t nx = v->sizes[0], ny = v->sizes[1];
    for (uint32_t bz = 0, i = 0; bz < g->dims[2]; bz++)
        for (uint32_t by = 0; by < g->dims[1]; by++)
            for (uint32_t bx = 0; bx < g->dims[0]; bx++, i++) {
                uint32_t b[3] = {bx, by, bz}, lo[3], hi[3];
                for (int a = 0; a < 3; a++) {
                    lo[a] = b[a] * OCC_B >= 2 ? b[a] * OCC_B - 2 : 0;
                    hi[a] = (b[a] + 1) * OCC_B + 1;
                    hi[a] = hi[a] < v->sizes[a] - 1 ? hi[a] : v->sizes[a] - 1;
                }
                float m = INFINITY;
                for (uint32_t z = lo[2]; z <= hi[2]; z++)
                    for (uint32_t y = lo[1]; y <= hi[1]; y++)
                        for (uint32_t x = lo[0]; x <= hi[0]; x++) {
                            float f = vox_at(v, (z * ny + y) * nx + x);
                            m = f < m ? f : m;
                            amax = fabsf(f) > amax ? fabsf(f) : amax;
                        }
                memcpy(occ_le + 4 * (size_t)i, &m, 4); /* the test host is little-endian */
            }
    g->absmax = amax;
    g->values = occ_le;
}

/* Occluder runs drawn (all cases): [0] those the shadow test keeps, [1]
 * all of them. */
static size_t n_runs[2];

/* The brick of *out (culling on) again with the runs in its shadow drawn
 * too (occ_keep_shadowed), which must cull the same rays with no fewer
 * runs. Returns same (the verdict so far, 1 or 0) where they do, 0 where
 * they do not, -1 if the render fails. */
static int shadow_check(struct rtp_rc *rc, const struct rtp_frame_req *fr,
                        const struct rtp_assign *as, const struct rtp_rc_out *out, int same)
{
    struct rtp_rc_out all;
    uint32_t culled = out->occ_culled;
    size_t runs = out->occ ? out->occ_faces : 0;
    rc->occ_keep_shadowed = true;
    int r = rtp_rc_render(rc, fr, as, &all, &rdiag);
    rc->occ_keep_shadowed = false;
    if (r) {
        tap_ok(false, "brick %u renders with its shadowed runs: %s", as->rank, rdiag.msg);
        return -1;
    }
    size_t runs_all = all.occ ? all.occ_faces : 0;
    n_runs[1] += runs_all;
    if (all.occ_culled != culled || runs_all < runs) {
        printf("# brick %u: %u rays culled without the shadowed runs, %u with them; runs %zu "
               "of %zu\n",
               as->rank, culled, all.occ_culled, runs, runs_all);
        return 0;
    }
    return same;
}

/* Each brick over its footprint, culling on then off, merged by nearest
 * depth (ties: the lower brick); the two merges must be the same bytes and
 * match the whole volume's rendering. Returns the rays culled. */
static uint32_t case_run(struct rtp_rc *rc, const struct rcf_vol *v,
                         const struct rtp_frame_req *fr0, const char *what,
                         const uint32_t (*boxes)[6], int nb, bool want_occ)
{
    struct rtp_frame_req fr = *fr0;
    struct rtp_rc_out out;
    struct rtp_occ_grid g;
    uint32_t ghost = (uint32_t)ceilf(fr.step) + 2, culled = 0;
    int engaged = 0, shadow_same = 1;
    double diag = 0;
    for (int a = 0; a < 3; a++)
        diag += pow(fr.region_size[a] * (double)v->spacing[a], 2);
    diag = sqrt(diag);
    occ_grid(v, &g);
    if (rcf_upload_whole(rc, v) || rtp_rc_render(rc, &fr, NULL, &out, &rdiag)) {
        tap_ok(false, "%s: whole renders (%s)", what, rdiag.msg);
        return 0;
    }
    memcpy(wbgr, out.bgr, sizeof wbgr);
    memcpy(wdep, out.depth, sizeof wdep);
    fr.decomp = RTP_DECOMP_OBJECT;
    fr.nassign = 0;
    for (int k = 0; k < 2; k++) {
        for (size_t p = 0; p < W * H; p++)
            mdep[k][p] = INFINITY;
        memset(mbgr[k], 0, sizeof mbgr[k]);
    }
    for (int b = 0; b < nb; b++) {
        struct rtp_assign as = {(uint32_t)b, {0}};
        memcpy(as.box, boxes[b], sizeof as.box);
        if (rcf_upload(rc, v, boxes[b], boxes[b] + 3, ghost) || rtp_rc_occ_set(rc, &g, &rdiag)) {
            tap_ok(false, "%s: brick %d uploads: %s", what, b, rdiag.msg);
            return 0;
        }
        for (int k = 0; k < 2; k++) {
            rtp_rc_set_occ(rc, k == 0);
            if (rtp_rc_render(rc, &fr, &as, &out, &rdiag)) {
                tap_ok(false, "%s: brick %d renders: %s", what, b, rdiag.msg);
                return 0;
            }
            if (k == 0) {
                engaged += out.occ;
                culled += out.occ_culled;
                n_runs[0] += out.occ ? out.occ_faces : 0;
            }
            rcf_paste(&out, W, H, fbgr, fdep, NULL);
            if (k == 0 && (shadow_same = shadow_check(rc, &fr, &as, &out, shadow_same)) < 0)
                return 0;
            for (size_t p = 0; p < W * H; p++)
                if (fdep[p] < mdep[k][p]) {
                    mdep[k][p] = fdep[p];
                    memcpy(mbgr[k] + 3 * p, fbgr + 3 * p, 3);
                }
        }
    }
    rtp_rc_set_occ(rc, true);
    tap_ok(shadow_same == 1,
           "%s: the runs in a brick's shadow cull no ray (each brick culls as many with them)",
           what);
    tap_ok(memcmp(mdep[0], mdep[1], sizeof mdep[0]) == 0 &&
               memcmp(mbgr[0], mbgr[1], sizeof mbgr[0]) == 0,
           "%s: %d bricks merged, culling on = off, bit for bit (%u rays culled, %d bricks "
           "culled)",
           what, nb, culled, engaged);
    if (want_occ)
        n_engaged += engaged > 0;
    else
        tap_ok(engaged == 0, "%s: culling stays off (%d bricks engaged)", what, engaged);
    if (fr.nth != 1 || fr.nsurf != 1)
        return culled; /* layer 0 is not the picture: only on = off above */
    /* the whole volume rounds a little differently from bricks (test_hits) */
    struct rcf_cmp c;
    rcf_compare(&c, mbgr[0], mdep[0], wbgr, wdep, W * H, 1e-4 * diag, 2);
    tap_ok(c.hit_mismatch <= W * H / 1000 && c.depth_bad == 0 && c.chan_bad <= c.chan_total / 200,
           "%s: merged with culling = whole (%u hits, %u mask differences, %u channels off)", what,
           c.both, c.hit_mismatch, c.chan_bad);
    return culled;
}

static const uint32_t eight64[8][6] = {{0, 0, 0, 32, 32, 32},   {32, 0, 0, 32, 32, 32},
                                       {0, 32, 0, 32, 32, 32},  {32, 32, 0, 32, 32, 32},
                                       {0, 0, 32, 32, 32, 32},  {32, 0, 32, 32, 32, 32},
                                       {0, 32, 32, 32, 32, 32}, {32, 32, 32, 32, 32, 32}};

static void sphere_cases(struct rtp_rc *rc, enum rtp_voxel type, const char *tname)
{
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr;
    char what[128];
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 64;
    if (rcf_make(&v, &pd, type)) {
        tap_ok(false, "sphere %s made", tname);
        return;
    }
    const double dir[3] = {0.8, -1.0, 0.6};
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    const uint32_t two[2][6] = {{0, 0, 0, 64, 64, 30}, {0, 0, 30, 64, 64, 34}};
    snprintf(what, sizeof what, "sphere %s, 2 bricks", tname);
    case_run(rc, &v, &fr, what, two, 2, true);
    const uint32_t four[4][6] = {{0, 0, 0, 30, 64, 34},
                                 {30, 0, 0, 34, 64, 34},
                                 {0, 0, 34, 30, 64, 30},
                                 {30, 0, 34, 34, 64, 30}};
    snprintf(what, sizeof what, "sphere %s, 4 bricks", tname);
    case_run(rc, &v, &fr, what, four, 4, true);
    fr.filter = RTP_FILTER_TRILINEAR;
    snprintf(what, sizeof what, "sphere %s, 4 bricks, trilinear", tname);
    case_run(rc, &v, &fr, what, four, 4, true);
    fr.filter = RTP_FILTER_CUBIC;
    snprintf(what, sizeof what, "sphere %s, 8 bricks", tname);
    case_run(rc, &v, &fr, what, eight64, 8, true);
    rcf_free(&v);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr;

    rtp_rc_set_occ_count(rc, true);
    sphere_cases(rc, RTP_VOXEL_U16, "u16");
    sphere_cases(rc, RTP_VOXEL_U8, "u8");
    sphere_cases(rc, RTP_VOXEL_F32, "f32");
    tap_ok(n_engaged >= 9, "culling engaged in %u of 12 sphere cases", n_engaged);
    /* the 2 slabs seen from above z: the near one's runs all lie in its
     * shadow, so it draws no occluder pass at all */
    {
        struct rtp_phantom_desc sd = {.kind = RTP_PHANTOM_SPHERE, .sizes = {64, 64, 64}};
        struct rcf_vol sv;
        struct rtp_frame_req sf;
        struct rtp_occ_grid sg;
        struct rtp_rc_out so;
        const double above[3] = {0.3, -0.4, 1.0};
        const uint32_t near[6] = {0, 0, 34, 64, 64, 30};
        struct rtp_assign sa = {1, {0}};
        memcpy(sa.box, near, sizeof sa.box);
        memset(&so, 0, sizeof so);
        bool made = !rcf_make(&sv, &sd, RTP_VOXEL_U16), ok = made;
        if (ok) {
            rcf_frame(&sf, &sv, W, H, above, 1.3, 0.5, RTP_SHADE_PHONG);
            sf.decomp = RTP_DECOMP_OBJECT;
            sf.nassign = 0;
            occ_grid(&sv, &sg);
            ok = !rcf_upload(rc, &sv, near, near + 3, (uint32_t)ceilf(sf.step) + 2) &&
                 !rtp_rc_occ_set(rc, &sg, &rdiag) && !rtp_rc_render(rc, &sf, &sa, &so, &rdiag);
        }
        bool off = ok && !so.occ;
        rc->occ_keep_shadowed = true;
        ok = ok && !rtp_rc_render(rc, &sf, &sa, &so, &rdiag);
        rc->occ_keep_shadowed = false;
        size_t all = ok && so.occ ? so.occ_faces : 0;
        tap_ok(ok && off && all > 0,
               "the near slab seen from above: no occluder pass (its %zu runs are all in its "
               "shadow)",
               all);
        if (made)
            rcf_free(&sv);
    }

    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 64;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16))
        return tap_ok(false, "sphere made"), 1;
    /* close and panned: the image border cuts bricks, some lie outside */
    const double dclose[3] = {0.7, -1.0, 0.4};
    rcf_frame(&fr, &v, W, H, dclose, 0.75, 0.5, RTP_SHADE_PHONG);
    fr.center[0] += 16.0f;
    fr.center[2] -= 24.0f;
    case_run(rc, &v, &fr, "8 bricks, close and panned", eight64, 8, true);
    /* a sub-region crop through the sphere */
    const double dir[3] = {0.8, -1.0, 0.6};
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    const uint32_t ro[3] = {6, 3, 10}, rs[3] = {50, 54, 44};
    memcpy(fr.region_origin, ro, sizeof ro);
    memcpy(fr.region_size, rs, sizeof rs);
    const uint32_t sub[4][6] = {{6, 3, 10, 25, 54, 20},
                                {31, 3, 10, 25, 54, 20},
                                {6, 3, 30, 25, 54, 24},
                                {31, 3, 30, 25, 54, 24}};
    case_run(rc, &v, &fr, "sub-region 50x54x44, 4 bricks", sub, 4, true);
    /* the eye inside the sphere (inside brick 0), looking out */
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    const float eye[3] = {26.0f, 27.0f, 28.0f}, ctr[3] = {50.0f, 40.0f, 44.0f};
    memcpy(fr.eye, eye, sizeof eye);
    memcpy(fr.center, ctr, sizeof ctr);
    case_run(rc, &v, &fr, "8 bricks, the eye inside", eight64, 8, true);
    /* the eye outside, but inside the region's box side: a brick's side 0 */
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    const float eye2[3] = {20.0f, -60.0f, 30.0f}, ctr2[3] = {32.0f, 32.0f, 32.0f};
    memcpy(fr.eye, eye2, sizeof eye2);
    memcpy(fr.center, ctr2, sizeof ctr2);
    case_run(rc, &v, &fr, "8 bricks, eye over one brick's face", eight64, 8, true);
    /* n-th crossing and several surfaces: not culled */
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    fr.nth = 2;
    case_run(rc, &v, &fr, "nth 2, 8 bricks", eight64, 8, false);
    fr.nth = 1;
    fr.nsurf = 2;
    fr.surf[1] = fr.surf[0];
    fr.surf[1].iso = 0.7f;
    fr.surf[1].opacity = 0.4f;
    case_run(rc, &v, &fr, "two surfaces, 8 bricks", eight64, 8, false);
    rcf_free(&v);

    /* a thick torus seen at a slant: rays through the near tube meet the
     * far tube in the rear bricks, hits the merge throws away */
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_TORUS;
    pd.sizes[0] = 96;
    pd.sizes[1] = 96;
    pd.sizes[2] = 40;
    pd.radius = 30.0;
    pd.tube = 13.0;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16))
        return tap_ok(false, "torus made"), 1;
    const double dt3[3] = {0.1, -1.0, 0.45};
    rcf_frame(&fr, &v, W, H, dt3, 1.2, 0.5, RTP_SHADE_PHONG);
    const uint32_t t2[2][6] = {{0, 0, 0, 96, 50, 40}, {0, 50, 0, 96, 46, 40}};
    uint32_t tc = case_run(rc, &v, &fr, "torus, 2 bricks", t2, 2, true);
    const uint32_t t4[4][6] = {{0, 0, 0, 45, 50, 40},
                               {45, 0, 0, 51, 50, 40},
                               {0, 50, 0, 45, 46, 40},
                               {45, 50, 0, 51, 46, 40}};
    tc += case_run(rc, &v, &fr, "torus, 4 bricks", t4, 4, true);
    fr.filter = RTP_FILTER_TRILINEAR;
    tc += case_run(rc, &v, &fr, "torus, 4 bricks, trilinear", t4, 4, true);
    tap_ok(tc > 300, "torus: %u rays culled (more than 300)", tc);
    rcf_free(&v);
    if (rcf_make(&v, &pd, RTP_VOXEL_F32))
        return tap_ok(false, "torus f32 made"), 1;
    rcf_frame(&fr, &v, W, H, dt3, 1.2, 0.5, RTP_SHADE_PHONG);
    case_run(rc, &v, &fr, "torus f32, 4 bricks", t4, 4, true);
    rcf_free(&v);

    /* the head phantom at 4 bricks (2x2x1 as the driver splits it): the
     * rear bricks' rays behind the skin are culled */
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_HEAD;
    pd.sizes[0] = 96;
    pd.sizes[1] = 96;
    pd.sizes[2] = 48;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16))
        return tap_ok(false, "head made"), 1;
    const double dh[3] = {0.3, -1.0, 0.2};
    rcf_frame(&fr, &v, W, H, dh, 1.3, 0.5, RTP_SHADE_PHONG);
    fr.surf[0].iso = (float)RTP_HEAD_ISO_SKIN;
    const uint32_t h4[4][6] = {{0, 0, 0, 48, 48, 48},
                               {48, 0, 0, 48, 48, 48},
                               {0, 48, 0, 48, 48, 48},
                               {48, 48, 0, 48, 48, 48}};
    uint32_t culled = case_run(rc, &v, &fr, "head 96x96x48, 4 bricks", h4, 4, true);
    tap_ok(culled > 100, "head, 4 bricks: %u rays culled (more than 100)", culled);
    /* a fresh raycaster whose first frame is a culled rear brick builds
     * the unculled twin of its program with it (a first build mid-orbit
     * stalls the rank for about 450 ms) */
    struct rtp_rc *rc2 = rcf_rc(false);
    struct rtp_occ_grid g2;
    struct rtp_rc_out o2;
    struct rtp_assign a3 = {3, {0}};
    memcpy(a3.box, h4[3], sizeof a3.box);
    struct rtp_frame_req fo = fr;
    fo.decomp = RTP_DECOMP_OBJECT;
    fo.nassign = 0;
    occ_grid(&v, &g2);
    bool built = rc2 && !rcf_upload(rc2, &v, h4[3], h4[3] + 3, (uint32_t)ceilf(fo.step) + 2) &&
                 !rtp_rc_occ_set(rc2, &g2, &rdiag) && !rtp_rc_render(rc2, &fo, &a3, &o2, &rdiag);
    uint32_t nocc = 0, ntwin = 0;
    for (unsigned k = 0; built && k < V_NUM; k++)
        if ((k & V_OCC) && rc2->prog[k].id) {
            nocc++;
            ntwin += rc2->prog[k & ~(unsigned)V_OCC].id != 0;
        }
    tap_ok(built && o2.occ && nocc == 1 && ntwin == 1,
           "a fresh raycaster's first frame, a culled rear brick: its program and the unculled "
           "twin built (culled %d, %u of %u)",
           built && o2.occ, ntwin, nocc);
    rtp_rc_destroy(&rc2);
    tap_ok(n_runs[0] < n_runs[1], "the shadow test leaves out runs: %zu drawn of %zu", n_runs[0],
           n_runs[1]);
    rcf_free(&v);
    rtp_rc_destroy(&rc);
    return tap_done();
}
