/* tests/raycaster/test_surfaces: several translucent isosurfaces
 * (docs/CONVENTIONS.md, "Several surfaces") on the head phantom, skin over
 * skull: the shaders against the reference renderer's blend; opacity 1 on
 * the outer surface gives the outer alone and opacity 0 the inner alone
 * (bit-identical); skipping changes no pixel; 2, 3 and 4 bricks merged by
 * the compositor's core give one raycaster's picture; nth strips crossings
 * of any surface. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "compositor/compositor.h"
#include "tests/raycaster/rc_fixture.h"
#include "tests/tap.h"

static struct rtp_diag rdiag;

#define W 96
#define H 80
#define NPX (W * H)

static uint8_t abgr[NPX * 3], bbgr[NPX * 3], rbgr[NPX * 3];
static float adep[NPX], bdep[NPX], rdep[NPX];

/* fr shows n surfaces: isovalue iso[i], opacity a[i], palette colour i. */
static void surfaces(struct rtp_frame_req *fr, uint32_t n, const double *iso, const float *a)
{
    memset(fr->surf, 0, sizeof fr->surf);
    fr->nsurf = n;
    for (uint32_t i = 0; i < n; i++) {
        fr->surf[i].iso = (float)iso[i];
        memcpy(fr->surf[i].rgb, rtp_surf_palette[i], sizeof fr->surf[i].rgb);
        fr->surf[i].opacity = a[i];
    }
}

/* The whole image of fr into bgr/depth (one layer). */
static int render(struct rtp_rc *rc, const struct rtp_frame_req *fr, uint8_t *bgr, float *depth)
{
    struct rtp_rc_out out;
    if (rtp_rc_render(rc, fr, &fr->assign[0], &out, &rdiag) || out.nlayers != 1 || out.w != W ||
        out.h != H)
        return -1;
    memcpy(bgr, out.bgr, NPX * 3);
    memcpy(depth, out.depth, NPX * sizeof(float));
    return 0;
}

static bool same(void)
{
    return memcmp(abgr, bbgr, sizeof abgr) == 0 && memcmp(adep, bdep, sizeof adep) == 0;
}

/* shader vs reference, as tests/raycaster/test_ref.c holds one surface */
static void vs_ref(struct rtp_rc *rc, const struct rcf_vol *v, const struct rtp_frame_req *fr,
                   const char *what)
{
    struct rcf_cmp c;
    double diag = rcf_diag(v);
    if (!tap_ok(render(rc, fr, abgr, adep) == 0, "%s: renders (%s)", what, rdiag.msg) ||
        !tap_ok(rcf_ref(fr, v, NULL, 1, rbgr, rdep, NULL) == 0, "%s: reference renders", what))
        return;
    rcf_compare(&c, abgr, adep, rbgr, rdep, NPX, 1e-3 * diag, 2);
    tap_ok(c.both > NPX / 10 && c.hit_mismatch <= NPX / 500,
           "%s: hit mask matches the reference (%u of %u differ, %u hit)", what, c.hit_mismatch,
           NPX, c.both);
    tap_ok(c.depth_bad == 0, "%s: depth within 1e-3 diagonal (max error %.2e diag)", what,
           c.depth_max / diag);
    tap_ok(c.chan_bad <= c.chan_total / 200,
           "%s: %.3f%% of colour channels within 2/255 (max off %g)", what,
           100.0 * (1.0 - (double)c.chan_bad / c.chan_total), c.chan_max);
}

struct got {
    int n;
    uint8_t bgr[NPX * 3];
    float depth[NPX];
};

static int emit(void *user, const struct rtp_frame *f)
{
    struct got *g = user;
    g->n++;
    if (f->width == W && f->height == H && !f->nmissing) {
        memcpy(g->bgr, f->bgr, sizeof g->bgr);
        memcpy(g->depth, f->depth, sizeof g->depth);
    }
    return 0;
}

/* nb bricks of boxes[] rendered as the raycaster process does (its
 * footprint, the layers and surface plane it sends) and merged by the
 * compositor's core, against one raycaster's picture (in abgr/adep). */
