/* viewer/driver: sockets, ready handshake, VOLUME_INFO, FRAME_REQ building
 * (the ranks in the table, cost-balanced kd tiles), frames in flight and their
 * re-publishing, peer liveness for rtp-snap and rtp-viewer. All work
 * happens in rtp_driver_poll, which waits at most the time it is given. */
#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/net.h"
#include "viewer/driver.h"

#define HANDSHAKE_HB_US 100000u /* PUB heartbeat while waiting for peers */
#define READY_HB_US 1000000u    /* after READY, while a peer is silent */
#define READY_HB_MAX 6          /* ... at most this many in a row */
#define STALE_US 1000000u       /* a peer silent this long is not alive */
#define INFLIGHT_MAX 16
#define LAT_N 15
#define FIRST_DEADLINE_MS 10000u  /* bricks to upload, shaders to compile */
#define JOIN_DEADLINE_MS 2000u    /* the same for a rank back in the table */
#define PROBATION_US 500000u      /* alive this long before a rank comes back ... */
#define PROBATION_MAX_US 8000000u /* ... doubling per exclusion up to this */
#define STRIKE_RESET_US 30000000u /* exclusions this far apart start over */
#define RESUME_REPUB_US 20000u    /* after the compositor's heartbeats resume */

struct peer {
    bool hello, bye;
    uint64_t last_us;
    uint32_t pid;
    uint64_t alive_since_us; /* first HELLO/HEARTBEAT after a silence */
    /* raycasters: reassignment (see rtp_driver_out) */
    bool out;             /* left out of the assignment table */
    bool hello_since_out; /* said HELLO while out: its SUB is live */
    uint32_t miss_run;    /* degraded frames in a row without its framelet */
    uint32_t strikes;     /* exclusions, each within STRIKE_RESET_US of the last */
    uint64_t out_us;      /* when it went out */
};

/* A balanced split as given out: ranks[k] got tile or brick k (the boxes
 * are in the request's table); screen space, for a width x height image,
 * made by the cuts cuts[0..n-2]; object space (object), for the region
 * origin/size, by bcuts[0..n-2]. */
struct split {
    bool used, object;
    uint32_t n, width, height;
    uint32_t origin[3], size[3];
    uint32_t ranks[RTP_ASSIGN_MAX];
    struct rtp_driver_cut cuts[RTP_ASSIGN_MAX];
    struct rtp_driver_bcut bcuts[RTP_ASSIGN_MAX];
    bool new_bricks; /* object space: a rank's brick differs from the last request's */
};

/* The view directions a brick split is chosen for: the last VIEW_N
 * submitted (an orbit's 16 frames span 180 degrees of it). */
#define VIEW_N 8

struct inflight {
    uint64_t id;
    uint64_t t_us;
    uint32_t deadline_ms;
    bool lowres;
    uint64_t repub_us;        /* when it is published again if still unanswered */
    uint32_t repub_iv_ms;     /* the interval after that */
    struct rtp_frame_req req; /* what went out, for re-publishing */
    struct split split;
    /* Some rank starts on it: the first frame or a rank back in the
     * table. Its costs hold the first draws (and, in screen space, the
     * volume's upload), not the picture's: the head phantom's frame 0 took
     * 47-53 ms of each of 4 ranks against 15-17 ms after it. The balance
     * does not learn from it. A new brick's upload and skip grid come
     * before the framelet's CPU clock starts: those frames are measured. */
    bool settling;
};

/* The recent costs of one kind of frame (full or preview), for the
 * deadline policy. */
struct cost_hist {
    uint64_t last_rx_us; /* when the previous frame of this kind came */
    float lat[LAT_N];
    uint16_t nlat, lat_pos;
};

struct rtp_driver {
    /* (fields ordered by size: clang-tidy's padding check) */
    void *ctx, *pub, *frames, *ctl, *loader;
    uint64_t next_hb_us;
    uint64_t last_pub_us; /* last FRAME_REQ or HEARTBEAT on PUB */
    uint64_t next_id;
    uint64_t last_frame_id;
    uint64_t n_reassign, n_repub;
    struct rtp_buf buf;
    struct rtp_ratelog log_bad, log_unasked; /* refused FRAMEs and ctl messages */
    struct rtp_ctl me;                       /* the viewer's HEARTBEATs on PUB */
    struct rtp_driver_desc desc;
    struct peer p_loader, p_comp, p_rc[RTP_ASSIGN_MAX];
    zmq_msg_t cur, in;
    struct cost_hist cost[2]; /* [0] full frames, [1] previews (LOWRES) */
    struct rtp_volume_info vi;
    struct rtp_frame frame;
    struct rtp_msg msg; /* scratch for FRAME_REQ encoding (large) */
    struct inflight fl[INFLIGHT_MAX];
    enum rtp_driver_state state;
    uint32_t hb_run; /* PUB heartbeats since the last FRAME_REQ or HELLO */
    uint32_t nfl;
    float frame_latency;
    float backoff; /* deadline factor while live ranks miss deadlines */
    /* reassignment and balance */
    uint32_t table_gen, sub_gen; /* membership changes; the last submitted's */
    /* the cost map (rtp_driver_map_update), learnt on map_w x map_h images */
    float map[RTP_DRIVER_MAP_BINS * RTP_DRIVER_MAP_BINS];
    float ratio[RTP_DRIVER_MAP_BINS * RTP_DRIVER_MAP_BINS]; /* map / its model, smoothed */
    uint32_t map_w, map_h;
    struct split last_split; /* the newest split given out */
    /* object space: the volume's cost map (rtp_driver_vmap_update) and
     * the unit view directions of the last frames submitted */
    float *vmap;
    /* screen space: the loader's max grid (OCC_GRID for OCC_MAX_REQ), for
     * the cost map of each view before it is rendered (rtp_driver_map_geo) */
    float *grid_maxs;
    struct rtp_driver_grid grid;
    float views[VIEW_N][3];
    uint32_t nviews, view_pos;
    bool have_vmap;
    bool vi_ok;
    bool vi_again;  /* the loader said it is loading: ask again */
    bool occ_asked; /* OCC_MAX_REQ sent, its answer not yet in */
    bool have_frame;
    bool joined; /* a rank came back since the last submit */
    /* A rank came back and no frame from join_from on is complete yet:
     * every request gets the join deadline, not only the first one (with 2
     * in flight the second got the adaptive ~150 ms while the restarted
     * rank still uploaded its brick for the first, missed it, went out
     * again and sat out a doubled probation: 3-11 s of degraded frames
     * per kill in the soak). */
    bool join_open;
    uint64_t join_from;
    /* object space: the bricks of the last request submitted, to tell a
     * rank given a new brick (which it fetches and uploads) */
    struct rtp_assign last_bricks[RTP_ASSIGN_MAX];
    uint32_t nlast_bricks;
    bool have_map;
    bool have_ratio;
    char vi_busy[128]; /* what the loader said while loading */
    uint8_t hist[RTP_HIST_BINS_MAX * 4];
};

static const char *role_name(int role)
{
    const char *n = rtp_role_name(role);
    return n ? n : "unknown";
}

struct rtp_driver *rtp_driver_create(const struct rtp_driver_desc *desc, struct rtp_diag *diag)
{
    if (!desc->pub_ep || !desc->frames_ep || !desc->ctl_ep || !desc->loader_ep) {
        rtp_diag_set(diag, RTP_EINVAL, "the driver needs --pub, --frame-ep, --ctl and --loader");
        return NULL;
    }
    struct rtp_driver *d = calloc(1, sizeof *d);
    if (!d) {
        rtp_diag_set(diag, RTP_ENOMEM, "no memory for the driver");
        return NULL;
    }
    d->desc = *desc;
    if (!d->desc.nraycasters)
        d->desc.nraycasters = 1;
    if (!d->desc.max_in_flight)
        d->desc.max_in_flight = 2;
    if (d->desc.max_in_flight > INFLIGHT_MAX)
        d->desc.max_in_flight = INFLIGHT_MAX;
    if (d->desc.nraycasters > RTP_ASSIGN_MAX) {
        rtp_diag_set(diag, RTP_ERANGE, "raycasters %u: at most %u", d->desc.nraycasters,
                     RTP_ASSIGN_MAX);
        goto out_free;
    }
    zmq_msg_init(&d->cur);
    zmq_msg_init(&d->in);
    d->state = RTP_DRIVER_WAITING;
    d->next_id = 0;
    d->backoff = 1;
    d->me.role = RTP_ROLE_VIEWER;
    d->ctx = zmq_ctx_new();
    if (!d->ctx) {
        rtp_diag_set(diag, RTP_EZMQ, "zmq_ctx_new: %s", zmq_strerror(errno));
        goto out_msgs;
    }
    struct rtp_sock_opts big = {0};
    big.maxmsg = (int64_t)(desc->max_msg_mb ? desc->max_msg_mb : 256) << 20;
    struct rtp_sock_opts pub_opts = {0};
    pub_opts.hwm = 16;
    /* No ZMTP heartbeats from the PUB. Any process reaching it can send
     * subscriptions, which libzmq reads only when we publish: once 16 wait,
     * it stops reading that peer; if the peer then hangs up, the engine
     * drops its fd (_io_error), and the next heartbeat timer's out_event
     * aborts on !_io_error (libzmq 4.3.4 stream_engine_base.cpp:331, as
     * in zeromq/libzmq#4364): 500 subscriptions from an XSUB killed
     * rtp-snap 3 runs in 3 with heartbeats, 0 in 3 without. Subscribers
     * keep theirs, and the PUB answers their PINGs. */
    pub_opts.heartbeat_ms = -1;
    d->pub = rtp_net_socket(d->ctx, ZMQ_PUB, desc->pub_ep, true, &pub_opts, diag);
    if (!d->pub)
        goto out_close;
    d->frames = rtp_net_socket(d->ctx, ZMQ_PULL, desc->frames_ep, true, &big, diag);
    if (!d->frames)
        goto out_close;
    struct rtp_sock_opts ctl_opts = {0};
    ctl_opts.hwm = 1000;
    d->ctl = rtp_net_socket(d->ctx, ZMQ_PULL, desc->ctl_ep, true, &ctl_opts, diag);
    if (!d->ctl)
        goto out_close;
    d->loader = rtp_net_socket(d->ctx, ZMQ_REQ, desc->loader_ep, false, &big, diag);
    if (!d->loader)
        goto out_close;
    struct rtp_msg m;
    m.type = RTP_MSG_VOLUME_INFO_REQ;
    m.u.volume_info_req.req_id = 1;
    if (rtp_net_send(d->loader, &m, &d->buf, 0, diag))
        goto out_close;
    return d;
out_close: /* rtp_net_close removes the socket files of ipc:// binds */
    rtp_net_close(&d->loader);
    rtp_net_close(&d->ctl);
    rtp_net_close(&d->frames);
    rtp_net_close(&d->pub);
    rtp_net_ctx_term(&d->ctx);
out_msgs:
    zmq_msg_close(&d->cur);
    zmq_msg_close(&d->in);
out_free:
    rtp_buf_free(&d->buf);
    free(d);
    return NULL;
}

