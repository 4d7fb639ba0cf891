/* compositor/composite: the merge core. Keeps up to RTP_COMP_SLOTS frames,
 * places screen tiles, keeps the nearest depth (or the n-th of the merged hit
 * lists) for bricks, and emits frames in id order on completion or deadline. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "compositor/compositor.h"

static int find_assign(const struct rtp_frame_req *req, uint32_t rank)
{
    for (uint32_t i = 0; i < req->nassign; i++)
        if (req->assign[i].rank == rank)
            return (int)i;
    return -1;
}

static void *grow(void *p, size_t bytes, bool *fail)
{
    size_t cap = 0; /* the slot keeps its capacities in pixels */
    if (rtp_grow(&p, &cap, bytes ? bytes : 1))
        *fail = true;
    return p;
}

/* Sizes the planes for req; allocates only when the image or nth grows. */
static bool want_curv(const struct rtp_frame_req *req)
{
    return req->shade == RTP_SHADE_CURV_RAW;
}

/* Sizes the planes for req; allocates only when the image or nth grows
 * (curvature planes only for curvature-raw). */
/* Entries per pixel of the hit lists for req (multi: several surfaces). */
static uint32_t list_len(const struct rtp_frame_req *req, bool multi)
{
    if (req->decomp != RTP_DECOMP_OBJECT)
        return 0;
    return multi ? RTP_HITS_MAX : req->nth > 1 ? req->nth : 0;
}

static int slot_reserve(struct rtp_comp_slot *s, const struct rtp_frame_req *req, bool multi)
{
    size_t px = (size_t)req->width * req->height;
    /* several surfaces keep their lists in lhit (curvature in lcurv) */
    size_t list = px * (multi ? 0 : list_len(req, multi));
    size_t clist = px * list_len(req, multi);
    bool fail = false;
    if (px > s->cap_px) {
        s->bgr = grow(s->bgr, px * 3, &fail);
        s->depth = grow(s->depth, px * sizeof(float), &fail);
        if (fail)
            return RTP_ENOMEM;
        s->cap_px = px;
    }
    if (list > s->cap_list) {
        s->ldepth = grow(s->ldepth, list * sizeof(float), &fail);
        s->lbgr = grow(s->lbgr, list * 3, &fail);
        s->lsurf = grow(s->lsurf, list, &fail);
        if (fail)
            return RTP_ENOMEM;
        s->cap_list = list;
    }
    if (multi && px > s->cap_lcount) {
        s->lcount = grow(s->lcount, px, &fail);
        s->lhit = grow(s->lhit, px * RTP_HITS_MAX * sizeof *s->lhit, &fail);
        if (fail)
            return RTP_ENOMEM;
        s->cap_lcount = px;
    }
    if (want_curv(req) && px > s->cap_curv) {
        s->curv = grow(s->curv, px * 2 * sizeof(float), &fail);
        if (fail)
            return RTP_ENOMEM;
        s->cap_curv = px;
    }
    if (want_curv(req) && clist > s->cap_lcurv) {
        s->lcurv = grow(s->lcurv, clist * 2 * sizeof(float), &fail);
        if (fail)
            return RTP_ENOMEM;
        s->cap_lcurv = clist;
    }
    return 0;
}

static void slot_clear(struct rtp_comp_slot *s)
{
    size_t px = (size_t)s->req.width * s->req.height;
    bool curv = want_curv(&s->req);
    if (s->multi && s->list_n) {
        /* the blend writes every pixel of the planes and reads only the
         * entries counted: clearing 8 entries a pixel was 16 MB at 512^2 */
        memset(s->lcount, 0, px);
        return;
    }
    memset(s->bgr, 0, px * 3);
    for (size_t i = 0; i < px; i++)
        s->depth[i] = INFINITY;
    if (curv)
        memset(s->curv, 0, px * 2 * sizeof(float));
    if (s->list_n) {
        size_t n = px * s->list_n;
        for (size_t i = 0; i < n; i++)
            s->ldepth[i] = INFINITY;
        memset(s->lbgr, 0, n * 3);
        memset(s->lsurf, RTP_SURF_NONE, n);
        if (curv)
            memset(s->lcurv, 0, n * 2 * sizeof(float));
    }
}