static void bricks(struct rtp_rc *rc, const struct rcf_vol *v, const struct rtp_frame_req *whole,
                   int nb, const uint32_t boxes[][6], const char *what)
{
    struct rtp_frame_req fr = *whole;
    struct rtp_comp c;
    struct got *g = calloc(1, sizeof *g);
    uint32_t ghost = (uint32_t)ceilf(fr.step) + 2;
    bool ok = g != NULL;
    if (ok)
        ok = render(rc, whole, abgr, adep) == 0;
    fr.decomp = RTP_DECOMP_OBJECT;
    fr.nassign = (uint32_t)nb;
    for (int b = 0; b < nb; b++) {
        fr.assign[b].rank = (uint32_t)b;
        memcpy(fr.assign[b].box, boxes[b], sizeof fr.assign[b].box);
    }
    rtp_comp_init(&c, emit, g);
    ok = ok && rtp_comp_add_req(&c, &fr, rtp_now_us(), &rdiag) == 0;
    int surf_planes = 0;
    for (int b = 0; ok && b < nb; b++) {
        struct rtp_rc_out out;
        ok = rcf_upload(rc, v, boxes[b], boxes[b] + 3, ghost) == 0 &&
             rtp_rc_render(rc, &fr, &fr.assign[b], &out, &rdiag) == 0;
        if (!ok)
            break;
        struct rtp_framelet fl;
        rtp_rc_framelet(&out, &fr, (uint32_t)b, &fl);
        surf_planes += out.has_surf || out.w == 0;
        ok = rtp_comp_add_framelet(&c, &fl, rtp_now_us(), &rdiag) >= 0;
    }
    ok = ok && g->n == 1;
    size_t within = 0, hits = 0, depth_bad = 0;
    for (size_t i = 0; ok && i < NPX; i++) {
        int e = 0;
        for (int k = 0; k < 3; k++)
            e = fmax(e, abs((int)g->bgr[3 * i + k] - (int)abgr[3 * i + k]));
        bool h1 = isfinite(g->depth[i]), h2 = isfinite(adep[i]);
        within += e <= 2 && h1 == h2;
        hits += h2;
        depth_bad += h1 && h2 && fabsf(g->depth[i] - adep[i]) > 1e-3f * (float)rcf_diag(v);
    }
    tap_ok(ok && surf_planes == nb,
           "%s: %d bricks render, send their surface planes and merge into one frame (%s)", what,
           nb, ok ? "" : rdiag.msg);
    tap_ok(ok && within * 1000 >= (size_t)NPX * 999 && depth_bad == 0 && hits > NPX / 10,
           "%s, %d bricks: %.3f%% of pixels within 2/255 of one raycaster (%zu hit, %zu "
           "depths off)",
           what, nb, 100.0 * (double)within / NPX, hits, depth_bad);
    rtp_comp_fini(&c);
    free(g);
    rcf_upload_whole(rc, v);
}

