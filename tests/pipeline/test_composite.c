/* test-pipeline-composite: the compositor's merge core on hand-made framelets — tile
 * placement, nearest depth, the n-th hit of merged lists, deadlines that
 * send degraded frames naming the missing rank, late and superseded frames,
 * and framelets that contradict their FRAME_REQ. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "compositor/compositor.h"
#include "tests/tap.h"

#define W 8
#define H 6

struct got {
    int n;
    uint64_t id[16];
    uint8_t flags[16];
    uint32_t nmissing[16], missing0[16], nranks[16];
    struct rtp_rank_time ranks[16][4]; /* the first 4 ranks of each frame */
    uint8_t bgr[W * H * 3];
    float depth[W * H];
    float curv[W * H * 2];
    bool has_curv;
};

static int emit(void *user, const struct rtp_frame *f)
{
    struct got *g = user;
    if (g->n < 16) {
        g->id[g->n] = f->frame_id;
        g->flags[g->n] = f->flags;
        g->nmissing[g->n] = f->nmissing;
        g->missing0[g->n] = f->nmissing ? f->missing[0] : 9999;
        g->nranks[g->n] = f->nranks;
        for (uint32_t i = 0; i < f->nranks && i < 4; i++)
            g->ranks[g->n][i] = f->ranks[i];
    }
    g->n++;
    if (f->width == W && f->height == H) {
        memcpy(g->bgr, f->bgr, sizeof g->bgr);
        memcpy(g->depth, f->depth, sizeof g->depth);
        g->has_curv = f->has_curv;
        if (f->has_curv)
            memcpy(g->curv, f->curv, sizeof g->curv);
    }
    return 0;
}

static void req_init(struct rtp_frame_req *q, uint64_t id, enum rtp_decomp dc, uint32_t nranks,
                     uint32_t nth)
{
    memset(q, 0, sizeof *q);
    q->frame_id = id;
    q->width = W;
    q->height = H;
    q->nth = nth;
    rtp_frame_req_one_surface(q, 0.5f);
    q->decomp = (uint8_t)dc;
    q->shade = RTP_SHADE_CURV_RAW;
    q->deadline_ms = 100;
    q->nassign = nranks;
    for (uint32_t i = 0; i < nranks; i++) {
        q->assign[i].rank = i;
        if (dc == RTP_DECOMP_SCREEN) { /* vertical strips */
            uint32_t x0 = W * i / nranks, x1 = W * (i + 1) / nranks;
            q->assign[i].box[0] = x0;
            q->assign[i].box[2] = x1 - x0;
            q->assign[i].box[3] = H;
        }
    }
}

struct planes {
    uint8_t bgr[W * H * 3 * 4];
    float depth[W * H * 4];
    float curv[W * H * 2 * 4];
};

static void fl_init(struct rtp_framelet *fl, struct planes *p, uint64_t id, uint32_t rank,
                    enum rtp_decomp dc, uint32_t x, uint32_t w, uint32_t nl)
{
    memset(fl, 0, sizeof *fl);
    fl->frame_id = id;
    fl->rank = rank;
    fl->decomp = (uint8_t)dc;
    fl->nlayers = (uint8_t)nl;
    fl->has_curv = 1;
    fl->width = W;
    fl->height = H;
    fl->x = x;
    fl->y = 0;
    fl->w = w;
    fl->h = H;
    fl->render_ms = 1.5f + (float)rank;
    fl->cpu_ms = 1.25f + (float)rank;
    fl->pixels = 10 + rank;
    fl->bgr = p->bgr;
    fl->depth = (const uint8_t *)p->depth;
    fl->curv = (const uint8_t *)p->curv;
}

/* Depth of brick b's layer l at pixel p: a deterministic interleaving. */
static float brick_depth(uint32_t b, uint32_t l, uint32_t p)
{
    if ((p + b) % 5 == 0)
        return INFINITY; /* a few pixels without a hit in this brick */
    return 10.0f + (float)l * 3.0f + (float)((p * 7 + b * 3) % 11) * 0.25f + b * 0.01f;
}