void rtp_comp_init(struct rtp_comp *c, rtp_comp_emit_fn emit, void *user)
{
    memset(c, 0, sizeof *c);
    c->emit = emit;
    c->user = user;
}

void rtp_comp_fini(struct rtp_comp *c)
{
    for (int i = 0; i < RTP_COMP_SLOTS; i++) {
        struct rtp_comp_slot *s = &c->slot[i];
        free(s->bgr);
        free(s->depth);
        free(s->curv);
        free(s->ldepth);
        free(s->lbgr);
        free(s->lcurv);
        free(s->lsurf);
        free(s->lcount);
        free(s->lhit);
    }
    memset(c, 0, sizeof *c);
}

/* The waiting slot with the smallest frame id, or NULL. */
static struct rtp_comp_slot *oldest(const struct rtp_comp *c)
{
    const struct rtp_comp_slot *best = NULL;
    for (int i = 0; i < RTP_COMP_SLOTS; i++) {
        const struct rtp_comp_slot *s = &c->slot[i];
        if (s->used && (!best || s->req.frame_id < best->req.frame_id))
            best = s;
    }
    return (struct rtp_comp_slot *)best;
}

static struct rtp_comp_slot *find_slot(struct rtp_comp *c, uint64_t id)
{
    for (int i = 0; i < RTP_COMP_SLOTS; i++)
        if (c->slot[i].used && c->slot[i].req.frame_id == id)
            return &c->slot[i];
    return NULL;
}

/* Object space, nth > 1: the output is entry nth-1 of each pixel's list. */
static void pick_nth(struct rtp_comp_slot *s)
{
    size_t px = (size_t)s->req.width * s->req.height;
    uint32_t n = s->req.nth;
    for (size_t p = 0; p < px; p++) {
        size_t k = p * n + (n - 1);
        s->depth[p] = s->ldepth[k];
        memcpy(s->bgr + p * 3, s->lbgr + k * 3, 3);
        if (want_curv(&s->req)) {
            s->curv[2 * p] = s->lcurv[2 * k];
            s->curv[2 * p + 1] = s->lcurv[2 * k + 1];
        }
    }
}

/* Object space, several surfaces: each pixel's merged list blended front
 * to back (rtp_surf_blend, as one raycaster does), the depth and curvature
 * of the first crossing blended. */
static void blend_lists(struct rtp_comp_slot *s)
{
    size_t px = (size_t)s->req.width * s->req.height;
    uint32_t n = s->list_n;
    bool curv = want_curv(&s->req);
    for (size_t p = 0; p < px; p++) {
        uint8_t c[3] = {0, 0, 0};
        const struct rtp_comp_hit *h = s->lhit + p * n;
        int f = s->lcount[p] ? rtp_surf_blend(&s->req, h->bgr, sizeof *h, &h->surf, sizeof *h,
                                              s->lcount[p], c)
                             : -1;
        size_t k = p * n + (size_t)(f >= 0 ? f : 0);
        memcpy(s->bgr + p * 3, c, 3);
        s->depth[p] = f >= 0 ? s->lhit[k].depth : INFINITY;
        if (curv) {
            s->curv[2 * p] = f >= 0 ? s->lcurv[2 * k] : 0.0f;
            s->curv[2 * p + 1] = f >= 0 ? s->lcurv[2 * k + 1] : 0.0f;
        }
    }
}

