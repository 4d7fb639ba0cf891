/* compositor/run: rtp-compositor's sockets and loop — SUB to FRAME_REQ, PULL
 * framelets, PUSH frames, PUSH HELLO/HEARTBEAT/BYE on ctl — around the merge
 * core of composite.c. */
#include <assert.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "compositor/compositor.h"
#include "proto/net.h"

#define HEARTBEAT_US (RTP_HEARTBEAT_MS * 1000u)
#define UNKNOWN_WAIT_MS 50 /* how long a framelet waits for its FRAME_REQ */
/* A framelet may run ahead of its FRAME_REQ on our SUB by the frames a
 * viewer keeps in flight (16 at most); one further ahead was never asked
 * for and is dropped without the wait, so forged ids cannot stall us. */
#define AHEAD_MAX 64
#define PULL_BATCH 64 /* framelets taken per poll at most */
/* Later than this past the end of a wait, the process was not running.
 * The loop does little besides waiting (a 512^2 composite: 2 ms). */
#define STOPPED_US 500000u

struct run {
    struct rtp_compositor_desc desc; /* defaults resolved */
    void *sub, *pull, *push, *ctl;
    struct rtp_buf out_buf;
    struct rtp_txpool out_pool; /* FRAME buffers libzmq sends without a copy */
    struct rtp_ctl me;          /* HELLO/HEARTBEAT/BYE on ctl */
    struct rtp_comp comp;
    uint64_t warned_push;
    uint64_t newest_req; /* the highest FRAME_REQ id seen, when have_req */
    bool have_req;
    /* log lines that peers can cause, one limit per cause */
    struct rtp_ratelog log_sub, log_pull, log_unknown, log_bad, log_degraded;
};

static int emit_frame(void *user, const struct rtp_frame *f)
{
    struct run *r = user;
    struct rtp_msg m;
    struct rtp_diag d = {{0}};
    m.type = RTP_MSG_FRAME;
    m.u.frame = *f;
    int rc = rtp_net_send_pooled(r->push, &m, &r->out_pool, &r->out_buf, ZMQ_DONTWAIT, &d);
    if (rc) {
        /* The viewer is gone or slow: drop, never block the loop. */
        if (r->warned_push++ == 0)
            fprintf(stderr, "rtp-compositor: frame %llu not sent to %s: %s\n",
                    (unsigned long long)f->frame_id, r->desc.frame_ep,
                    d.msg[0] ? d.msg : rtp_strerror(rc));
    } else {
        r->warned_push = 0;
    }
    if (f->flags & RTP_FRAME_DEGRADED) {
        /* Never silent: a framelet over --max-msg-mb is dropped by the
         * transport with its connection, and this line is all that shows. */
        char ranks[256];
        size_t n = 0;
        ranks[0] = 0;
        for (uint32_t i = 0; i < f->nmissing && n < sizeof ranks; i++) {
            int w = snprintf(ranks + n, sizeof ranks - n, "%s%u", i ? "," : "", f->missing[i]);
            n += w > 0 ? (size_t)w : 0;
        }
        rtp_ratelog_printf(&r->log_degraded,
                           "rtp-compositor: frame %llu degraded: %s%s before it went out (late, "
                           "refused, or over the %u MiB --max-msg-mb and dropped by the "
                           "transport)",
                           (unsigned long long)f->frame_id,
                           f->nmissing ? "no framelet from rank " : "no rank missing", ranks,
                           r->desc.max_msg_mb);
    }
    if (r->desc.verbose) {
        fprintf(stderr, "rtp-compositor: frame %llu%s composite %.2f ms total %.2f ms",
                (unsigned long long)f->frame_id, f->flags & RTP_FRAME_DEGRADED ? " DEGRADED" : "",
                f->composite_ms, f->total_ms);
        for (uint32_t i = 0; i < f->nmissing; i++)
            fprintf(stderr, "%s%u", i ? "," : " missing ", f->missing[i]);
        fputc('\n', stderr);
    }
    return 0;
}

/* Handles whatever waits on the SUB; returns after at most timeout_ms. */
static int on_sub(struct run *r, int timeout_ms, struct rtp_diag *diag)
{
    zmq_msg_t zm;
    struct rtp_msg m;
    struct rtp_diag d = {{0}};
    zmq_msg_init(&zm);
    int rc = rtp_net_recv(r->sub, &zm, &m, timeout_ms, &d);
    if (rc == RTP_ETIMEOUT || rc == RTP_EINTR) {
        rc = 0;
        goto out;
    }
    if (rc) {
        rtp_ratelog_printf(&r->log_sub, "rtp-compositor: bad message from %s dropped: %s",
                           r->desc.framereq_ep, d.msg[0] ? d.msg : rtp_strerror(rc));
        rc = 0;
        goto out;
    }
    /* Anything on the SUB proves the subscription is live. */
    if (!r->me.hello)
        rtp_net_ctl_send(r->ctl, &r->me, RTP_MSG_HELLO, 0, "rtp-compositor", NULL);
    if (m.type == RTP_MSG_FRAME_REQ) {
        if (!r->have_req || m.u.frame_req.frame_id > r->newest_req)
            r->newest_req = m.u.frame_req.frame_id;
        r->have_req = true;
        rc = rtp_comp_add_req(&r->comp, &m.u.frame_req, rtp_now_us(), diag);
        if (rc)
            goto out;
    }
    rc = 1;
out:
    zmq_msg_close(&zm);
    return rc;
}