int main(void)
{
    struct rtp_rc *rc = rcf_rc(false);
    struct rcf_vol v;
    struct rtp_phantom_desc pd;
    struct rtp_frame_req fr, f1;
    const double d1[3] = {1.0, -0.7, 0.45};
    const double skin_skull[2] = {RTP_HEAD_ISO_SKIN, RTP_HEAD_ISO_SKULL};
    const double skull_skin[2] = {RTP_HEAD_ISO_SKULL, RTP_HEAD_ISO_SKIN};

    memset(&pd, 0, sizeof pd);
    pd.kind = RTP_PHANTOM_HEAD;
    pd.sizes[0] = 64;
    pd.sizes[1] = 64;
    pd.sizes[2] = 40;
    pd.edge = 1.0;
    if (rcf_make(&v, &pd, RTP_VOXEL_U8) || rcf_upload_whole(rc, &v))
        return tap_ok(false, "head uploaded"), 1;
    rcf_frame(&fr, &v, W, H, d1, 1.4, RTP_HEAD_ISO_SKIN, RTP_SHADE_PHONG);

    /* the single surface is the frame of version 2: reference as today */
    vs_ref(rc, &v, &fr, "skin alone, opaque");
    surfaces(&fr, 2, skin_skull, (const float[]){0.3f, 1.0f});
    vs_ref(rc, &v, &fr, "skin 0.3 over skull 1, phong");
    fr.shade = RTP_SHADE_CURV_MEAN;
    vs_ref(rc, &v, &fr, "skin 0.3 over skull 1, curv-mean");
    fr.shade = RTP_SHADE_NORMALS;
    surfaces(&fr, 2, skull_skin, (const float[]){0.8f, 0.45f});
    vs_ref(rc, &v, &fr, "skull 0.8 and skin 0.45 (listed inner first), normals");
    fr.shade = RTP_SHADE_PHONG;
    surfaces(&fr, 3, (const double[]){RTP_HEAD_ISO_SKIN, 1030.0, RTP_HEAD_ISO_SKULL},
             (const float[]){0.25f, 0.4f, 1.0f});
    vs_ref(rc, &v, &fr, "three surfaces");
    surfaces(&fr, 4, (const double[]){RTP_HEAD_ISO_SKIN, 800.0, 1030.0, RTP_HEAD_ISO_SKULL},
             (const float[]){0.2f, 0.2f, 0.3f, 0.6f});
    vs_ref(rc, &v, &fr, "four surfaces, none opaque");
    fr.nth = 2;
    surfaces(&fr, 2, skin_skull, (const float[]){0.3f, 1.0f});
    vs_ref(rc, &v, &fr, "skin 0.3 over skull 1, nth 2");

    /* the blend shows both: the translucent skin changes the picture of
     * the skin alone, and the skull's colour shows through it */
    f1 = fr;
    surfaces(&f1, 1, skin_skull, (const float[]){1.0f});
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0,
           "skin 0.3 over skull 1 and skin alone render");
    size_t changed = 0, skinhits = 0;
    for (size_t i = 0; i < NPX; i++) {
        skinhits += isfinite(bdep[i]);
        changed += isfinite(bdep[i]) && memcmp(abgr + 3 * i, bbgr + 3 * i, 3) != 0;
    }
    tap_ok(changed * 2 > skinhits,
           "skin 0.3 over skull 1: %zu of the skin's %zu pixels differ "
           "from the opaque skin",
           changed, skinhits);

    /* opacity 1 outside = the outer alone; opacity 0 = the inner alone */
    fr.nth = 1;
    f1 = fr;
    surfaces(&f1, 1, skin_skull, (const float[]){1.0f});
    surfaces(&fr, 2, skin_skull, (const float[]){1.0f, 0.3f});
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "skin at opacity 1 over skull 0.3 = skin alone (bit-identical)");
    surfaces(&fr, 2, skin_skull, (const float[]){0.0f, 0.6f});
    surfaces(&f1, 1, skin_skull + 1, (const float[]){0.6f});
    memcpy(f1.surf[0].rgb, fr.surf[1].rgb, sizeof f1.surf[0].rgb); /* the skull's colour */
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "skin at opacity 0 over skull 0.6 = skull 0.6 alone (bit-identical)");
    surfaces(&fr, 2, skin_skull, (const float[]){0.0f, 1.0f});
    surfaces(&f1, 1, skin_skull + 1, (const float[]){1.0f});
    memcpy(f1.surf[0].rgb, fr.surf[1].rgb, sizeof f1.surf[0].rgb); /* the skull's colour */
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "skin at opacity 0 over skull 1 = skull alone (bit-identical)");
    surfaces(&fr, 2, skin_skull, (const float[]){0.0f, 0.0f});
    bool none = render(rc, &fr, abgr, adep) == 0;
    for (size_t i = 0; none && i < NPX; i++)
        none = !isfinite(adep[i]) && !abgr[3 * i] && !abgr[3 * i + 1] && !abgr[3 * i + 2];
    tap_ok(none, "every surface at opacity 0: no hit anywhere");

    /* nth strips crossings of any surface: skin 1 over skull 1 with nth 2
     * shows the skull where the ray crosses it next */
    surfaces(&fr, 2, skin_skull, (const float[]){1.0f, 1.0f});
    fr.nth = 2;
    f1 = fr;
    f1.nth = 1;
    surfaces(&f1, 1, skin_skull, (const float[]){1.0f});
    int strip_ok = render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0;
    size_t behind = 0, hits2 = 0;
    for (size_t i = 0; strip_ok && i < NPX; i++) {
        hits2 += isfinite(adep[i]);
        behind += isfinite(adep[i]) && !(adep[i] > bdep[i]);
    }
    tap_ok(strip_ok && hits2 > NPX / 10 && behind == 0,
           "nth 2 with two surfaces: every hit lies behind the first crossing (%zu hits, %zu not)",
           hits2, behind);
    fr.nth = 1;

    /* skipping and the proxy change no pixel */
    surfaces(&fr, 3, (const double[]){RTP_HEAD_ISO_SKIN, 1030.0, RTP_HEAD_ISO_SKULL},
             (const float[]){0.3f, 0.5f, 1.0f});
    f1 = fr;
    f1.flags |= RTP_FRAME_NO_SKIP;
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "three surfaces: skipping changes no pixel");
    rtp_rc_set_proxy(rc, false);
    tap_ok(render(rc, &fr, bbgr, bdep) == 0 && same(),
           "three surfaces: the proxy pass changes no pixel");
    rtp_rc_set_proxy(rc, true);
    surfaces(&fr, 2, skin_skull, (const float[]){0.3f, 1.0f}); /* between-blocks skipped */
    f1 = fr;
    f1.flags |= RTP_FRAME_NO_SKIP;
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "two surfaces (blocks between them skipped): skipping changes no pixel");
    f1 = fr;
    f1.nth = 2;
    fr.nth = 2;
    f1.flags |= RTP_FRAME_NO_SKIP;
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "two surfaces, nth 2: skipping changes no pixel");
    fr.nth = 1;
    for (int k = 0; k < 2; k++) { /* from inside the head: rays start between the isovalues */
        struct rtp_frame_req g = fr;
        g.eye[0] = g.center[0] + 4.0f;
        g.eye[1] = g.center[1] - 3.0f;
        g.eye[2] = g.center[2] + 2.0f;
        if (k)
            g.flags |= RTP_FRAME_NO_SKIP;
        if (render(rc, &g, k ? bbgr : abgr, k ? bdep : adep))
            break;
    }
    tap_ok(same(), "two surfaces, the eye inside the head: skipping changes no pixel");
    surfaces(&fr, 3, (const double[]){RTP_HEAD_ISO_SKIN, 1030.0, RTP_HEAD_ISO_SKULL},
             (const float[]){0.3f, 0.5f, 1.0f});
    f1 = fr;
    f1.flags |= RTP_FRAME_NO_SKIP;
    fr.shade = RTP_SHADE_CURV_RAW;
    f1.shade = RTP_SHADE_CURV_RAW;
    tap_ok(render(rc, &fr, abgr, adep) == 0 && render(rc, &f1, bbgr, bdep) == 0 && same(),
           "three surfaces, curvature-raw: skipping changes no pixel");
    fr.shade = RTP_SHADE_PHONG;

    /* bricks = one raycaster */
    surfaces(&fr, 2, skin_skull, (const float[]){0.3f, 1.0f});
    const uint32_t b2[2][6] = {{0, 0, 0, 30, 64, 40}, {30, 0, 0, 34, 64, 40}};
    const uint32_t b3[3][6] = {
        {0, 0, 0, 64, 21, 40}, {0, 21, 0, 64, 22, 40}, {0, 43, 0, 64, 21, 40}};
    const uint32_t b4[4][6] = {{0, 0, 0, 32, 32, 40},
                               {32, 0, 0, 32, 32, 40},
                               {0, 32, 0, 32, 32, 40},
                               {32, 32, 0, 32, 32, 40}};
    bricks(rc, &v, &fr, 2, b2, "skin 0.3 over skull 1");
    bricks(rc, &v, &fr, 3, b3, "skin 0.3 over skull 1");
    bricks(rc, &v, &fr, 4, b4, "skin 0.3 over skull 1");
    surfaces(&fr, 4, (const double[]){RTP_HEAD_ISO_SKIN, 800.0, 1030.0, RTP_HEAD_ISO_SKULL},
             (const float[]){0.2f, 0.2f, 0.3f, 0.6f});
    fr.shade = RTP_SHADE_CURV_MEAN;
    bricks(rc, &v, &fr, 4, b4, "four surfaces, curv-mean");
    fr.shade = RTP_SHADE_PHONG;
    fr.nth = 2;
    surfaces(&fr, 2, skin_skull, (const float[]){0.5f, 1.0f});
    bricks(rc, &v, &fr, 3, b3, "skin 0.5 over skull 1, nth 2");

    rcf_free(&v);
    rtp_rc_destroy(&rc);
    return tap_done();
}
