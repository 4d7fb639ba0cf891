/* tests/raycaster/test_firststop: a brick's ray stops at its first sample at
 * or above the isovalue that is not a crossing it owns (RTP_FIRST_STOP in
 * shaders/raycast.frag). Merged by nearest depth, the bricks give the same
 * bytes as with the full march (RTP_NO_FIRST_STOP), the rule does engage
 * (fewer fetches), and the hits that must stay do: the eye inside the solid
 * (the cap hit at t0), a cavity around the eye whose wall lies in other
 * bricks, a surface on a brick face, a thin sheet where a brick's texture
 * clamps, and the n-th crossing (full march). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

/* why the last rtp_rc_* call failed */
static struct rtp_diag rdiag;

#define W 72
#define H 64
#define MAXB 8

static uint8_t wbgr[W * H * 3];
static float wdep[W * H];
/* per march (0: first stop, 1: full): the merged picture */
static uint8_t mbgr[2][W * H * 3];
static float mdep[2][W * H];
/* nth > 1: every brick's layers, per march */
static uint8_t lbgr[2][MAXB][RTP_HITS_MAX * W * H * 3];
static float ldep[2][MAXB][RTP_HITS_MAX * W * H];

static const char *const full_def = "#define RTP_NO_FIRST_STOP 1\n";

static struct rtp_rc *make_rc(bool count, const char *defines)
{
    struct rtp_rc_desc d;
    struct rtp_diag diag = {{0}};
    memset(&d, 0, sizeof d);
    d.count_fetches = count;
    d.defines = defines;
    struct rtp_rc *rc = rtp_rc_create(&d, &diag);
    if (!rc) {
        printf("not ok - renderer created: %s\n", diag.msg);
        exit(1);
    }
    return rc;
}

/* The renderers: [march][count]; march 0 first stop, 1 full. */
static struct rtp_rc *rcs[2][2];

/* Fetches of every brick's framelet summed (the counting variants). */
static double fetches(int m, const struct rcf_vol *v, const struct rtp_frame_req *fr,
                      const uint32_t (*boxes)[6], int nb, uint32_t ghost)
{
    struct rtp_rc *rc = rcs[m][1];
    struct rtp_rc_out out;
    double sum = 0;
    for (int b = 0; b < nb; b++) {
        struct rtp_assign as = {(uint32_t)b, {0}};
        memcpy(as.box, boxes[b], sizeof as.box);
        if (rcf_upload(rc, v, boxes[b], boxes[b] + 3, ghost) ||
            rtp_rc_render(rc, fr, &as, &out, &rdiag))
            return -1;
        sum += out.fetches_per_pixel * out.w * out.h;
    }
    return sum;
}

/* Each brick over its footprint with both marches. nth 1: merged by
 * nearest depth (ties: the lower brick), the two merges must be the same
 * bytes and match the whole volume's rendering (within its rounding, as
 * in test_hits); nth > 1: every brick's layers must be the same bytes.
 * want_less: the first stop must save fetches here. */