/* Handles one message waiting on the PULL. Returns 1 when one was taken
 * (merged or dropped), 0 when none waited, or a negative code. */
static int on_pull(struct run *r, struct rtp_diag *diag)
{
    zmq_msg_t zm;
    struct rtp_msg m;
    struct rtp_diag d = {{0}};
    zmq_msg_init(&zm);
    int rc = rtp_net_recv(r->pull, &zm, &m, 0, &d);
    if (rc == RTP_ETIMEOUT || rc == RTP_EINTR) {
        rc = 0;
        goto out;
    }
    if (rc || m.type != RTP_MSG_FRAMELET) {
        rtp_ratelog_printf(&r->log_pull, "rtp-compositor: bad message on %s dropped: %s",
                           r->desc.bind_ep,
                           rc ? (d.msg[0] ? d.msg : rtp_strerror(rc)) : "not a FRAMELET");
        rc = 1;
        goto out;
    }
    rc = rtp_comp_add_framelet(&r->comp, &m.u.framelet, rtp_now_us(), &d);
    /* Its FRAME_REQ may still wait on the SUB: read that first, once. */
    uint64_t id = m.u.framelet.frame_id;
    bool plausible = !r->have_req || id <= r->newest_req + AHEAD_MAX;
    for (int tries = 0; rc == RTP_COMP_UNKNOWN && plausible && tries < 4; tries++) {
        int s = on_sub(r, UNKNOWN_WAIT_MS / 4, diag);
        if (s < 0) {
            rc = s;
            goto out;
        }
        rc = rtp_comp_add_framelet(&r->comp, &m.u.framelet, rtp_now_us(), &d);
    }
    if (rc == RTP_COMP_UNKNOWN) {
        rtp_ratelog_printf(&r->log_unknown,
                           "rtp-compositor: framelet of frame %llu from rank %u dropped: no "
                           "FRAME_REQ for it%s",
                           (unsigned long long)id, m.u.framelet.rank,
                           plausible ? "" : " (never requested: too far ahead)");
    } else if (rc == RTP_ENOMEM) {
        rtp_diag_set(diag, rc, "%s", d.msg);
        goto out;
    } else if (rc < 0) {
        rtp_ratelog_printf(&r->log_bad, "rtp-compositor: %s: dropped", d.msg);
    } else if (rc == RTP_COMP_LATE && r->desc.verbose) {
        fprintf(stderr,
                "rtp-compositor: late framelet of frame %llu from rank %u "
                "dropped\n",
                (unsigned long long)m.u.framelet.frame_id, m.u.framelet.rank);
    }
    rc = 1;
out:
    zmq_msg_close(&zm);
    return rc;
}

/* The desc with each zero field replaced by its default (sokol's _sg_def):
 * the compositor's defaults live here and nowhere else. */
static struct rtp_compositor_desc desc_defaults(const struct rtp_compositor_desc *desc)
{
    struct rtp_compositor_desc d = *desc;
    d.max_msg_mb = RTP_DEF(d.max_msg_mb, RTP_COMPOSITOR_MSG_MB_DEFAULT);
    return d;
}

/* Opens SUB, PULL (bound), PUSH and ctl in ctx. Returns 0 or RTP_EZMQ with
 * diag naming the endpoint; what was opened is closed by the caller. */
static int open_sockets(struct run *r, void *ctx, struct rtp_diag *diag)
{
    const struct rtp_compositor_desc *d = &r->desc;
    /* No ZMTP heartbeats on the framelet link, here or in the raycasters:
     * after a SIGSTOP libzmq runs its expired heartbeat timers before it
     * reads the socket, closing a connection whose framelets sit unread
     * in the kernel (1 frame in 4 lost after a 5 s pause of ours). A dead
     * raycaster is the driver's to see, by its ctl heartbeats. */
    struct rtp_sock_opts big = {.maxmsg = (int64_t)d->max_msg_mb << 20, .heartbeat_ms = -1};
    struct rtp_sock_opts ctl_opts = {.immediate = true};
    if (!(r->sub = rtp_net_socket(ctx, ZMQ_SUB, d->framereq_ep, false, NULL, diag)) ||
        !(r->pull = rtp_net_socket(ctx, ZMQ_PULL, d->bind_ep, true, &big, diag)) ||
        !(r->push = rtp_net_socket(ctx, ZMQ_PUSH, d->frame_ep, false, NULL, diag)) ||
        !(r->ctl = rtp_net_socket(ctx, ZMQ_PUSH, d->ctl_ep, false, &ctl_opts, diag)))
        return RTP_EZMQ;
    return 0;
}