void rtp_driver_destroy(struct rtp_driver **dp)
{
    if (!dp || !*dp)
        return;
    struct rtp_driver *d = *dp;
    rtp_net_close(&d->loader); /* and the socket files of ipc:// binds */
    rtp_net_close(&d->ctl);
    rtp_net_close(&d->frames);
    rtp_net_close(&d->pub);
    rtp_net_ctx_term(&d->ctx);
    zmq_msg_close(&d->cur);
    zmq_msg_close(&d->in);
    rtp_buf_free(&d->buf);
    free(d->vmap);
    free(d->grid_maxs);
    free(d);
    *dp = NULL;
}

enum rtp_driver_state rtp_driver_state(const struct rtp_driver *d)
{
    return d->state;
}

const struct rtp_volume_info *rtp_driver_volume(const struct rtp_driver *d)
{
    return d->vi_ok ? &d->vi : NULL;
}

static struct peer *peer_of(struct rtp_driver *d, int role, uint32_t rank)
{
    switch (role) {
    case RTP_ROLE_LOADER:
        return &d->p_loader;
    case RTP_ROLE_COMPOSITOR:
        return &d->p_comp;
    case RTP_ROLE_RAYCASTER:
        return rank < d->desc.nraycasters ? &d->p_rc[rank] : NULL;
    default:
        return NULL;
    }
}

bool rtp_driver_peer_alive(const struct rtp_driver *d, enum rtp_role role, uint32_t rank)
{
    struct peer *p = peer_of((struct rtp_driver *)d, role, rank);
    if (!p || !p->hello || p->bye)
        return false;
    return rtp_now_us() - p->last_us < STALE_US;
}

/* A HELLO or HEARTBEAT from p. When the compositor speaks again after a
 * silence (stopped, or its connections dropped), what was published
 * meanwhile may be lost: re-publish what is unanswered once its
 * connections are back (they reconnect every 100 ms). */
static void republish(struct rtp_driver *d, struct inflight *f, uint64_t now, bool again);

static void touch(struct rtp_driver *d, struct peer *p, uint64_t now, bool fresh)
{
    if (!p->last_us || now - p->last_us >= STALE_US || fresh) {
        p->alive_since_us = now;
        if (p == &d->p_comp && p->last_us)
            for (uint32_t i = 0; i < d->nfl; i++) {
                d->fl[i].repub_us = now + RESUME_REPUB_US;
                d->fl[i].repub_iv_ms = RESUME_REPUB_US / 1000u;
            }
    }
    p->last_us = now;
}

static void update_state(struct rtp_driver *d)
{
    if (d->state == RTP_DRIVER_READY)
        return;
    if (!d->vi_ok || !d->p_comp.hello)
        return;
    for (uint32_t i = 0; i < d->desc.nraycasters; i++)
        if (!d->p_rc[i].hello)
            return;
    d->state = RTP_DRIVER_READY;
    if (d->desc.verbose)
        fprintf(stderr,
                "driver: all %u raycasters, the compositor and the loader "
                "are ready\n",
                d->desc.nraycasters);
}

static int on_ctl(struct rtp_driver *d, struct rtp_diag *diag)
{
    zmq_msg_t zm;
    struct rtp_msg m;
    struct rtp_diag dd = {{0}};
    zmq_msg_init(&zm);
    int rc = rtp_net_recv(d->ctl, &zm, &m, 0, &dd);
    if (rc == RTP_ETIMEOUT || rc == RTP_EINTR) {
        rc = 0;
        goto out;
    }
    if (rc) {
        rtp_ratelog_printf(&d->log_bad, "driver: bad message on %s dropped: %s", d->desc.ctl_ep,
                           dd.msg[0] ? dd.msg : rtp_strerror(rc));
        rc = 1;
        goto out;
    }
    uint64_t now = rtp_now_us();
    struct peer *p = NULL;
    switch (m.type) {
    case RTP_MSG_HELLO:
    case RTP_MSG_BYE:
        p = peer_of(d, m.u.hello.role, m.u.hello.rank);
        if (!p) {
            fprintf(stderr,
                    "driver: %s from %s rank %u (pid %u) ignored: not "
                    "expected (%u raycasters)\n",
                    rtp_msg_type_name(m.type), role_name(m.u.hello.role), m.u.hello.rank,
                    m.u.hello.pid, d->desc.nraycasters);
            break;
        }
        /* a HELLO from a new process (restarted within STALE_US) is a
         * fresh start too: what was published before it never reached it */
        bool restarted = m.type == RTP_MSG_HELLO && p->pid && p->pid != m.u.hello.pid;
        touch(d, p, now, restarted);
        p->pid = m.u.hello.pid;
        /* A restarted compositor's HELLO proves its SUB is live (it says
         * HELLO after the first message there): publish what is unanswered
         * now, before a newer request it could finish first, which would
         * leave the older frames without an answer. */
        if (restarted && p == &d->p_comp)
            for (uint32_t i = 0; i < d->nfl; i++)
                republish(d, &d->fl[i], now, true);
        if (m.type == RTP_MSG_HELLO) {
            p->hello = true;
            p->bye = false;
            p->hello_since_out = p->out;
            d->hb_run = 0;
        } else {
            p->bye = true;
        }
        if (d->desc.verbose)
            fprintf(stderr, "driver: %s from %s rank %u pid %u %s\n", rtp_msg_type_name(m.type),
                    role_name(m.u.hello.role), m.u.hello.rank, m.u.hello.pid, m.u.hello.text);
        break;
    case RTP_MSG_HEARTBEAT:
        p = peer_of(d, m.u.heartbeat.role, m.u.heartbeat.rank);
        if (p)
            touch(d, p, now, false);
        break;
    case RTP_MSG_ERROR:
        rc = rtp_diag_set(diag, RTP_EPEER, "%s rank %u reported %s: %s", role_name(m.u.error.role),
                          m.u.error.rank, rtp_strerror(m.u.error.code), m.u.error.text);
        goto out;
    default:
        fprintf(stderr, "driver: %s on %s ignored\n", rtp_msg_type_name(m.type), d->desc.ctl_ep);
        break;
    }
    update_state(d);
    rc = 1;
out:
    zmq_msg_close(&zm);
    return rc;
}

/* The loader's answer to OCC_MAX_REQ: an OCC_GRID of this volume is copied
 * (m's values point into the message); anything else (an ERROR from a
 * loader before OCC_MAX_REQ, or one without grids) leaves no grid. */
static void keep_grid(struct rtp_driver *d, const struct rtp_msg *m)
{
    const char *why = NULL;
    if (m->type != RTP_MSG_OCC_GRID)
        why = m->type == RTP_MSG_ERROR ? m->u.error.text : rtp_msg_type_name(m->type);
    else if (memcmp(m->u.occ_grid.sizes, d->vi.sizes, sizeof d->vi.sizes) != 0)
        why = "OCC_GRID sizes differ from VOLUME_INFO's";
    if (why) {
        if (d->desc.verbose)
            fprintf(stderr, "driver: no max grid from the loader: %s\n", why);
        return;
    }
    const struct rtp_occ_grid *g = &m->u.occ_grid;
    size_t n = (size_t)g->dims[0] * g->dims[1] * g->dims[2];
    float *maxs = malloc(n * sizeof *maxs);
    if (!maxs)
        return;
    memcpy(maxs, g->values, n * sizeof *maxs); /* little-endian f32, as the host's */
    free(d->grid_maxs);
    d->grid_maxs = maxs;
    d->grid.block = g->block;
    memcpy(d->grid.dims, g->dims, sizeof d->grid.dims);
    d->grid.maxs = maxs;
    if (d->desc.verbose)
        fprintf(stderr, "driver: max grid %ux%ux%u blocks of %u: screen tiles sized per view\n",
                g->dims[0], g->dims[1], g->dims[2], g->block);
}