static void case_run(const struct rcf_vol *v, const struct rtp_frame_req *fr0, const char *what,
                     const uint32_t (*boxes)[6], int nb, bool want_less)
{
    struct rtp_frame_req fr = *fr0;
    struct rtp_rc_out out;
    uint32_t ghost = (uint32_t)ceilf(fr.step) + 2;
    double diag = 0;
    for (int a = 0; a < 3; a++)
        diag += pow(fr.region_size[a] * (double)v->spacing[a], 2);
    diag = sqrt(diag);
    if (rcf_upload_whole(rcs[1][0], v) || rtp_rc_render(rcs[1][0], &fr, NULL, &out, &rdiag)) {
        tap_ok(false, "%s: whole renders (%s)", what, rdiag.msg);
        return;
    }
    memcpy(wbgr, out.bgr, sizeof wbgr);
    memcpy(wdep, out.depth, sizeof wdep);
    fr.decomp = RTP_DECOMP_OBJECT;
    fr.nassign = 0;
    for (int m = 0; m < 2; m++) {
        for (size_t p = 0; p < W * H; p++)
            mdep[m][p] = INFINITY;
        memset(mbgr[m], 0, sizeof mbgr[m]);
        for (int b = 0; b < nb; b++) {
            struct rtp_assign as = {(uint32_t)b, {0}};
            memcpy(as.box, boxes[b], sizeof as.box);
            if (rcf_upload(rcs[m][0], v, boxes[b], boxes[b] + 3, ghost) ||
                rtp_rc_render(rcs[m][0], &fr, &as, &out, &rdiag)) {
                tap_ok(false, "%s: brick %d renders: %s", what, b, rdiag.msg);
                return;
            }
            rcf_paste(&out, W, H, lbgr[m][b], ldep[m][b], NULL);
            for (size_t p = 0; p < W * H; p++)
                if (ldep[m][b][p] < mdep[m][p]) {
                    mdep[m][p] = ldep[m][b][p];
                    memcpy(mbgr[m] + 3 * p, lbgr[m][b] + 3 * p, 3);
                }
        }
    }
    if (fr.nth > 1) {
        bool same = true;
        size_t n = (size_t)fr.nth * W * H;
        for (int b = 0; b < nb; b++)
            same = same && memcmp(ldep[0][b], ldep[1][b], n * sizeof(float)) == 0 &&
                   memcmp(lbgr[0][b], lbgr[1][b], n * 3) == 0;
        tap_ok(same, "%s: nth %u, every brick's %u layers are the full march's, bit for bit", what,
               fr.nth, fr.nth);
        return;
    }
    uint32_t nhit = 0;
    for (size_t p = 0; p < W * H; p++)
        nhit += isfinite(mdep[0][p]);
    tap_ok(memcmp(mdep[0], mdep[1], sizeof mdep[0]) == 0 &&
               memcmp(mbgr[0], mbgr[1], sizeof mbgr[0]) == 0 && nhit > 0,
           "%s: %d bricks merged, first stop = full march, bit for bit (%u hits)", what, nb, nhit);
    struct rcf_cmp c;
    rcf_compare(&c, mbgr[0], mdep[0], wbgr, wdep, W * H, 1e-4 * diag, 2);
    tap_ok(c.hit_mismatch <= W * H / 1000 && c.depth_bad == 0 && c.chan_bad <= c.chan_total / 200,
           "%s: merged = whole (%u hits, %u mask differences, %u channels off)", what, c.both,
           c.hit_mismatch, c.chan_bad);
    double f0 = fetches(0, v, &fr, boxes, nb, ghost), f1 = fetches(1, v, &fr, boxes, nb, ghost);
    if (want_less)
        tap_ok(f0 >= 0 && f0 < 0.95 * f1, "%s: the first stop engages: %.0f fetches, full %.0f",
               what, f0, f1);
    else
        tap_ok(f0 >= 0 && f0 <= f1, "%s: no more fetches than the full march: %.0f, %.0f", what, f0,
               f1);
}

/* A u8 volume n^3, voxel value from fn(x, y, z) in [0, 1]. */
static int make_vol(struct rcf_vol *v, uint32_t n, double (*fn)(double, double, double, double))
{
    memset(v, 0, sizeof *v);
    v->type = RTP_VOXEL_U8;
    size_t nv = (size_t)n * n * n;
    v->vox = malloc(nv);
    v->norm = malloc(nv * sizeof(float));
    if (!v->vox || !v->norm)
        return -1;
    for (int a = 0; a < 3; a++) {
        v->sizes[a] = n;
        v->spacing[a] = 1.0f;
    }
    v->scale = 1.0 / 255.0;
    v->offset = 0.0;
    for (uint32_t z = 0, i = 0; z < n; z++)
        for (uint32_t y = 0; y < n; y++)
            for (uint32_t x = 0; x < n; x++, i++) {
                double f = fn(x + 0.5, y + 0.5, z + 0.5, n);
                uint8_t u = (uint8_t)lround(255.0 * fmin(fmax(f, 0.0), 1.0));
                ((uint8_t *)v->vox)[i] = u;
                v->norm[i] = u / 255.0f;
            }
    return 0;
}

/* A solid cube (1) with a ball of air (0) of radius n/4 at its centre and
 * a layer of air outside, smooth over about a voxel. */
static double cavity(double x, double y, double z, double n)
{
    double c = 0.5 * n, r = sqrt((x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c));
    double inner = 0.5 + 0.5 * tanh((r - 0.25 * n) / 1.0);
    double m = fmax(fmax(fabs(x - c), fabs(y - c)), fabs(z - c));
    double outer = 0.5 - 0.5 * tanh((m - 0.4 * n) / 1.0);
    return inner * outer;
}

/* Air with a sheet of one voxel at x = 29 (0.8: its B-spline peaks at 0.53,
 * over the isovalue 0.5 for a fifth of a voxel, so most rays' samples miss
 * it) and solid for x >= 36. Split at x = 32 with ghosts of 3, the sheet is
 * the upper brick's first delivered voxel: outside that box its texture
 * clamps to the sheet's value, above the isovalue, where the field is air. */
static double sheet(double x, double y, double z, double n)
{
    (void)y, (void)z, (void)n;
    return x >= 36.0 ? 1.0 : floor(x) == 29.0 ? 0.8 : 0.0;
}

/* Solid (1) for z >= n/2, air below: the surface on the bricks' z face. */
static double slab(double x, double y, double z, double n)
{
    (void)x, (void)y;
    return z >= 0.5 * n ? 1.0 : 0.0;
}

static const uint32_t eight64[8][6] = {{0, 0, 0, 32, 32, 32},   {32, 0, 0, 32, 32, 32},
                                       {0, 32, 0, 32, 32, 32},  {32, 32, 0, 32, 32, 32},
                                       {0, 0, 32, 32, 32, 32},  {32, 0, 32, 32, 32, 32},
                                       {0, 32, 32, 32, 32, 32}, {32, 32, 32, 32, 32, 32}};