static void test_screen(void)
{
    struct got g;
    memset(&g, 0, sizeof g);
    struct rtp_comp c;
    rtp_comp_init(&c, emit, &g);
    struct rtp_frame_req q;
    req_init(&q, 5, RTP_DECOMP_SCREEN, 3, 1);
    struct rtp_diag d = {{0}};
    tap_ok(rtp_comp_add_req(&c, &q, 1000, &d) == 0, "screen: FRAME_REQ registered");
    static struct planes p;
    for (uint32_t r = 0; r < 3; r++) {
        struct rtp_framelet fl;
        uint32_t x = q.assign[r].box[0], w = q.assign[r].box[2];
        fl_init(&fl, &p, 5, r, RTP_DECOMP_SCREEN, x, w, 1);
        for (uint32_t i = 0; i < w * H; i++) {
            p.bgr[3 * i] = (uint8_t)(r * 50 + 1);
            p.bgr[3 * i + 1] = (uint8_t)i;
            p.bgr[3 * i + 2] = 7;
            p.depth[i] = (float)(r * 100 + i);
            p.curv[2 * i] = (float)r;
            p.curv[2 * i + 1] = -(float)r;
        }
        int rc = rtp_comp_add_framelet(&c, &fl, 2000 + r, &d);
        tap_ok(rc == RTP_COMP_ACCEPTED, "screen: framelet of rank %u accepted (%d %s)", r, rc,
               d.msg);
        tap_ok(g.n == (r == 2 ? 1 : 0), "screen: frame out only when complete (%d after %u)", g.n,
               r + 1);
    }
    bool place = true;
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++) {
            uint32_t r = 0;
            while (r + 1 < 3 && x >= q.assign[r + 1].box[0])
                r++;
            uint32_t i = y * q.assign[r].box[2] + (x - q.assign[r].box[0]);
            size_t o = y * W + x;
            if (g.bgr[3 * o] != r * 50 + 1 || g.bgr[3 * o + 1] != (uint8_t)i ||
                g.depth[o] != (float)(r * 100 + i) || g.curv[2 * o] != (float)r)
                place = false;
        }
    tap_ok(place, "screen: every tile lands at its place (colour, depth, curvature)");
    tap_ok(g.flags[0] == 0 && g.nmissing[0] == 0 && g.nranks[0] == 3,
           "screen: complete frame not degraded, 3 rank times");
    bool costs = true;
    for (uint32_t i = 0; i < 3; i++) {
        const struct rtp_rank_time *t = &g.ranks[0][i];
        costs = costs && t->rank == i && t->render_ms == 1.5f + (float)i &&
                t->cpu_ms == 1.25f + (float)i && t->pixels == 10 + i;
    }
    tap_ok(costs, "screen: FRAME carries each rank's render_ms, cpu_ms and pixels");
    struct rtp_framelet fl;
    fl_init(&fl, &p, 5, 0, RTP_DECOMP_SCREEN, 0, 2, 1);
    tap_ok(rtp_comp_add_framelet(&c, &fl, 3000, &d) == RTP_COMP_LATE,
           "screen: a late framelet of a sent frame is dropped by id");
    tap_ok(c.n_late == 1, "screen: late framelet counted");
    rtp_comp_fini(&c);
}