static int on_loader(struct rtp_driver *d, struct rtp_diag *diag)
{
    zmq_msg_t zm;
    struct rtp_msg m;
    struct rtp_diag dd = {{0}};
    zmq_msg_init(&zm);
    int rc = rtp_net_recv(d->loader, &zm, &m, 0, &dd);
    if (rc == RTP_ETIMEOUT || rc == RTP_EINTR) {
        rc = 0;
        goto out;
    }
    if (d->occ_asked) {
        /* the answer to OCC_MAX_REQ: never fatal; without a grid the tiles
         * are sized from the frames' pictures */
        d->occ_asked = false;
        if (!rc)
            keep_grid(d, &m);
        else if (d->desc.verbose)
            fprintf(stderr, "driver: no max grid from the loader: %s\n",
                    dd.msg[0] ? dd.msg : rtp_strerror(rc));
        rc = 0;
        goto out;
    }
    if (rc) {
        rc = rtp_diag_set(diag, rc, "loader at %s: bad VOLUME_INFO: %s", d->desc.loader_ep,
                          dd.msg[0] ? dd.msg : rtp_strerror(rc));
        goto out;
    }
    if (m.type == RTP_MSG_ERROR && m.u.error.code == RTP_EBUSY) {
        /* "loading FILE: NN %": asked again with the next handshake heartbeat */
        snprintf(d->vi_busy, sizeof d->vi_busy, "%.120s", m.u.error.text);
        d->vi_again = true;
        rc = 0;
        goto out;
    }
    if (m.type == RTP_MSG_ERROR) {
        rc = rtp_diag_set(diag, RTP_EPEER, "loader at %s: %s", d->desc.loader_ep, m.u.error.text);
        goto out;
    }
    if (m.type != RTP_MSG_VOLUME_INFO) {
        rc = rtp_diag_set(diag, RTP_ETYPE,
                          "loader at %s answered %s, want "
                          "VOLUME_INFO",
                          d->desc.loader_ep, rtp_msg_type_name(m.type));
        goto out;
    }
    d->vi = m.u.volume_info;
    if (d->vi.nbins > RTP_HIST_BINS_MAX)
        d->vi.nbins = 0;
    memcpy(d->hist, m.u.volume_info.hist, (size_t)d->vi.nbins * 4);
    d->vi.hist = d->hist;
    d->vi_ok = true;
    d->p_loader.hello = true;
    d->p_loader.last_us = rtp_now_us();
    update_state(d);
    if (!d->desc.no_balance) {
        struct rtp_msg q = {.type = RTP_MSG_OCC_MAX_REQ};
        q.u.occ_req.req_id = 2;
        d->occ_asked = rtp_net_send(d->loader, &q, &d->buf, ZMQ_DONTWAIT, NULL) == 0;
    }
    rc = 1;
out:
    zmq_msg_close(&zm);
    return rc;
}

/* The cost of the i-th rank reported in f, for the balance: its framelet's
 * process CPU time (protocol 2), which on shared cores does not count a
 * rank's wait for a core as wall time does; the wall time only where a peer
 * reports no CPU (0: an older or simpler raycaster). */
static float framelet_cost(const struct rtp_frame *f, uint32_t i)
{
    return f->ranks[i].cpu_ms > 0 ? f->ranks[i].cpu_ms : f->ranks[i].render_ms;
}

/* Whether a map learnt on mw x mh images fits a w x h one: the same
 * aspect (a preview at a lower resolution sees the same picture). */
static bool same_aspect(uint32_t mw, uint32_t mh, uint32_t w, uint32_t h)
{
    return (uint64_t)mw * h == (uint64_t)mh * w;
}

/* The share of the newest frame in the map's scale over its model, bin by
 * bin: the same tile's cpu_ms varies by about 10 % from frame to frame on
 * shared cores. Busiest/mean over 10 paired runs (head and MRI brain, 4
 * and 8 ranks): 1.115 on average with 0.5 against 1.132 with 1 (0.5
 * better in 7); 0.3 was no better than 0.5. */
#define MAP_SMOOTH 0.5f

/* A complete frame rendered with fl's brick split, cost[k] brick k's: the
 * volume's map takes the shape of its hits (rtp_driver_vmap_model), or
 * without depth keeps the shape it had, is scaled brick by brick to the
 * costs (rtp_driver_vmap_update) and averaged with the last frames'
 * (MAP_SMOOTH). */
static void learn_brick_cost(struct rtp_driver *d, const struct inflight *fl,
                             const struct rtp_frame *f, const float *cost)
{
    enum { NB = RTP_DRIVER_VMAP_BINS * RTP_DRIVER_VMAP_BINS * RTP_DRIVER_VMAP_BINS };
    const struct split *sp = &fl->split;
    float *m = malloc(NB * sizeof *m);
    if (!d->vmap)
        d->vmap = calloc(NB, sizeof *d->vmap);
    if (!m || !d->vmap) {
        free(m);
        return; /* no memory: the split stays as it is */
    }
    if (f->depth && f->width == fl->req.width && f->height == fl->req.height)
        rtp_driver_vmap_model(f->depth, &fl->req, d->vi.spacing, d->vi.sizes, 1.0f, m);
    else
        memcpy(m, d->vmap, NB * sizeof *m);
    if (rtp_driver_vmap_update(m, d->vi.sizes, fl->req.assign, cost, sp->n, NULL) == 0) {
        for (uint32_t i = 0; i < NB; i++)
            d->vmap[i] = d->have_vmap ? (1 - MAP_SMOOTH) * d->vmap[i] + MAP_SMOOTH * m[i] : m[i];
        d->have_vmap = true;
    }
    free(m);
}

/* Whether screen tiles are sized from each view's own cost map (the
 * loader's max grid is in, and a max bounds the data values: scale > 0;
 * geo_map). Then the frames' pictures are not learnt: rtp_driver_map_model
 * alone took 1.0 ms of the driver a frame at 512^2, 4.0 at 1024^2, for a
 * map nothing read. (A frame that shows no surface, which geo_map cannot
 * size, gets the region's footprint, rtp_driver_map_prior.) */
static bool geo_ready(const struct rtp_driver *d)
{
    return d->grid.maxs && d->vi.scale > 0;
}

/* Frame 0 of screen tiles, complete: its cost is the first draws'
 * (struct inflight, settling), but its picture says where the next
 * frames' cost lies; frame 1 waits for it (rtp_driver_can_submit). The map
 * takes its shape alone (rtp_driver_map_model), which the first measured
 * frame scales. Frames 1 and 2 used to go out sized from nothing: equal
 * tiles of 8 on the 512^2 head gave 4 ranks 1 ms of a frame's 50
 * (busiest/mean 2.0). Object space does not wait: its planes hold for
 * PLANE_HOLD splits after the first, and a first move sized from hits
 * alone, tried, made the planes move every third frame (busiest rank of
 * the MRI brain at 4 ranks 35 -> 44-53 ms). */
static void learn_shape(struct rtp_driver *d, const struct inflight *fl, const struct rtp_frame *f)
{
    const struct split *sp = &fl->split;
    if (!sp->used || sp->object || geo_ready(d) || !f->depth || f->width != fl->req.width ||
        f->height != fl->req.height)
        return;
    rtp_driver_map_model(f->depth, f->width, f->height, RTP_DRIVER_HIT_COST, d->map);
    d->have_map = true;
    d->have_ratio = false;
    d->map_w = f->width;
    d->map_h = f->height;
}

/* A complete frame rendered with fl's kd split: the map takes the shape
 * of its picture (rtp_driver_map_model), or without depth keeps the shape
 * it had, and each tile's cost is spread over the bins under it in that
 * shape (rtp_driver_map_update); with the model, the scale this gives each
 * bin over its model value is averaged with the last frames' (MAP_SMOOTH). */
static void learn_cost(struct rtp_driver *d, const struct inflight *fl, const struct rtp_frame *f)
{
    const struct split *sp = &fl->split;
    float cost[RTP_ASSIGN_MAX] = {0};
    if (!sp->used || (!sp->object && geo_ready(d)))
        return;
    for (uint32_t k = 0; k < sp->n; k++) {
        float c = -1;
        for (uint32_t i = 0; i < f->nranks; i++)
            if (f->ranks[i].rank == sp->ranks[k])
                c = framelet_cost(f, i);
        if (!(c >= 0))
            return; /* a tile without a cost: keep the older map */
        cost[k] = c;
    }
    if (sp->object) {
        learn_brick_cost(d, fl, f, cost);
        return;
    }
    bool model = f->depth && f->width == sp->width && f->height == sp->height;
    bool fits = d->have_map && same_aspect(d->map_w, d->map_h, sp->width, sp->height);
    enum { NB = RTP_DRIVER_MAP_BINS * RTP_DRIVER_MAP_BINS };
    float m0[NB];
    if (model)
        rtp_driver_map_model(f->depth, f->width, f->height, RTP_DRIVER_HIT_COST, d->map);
    else if (!fits)
        memset(d->map, 0, sizeof d->map);
    memcpy(m0, d->map, sizeof m0);
    if (rtp_driver_map_update(d->map, sp->width, sp->height, fl->req.assign, cost, sp->n, NULL))
        return;
    if (model) {
        for (uint32_t i = 0; i < NB; i++) {
            float r = m0[i] > 0 ? d->map[i] / m0[i] : 0;
            d->ratio[i] =
                fits && d->have_ratio ? (1 - MAP_SMOOTH) * d->ratio[i] + MAP_SMOOTH * r : r;
            d->map[i] = m0[i] * d->ratio[i];
        }
        d->have_ratio = true;
    } else {
        d->have_ratio = false;
    }
    d->have_map = true;
    d->map_w = sp->width;
    d->map_h = sp->height;
}

/* Ranks that delivered start over; ranks missing from a frame that some
 * other rank made count one more miss (a frame nobody made says nothing
 * about one rank). */
static void count_misses(struct rtp_driver *d, const struct rtp_frame *f)
{
    for (uint32_t i = 0; i < f->nranks; i++)
        if (f->ranks[i].rank < d->desc.nraycasters)
            d->p_rc[f->ranks[i].rank].miss_run = 0;
    if (!f->nranks)
        return;
    for (uint32_t i = 0; i < f->nmissing; i++)
        if (f->missing[i] < d->desc.nraycasters)
            d->p_rc[f->missing[i]].miss_run++;
}