/* Sends slot s (degraded when ranks are missing) and frees the slot. */
static int emit_slot(struct rtp_comp *c, struct rtp_comp_slot *s, uint64_t now_us)
{
    struct rtp_frame *f = &c->out;
    uint64_t t0 = rtp_now_us();
    if (s->list_n && s->multi)
        blend_lists(s);
    else if (s->list_n)
        pick_nth(s);
    f->frame_id = s->req.frame_id;
    f->width = s->req.width;
    f->height = s->req.height;
    f->has_curv = want_curv(&s->req);
    f->nranks = 0;
    f->nmissing = 0;
    for (uint32_t i = 0; i < s->req.nassign; i++) {
        if (s->got[i]) {
            f->ranks[f->nranks] = s->cost[i];
            f->ranks[f->nranks].rank = s->req.assign[i].rank;
            f->nranks++;
        } else {
            f->missing[f->nmissing++] = s->req.assign[i].rank;
        }
    }
    f->flags = f->nmissing ? RTP_FRAME_DEGRADED : 0;
    s->composite_ms += (float)(rtp_now_us() - t0) / 1000.0f;
    f->composite_ms = s->composite_ms;
    f->total_ms = s->nreceived ? (float)(now_us - s->t_first_us) / 1000.0f : 0.0f;
    f->bgr = s->bgr;
    f->depth = (const uint8_t *)s->depth;
    f->curv = f->has_curv ? (const uint8_t *)s->curv : NULL;
    c->last_sent_id = s->req.frame_id;
    c->sent_any = true;
    c->n_frames++;
    if (f->nmissing)
        c->n_degraded++;
    s->used = false;
    int rc = c->emit ? c->emit(c->user, f) : 0;
    /* The next oldest frame is now at the head: its deadline clock runs. */
    struct rtp_comp_slot *h = oldest(c);
    if (h && !h->clock_started) {
        h->clock_started = true;
        h->t_start_us = now_us;
    }
    return rc;
}

int rtp_comp_add_req(struct rtp_comp *c, const struct rtp_frame_req *req, uint64_t now_us,
                     struct rtp_diag *diag)
{
    if (c->sent_any && req->frame_id <= c->last_sent_id)
        return 0;
    if (find_slot(c, req->frame_id))
        return 0;
    struct rtp_comp_slot *s = NULL;
    for (int i = 0; i < RTP_COMP_SLOTS && !s; i++)
        if (!c->slot[i].used)
            s = &c->slot[i];
    if (!s) {
        s = oldest(c);
        int rc = emit_slot(c, s, now_us);
        if (rc)
            return rc;
    }
    struct rtp_surf_set ss;
    rtp_frame_req_surfaces(req, &ss);
    int rc = slot_reserve(s, req, ss.multi);
    if (rc)
        return rtp_diag_set(diag, rc, "frame %llu: no memory for %ux%u pixels",
                            (unsigned long long)req->frame_id, req->width, req->height);
    s->req = *req;
    s->multi = ss.multi;
    s->list_n = list_len(req, ss.multi);
    s->used = true;
    s->nreceived = 0;
    s->composite_ms = 0;
    memset(s->got, 0, sizeof s->got);
    memset(s->cost, 0, sizeof s->cost);
    s->clock_started = oldest(c) == s;
    s->t_start_us = now_us;
    s->t_first_us = now_us;
    uint64_t t0 = rtp_now_us();
    slot_clear(s);
    s->composite_ms += (float)(rtp_now_us() - t0) / 1000.0f;
    /* A frame with nothing to wait for goes out at once. */
    if (req->nassign == 0)
        return emit_slot(c, s, now_us);
    return 0;
}

static void place_tile(struct rtp_comp_slot *s, const struct rtp_framelet *fl, uint32_t layer)
{
    size_t W = s->req.width;
    size_t lpx = (size_t)fl->w * fl->h;
    const uint8_t *bgr = fl->bgr + layer * lpx * 3;
    const uint8_t *dep = fl->depth + layer * lpx * 4;
    const uint8_t *cur = fl->has_curv && want_curv(&s->req) ? fl->curv + layer * lpx * 8 : NULL;
    for (uint32_t y = 0; y < fl->h; y++) {
        size_t o = (fl->y + y) * W + fl->x;
        size_t i = (size_t)y * fl->w;
        memcpy(s->bgr + o * 3, bgr + i * 3, (size_t)fl->w * 3);
        memcpy(s->depth + o, dep + i * 4, (size_t)fl->w * 4);
        if (cur)
            memcpy(s->curv + 2 * o, cur + i * 8, (size_t)fl->w * 8);
    }
}