static void test_object(uint32_t nth, uint32_t nbricks)
{
    struct got g;
    memset(&g, 0, sizeof g);
    struct rtp_comp c;
    rtp_comp_init(&c, emit, &g);
    struct rtp_frame_req q;
    req_init(&q, 1, RTP_DECOMP_OBJECT, nbricks, nth);
    struct rtp_diag d = {{0}};
    rtp_comp_add_req(&c, &q, 0, &d);
    static struct planes p;
    for (uint32_t b = 0; b < nbricks; b++) {
        struct rtp_framelet fl;
        fl_init(&fl, &p, 1, b, RTP_DECOMP_OBJECT, 0, W, nth);
        for (uint32_t l = 0; l < nth; l++)
            for (uint32_t i = 0; i < W * H; i++) {
                size_t o = l * W * H + i;
                p.depth[o] = brick_depth(b, l, i);
                if (l > 0 && isinf(p.depth[o - W * H]))
                    p.depth[o] = INFINITY; /* lists are nearest first */
                p.bgr[3 * o] = (uint8_t)b;
                p.bgr[3 * o + 1] = (uint8_t)l;
                p.bgr[3 * o + 2] = (uint8_t)i;
                p.curv[2 * o] = (float)(b * 10 + l);
                p.curv[2 * o + 1] = 0.5f;
            }
        int rc = rtp_comp_add_framelet(&c, &fl, 10, &d);
        tap_ok(rc == 0, "object nth %u: brick %u accepted (%s)", nth, b, d.msg);
    }
    tap_ok(g.n == 1, "object nth %u: one frame out", nth);
    /* Brute force: all hits of all bricks sorted, the nth one. */
    bool ok = true;
    for (uint32_t i = 0; i < W * H && ok; i++) {
        float best[64];
        uint32_t who[64], lay[64], n = 0;
        for (uint32_t b = 0; b < nbricks; b++)
            for (uint32_t l = 0; l < nth; l++) {
                float dd = brick_depth(b, l, i);
                bool dead = isinf(brick_depth(b, 0, i));
                if (isinf(dd) || dead)
                    continue;
                uint32_t k = n++;
                while (k > 0 && best[k - 1] > dd) {
                    best[k] = best[k - 1];
                    who[k] = who[k - 1];
                    lay[k] = lay[k - 1];
                    k--;
                }
                best[k] = dd;
                who[k] = b;
                lay[k] = l;
            }
        if (n < nth) {
            ok = isinf(g.depth[i]) && g.bgr[3 * i] == 0 && g.bgr[3 * i + 1] == 0;
        } else {
            uint32_t k = nth - 1;
            ok = g.depth[i] == best[k] && g.bgr[3 * i] == who[k] && g.bgr[3 * i + 1] == lay[k] &&
                 g.curv[2 * i] == (float)(who[k] * 10 + lay[k]);
        }
        if (!ok)
            printf("# pixel %u: got depth %g bgr %u,%u\n", i, g.depth[i], g.bgr[3 * i],
                   g.bgr[3 * i + 1]);
    }
    tap_ok(ok,
           "object nth %u, %u bricks: every pixel shows hit number %u of the merged "
           "hit lists (depth, colour, curvature), background where fewer",
           nth, nbricks, nth);
    rtp_comp_fini(&c);
}