static int on_frame(struct rtp_driver *d, struct rtp_diag *diag)
{
    struct rtp_msg m;
    struct rtp_diag dd = {{0}};
    (void)diag;
    int rc = rtp_net_recv(d->frames, &d->in, &m, 0, &dd);
    if (rc == RTP_ETIMEOUT || rc == RTP_EINTR)
        return 0;
    if (rc || m.type != RTP_MSG_FRAME) {
        rtp_ratelog_printf(&d->log_bad, "driver: bad message on %s dropped: %s", d->desc.frames_ep,
                           rc ? (dd.msg[0] ? dd.msg : rtp_strerror(rc)) : "not a FRAME");
        return 0;
    }
    uint64_t id = m.u.frame.frame_id;
    if (d->have_frame && id <= d->last_frame_id)
        return 0; /* older than what is shown */
    /* Only frames asked for and not yet answered: one forged FRAME with a
     * huge id would otherwise hide every real frame behind it. */
    bool asked = false;
    for (uint32_t i = 0; i < d->nfl && !asked; i++)
        asked = d->fl[i].id == id;
    if (!asked) {
        if (d->nfl)
            rtp_ratelog_printf(&d->log_unasked,
                               "driver: FRAME %llu on %s dropped: not requested (in flight: "
                               "%llu..%llu)",
                               (unsigned long long)id, d->desc.frames_ep,
                               (unsigned long long)d->fl[0].id,
                               (unsigned long long)d->fl[d->nfl - 1].id);
        else
            rtp_ratelog_printf(&d->log_unasked,
                               "driver: FRAME %llu on %s dropped: not requested (none in flight)",
                               (unsigned long long)id, d->desc.frames_ep);
        return 0;
    }
    uint64_t now = rtp_now_us();
    float lat = 0;
    uint32_t k = 0;
    bool lowres = false;
    for (uint32_t i = 0; i < d->nfl; i++) {
        if (d->fl[i].id == id) {
            lat = (float)(now - d->fl[i].t_us) / 1000.0f;
            lowres = d->fl[i].lowres;
            if (!m.u.frame.nmissing && !d->fl[i].settling)
                learn_cost(d, &d->fl[i], &m.u.frame);
            else if (!m.u.frame.nmissing && id == 0)
                learn_shape(d, &d->fl[i], &m.u.frame);
            if (!m.u.frame.nmissing && d->join_open && id >= d->join_from)
                d->join_open = false;
        }
        if (d->fl[i].id > id) {
            if (k != i)
                d->fl[k] = d->fl[i]; /* frames up to id are answered or gone */
            k++;
        }
    }
    d->nfl = k;
    count_misses(d, &m.u.frame);
    zmq_msg_move(&d->cur, &d->in);
    d->frame = m.u.frame;
    d->frame_latency = lat;
    /* The deadline follows the render time: with several frames in flight
     * the latency includes the wait in the queue, the interval between
     * frames does not; after an idle spell the interval is long, the
     * latency is not. The smaller of the two is what a frame costs.
     * Previews cost a fraction of a full frame: each kind has its own. */
    struct cost_hist *h = &d->cost[lowres];
    float cost = lat;
    if (h->last_rx_us) {
        float iv = (float)(now - h->last_rx_us) / 1000.0f;
        if (iv < cost)
            cost = iv;
    }
    h->last_rx_us = now;
    d->have_frame = true;
    d->last_frame_id = id;
    if (!(m.u.frame.flags & RTP_FRAME_DEGRADED)) {
        if (cost > 0) {
            h->lat[h->lat_pos] = cost;
            h->lat_pos = (uint16_t)((h->lat_pos + 1) % LAT_N);
            if (h->nlat < LAT_N)
                h->nlat++;
        }
        d->backoff = 1;
        d->me.role = RTP_ROLE_VIEWER;
    } else {
        /* A live rank missed the deadline: it is slow, not gone, so wait
         * longer next time; ranks without heartbeats do not count. */
        bool slow = false;
        for (uint32_t i = 0; i < m.u.frame.nmissing; i++)
            if (rtp_driver_peer_alive(d, RTP_ROLE_RAYCASTER, m.u.frame.missing[i]))
                slow = true;
        if (slow)
            d->backoff = d->backoff * 1.5f > 8 ? 8 : d->backoff * 1.5f;
        else
            d->backoff = 1;
        d->me.role = RTP_ROLE_VIEWER;
    }
    return 1;
}

static void publish_heartbeat(struct rtp_driver *d)
{
    struct rtp_msg m;
    rtp_net_ctl_msg(&m, &d->me, RTP_MSG_HEARTBEAT, 0, NULL);
    d->last_pub_us = m.u.heartbeat.time_us;
    rtp_net_send(d->pub, &m, &d->buf, ZMQ_DONTWAIT, NULL);
}

void rtp_driver_missing(const struct rtp_driver *d, char *buf, size_t cap)
{
    size_t n = 0;
    buf[0] = 0;
#define ADD(...)                                                                                   \
    do {                                                                                           \
        if (n < cap) {                                                                             \
            int w = snprintf(buf + n, cap - n, "%s", n ? ", " : "");                               \
            n += w > 0 ? (size_t)w : 0;                                                            \
        }                                                                                          \
        if (n < cap) {                                                                             \
            int w = snprintf(buf + n, cap - n, __VA_ARGS__);                                       \
            n += w > 0 ? (size_t)w : 0;                                                            \
        }                                                                                          \
    } while (0)
    if (!d->vi_ok && d->vi_busy[0])
        ADD("loader (%s)", d->vi_busy);
    else if (!d->vi_ok)
        ADD("loader (no VOLUME_INFO from %s)", d->desc.loader_ep);
    if (!d->p_comp.hello)
        ADD("compositor (no HELLO on %s)", d->desc.ctl_ep);
    else if (!rtp_driver_peer_alive(d, RTP_ROLE_COMPOSITOR, 0))
        ADD("compositor (%s)", d->p_comp.bye ? "said BYE" : "no heartbeat for 1 s");
    for (uint32_t i = 0; i < d->desc.nraycasters; i++) {
        const struct peer *p = &d->p_rc[i];
        if (!p->hello)
            ADD("raycaster rank %u (no HELLO)", i);
        else if (!rtp_driver_peer_alive(d, RTP_ROLE_RAYCASTER, i))
            ADD("raycaster rank %u (%s)", i, p->bye ? "said BYE" : "no heartbeat for 1 s");
    }
#undef ADD
}

/* Whether f's FRAME_REQ may have been lost: a subscriber (the compositor,
 * or a raycaster in the table) is silent now, or came back from a silence
 * or a restart after f was published (its subscription was dropped and made
 * again). When every one was heard throughout, f is only slow: publishing
 * it again would make a raycaster render it twice and fall further behind
 * (measured: after a 5 s SIGSTOP of a 100 ms raycaster, every third frame
 * stayed degraded for 15 frames while it re-rendered repeats). */
static bool may_be_lost(const struct rtp_driver *d, const struct inflight *f, uint64_t now)
{
    const struct peer *c = &d->p_comp;
    if (!c->last_us || now - c->last_us >= STALE_US || c->alive_since_us > f->t_us)
        return true;
    for (uint32_t i = 0; i < d->desc.nraycasters; i++) {
        const struct peer *r = &d->p_rc[i];
        if (r->out)
            continue;
        if (!r->last_us || now - r->last_us >= STALE_US || r->alive_since_us > f->t_us)
            return true;
    }
    return false;
}

/* Publishes f's FRAME_REQ again, same id and table (the compositor ignores
 * a request it holds or answered; a raycaster that sent its framelet skips
 * it), and backs off: the interval doubles up to RTP_DRIVER_REPUB_MAX_MS.
 * With again it carries RTP_FRAME_AGAIN: the compositor that held the
 * framelets restarted, so the raycasters render it once more. */
static void republish(struct rtp_driver *d, struct inflight *f, uint64_t now, bool again)
{
    d->msg.type = RTP_MSG_FRAME_REQ;
    d->msg.u.frame_req = f->req;
    if (again)
        d->msg.u.frame_req.flags |= RTP_FRAME_AGAIN;
    rtp_net_send(d->pub, &d->msg, &d->buf, ZMQ_DONTWAIT, NULL);
    d->last_pub_us = now;
    d->hb_run = 0;
    d->n_repub++;
    if (d->desc.verbose)
        fprintf(stderr, "driver: frame %llu unanswered after %u ms: published again\n",
                (unsigned long long)f->id, (unsigned)((now - f->t_us) / 1000u));
    f->repub_us = now + (uint64_t)f->repub_iv_ms * 1000u;
    f->repub_iv_ms =
        f->repub_iv_ms * 2 > RTP_DRIVER_REPUB_MAX_MS ? RTP_DRIVER_REPUB_MAX_MS : f->repub_iv_ms * 2;
}