/* Object space, nth == 1: keep the nearest depth per pixel. */
static void merge_nearest(struct rtp_comp_slot *s, const struct rtp_framelet *fl)
{
    size_t W = s->req.width;
    const uint8_t *cur = fl->has_curv && want_curv(&s->req) ? fl->curv : NULL;
    for (uint32_t y = 0; y < fl->h; y++) {
        size_t o = (fl->y + y) * W + fl->x;
        size_t i = (size_t)y * fl->w;
        float *od = s->depth + o;
        const uint8_t *fd = fl->depth + i * 4;
        for (uint32_t x = 0; x < fl->w; x++) {
            float d;
            memcpy(&d, fd + 4 * x, 4);
            if (d < od[x]) {
                od[x] = d;
                memcpy(s->bgr + (o + x) * 3, fl->bgr + (i + x) * 3, 3);
                if (cur)
                    memcpy(s->curv + 2 * (o + x), cur + (i + x) * 8, 8);
            }
        }
    }
}

/* Object space, several surfaces: insert the framelet's hits (nearest
 * first) into each pixel's list of the RTP_HITS_MAX nearest, of which
 * lcount are used (the rest is not cleared per frame). */
static void merge_multi(struct rtp_comp_slot *s, const struct rtp_framelet *fl)
{
    size_t W = s->req.width;
    const uint32_t n = s->list_n;
    bool curv = want_curv(&s->req);
    size_t lpx = (size_t)fl->w * fl->h;
    static const float zero[2] = {0, 0};
    for (uint32_t y = 0; y < fl->h; y++) {
        for (uint32_t x = 0; x < fl->w; x++) {
            size_t p = (fl->y + y) * W + fl->x + x;
            size_t i = (size_t)y * fl->w + x;
            struct rtp_comp_hit *lh = s->lhit + p * n;
            float *lc = curv ? s->lcurv + p * n * 2 : NULL;
            uint32_t c = s->lcount[p];
            for (uint32_t l = 0; l < fl->nlayers; l++) {
                float d;
                size_t fi = l * lpx + i;
                memcpy(&d, fl->depth + fi * 4, 4);
                if (!(d < INFINITY) || (c == n && !(d < lh[n - 1].depth)))
                    break; /* layers are sorted: the rest is farther */
                uint32_t k = c < n ? c : n - 1;
                while (k > 0 && lh[k - 1].depth > d) {
                    lh[k] = lh[k - 1];
                    if (lc)
                        memcpy(lc + 2 * k, lc + 2 * (k - 1), 8);
                    k--;
                }
                lh[k].depth = d;
                lh[k].surf = fl->surf[fi];
                memcpy(lh[k].bgr, fl->bgr + fi * 3, 3);
                if (lc)
                    memcpy(lc + 2 * k, fl->has_curv ? (const void *)(fl->curv + fi * 8) : zero, 8);
                c += c < n;
            }
            s->lcount[p] = (uint8_t)c;
        }
    }
}

/* Object space, nth > 1: insert the framelet's hits (nearest first) into
 * each pixel's list of the nth nearest. */