/* Waits at most wait_us for the SUB or the PULL, then handles what came:
 * FRAME_REQs first, so a framelet finds its frame. Returns 0 or a negative
 * code. */
static int poll_sockets(struct run *r, int64_t wait_us, struct rtp_diag *diag)
{
    zmq_pollitem_t items[2] = {
        {r->sub, 0, ZMQ_POLLIN, 0},
        {r->pull, 0, ZMQ_POLLIN, 0},
    };
    int rc = 0;
    int n = zmq_poll(items, 2, (long)((wait_us + 999) / 1000));
    if (n < 0)
        return errno == EINTR ? 0
                              : rtp_diag_set(diag, RTP_EZMQ, "zmq_poll: %s", zmq_strerror(errno));
    if (items[0].revents & ZMQ_POLLIN) {
        while ((rc = on_sub(r, 0, diag)) == 1)
            ;
        if (rc < 0)
            return rc;
    }
    /* Every framelet that waits, up to a bound that keeps the SUB read. */
    if (items[1].revents & ZMQ_POLLIN)
        for (int k = 0; k < PULL_BATCH && (rc = on_pull(r, diag)) == 1; k++)
            ;
    return rc < 0 ? rc : 0;
}

/* The loop until SIGINT/SIGTERM: a HEARTBEAT every RTP_HEARTBEAT_MS once
 * HELLO is out, frames whose deadline passed, then the sockets. Returns 0
 * or a negative code. */
static int serve(struct run *r, struct rtp_diag *diag)
{
    uint64_t next_hb = rtp_now_us() + HEARTBEAT_US;
    uint64_t woke_by = rtp_now_us(); /* when the last wait was to end */
    while (!rtp_net_stop) {
        uint64_t now = rtp_now_us();
        if (now >= next_hb) {
            if (r->me.hello)
                rtp_net_ctl_send(r->ctl, &r->me, RTP_MSG_HEARTBEAT, 0, NULL, NULL);
            next_hb = now + HEARTBEAT_US;
        }
        /* Woken far later than asked: the process was stopped (SIGSTOP)
         * or starved. The framelets that came in time still sit in the
         * kernel's buffers, unread by libzmq's I/O thread: give them the
         * time we lost before judging any deadline. */
        if (now > woke_by + STOPPED_US)
            rtp_comp_shift(&r->comp, now - woke_by);
        int rc = rtp_comp_tick(&r->comp, now);
        if (rc)
            return rc;
        int64_t wait = (int64_t)(next_hb - now);
        int64_t dl = rtp_comp_wait_us(&r->comp, now);
        if (dl >= 0 && dl < wait)
            wait = dl;
        woke_by = now + (uint64_t)(wait > 0 ? wait : 0);
        rc = poll_sockets(r, wait, diag);
        woke_by = woke_by > rtp_now_us() ? rtp_now_us() : woke_by;
        if (rc)
            return rc;
    }
    return 0;
}

int rtp_compositor_run(const struct rtp_compositor_desc *desc, struct rtp_diag *diag)
{
    assert(desc);
    assert(desc->framereq_ep && desc->bind_ep && desc->frame_ep && desc->ctl_ep);
    assert(desc->max_msg_mb <= RTP_COMPOSITOR_MSG_MB_MAX);
    struct run r;
    memset(&r, 0, sizeof r);
    r.desc = desc_defaults(desc);
    r.me.role = RTP_ROLE_COMPOSITOR;
    void *ctx = zmq_ctx_new();
    if (!ctx)
        return rtp_diag_set(diag, RTP_EZMQ, "zmq_ctx_new: %s", zmq_strerror(errno));
    int rc = open_sockets(&r, ctx, diag);
    if (rc)
        goto out_close;
    rtp_comp_init(&r.comp, emit_frame, &r);
    rc = serve(&r, diag);
    rtp_net_ctl_send(r.ctl, &r.me, RTP_MSG_BYE, 0, rc ? "error" : "stopped", NULL);
    if (r.desc.verbose)
        fprintf(stderr,
                "rtp-compositor: %llu frames, %llu degraded, %llu late and "
                "%llu bad framelets dropped\n",
                (unsigned long long)r.comp.n_frames, (unsigned long long)r.comp.n_degraded,
                (unsigned long long)r.comp.n_late, (unsigned long long)r.comp.n_bad);
    rtp_comp_fini(&r.comp);
out_close:
    rtp_net_close(&r.ctl);
    rtp_net_close(&r.push);
    rtp_net_close(&r.pull); /* and its ipc:// socket file */
    rtp_net_close(&r.sub);
    rtp_buf_free(&r.out_buf);
    rtp_txpool_free(&r.out_pool);
    rtp_buf_free(&r.me.buf);
    rtp_net_ctx_term(&ctx);
    return rc;
}