int rtp_driver_poll(struct rtp_driver *d, int timeout_ms, struct rtp_diag *diag)
{
    uint64_t start = rtp_now_us();
    uint64_t end = start + (uint64_t)(timeout_ms > 0 ? timeout_ms : 0) * 1000u;
    int got_frame = 0;
    int rc = 0;
    for (;;) {
        uint64_t now = rtp_now_us();
        /* Every 100 ms while waiting. After READY only when the PUB has
         * been quiet for 1 s and a peer is silent (a restarted stage says
         * HELLO once something reaches its SUB), at most READY_HB_MAX in a
         * row: more would fill a busy raycaster's SUB queue, which with ZMTP
         * heartbeats trips libzmq 4.3.4's _input_stopped assertion
         * (zeromq/libzmq#3937). */
        if (now >= d->next_hb_us) {
            if (d->state != RTP_DRIVER_READY) {
                publish_heartbeat(d);
                if (d->vi_again) {
                    struct rtp_msg q = {.type = RTP_MSG_VOLUME_INFO_REQ};
                    q.u.volume_info_req.req_id = 1;
                    d->vi_again = rtp_net_send(d->loader, &q, &d->buf, ZMQ_DONTWAIT, NULL) != 0;
                }
                d->next_hb_us = now + HANDSHAKE_HB_US;
            } else {
                char miss[8];
                rtp_driver_missing(d, miss, sizeof miss);
                if (miss[0] && d->hb_run < READY_HB_MAX && now - d->last_pub_us >= READY_HB_US) {
                    publish_heartbeat(d);
                    d->hb_run++;
                }
                d->next_hb_us = now + READY_HB_US;
            }
        }
        if (d->nfl) {
            const struct inflight *f = &d->fl[0];
            uint64_t grace = d->desc.frame_grace_ms ? d->desc.frame_grace_ms : 10000;
            uint64_t lim = f->t_us + ((uint64_t)f->deadline_ms + grace) * 1000u;
            if (now > lim) {
                char miss[512];
                rtp_driver_missing(d, miss, sizeof miss);
                rc = rtp_diag_set(diag, RTP_ETIMEOUT,
                                  "no FRAME for frame %llu after %u ms on %s%s%s",
                                  (unsigned long long)f->id, (unsigned)((now - f->t_us) / 1000u),
                                  d->desc.frames_ep, miss[0] ? "; missing: " : "", miss);
                memmove(d->fl, d->fl + 1, (d->nfl - 1) * sizeof d->fl[0]);
                d->nfl--;
                return rc;
            }
        }
        int64_t wait_us = (int64_t)(end > now ? end - now : 0);
        for (uint32_t i = 0; i < d->nfl; i++) {
            if (now >= d->fl[i].repub_us) {
                if (may_be_lost(d, &d->fl[i], now))
                    republish(d, &d->fl[i], now, false);
                else /* look again after the same interval */
                    d->fl[i].repub_us = now + (uint64_t)d->fl[i].repub_iv_ms * 1000u;
            }
            int64_t to_repub = (int64_t)(d->fl[i].repub_us - now);
            if (to_repub < wait_us)
                wait_us = to_repub > 0 ? to_repub : 0;
        }
        if (got_frame)
            wait_us = 0;
        int64_t to_hb = (int64_t)(d->next_hb_us - now);
        if (to_hb < wait_us)
            wait_us = to_hb > 0 ? to_hb : 0;
        zmq_pollitem_t it[3] = {
            {d->ctl, 0, ZMQ_POLLIN, 0},
            {d->loader, 0, ZMQ_POLLIN, 0},
            {d->frames, 0, ZMQ_POLLIN, 0},
        };
        int n = zmq_poll(it, 3, (long)((wait_us + 999) / 1000));
        if (n < 0) {
            if (errno == EINTR)
                return rtp_diag_set(diag, RTP_EINTR, "interrupted");
            return rtp_diag_set(diag, RTP_EZMQ, "zmq_poll: %s", zmq_strerror(errno));
        }
        if (it[0].revents & ZMQ_POLLIN)
            while ((rc = on_ctl(d, diag)) == 1)
                ;
        if (rc < 0)
            return rc;
        if (it[1].revents & ZMQ_POLLIN) {
            rc = on_loader(d, diag);
            if (rc < 0)
                return rc;
        }
        /* One frame per call, so rtp-snap records every frame; the next
         * call returns the next one at once. */
        if (it[2].revents & ZMQ_POLLIN)
            got_frame = on_frame(d, diag);
        if (got_frame || rtp_now_us() >= end)
            return got_frame;
    }
}

int rtp_driver_wait_ready(struct rtp_driver *d, int timeout_ms, struct rtp_diag *diag)
{
    uint64_t end = rtp_now_us() + (uint64_t)timeout_ms * 1000u;
    while (d->state != RTP_DRIVER_READY) {
        if (rtp_net_stop)
            return rtp_diag_set(diag, RTP_EINTR,
                                "interrupted while waiting for "
                                "the stages");
        uint64_t now = rtp_now_us();
        if (now >= end) {
            char miss[1024];
            rtp_driver_missing(d, miss, sizeof miss);
            return rtp_diag_set(diag, RTP_ETIMEOUT, "stages not ready after %d ms: %s", timeout_ms,
                                miss);
        }
        int left = (int)((end - now) / 1000u);
        int rc = rtp_driver_poll(d, left < 50 ? left : 50, diag);
        if (rc < 0 && rc != RTP_EINTR)
            return rc;
    }
    return 0;
}

/* Otsu's threshold over the served-value histogram, in data units. */
static float default_iso(const struct rtp_volume_info *vi)
{
    double lo = vi->range[0], hi = vi->range[1];
    float fallback = (float)(lo + 0.3 * (hi - lo));
    if (vi->nbins < 2 || !(vi->hist_hi > vi->hist_lo))
        return fallback;
    double total = 0, sum = 0;
    for (uint32_t i = 0; i < vi->nbins; i++) {
        uint32_t c;
        memcpy(&c, vi->hist + 4 * i, 4);
        total += c;
        sum += (double)i * c;
    }
    if (total <= 0)
        return fallback;
    double wb = 0, sb = 0, best = -1;
    uint32_t bi = vi->nbins / 3;
    for (uint32_t i = 0; i + 1 < vi->nbins; i++) {
        uint32_t c;
        memcpy(&c, vi->hist + 4 * i, 4);
        wb += c;
        sb += (double)i * c;
        double wf = total - wb;
        if (wb <= 0 || wf <= 0)
            continue;
        double mb = sb / wb, mf = (sum - sb) / wf;
        double v = wb * wf * (mb - mf) * (mb - mf);
        if (v > best) {
            best = v;
            bi = i;
        }
    }
    double served = vi->hist_lo + (vi->hist_hi - vi->hist_lo) * (bi + 1.0) / vi->nbins;
    return (float)(vi->offset + vi->scale * served);
}

static void region_of(const struct rtp_driver *d, const struct rtp_view *v, uint32_t o[3],
                      uint32_t s[3])
{
    bool given = v->region_size[0] || v->region_size[1] || v->region_size[2];
    for (int i = 0; i < 3; i++) {
        o[i] = given ? v->region_origin[i] : 0;
        s[i] = given ? v->region_size[i] : d->vi.expected[i];
        if (!s[i])
            s[i] = d->vi.sizes[i];
    }
}

void rtp_driver_frame_view(const struct rtp_driver *d, struct rtp_view *v)
{
    if (!d->vi_ok)
        return;
    uint32_t o[3], s[3];
    region_of(d, v, o, s);
    double r2 = 0;
    for (int i = 0; i < 3; i++) {
        double sp = d->vi.spacing[i];
        v->center[i] = (float)((o[i] + s[i] * 0.5) * sp);
        r2 += (s[i] * sp * 0.5) * (s[i] * sp * 0.5);
    }
    float fov = v->fov_deg > 0 ? v->fov_deg : 45;
    double dist = sqrt(r2) / sin(fov * M_PI / 360.0);
    double dir[3] = {RTP_VIEW_DIR_X, RTP_VIEW_DIR_Y, RTP_VIEW_DIR_Z};
    double dl = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (int i = 0; i < 3; i++)
        v->eye[i] = v->center[i] + (float)(dist * dir[i] / dl);
}

void rtp_driver_default_view(const struct rtp_driver *d, struct rtp_view *v)
{
    memset(v, 0, sizeof *v);
    v->fov_deg = 45;
    v->width = v->height = 512;
    v->nth = 1;
    v->shade = RTP_SHADE_PHONG;
    v->filter = RTP_FILTER_CUBIC;
    v->decomp = RTP_DECOMP_SCREEN;
    v->step = 0.5f;
    v->up[2] = 1;
    if (!d->vi_ok)
        return;
    rtp_driver_frame_view(d, v);
    v->nsurf = 1;
    v->surf[0].iso = default_iso(&d->vi);
    memcpy(v->surf[0].rgb, rtp_surf_palette[0], sizeof v->surf[0].rgb);
    v->surf[0].opacity = 1;
}

int rtp_driver_bricks(uint32_t n, const uint32_t origin[3], const uint32_t size[3],
                      const float spacing[3], struct rtp_assign *out, struct rtp_diag *diag)
{
    /* without map and view, the kd split is this bisection */
    return rtp_driver_bricks_kd(n, origin, size, spacing, NULL, NULL, NULL, NULL, out, NULL, diag);
}

/* The extent [lo, hi) of bin i overlapping [a0, a1), both in bin units. */
static double overlap(uint32_t i, double a0, double a1)
{
    double lo = a0 > i ? a0 : i, hi = a1 < i + 1.0 ? a1 : i + 1.0;
    return hi > lo ? hi - lo : 0;
}