int main(void)
{
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr;
    for (int m = 0; m < 2; m++)
        for (int k = 0; k < 2; k++)
            rcs[m][k] = make_rc(k == 1, m ? full_def : NULL);

    /* a solid ball from outside: the rear bricks' rays start inside it */
    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_SPHERE;
    pd.sizes[0] = pd.sizes[1] = pd.sizes[2] = 64;
    if (rcf_make(&v, &pd, RTP_VOXEL_U16))
        return tap_ok(false, "sphere made"), 1;
    const double dir[3] = {0.8, -1.0, 0.6};
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    const uint32_t four[4][6] = {{0, 0, 0, 30, 64, 34},
                                 {30, 0, 0, 34, 64, 34},
                                 {0, 0, 34, 30, 64, 30},
                                 {30, 0, 34, 34, 64, 30}};
    case_run(&v, &fr, "sphere, 4 bricks", four, 4, true);
    case_run(&v, &fr, "sphere, 8 bricks", eight64, 8, true);
    fr.filter = RTP_FILTER_TRILINEAR;
    case_run(&v, &fr, "sphere, 8 bricks, trilinear", eight64, 8, true);
    fr.filter = RTP_FILTER_CUBIC;
    for (int m = 0; m < 2; m++)
        rtp_rc_set_proxy(rcs[m][0], false);
    case_run(&v, &fr, "sphere, 8 bricks, no proxy", eight64, 8, true);
    for (int m = 0; m < 2; m++)
        rtp_rc_set_proxy(rcs[m][0], true);
    /* the eye inside the ball (in brick 0): every ray's first sample is at
     * or above the isovalue, the hit is the cap at t0 in the eye's brick */
    const float eye[3] = {26.0f, 27.0f, 28.0f}, ctr[3] = {50.0f, 40.0f, 44.0f};
    memcpy(fr.eye, eye, sizeof eye);
    memcpy(fr.center, ctr, sizeof ctr);
    case_run(&v, &fr, "sphere, 8 bricks, the eye inside the solid", eight64, 8, true);
    /* nth 2: several layers keep the full march */
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    fr.nth = 2;
    case_run(&v, &fr, "sphere, 8 bricks", eight64, 8, false);
    rcf_free(&v);

    /* the eye in an air ball inside a solid cube: the cavity's wall, the
     * first crossing, lies in the bricks around the eye's */
    if (make_vol(&v, 64, cavity))
        return tap_ok(false, "cavity made"), 1;
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    fr.fov_deg = 90.0f;
    const float ceye[3] = {30.0f, 29.0f, 31.0f}, cctr[3] = {40.0f, 36.0f, 38.0f};
    memcpy(fr.eye, ceye, sizeof ceye);
    memcpy(fr.center, cctr, sizeof cctr);
    case_run(&v, &fr, "cavity around the eye, 8 bricks", eight64, 8, false);
    /* from outside: the cube's faces hide the cavity */
    rcf_frame(&fr, &v, W, H, dir, 1.3, 0.5, RTP_SHADE_PHONG);
    case_run(&v, &fr, "cavity cube from outside, 8 bricks", eight64, 8, true);
    rcf_free(&v);

    /* a thin sheet on the upper brick's ghost face: a sample where its
     * texture clamps must not stop the march (the rays that miss the sheet
     * show the solid behind it, in the upper brick) */
    if (make_vol(&v, 64, sheet))
        return tap_ok(false, "sheet made"), 1;
    const double along_x[3] = {-1.0, 0.15, 0.1};
    rcf_frame(&fr, &v, W, H, along_x, 1.3, 0.5, RTP_SHADE_PHONG);
    const uint32_t halves[2][6] = {{0, 0, 0, 32, 64, 64}, {32, 0, 0, 32, 64, 64}};
    /* step 1: the march's first sample lies 2-3 voxels before the box,
     * where its support reaches past the ghosts of 3 */
    fr.step = 1.0f;
    case_run(&v, &fr, "a thin sheet on a brick's ghost face, step 1, 2 bricks", halves, 2, false);
    fr.step = 1.7f;
    case_run(&v, &fr, "a thin sheet on a brick's ghost face, step 1.7, 2 bricks", halves, 2, false);
    rcf_free(&v);

    /* the surface on the bricks' z face, seen from below and obliquely:
     * the upper bricks' first owned sample is the crossing */
    if (make_vol(&v, 64, slab))
        return tap_ok(false, "slab made"), 1;
    const double below[3] = {0.3, -0.4, -1.0};
    rcf_frame(&fr, &v, W, H, below, 1.3, 0.5, RTP_SHADE_PHONG);
    case_run(&v, &fr, "surface on a brick face, 8 bricks", eight64, 8, false);
    rcf_free(&v);

    for (int m = 0; m < 2; m++)
        for (int k = 0; k < 2; k++)
            rtp_rc_destroy(&rcs[m][k]);
    return tap_done();
}