static void test_deadline(void)
{
    struct got g;
    memset(&g, 0, sizeof g);
    struct rtp_comp c;
    rtp_comp_init(&c, emit, &g);
    struct rtp_frame_req q;
    struct rtp_diag d = {{0}};
    struct planes p;
    memset(&p, 0, sizeof p);
    req_init(&q, 10, RTP_DECOMP_OBJECT, 3, 1);
    rtp_comp_add_req(&c, &q, 1000000, &d);
    struct rtp_framelet fl;
    fl_init(&fl, &p, 10, 0, RTP_DECOMP_OBJECT, 0, W, 1);
    rtp_comp_add_framelet(&c, &fl, 1010000, &d);
    fl.rank = 2;
    rtp_comp_add_framelet(&c, &fl, 1020000, &d);
    rtp_comp_tick(&c, 1050000);
    tap_ok(g.n == 0, "deadline: nothing sent before the deadline");
    tap_ok(rtp_comp_wait_us(&c, 1050000) == 50000,
           "deadline: counted 100 ms from the FRAME_REQ (%lld us left)",
           (long long)rtp_comp_wait_us(&c, 1050000));
    rtp_comp_tick(&c, 1110000);
    tap_ok(g.n == 1 && (g.flags[0] & RTP_FRAME_DEGRADED), "deadline: frame sent degraded");
    tap_ok(g.nmissing[0] == 1 && g.missing0[0] == 1 && g.nranks[0] == 2,
           "deadline: the missing rank 1 is named, two ranks timed");
    fl.rank = 1;
    tap_ok(rtp_comp_add_framelet(&c, &fl, 1120000, &d) == RTP_COMP_LATE,
           "deadline: rank 1's framelet arriving afterwards is dropped");
    tap_ok(g.n == 1, "deadline: and sends nothing");

    /* Frames 11 and 12 wait; 12 completes first: 11 goes out degraded. */
    req_init(&q, 11, RTP_DECOMP_SCREEN, 2, 1);
    rtp_comp_add_req(&c, &q, 2000000, &d);
    req_init(&q, 12, RTP_DECOMP_SCREEN, 2, 1);
    rtp_comp_add_req(&c, &q, 2000000, &d);
    fl_init(&fl, &p, 11, 0, RTP_DECOMP_SCREEN, 0, W / 2, 1);
    rtp_comp_add_framelet(&c, &fl, 2010000, &d);
    fl_init(&fl, &p, 12, 0, RTP_DECOMP_SCREEN, 0, W / 2, 1);
    rtp_comp_add_framelet(&c, &fl, 2020000, &d);
    fl_init(&fl, &p, 12, 1, RTP_DECOMP_SCREEN, W / 2, W / 2, 1);
    rtp_comp_add_framelet(&c, &fl, 2030000, &d);
    tap_ok(g.n == 3 && g.id[1] == 11 && g.id[2] == 12,
           "supersede: the older frame goes out first (ids %llu, %llu)",
           (unsigned long long)g.id[1], (unsigned long long)g.id[2]);
    tap_ok((g.flags[1] & RTP_FRAME_DEGRADED) && g.missing0[1] == 1 && g.flags[2] == 0,
           "supersede: frame 11 degraded naming rank 1, frame 12 complete");

    /* More frames than slots: the oldest is forced out. */
    for (uint64_t id = 20; id < 20 + RTP_COMP_SLOTS + 1; id++) {
        req_init(&q, id, RTP_DECOMP_SCREEN, 2, 1);
        rtp_comp_add_req(&c, &q, 3000000, &d);
    }
    tap_ok(g.n == 4 && g.id[3] == 20 && (g.flags[3] & RTP_FRAME_DEGRADED) && g.nmissing[3] == 2,
           "slots: a FRAME_REQ beyond %d waiting frames forces the oldest out, "
           "degraded",
           RTP_COMP_SLOTS);
    req_init(&q, 15, RTP_DECOMP_SCREEN, 2, 1);
    rtp_comp_add_req(&c, &q, 3000000, &d);
    tap_ok(g.n == 4, "an old FRAME_REQ id is ignored");
    rtp_comp_flush(&c);
    tap_ok(g.n == 4 + RTP_COMP_SLOTS, "flush sends every waiting frame");
    fl_init(&fl, &p, 99, 0, RTP_DECOMP_SCREEN, 0, W / 2, 1);
    tap_ok(rtp_comp_add_framelet(&c, &fl, 4000000, &d) == RTP_COMP_UNKNOWN,
           "a framelet of a frame not yet requested is reported unknown");
    rtp_comp_fini(&c);
}