int rtp_driver_map_update(float *map, uint32_t width, uint32_t height,
                          const struct rtp_assign *tiles, const float *cost, uint32_t n,
                          struct rtp_diag *diag)
{
    enum { B = RTP_DRIVER_MAP_BINS };
    assert(map && (!n || (tiles && cost)));
    for (uint32_t k = 0; k < n; k++) {
        const uint32_t *t = tiles[k].box;
        if (!t[2] || !t[3] || t[0] > width || t[2] > width - t[0] || t[1] > height ||
            t[3] > height - t[1])
            return rtp_diag_set(diag, RTP_EINVAL,
                                "tile %u (rank %u) %ux%u at %u,%u: want a non-empty box inside "
                                "the %ux%u image",
                                k, tiles[k].rank, t[2], t[3], t[0], t[1], width, height);
    }
    /* next[b] = sum over tiles k of (the share of bin b under k) * its old
     * cost * (cost_k / what the old map predicted for k) */
    static_assert(B * B * sizeof(float) <= 16384, "the map is kept on the stack");
    float next[B * B];
    memset(next, 0, sizeof next);
    for (uint32_t k = 0; k < n; k++) {
        const uint32_t *t = tiles[k].box;
        double x0 = (double)t[0] * B / width, x1 = (double)(t[0] + t[2]) * B / width;
        double y0 = (double)t[1] * B / height, y1 = (double)(t[1] + t[3]) * B / height;
        uint32_t i0 = (uint32_t)x0, j0 = (uint32_t)y0;
        uint32_t i1 = (uint32_t)ceil(x1), j1 = (uint32_t)ceil(y1);
        double pred = 0;
        for (uint32_t j = j0; j < j1; j++)
            for (uint32_t i = i0; i < i1; i++)
                pred += map[j * B + i] * overlap(i, x0, x1) * overlap(j, y0, y1);
        double c = isfinite(cost[k]) && cost[k] > 0 ? cost[k] : 0;
        double area = (x1 - x0) * (y1 - y0);
        for (uint32_t j = j0; j < j1; j++)
            for (uint32_t i = i0; i < i1; i++) {
                double w = overlap(i, x0, x1) * overlap(j, y0, y1);
                next[j * B + i] += (float)(pred > 0 ? map[j * B + i] * w * c / pred : c * w / area);
            }
    }
    memcpy(map, next, sizeof next);
    return 0;
}

void rtp_driver_map_model(const uint8_t *depth, uint32_t width, uint32_t height, float hit_cost,
                          float *map)
{
    enum { B = RTP_DRIVER_MAP_BINS };
    assert(depth && map && width && height);
    memset(map, 0, B * B * sizeof map[0]);
    for (uint32_t y = 0; y < height; y++) {
        float *row = map + (size_t)((uint64_t)y * B / height) * B;
        const uint8_t *dp = depth + (size_t)y * width * 4;
        for (uint32_t x = 0; x < width; x++) {
            float t;
            memcpy(&t, dp + 4 * (size_t)x, 4);
            row[(uint64_t)x * B / width] += isfinite(t) ? hit_cost : 1.0f;
        }
    }
}

bool rtp_driver_ray_basis(const struct rtp_frame_req *req, double f[3], double ra[3], double ua[3])
{
    double r[3], u[3], fl = 0, rl = 0;
    for (int i = 0; i < 3; i++) {
        f[i] = (double)req->center[i] - req->eye[i];
        fl += f[i] * f[i];
    }
    r[0] = f[1] * req->up[2] - f[2] * req->up[1];
    r[1] = f[2] * req->up[0] - f[0] * req->up[2];
    r[2] = f[0] * req->up[1] - f[1] * req->up[0];
    for (int i = 0; i < 3; i++)
        rl += r[i] * r[i];
    if (!(fl > 0) || !(rl > 0) || !req->width || !req->height)
        return false;
    for (int i = 0; i < 3; i++) {
        f[i] /= sqrt(fl);
        r[i] /= sqrt(rl);
    }
    u[0] = r[1] * f[2] - r[2] * f[1];
    u[1] = r[2] * f[0] - r[0] * f[2];
    u[2] = r[0] * f[1] - r[1] * f[0];
    double a = tan(req->fov_deg * M_PI / 360.0), asp = (double)req->width / req->height;
    for (int i = 0; i < 3; i++) {
        ra[i] = r[i] * asp * a;
        ua[i] = u[i] * a;
    }
    return true;
}

/* A cut keeps its axis until the other extent is this much shorter. */
#define KD_FLIP 0.75

/* The recursion of rtp_driver_kd. */
struct kd {
    const float *map;
    double floor; /* cost added to every bin */
    const struct rtp_driver_cut *prev;
    float damping;
    uint32_t width, height;
    struct rtp_assign *out;
    struct rtp_driver_cut *cuts;
    uint32_t nout, ncut;
};

/* Where along axis the cost of the pixel rectangle [x0, x1) x [y0, y1)
 * reaches share of its total: a fraction of its extent along axis. */
static double kd_target(const struct kd *c, const uint32_t r[4], uint8_t axis, double share)
{
    enum { B = RTP_DRIVER_MAP_BINS };
    double x0 = (double)r[0] * B / c->width, x1 = (double)r[2] * B / c->width;
    double y0 = (double)r[1] * B / c->height, y1 = (double)r[3] * B / c->height;
    double a0 = axis ? y0 : x0, a1 = axis ? y1 : x1, b0 = axis ? x0 : y0, b1 = axis ? x1 : y1;
    uint32_t i0 = (uint32_t)a0, i1 = (uint32_t)ceil(a1);
    uint32_t j0 = (uint32_t)b0, j1 = (uint32_t)ceil(b1);
    double line[B], total = 0; /* the rectangle's cost per bin along axis */
    for (uint32_t i = i0; i < i1; i++) {
        double s = 0;
        for (uint32_t j = j0; j < j1; j++) {
            float v = axis ? c->map[i * B + j] : c->map[j * B + i];
            s += ((isfinite(v) && v > 0 ? v : 0) + c->floor) * overlap(j, b0, b1);
        }
        line[i] = s * overlap(i, a0, a1);
        total += line[i];
    }
    if (!(total > 0))
        return share;
    double goal = total * share, acc = 0;
    uint32_t i = i0;
    while (i + 1 < i1 && acc + line[i] < goal)
        acc += line[i++];
    double lo = a0 > i ? a0 : i, w = overlap(i, a0, a1);
    double x = line[i] > 0 ? lo + w * (goal - acc) / line[i] : lo;
    double t = (x - a0) / (a1 - a0);
    return t < 0 ? 0 : t > 1 ? 1 : t;
}

/* Splits r = {x0, y0, x1, y1} (pixels) into n tiles. */
static void kd_split(struct kd *c, const uint32_t r[4], uint32_t n)
{
    if (n == 1) {
        struct rtp_assign *a = &c->out[c->nout];
        memset(a, 0, sizeof *a);
        a->rank = c->nout++;
        a->box[0] = r[0];
        a->box[1] = r[1];
        a->box[2] = r[2] - r[0];
        a->box[3] = r[3] - r[1];
        return;
    }
    uint32_t node = c->ncut++;
    uint32_t wx = r[2] - r[0], wy = r[3] - r[1];
    uint8_t axis = wx >= wy ? 0 : 1;
    /* Keep the last split's axis while the rectangle is not clearly longer
     * the other way: near square, a flip re-cuts the tiles below it from a
     * map that has not seen them yet (the synthetic picture of
     * test-pipeline-assign, 5 tiles: busiest/mean 1.62 at frame 2 after a
     * flip, 1.05 two frames later). */
    if (c->prev && isfinite(c->prev[node].at) && c->prev[node].axis != axis) {
        uint32_t keep = c->prev[node].axis ? wy : wx, other = c->prev[node].axis ? wx : wy;
        if (keep >= n && (double)keep >= KD_FLIP * other)
            axis = c->prev[node].axis;
    }
    uint32_t nl = n / 2, a0 = r[axis], a1 = r[2 + axis];
    double t = c->map ? kd_target(c, r, axis, (double)nl / n) : (double)nl / n;
    if (c->prev && c->prev[node].axis == axis && isfinite(c->prev[node].at))
        t = c->damping * c->prev[node].at + (1 - c->damping) * t;
    /* a pixel along axis per tile on either side: a side then has at least
     * as many pixels along its longer axis as tiles, as r had */
    long pmin = (long)a0 + (long)nl, pmax = (long)a1 - (long)(n - nl);
    long px = (long)a0 + lround(t * (a1 - a0));
    px = px < pmin ? pmin : px > pmax ? pmax : px;
    if (c->cuts) {
        c->cuts[node].at = (float)t;
        c->cuts[node].axis = axis;
    }
    uint32_t lo[4] = {r[0], r[1], r[2], r[3]}, hi[4] = {r[0], r[1], r[2], r[3]};
    lo[2 + axis] = (uint32_t)px;
    hi[axis] = (uint32_t)px;
    kd_split(c, lo, nl);
    kd_split(c, hi, n - nl);
}

int rtp_driver_kd(uint32_t n, uint32_t width, uint32_t height, const float *map,
                  const struct rtp_driver_cut *prev, float damping, struct rtp_assign *out,
                  struct rtp_driver_cut *cuts, struct rtp_diag *diag)
{
    enum { B = RTP_DRIVER_MAP_BINS };
    assert(out && damping >= 0 && damping < 1);
    if (n < 1 || n > RTP_ASSIGN_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "%u tiles: want 1..%u", n, RTP_ASSIGN_MAX);
    if ((width > height ? width : height) < n)
        return rtp_diag_set(diag, RTP_EINVAL, "image %ux%u is too small for %u tiles", width,
                            height, n);
    struct kd c = {.prev = prev,
                   .damping = damping,
                   .width = width,
                   .height = height,
                   .out = out,
                   .cuts = cuts};
    if (map) {
        /* The floor: a bin measured at 0 ms (timer grain, background still
         * marching its rays) costs 2 % of the mean, so no tile is given the
         * whole image; a map of zeros is no measurement. */
        double total = 0;
        for (uint32_t i = 0; i < B * B; i++)
            total += isfinite(map[i]) && map[i] > 0 ? map[i] : 0;
        c.map = total > 0 ? map : NULL;
        c.floor = 0.02 * total / (B * B);
    }
    const uint32_t whole[4] = {0, 0, width, height};
    kd_split(&c, whole, n);
    return 0;
}