static void merge_lists(struct rtp_comp_slot *s, const struct rtp_framelet *fl)
{
    size_t W = s->req.width;
    uint32_t n = s->list_n;
    bool curv = want_curv(&s->req);
    size_t lpx = (size_t)fl->w * fl->h;
    for (uint32_t y = 0; y < fl->h; y++) {
        for (uint32_t x = 0; x < fl->w; x++) {
            size_t p = (fl->y + y) * W + fl->x + x;
            size_t i = (size_t)y * fl->w + x;
            float *ld = s->ldepth + p * n;
            uint8_t *lb = s->lbgr + p * n * 3;
            float *lc = curv ? s->lcurv + p * n * 2 : NULL;
            uint8_t *ls = s->lsurf + p * n;
            for (uint32_t l = 0; l < fl->nlayers; l++) {
                float d;
                size_t fi = l * lpx + i;
                memcpy(&d, fl->depth + fi * 4, 4);
                if (!(d < ld[n - 1]))
                    break; /* layers are sorted: the rest is farther */
                uint32_t k = n - 1;
                while (k > 0 && ld[k - 1] > d) {
                    ld[k] = ld[k - 1];
                    ls[k] = ls[k - 1];
                    memcpy(lb + k * 3, lb + (k - 1) * 3, 3);
                    if (lc) {
                        lc[2 * k] = lc[2 * (k - 1)];
                        lc[2 * k + 1] = lc[2 * (k - 1) + 1];
                    }
                    k--;
                }
                ld[k] = d;
                ls[k] = fl->has_surf ? fl->surf[fi] : 0;
                memcpy(lb + k * 3, fl->bgr + fi * 3, 3);
                if (lc && fl->has_curv) {
                    memcpy(lc + 2 * k, fl->curv + fi * 8, 8);
                } else if (lc) {
                    lc[2 * k] = 0;
                    lc[2 * k + 1] = 0;
                }
            }
        }
    }
}

int rtp_comp_add_framelet(struct rtp_comp *c, const struct rtp_framelet *fl, uint64_t now_us,
                          struct rtp_diag *diag)
{
    if (c->sent_any && fl->frame_id <= c->last_sent_id) {
        c->n_late++;
        return RTP_COMP_LATE;
    }
    struct rtp_comp_slot *s = find_slot(c, fl->frame_id);
    if (!s) {
        /* Older than every waiting frame: it was forced out already. */
        struct rtp_comp_slot *h = oldest(c);
        if (h && fl->frame_id < h->req.frame_id) {
            c->n_late++;
            return RTP_COMP_LATE;
        }
        return RTP_COMP_UNKNOWN;
    }
    const struct rtp_frame_req *req = &s->req;
    int ai = find_assign(req, fl->rank);
    int rc = 0;
    if (ai < 0) {
        rc = rtp_diag_set(diag, RTP_ERANGE,
                          "framelet of frame %llu: rank %u is not in the assignment "
                          "table (%u entries)",
                          (unsigned long long)fl->frame_id, fl->rank, req->nassign);
    } else if (s->got[ai]) {
        rc = rtp_diag_set(diag, RTP_EEXIST, "framelet of frame %llu: rank %u sent it twice",
                          (unsigned long long)fl->frame_id, fl->rank);
    } else if (fl->width != req->width || fl->height != req->height) {
        rc = rtp_diag_set(diag, RTP_ERANGE,
                          "framelet of frame %llu from rank %u: image %ux%u, the "
                          "FRAME_REQ asked for %ux%u",
                          (unsigned long long)fl->frame_id, fl->rank, fl->width, fl->height,
                          req->width, req->height);
    } else if (fl->decomp != req->decomp) {
        rc = rtp_diag_set(diag, RTP_ERANGE,
                          "framelet of frame %llu from rank %u: decomp %u, the "
                          "FRAME_REQ asked for %u",
                          (unsigned long long)fl->frame_id, fl->rank, fl->decomp, req->decomp);
    } else if (fl->nlayers < 1 ||
               ((fl->w == 0 || fl->h == 0) &&
                !(req->decomp == RTP_DECOMP_OBJECT && fl->w == 0 && fl->h == 0)) ||
               fl->x > req->width || fl->w > req->width - fl->x || fl->y > req->height ||
               fl->h > req->height - fl->y) {
        rc = rtp_diag_set(diag, RTP_ERANGE,
                          "framelet of frame %llu from rank %u: rectangle %u,%u "
                          "%ux%u (layers %u) outside the %ux%u image",
                          (unsigned long long)fl->frame_id, fl->rank, fl->x, fl->y, fl->w, fl->h,
                          fl->nlayers, req->width, req->height);
    } else if (s->multi && req->decomp == RTP_DECOMP_OBJECT && fl->w && !fl->has_surf) {
        rc = rtp_diag_set(diag, RTP_ERANGE,
                          "framelet of frame %llu from rank %u: has_surf 0, but a frame of "
                          "several surfaces needs the surf plane of each hit",
                          (unsigned long long)fl->frame_id, fl->rank);
    } else if (req->decomp == RTP_DECOMP_SCREEN &&
               (fl->x != req->assign[ai].box[0] || fl->y != req->assign[ai].box[1] ||
                fl->w != req->assign[ai].box[2] || fl->h != req->assign[ai].box[3])) {
        rc = rtp_diag_set(diag, RTP_ERANGE,
                          "framelet of frame %llu from rank %u: tile %u,%u %ux%u, "
                          "assigned %u,%u %ux%u",
                          (unsigned long long)fl->frame_id, fl->rank, fl->x, fl->y, fl->w, fl->h,
                          req->assign[ai].box[0], req->assign[ai].box[1], req->assign[ai].box[2],
                          req->assign[ai].box[3]);
    }
    if (rc) {
        c->n_bad++;
        return rc;
    }
    uint64_t t0 = rtp_now_us();
    if (req->decomp == RTP_DECOMP_SCREEN) {
        uint32_t layer = !s->multi && req->nth > 1 && fl->nlayers >= req->nth ? req->nth - 1 : 0;
        place_tile(s, fl, layer);
    } else if (s->multi && s->list_n) {
        merge_multi(s, fl);
    } else if (s->list_n) {
        merge_lists(s, fl);
    } else {
        merge_nearest(s, fl);
    }
    s->composite_ms += (float)(rtp_now_us() - t0) / 1000.0f;
    s->got[ai] = true;
    s->cost[ai] = (struct rtp_rank_time){
        .rank = fl->rank, .render_ms = fl->render_ms, .cpu_ms = fl->cpu_ms, .pixels = fl->pixels};
    if (s->nreceived++ == 0) {
        s->t_first_us = now_us;
        if (!s->clock_started) {
            s->clock_started = true;
            s->t_start_us = now_us;
        }
    }
    if (s->nreceived < req->nassign)
        return RTP_COMP_ACCEPTED;
    /* Complete: every older frame is superseded and goes out first. */
    for (;;) {
        struct rtp_comp_slot *h = oldest(c);
        rc = emit_slot(c, h, now_us);
        if (rc || h == s)
            break;
    }
    return rc;
}