/* Object space framelets may carry only the brick's screen rectangle. */
static void test_subrect(void)
{
    struct got g;
    memset(&g, 0, sizeof g);
    struct rtp_comp c;
    rtp_comp_init(&c, emit, &g);
    struct rtp_frame_req q;
    struct rtp_diag d = {{0}};
    req_init(&q, 1, RTP_DECOMP_OBJECT, 2, 1);
    rtp_comp_add_req(&c, &q, 0, &d);
    static struct planes p;
    memset(&p, 0, sizeof p);
    struct rtp_framelet fl;
    /* rank 0: columns 1..4, depth 5; rank 1: columns 3..7, depth 3 */
    fl_init(&fl, &p, 1, 0, RTP_DECOMP_OBJECT, 1, 4, 1);
    for (uint32_t i = 0; i < 4 * H; i++) {
        p.depth[i] = 5;
        p.bgr[3 * i] = 10;
    }
    rtp_comp_add_framelet(&c, &fl, 1, &d);
    fl_init(&fl, &p, 1, 1, RTP_DECOMP_OBJECT, 3, 5, 1);
    for (uint32_t i = 0; i < 5 * H; i++) {
        p.depth[i] = 3;
        p.bgr[3 * i] = 20;
    }
    rtp_comp_add_framelet(&c, &fl, 2, &d);
    bool ok = g.n == 1;
    for (uint32_t y = 0; y < H && ok; y++)
        for (uint32_t x = 0; x < W && ok; x++) {
            size_t o = y * W + x;
            float want = x >= 3 ? 3 : (x >= 1 ? 5 : INFINITY);
            uint8_t col = x >= 3 ? 20 : (x >= 1 ? 10 : 0);
            ok = g.depth[o] == want && g.bgr[3 * o] == col;
        }
    tap_ok(ok, "object space: framelets of sub-rectangles merge at their place");
    rtp_comp_fini(&c);

    /* a 0x0 framelet (a brick out of view or empty at the isovalue) counts
     * as arrived and adds nothing; in screen space it is refused */
    memset(&g, 0, sizeof g);
    rtp_comp_init(&c, emit, &g);
    req_init(&q, 2, RTP_DECOMP_OBJECT, 2, 1);
    rtp_comp_add_req(&c, &q, 0, &d);
    fl_init(&fl, &p, 2, 0, RTP_DECOMP_OBJECT, 0, 0, 1);
    fl.h = 0;
    int r0 = rtp_comp_add_framelet(&c, &fl, 1, &d);
    fl_init(&fl, &p, 2, 1, RTP_DECOMP_OBJECT, 3, 5, 1);
    rtp_comp_add_framelet(&c, &fl, 2, &d);
    ok = r0 == RTP_COMP_ACCEPTED && g.n == 1 && g.nmissing[0] == 0 && g.flags[0] == 0;
    for (uint32_t y = 0; y < H && ok; y++)
        for (uint32_t x = 0; x < W && ok; x++)
            ok = g.depth[y * W + x] == (x >= 3 ? 3 : INFINITY);
    tap_ok(ok, "object space: a 0x0 framelet completes its rank and adds no pixel (%d)", r0);
    rtp_comp_fini(&c);
    memset(&g, 0, sizeof g);
    rtp_comp_init(&c, emit, &g);
    req_init(&q, 3, RTP_DECOMP_SCREEN, 2, 1);
    rtp_comp_add_req(&c, &q, 0, &d);
    fl_init(&fl, &p, 3, 0, RTP_DECOMP_SCREEN, 0, 0, 1);
    fl.h = 0;
    tap_ok(rtp_comp_add_framelet(&c, &fl, 1, &d) == RTP_ERANGE,
           "screen space: a 0x0 tile is refused");
    rtp_comp_fini(&c);
}