int rtp_driver_tiles(uint32_t n, uint32_t width, uint32_t height, struct rtp_assign *out,
                     struct rtp_diag *diag)
{
    if (n < 1 || n > RTP_ASSIGN_MAX)
        return rtp_diag_set(diag, RTP_ERANGE, "%u tiles: want 1..%u", n, RTP_ASSIGN_MAX);
    uint32_t rows = (uint32_t)lround(sqrt((double)n));
    if (rows < 1)
        rows = 1;
    uint32_t k = 0;
    for (uint32_t r = 0; r < rows; r++) {
        uint32_t cols = n / rows + (r < n % rows ? 1 : 0);
        uint32_t y0 = (uint32_t)((uint64_t)height * r / rows);
        uint32_t y1 = (uint32_t)((uint64_t)height * (r + 1) / rows);
        for (uint32_t c = 0; c < cols; c++) {
            uint32_t x0 = (uint32_t)((uint64_t)width * c / cols);
            uint32_t x1 = (uint32_t)((uint64_t)width * (c + 1) / cols);
            if (x1 <= x0 || y1 <= y0)
                return rtp_diag_set(diag, RTP_EINVAL, "image %ux%u is too small for %u tiles",
                                    width, height, n);
            struct rtp_assign *a = &out[k];
            memset(a, 0, sizeof *a);
            a->rank = k++;
            a->box[0] = x0;
            a->box[1] = y0;
            a->box[2] = x1 - x0;
            a->box[3] = y1 - y0;
        }
    }
    return 0;
}

/* The ranks the table is built for, in rank order: those not out, or all
 * when every rank is out. Returns how many. */
static uint32_t table_ranks(const struct rtp_driver *d, uint32_t *ranks)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < d->desc.nraycasters; i++)
        if (!d->p_rc[i].out)
            ranks[n++] = i;
    if (!n)
        for (uint32_t i = 0; i < d->desc.nraycasters; i++)
            ranks[n++] = i;
    return n;
}

/* Takes ranks out of the table and back in (see rtp_driver_out). */
static void update_ranks(struct rtp_driver *d, uint64_t now)
{
    for (uint32_t i = 0; i < d->desc.nraycasters; i++) {
        struct peer *p = &d->p_rc[i];
        bool alive = rtp_driver_peer_alive(d, RTP_ROLE_RAYCASTER, i);
        if (!p->out) {
            if (alive && p->miss_run < RTP_DRIVER_MISS_OUT)
                continue;
            p->out = true;
            p->hello_since_out = false;
            if (p->out_us && now - p->out_us > STRIKE_RESET_US)
                p->strikes = 0;
            p->strikes++;
            p->out_us = now;
            d->n_reassign++;
            d->table_gen++;
            if (d->desc.verbose)
                fprintf(stderr, "driver: raycaster rank %u out of the table: %s\n", i,
                        p->bye   ? "said BYE"
                        : !alive ? "no heartbeat for 1 s"
                                 : "missed 2 deadlines in a row");
            continue;
        }
        uint64_t prob = PROBATION_US;
        for (uint32_t k = 1; k < p->strikes && prob < PROBATION_MAX_US; k++)
            prob *= 2;
        if (prob > PROBATION_MAX_US)
            prob = PROBATION_MAX_US;
        /* Alive is not enough: a rank stopped just after it went out still
         * looks alive for a second. It must have been heard from a whole
         * probation after it went out (or since it came back from a
         * silence, whichever is later). */
        uint64_t since = p->alive_since_us > p->out_us ? p->alive_since_us : p->out_us;
        /* Heard again after a silence of 1 s or more since it went out
         * (SIGSTOP then SIGCONT, a link back), on its first exclusion in
         * STRIKE_RESET_US: back at once, the join deadline covering its
         * first frames. The probation after SIGCONT kept a rank out for
         * 1.4 s, 6 frame times, in the soak; a rank that keeps going out
         * (strikes) still sits its probation out. */
        bool resumed = p->alive_since_us > p->out_us && p->strikes <= 1;
        if (!alive ||
            !(p->hello_since_out || resumed || (now - since >= prob && p->last_us >= since + prob)))
            continue;
        if (d->desc.verbose)
            fprintf(stderr, "driver: raycaster rank %u back in the table: %s\n", i,
                    p->hello_since_out ? "said HELLO"
                    : resumed          ? "heard again after a silence"
                                       : "alive through its probation");
        p->out = false;
        p->hello_since_out = false;
        p->miss_run = 0;
        d->n_reassign++;
        d->table_gen++;
        d->joined = true;
    }
}

/* v's unit view direction (eye to centre, world units) into dir; false
 * when eye and centre coincide. */
static bool view_dir(const struct rtp_view *v, float dir[3])
{
    double l = 0, e[3];
    for (int a = 0; a < 3; a++) {
        e[a] = (double)v->center[a] - v->eye[a];
        l += e[a] * e[a];
    }
    if (!(l > 0))
        return false;
    for (int a = 0; a < 3; a++)
        dir[a] = (float)(e[a] / sqrt(l));
    return true;
}

/* One more of the recent view directions (rtp_driver_bricks_kd's). */
static void push_view(struct rtp_driver *d, const struct rtp_view *v)
{
    if (view_dir(v, d->views[d->view_pos])) {
        d->view_pos = (d->view_pos + 1) % VIEW_N;
        d->nviews += d->nviews < VIEW_N;
    }
}

void rtp_driver_expect_views(struct rtp_driver *d, const struct rtp_view *v, uint32_t n)
{
    assert(d && (v || !n));
    for (uint32_t i = 0; i < n; i++)
        push_view(d, &v[i]);
}

/* rtp_driver_map_geo of req into map, with the loader's max grid, at the
 * served value of req's lowest shown surface (the outermost, where the
 * values rise inward). False without a grid, or where the data's order is
 * reversed (scale <= 0: a max does not bound the data values from above). */
static bool geo_map(const struct rtp_driver *d, const struct rtp_frame_req *req, float *map)
{
    struct rtp_surf_set set;
    if (!geo_ready(d))
        return false;
    rtp_frame_req_surfaces(req, &set);
    if (!set.n)
        return false;
    double thr = (req->surf[set.index[0]].iso - d->vi.offset) / d->vi.scale;
    return rtp_driver_map_geo(req, d->vi.spacing, &d->grid, (float)thr, map);
}

/* Screen space, balanced: the kd split of the cost map (rtp_driver_kd),
 * damped toward the last split when it was made for the same ranks and
 * an image of the same aspect; *sp records it. */
static int kd_tiles(const struct rtp_driver *d, uint32_t n, const uint32_t *ranks,
                    struct rtp_frame_req *req, struct split *sp, struct rtp_diag *diag)
{
    const struct split *ls = &d->last_split;
    uint32_t w = req->width, h = req->height;
    bool have = d->have_map && same_aspect(d->map_w, d->map_h, w, h);
    bool same = ls->used && ls->n == n && same_aspect(ls->width, ls->height, w, h) &&
                !memcmp(ls->ranks, ranks, n * sizeof ranks[0]);
    /* with the loader's max grid, the view about to be rendered
     * (rtp_driver_map_geo); else the last pictures' map, scaled to the
     * ranks' cost, or before any, the region's footprint
     * (rtp_driver_map_prior) */
    float prior[RTP_DRIVER_MAP_BINS * RTP_DRIVER_MAP_BINS];
    if (geo_map(d, req, prior))
        have = false;
    else if (!have)
        rtp_driver_map_prior(req, d->vi.spacing, RTP_DRIVER_HIT_COST, prior);
    int rc = rtp_driver_kd(n, w, h, have ? d->map : prior, same ? ls->cuts : NULL,
                           RTP_DRIVER_DAMPING, req->assign, sp->cuts, diag);
    if (rc)
        return rc;
    sp->used = true;
    sp->n = n;
    sp->width = w;
    sp->height = h;
    memcpy(sp->ranks, ranks, n * sizeof ranks[0]);
    return 0;
}

/* Object space, balanced: the brick split of the volume's cost map
 * (rtp_driver_bricks_kd) across the recent views (v's and the last
 * VIEW_N - 1 submitted), kept near the last split when it was made for
 * the same ranks and region; *sp records it. */
static int kd_bricks(const struct rtp_driver *d, const struct rtp_view *v, uint32_t n,
                     const uint32_t *ranks, struct rtp_frame_req *req, struct split *sp,
                     struct rtp_diag *diag)
{
    const struct split *ls = &d->last_split;
    bool same = ls->used && ls->object && ls->n == n &&
                !memcmp(ls->ranks, ranks, n * sizeof ranks[0]) &&
                !memcmp(ls->origin, req->region_origin, sizeof ls->origin) &&
                !memcmp(ls->size, req->region_size, sizeof ls->size);
    float w[3] = {0, 0, 0}, dir[3];
    bool any = view_dir(v, dir);
    for (int a = 0; a < 3 && any; a++)
        w[a] = fabsf(dir[a]);
    for (uint32_t i = 0; i < d->nviews && i + 1 < VIEW_N; i++) {
        const float *p = d->views[(d->view_pos + VIEW_N - 1 - i) % VIEW_N];
        for (int a = 0; a < 3; a++)
            w[a] = fabsf(p[a]) > w[a] ? fabsf(p[a]) : w[a];
        any = true;
    }
    for (int a = 0; a < 3 && !any; a++)
        w[a] = 1;
    int rc = rtp_driver_bricks_kd(n, req->region_origin, req->region_size, d->vi.spacing,
                                  d->vi.sizes, d->have_vmap ? d->vmap : NULL, w,
                                  same ? ls->bcuts : NULL, req->assign, sp->bcuts, diag);
    if (rc)
        return rc;
    sp->used = sp->object = true;
    sp->n = n;
    memcpy(sp->origin, req->region_origin, sizeof sp->origin);
    memcpy(sp->size, req->region_size, sizeof sp->size);
    memcpy(sp->ranks, ranks, n * sizeof ranks[0]);
    return 0;
}

/* Whether req (object space) gives a rank of the last object request a
 * different brick: that rank fetches it from the loader and uploads it
 * before it renders, as a rank back in the table does. */