static bool expired(const struct rtp_comp_slot *s, uint64_t now_us)
{
    return s->clock_started && now_us >= s->t_start_us + (uint64_t)s->req.deadline_ms * 1000u;
}

int rtp_comp_tick(struct rtp_comp *c, uint64_t now_us)
{
    int rc = 0;
    struct rtp_comp_slot *h;
    while (!rc && (h = oldest(c)) && expired(h, now_us))
        rc = emit_slot(c, h, now_us);
    return rc;
}

int64_t rtp_comp_wait_us(const struct rtp_comp *c, uint64_t now_us)
{
    const struct rtp_comp_slot *h = oldest(c);
    if (!h)
        return -1;
    uint64_t end = h->t_start_us + (uint64_t)h->req.deadline_ms * 1000u;
    return end > now_us ? (int64_t)(end - now_us) : 0;
}

void rtp_comp_shift(struct rtp_comp *c, uint64_t us)
{
    for (int i = 0; i < RTP_COMP_SLOTS; i++) {
        struct rtp_comp_slot *s = &c->slot[i];
        if (s->used) {
            s->t_start_us += us;
            s->t_first_us += us;
        }
    }
}

int rtp_comp_flush(struct rtp_comp *c)
{
    int rc = 0;
    struct rtp_comp_slot *h;
    while (!rc && (h = oldest(c)))
        rc = emit_slot(c, h, rtp_now_us());
    return rc;
}