static void test_bad(void)
{
    struct got g;
    memset(&g, 0, sizeof g);
    struct rtp_comp c;
    rtp_comp_init(&c, emit, &g);
    struct rtp_frame_req q;
    struct rtp_diag d = {{0}};
    struct planes p;
    memset(&p, 0, sizeof p);
    req_init(&q, 1, RTP_DECOMP_SCREEN, 2, 1);
    rtp_comp_add_req(&c, &q, 0, &d);
    struct rtp_framelet fl;
    fl_init(&fl, &p, 1, 7, RTP_DECOMP_SCREEN, 0, W / 2, 1);
    int rc = rtp_comp_add_framelet(&c, &fl, 1, &d);
    tap_ok(rc < 0 && strstr(d.msg, "rank 7"), "bad: unknown rank rejected: %s", d.msg);
    fl_init(&fl, &p, 1, 0, RTP_DECOMP_SCREEN, 1, W / 2, 1);
    rc = rtp_comp_add_framelet(&c, &fl, 1, &d);
    tap_ok(rc < 0 && strstr(d.msg, "assigned"), "bad: wrong tile rejected: %s", d.msg);
    fl_init(&fl, &p, 1, 0, RTP_DECOMP_OBJECT, 0, W / 2, 1);
    rc = rtp_comp_add_framelet(&c, &fl, 1, &d);
    tap_ok(rc < 0 && strstr(d.msg, "decomp"), "bad: wrong decomposition rejected: %s", d.msg);
    fl_init(&fl, &p, 1, 0, RTP_DECOMP_SCREEN, 0, W / 2, 1);
    fl.width = W * 2;
    rc = rtp_comp_add_framelet(&c, &fl, 1, &d);
    tap_ok(rc < 0 && strstr(d.msg, "image"), "bad: wrong image size rejected: %s", d.msg);
    fl_init(&fl, &p, 1, 0, RTP_DECOMP_SCREEN, 0, W / 2, 1);
    tap_ok(rtp_comp_add_framelet(&c, &fl, 1, &d) == 0, "bad: then a good one is accepted");
    rc = rtp_comp_add_framelet(&c, &fl, 1, &d);
    tap_ok(rc < 0 && strstr(d.msg, "twice"), "bad: a duplicate is rejected: %s", d.msg);
    tap_ok(g.n == 0 && c.n_bad == 5, "bad: nothing sent, 5 counted");
    rtp_comp_fini(&c);
}

static void test_speed(void)
{
    /* 4 framelets of 1024^2 depth-composited: target <= 10 ms (one core). */
    enum { S = 1024 };
    size_t px = (size_t)S * S;
    uint8_t *bgr = malloc(px * 3);
    float *dep = malloc(px * 4);
    if (!bgr || !dep) {
        tap_ok(false, "speed: no memory");
        free(bgr);
        free(dep);
        return;
    }
    struct rtp_comp c;
    rtp_comp_init(&c, NULL, NULL);
    struct rtp_frame_req *q = calloc(1, sizeof *q);
    q->width = S;
    q->height = S;
    q->nth = 1;
    q->decomp = RTP_DECOMP_OBJECT;
    q->shade = RTP_SHADE_PHONG;
    q->deadline_ms = 1000;
    q->nassign = 4;
    for (uint32_t i = 0; i < 4; i++)
        q->assign[i].rank = i;
    struct rtp_diag d = {{0}};
    float best = 1e9f;
    for (int it = 0; it < 5; it++) {
        q->frame_id = (uint64_t)it;
        rtp_comp_add_req(&c, q, 0, &d);
        uint64_t t0 = rtp_now_us();
        for (uint32_t b = 0; b < 4; b++) {
            for (size_t i = 0; i < px; i++)
                dep[i] = (i + b * 7919) % 13 == 0 ? INFINITY : (float)((i * 31 + b * 17) % 97);
            memset(bgr, (int)b, px * 3);
            struct rtp_framelet fl;
            memset(&fl, 0, sizeof fl);
            fl.frame_id = q->frame_id;
            fl.rank = b;
            fl.decomp = RTP_DECOMP_OBJECT;
            fl.nlayers = 1;
            fl.width = fl.w = S;
            fl.height = fl.h = S;
            fl.bgr = bgr;
            fl.depth = (const uint8_t *)dep;
            t0 = b == 0 ? rtp_now_us() : t0;
            rtp_comp_add_framelet(&c, &fl, 1, &d);
        }
        (void)t0;
        if (c.out.composite_ms < best)
            best = c.out.composite_ms;
    }
    printf("# composite of 4 framelets 1024x1024 (object space): %.2f ms (best of 5)\n", best);
#if defined(__SANITIZE_ADDRESS__)
    bool timed = false; /* instrumented code: the time means nothing */
#else
    bool timed = !getenv("RTP_MEMCHECK");
#endif
    if (timed)
        tap_ok(best < 40.0f,
               "speed: 4 framelets of 1024^2 composite in %.2f ms (target "
               "10 ms; the test allows 40 on a loaded machine)",
               best);
    else
        printf("# speed not checked under a sanitizer or valgrind\n");
    free(q);
    rtp_comp_fini(&c);
    free(bgr);
    free(dep);
}