static bool bricks_moved(const struct rtp_driver *d, const struct rtp_frame_req *req)
{
    for (uint32_t k = 0; k < req->nassign; k++)
        for (uint32_t j = 0; j < d->nlast_bricks; j++)
            if (d->last_bricks[j].rank == req->assign[k].rank &&
                memcmp(d->last_bricks[j].box, req->assign[k].box, sizeof req->assign[k].box) != 0)
                return true;
    return false;
}

/* rtp_driver_build_req, also recording a balanced split in *sp. */
static int build(const struct rtp_driver *d, const struct rtp_view *v, uint64_t frame_id,
                 struct rtp_frame_req *req, struct split *sp, struct rtp_diag *diag)
{
    memset(req, 0, sizeof *req - sizeof req->assign);
    sp->used = sp->object = sp->new_bricks = false;
    req->frame_id = frame_id;
    for (int i = 0; i < 3; i++) {
        req->eye[i] = v->eye[i];
        req->center[i] = v->center[i];
        req->up[i] = v->up[i];
    }
    req->fov_deg = v->fov_deg > 0 ? v->fov_deg : 45;
    req->width = v->width ? v->width : 512;
    req->height = v->height ? v->height : 512;
    req->nsurf = v->nsurf ? v->nsurf : 1;
    memcpy(req->surf, v->surf, sizeof req->surf);
    req->nth = v->nth ? v->nth : 1;
    req->shade = v->shade ? (uint8_t)v->shade : RTP_SHADE_PHONG;
    req->filter = v->filter ? (uint8_t)v->filter : RTP_FILTER_CUBIC;
    req->decomp = v->decomp ? (uint8_t)v->decomp : RTP_DECOMP_SCREEN;
    req->flags = v->flags;
    req->step = v->step > 0 ? v->step : 0.5f;
    region_of(d, v, req->region_origin, req->region_size);
    req->deadline_ms = v->deadline_ms ? v->deadline_ms : rtp_driver_deadline_ms(d, v->flags);
    bool screen = req->decomp == RTP_DECOMP_SCREEN;
    /* A rank back in the table may be a restarted process (shaders, its
     * brick), and new bricks are uploaded: like the first frames. */
    if (!v->deadline_ms &&
        ((d->table_gen != d->sub_gen && (d->joined || !screen)) || d->join_open) &&
        req->deadline_ms < JOIN_DEADLINE_MS)
        req->deadline_ms = JOIN_DEADLINE_MS;
    uint32_t ranks[RTP_ASSIGN_MAX];
    uint32_t n = table_ranks(d, ranks);
    req->nassign = 0;
    int rc;
    uint32_t longer = req->width > req->height ? req->width : req->height;
    if (screen && !d->desc.no_balance && longer >= n) /* else the grid may still fit */
        rc = kd_tiles(d, n, ranks, req, sp, diag);
    else if (screen)
        rc = rtp_driver_tiles(n, req->width, req->height, req->assign, diag);
    else if (!d->desc.no_balance && n > 1)
        rc = kd_bricks(d, v, n, ranks, req, sp, diag);
    else
        rc = rtp_driver_bricks(n, req->region_origin, req->region_size, d->vi.spacing, req->assign,
                               diag);
    if (rc)
        return rc;
    for (uint32_t k = 0; k < n; k++)
        req->assign[k].rank = ranks[k];
    req->nassign = n;
    /* The balance moved a plane: the ranks with a new brick upload it
     * (a measured 2 degraded frames and 2 reassignments early in a
     * faultless -r 4 object run on the MRI brain with the adaptive one). */
    sp->new_bricks = !screen && bricks_moved(d, req);
    if (sp->new_bricks && !v->deadline_ms && req->deadline_ms < JOIN_DEADLINE_MS)
        req->deadline_ms = JOIN_DEADLINE_MS;
    struct rtp_msg m;
    m.type = RTP_MSG_FRAME_REQ;
    m.u.frame_req = *req;
    return rtp_msg_validate(&m, diag);
}

int rtp_driver_build_req(const struct rtp_driver *d, const struct rtp_view *v, uint64_t frame_id,
                         struct rtp_frame_req *req, struct rtp_diag *diag)
{
    struct split sp;
    return build(d, v, frame_id, req, &sp, diag);
}

bool rtp_driver_can_submit(const struct rtp_driver *d)
{
    /* balanced screen tiles without the loader's grid: the second frame
     * waits for the first's picture, all the split of the next one has to
     * go on (learn_shape) */
    if (!d->desc.no_balance && !d->have_frame && d->nfl > 0 && d->last_split.used &&
        !d->last_split.object && !geo_ready(d))
        return false;
    return d->state == RTP_DRIVER_READY && d->nfl < d->desc.max_in_flight;
}

int rtp_driver_submit(struct rtp_driver *d, const struct rtp_view *v, uint64_t *frame_id,
                      struct rtp_diag *diag)
{
    if (d->state != RTP_DRIVER_READY)
        return rtp_diag_set(diag, RTP_EPEER, "stages not ready yet");
    if (d->nfl >= d->desc.max_in_flight)
        return RTP_ETIMEOUT;
    update_ranks(d, rtp_now_us());
    struct inflight *f = &d->fl[d->nfl];
    struct rtp_frame_req *req = &f->req;
    int rc = build(d, v, d->next_id, req, &f->split, diag);
    if (rc)
        return rc;
    d->msg.type = RTP_MSG_FRAME_REQ;
    d->msg.u.frame_req = *req;
    rc = rtp_net_send(d->pub, &d->msg, &d->buf, 0, diag);
    if (rc)
        return rc;
    uint64_t now = rtp_now_us();
    d->last_pub_us = now;
    d->hb_run = 0;
    f->id = req->frame_id;
    f->t_us = now;
    f->deadline_ms = req->deadline_ms;
    f->lowres = (req->flags & RTP_FRAME_LOWRES) != 0;
    /* The compositor answers at its deadline, counted from when the
     * request reached it: give it that, the merge and the trip back. */
    uint32_t slack = req->deadline_ms / 2 > RTP_DRIVER_REPUB_MIN_MS ? req->deadline_ms / 2
                                                                    : RTP_DRIVER_REPUB_MIN_MS;
    f->repub_us = now + ((uint64_t)req->deadline_ms + slack) * 1000u;
    f->repub_iv_ms = req->deadline_ms < RTP_DRIVER_REPUB_MIN_MS   ? RTP_DRIVER_REPUB_MIN_MS
                     : req->deadline_ms > RTP_DRIVER_REPUB_MAX_MS ? RTP_DRIVER_REPUB_MAX_MS
                                                                  : req->deadline_ms;
    if (f->split.used)
        d->last_split = f->split;
    push_view(d, v);
    if (d->joined && d->table_gen != d->sub_gen && !d->join_open) {
        d->join_open = true;
        d->join_from = req->frame_id;
    }
    f->settling = d->table_gen != d->sub_gen || req->frame_id == 0;
    if (req->decomp != RTP_DECOMP_SCREEN) {
        /* until a frame with the new bricks is complete, as for a join */
        if (f->split.new_bricks) {
            d->join_open = true;
            d->join_from = req->frame_id;
            if (d->desc.verbose)
                fprintf(stderr, "driver: frame %llu moves bricks: deadline %u ms\n",
                        (unsigned long long)req->frame_id, req->deadline_ms);
        }
        memcpy(d->last_bricks, req->assign, req->nassign * sizeof req->assign[0]);
        d->nlast_bricks = req->nassign;
    }
    d->sub_gen = d->table_gen;
    d->joined = false;
    d->nfl++;
    if (frame_id)
        *frame_id = req->frame_id;
    d->next_id++;
    return 0;
}

uint32_t rtp_driver_out(const struct rtp_driver *d, uint32_t *ranks, uint32_t cap)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < d->desc.nraycasters; i++)
        if (d->p_rc[i].out) {
            if (n < cap)
                ranks[n] = i;
            n++;
        }
    return n;
}

uint64_t rtp_driver_reassignments(const struct rtp_driver *d)
{
    return d->n_reassign;
}

uint64_t rtp_driver_republished(const struct rtp_driver *d)
{
    return d->n_repub;
}

const struct rtp_frame *rtp_driver_frame(const struct rtp_driver *d, float *latency_ms)
{
    if (!d->have_frame)
        return NULL;
    if (latency_ms)
        *latency_ms = d->frame_latency;
    return &d->frame;
}

uint32_t rtp_driver_in_flight(const struct rtp_driver *d)
{
    return d->nfl;
}

static int cmp_float(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

float rtp_driver_median(float *v, uint32_t n)
{
    assert(v || !n);
    if (!n)
        return 0;
    qsort(v, n, sizeof v[0], cmp_float);
    return n % 2 ? v[n / 2] : 0.5f * (v[n / 2 - 1] + v[n / 2]);
}

uint32_t rtp_driver_deadline_ms(const struct rtp_driver *d, uint8_t flags)
{
    const struct cost_hist *h = &d->cost[(flags & RTP_FRAME_LOWRES) != 0];
    if (h->nlat < 2)
        return 10000; /* the first frames upload bricks and compile shaders */
    float v[LAT_N];
    memcpy(v, h->lat, h->nlat * sizeof v[0]);
    float med = rtp_driver_median(v, h->nlat);
    /* The cost changes along an orbit: follow the last few frames too. */
    float recent = 0;
    for (uint32_t i = 1; i <= 3 && i <= h->nlat; i++) {
        float x = h->lat[(h->lat_pos + LAT_N - i) % LAT_N];
        recent = x > recent ? x : recent;
    }
    /* ... up to 1.2x the median, so a dead rank still shows within two
     * frame times; slower live ranks are the backoff's business. */
    float base = med > recent ? med : recent;
    if (base > 1.2f * med)
        base = 1.2f * med;
    uint32_t ms = (uint32_t)(base * 1.3f * d->backoff) + 20;
    return ms < 50 ? 50 : ms;
}