/* Several surfaces, object space: two bricks' hit lists (with their
 * surface planes) merged by depth and blended front to back with the
 * FRAME_REQ's opacities; nth strips the nearest; a brick without a surface
 * plane is refused. */
static void test_surfaces(void)
{
    struct got g;
    struct rtp_comp c;
    struct rtp_frame_req q;
    static struct planes p[2];
    static uint8_t surf[2][W * H * 2];
    struct rtp_diag d = {{0}};
    for (uint32_t nth = 1; nth <= 2; nth++) {
        memset(&g, 0, sizeof g);
        rtp_comp_init(&c, emit, &g);
        req_init(&q, 1, RTP_DECOMP_OBJECT, 2, nth);
        q.shade = RTP_SHADE_PHONG;
        q.nsurf = 2;
        q.surf[1] = q.surf[0];
        q.surf[0].opacity = 0.5f;
        q.surf[1].opacity = 1.0f;
        int rc = rtp_comp_add_req(&c, &q, 0, &d);
        /* brick 0: surface 0 at depth 10 (grey 200) on every pixel; brick 1:
         * surface 1 at depth 5 on even pixels (grey 40), 20 on odd (100) */
        for (int b = 0; b < 2; b++)
            for (uint32_t i = 0; i < W * H; i++) {
                bool even = i % 2 == 0;
                p[b].depth[i] = b == 0 ? 10.0f : even ? 5.0f : 20.0f;
                memset(p[b].bgr + 3 * i, b == 0 ? 200 : even ? 40 : 100, 3);
                surf[b][i] = (uint8_t)b;
            }
        struct rtp_framelet fl;
        fl_init(&fl, &p[0], 1, 0, RTP_DECOMP_OBJECT, 0, W, 1);
        fl.has_curv = 0;
        int bad = rtp_comp_add_framelet(&c, &fl, 0, &d);
        bool refused = bad < 0 && strstr(d.msg, "has_surf 0");
        fl.has_surf = 1;
        fl.surf = surf[0];
        rc = rc ? rc : rtp_comp_add_framelet(&c, &fl, 0, &d);
        fl_init(&fl, &p[1], 1, 1, RTP_DECOMP_OBJECT, 0, W, 1);
        fl.has_curv = 0;
        fl.has_surf = 1;
        fl.surf = surf[1];
        rc = rc ? rc : rtp_comp_add_framelet(&c, &fl, 0, &d);
        size_t okpx = 0;
        for (uint32_t i = 0; i < W * H; i++) {
            bool even = i % 2 == 0;
            /* nth 1, even: 40 opaque in front; odd: 0.5 of 200 over 100 */
            int want = nth == 1 ? (even ? 40 : 150) : (even ? 200 : 100);
            float wd = nth == 1 ? (even ? 5.0f : 10.0f) : (even ? 10.0f : 20.0f);
            if (nth == 2 && even) /* 200 at 0.5 alone over black */
                want = 100;
            okpx += g.bgr[3 * i] == want && g.bgr[3 * i + 2] == want && g.depth[i] == wd;
        }
        tap_ok(refused, "several surfaces: a brick without its surface plane is refused (%s)",
               d.msg);
        tap_ok(rc == 0 && g.n == 1 && okpx == W * H,
               "several surfaces, nth %u: 2 bricks' lists merged by depth and blended (%zu of %d "
               "pixels right)",
               nth, okpx, W * H);
        rtp_comp_fini(&c);
    }
}

int main(void)
{
    test_screen();
    test_object(1, 3);
    test_object(2, 3);
    test_object(3, 4);
    test_deadline();
    test_subrect();
    test_surfaces();
    test_bad();
    test_speed();
    return tap_done();
}
