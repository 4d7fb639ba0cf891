/* loader/serve: answering requests — BRICK_REQ turned into a BRICK (a
 * descriptor into the segment, or voxels packed inline) or an ERROR, and the
 * REP loop with its heartbeats on the control link. */
#include <assert.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "loader/loader.h"
#include "proto/net.h"

void rtp_loader_expected(const uint32_t sizes[3], const uint32_t want[3], uint32_t out[3])
{
    assert(sizes && want && out);
    for (int i = 0; i < 3; i++)
        out[i] = want[i] == 0 || want[i] > sizes[i] ? sizes[i] : want[i];
}

/* An ERROR reply from the loader (role LOADER) with printf-style text. */
static void error_init(struct rtp_msg *reply, int code)
{
    memset(reply, 0, sizeof *reply);
    reply->type = RTP_MSG_ERROR;
    reply->u.error.code = code;
    reply->u.error.role = RTP_ROLE_LOADER;
}
#define set_error(reply, code, ...)                                                                \
    do {                                                                                           \
        error_init((reply), (code));                                                               \
        snprintf((reply)->u.error.text, sizeof(reply)->u.error.text, __VA_ARGS__);                 \
    } while (0)

void rtp_loader_brick(const struct rtp_loader_state *st, const struct rtp_brick_req *req,
                      struct rtp_buf *pack, struct rtp_msg *reply)
{
    assert(st && req && reply);
    const uint32_t *dim = st->info.sizes;
    const char *axis = "xyz";
    char b1[32];
    if (req->xfer != RTP_XFER_SHM && req->xfer != RTP_XFER_INLINE) {
        set_error(reply, RTP_EINVAL, "BRICK_REQ %u: xfer %u, want 1 (shm) or 2 (inline)",
                  (unsigned)req->req_id, (unsigned)req->xfer);
        return;
    }
    if (req->xfer == RTP_XFER_SHM && !st->shm) {
        set_error(reply, RTP_EUNSUP, "BRICK_REQ %u: xfer shm, but this loader has no segment",
                  (unsigned)req->req_id);
        return;
    }
    if (req->ghost > RTP_VOLUME_DIM_MAX) {
        set_error(reply, RTP_ERANGE, "BRICK_REQ %u: ghost %u, at most %d", (unsigned)req->req_id,
                  (unsigned)req->ghost, RTP_VOLUME_DIM_MAX);
        return;
    }
    uint32_t in_o[3], in_s[3], lo[3], hi[3];
    for (int i = 0; i < 3; i++) {
        if (req->size[i] == 0) {
            set_error(reply, RTP_ERANGE, "BRICK_REQ %u: size %c is 0, want at least 1",
                      (unsigned)req->req_id, axis[i]);
            return;
        }
        if (req->origin[i] >= dim[i]) {
            set_error(reply, RTP_ERANGE,
                      "BRICK_REQ %u: origin %c %u is outside the volume "
                      "(sizes %ux%ux%u)",
                      (unsigned)req->req_id, axis[i], (unsigned)req->origin[i], (unsigned)dim[0],
                      (unsigned)dim[1], (unsigned)dim[2]);
            return;
        }
        in_o[i] = req->origin[i];
        uint64_t end = (uint64_t)req->origin[i] + req->size[i];
        in_s[i] = (uint32_t)((end > dim[i] ? dim[i] : end) - in_o[i]);
        lo[i] = in_o[i] > req->ghost ? in_o[i] - req->ghost : 0;
        uint64_t h = (uint64_t)in_o[i] + in_s[i] + req->ghost;
        hi[i] = h > dim[i] ? dim[i] : (uint32_t)h;
    }
    enum rtp_voxel type = (enum rtp_voxel)st->info.served_type;
    size_t vs = rtp_voxel_size(type);
    uint64_t sy = (uint64_t)dim[0] * vs, sz = sy * dim[1];
    uint32_t s[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    uint64_t nbytes = (uint64_t)s[0] * s[1] * s[2] * vs;
    if (req->xfer == RTP_XFER_INLINE && nbytes > RTP_MSG_SIZE_MAX - 4096) {
        set_error(reply, RTP_ERANGE,
                  "BRICK_REQ %u: inline box %ux%ux%u needs %s, over the "
                  "message limit: use xfer shm or smaller bricks",
                  (unsigned)req->req_id, (unsigned)s[0], (unsigned)s[1], (unsigned)s[2],
                  rtp_volume_bytes_str(nbytes, b1));
        return;
    }
    if (req->xfer == RTP_XFER_INLINE && !(hi[0] - lo[0] == dim[0] && hi[1] - lo[1] == dim[1]) &&
        rtp_buf_reserve(pack, (size_t)nbytes) != 0) {
        set_error(reply, RTP_ENOMEM, "BRICK_REQ %u: no memory for %s inline", (unsigned)req->req_id,
                  rtp_volume_bytes_str(nbytes, b1));
        return;
    }
    memset(reply, 0, sizeof *reply);
    reply->type = RTP_MSG_BRICK;
    struct rtp_brick *b = &reply->u.brick;
    b->req_id = req->req_id;
    b->xfer = req->xfer;
    b->type = (uint8_t)type;
    memcpy(b->origin, lo, sizeof lo);
    memcpy(b->size, s, sizeof s);
    memcpy(b->inner_origin, in_o, sizeof in_o);
    memcpy(b->inner_size, in_s, sizeof in_s);
    b->generation = st->generation;
    uint64_t first = lo[2] * sz + lo[1] * sy + lo[0] * vs;
    if (req->xfer == RTP_XFER_SHM) {
        snprintf(b->shm_name, sizeof b->shm_name, "%s", st->shm->name);
        b->shm_size = st->shm->size;
        b->offset = RTP_SHM_HEADER_SIZE + first;
        b->stride_y = sy;
        b->stride_z = sz;
        return;
    }
    const uint8_t *src = st->voxels + first;
    b->nbytes = nbytes;
    if (s[0] == dim[0] && s[1] == dim[1]) {
        /* whole slices are contiguous in the volume: no packing */
        b->voxels = src;
        return;
    }
    uint8_t *dst = pack->data;
    size_t row = (size_t)s[0] * vs;
    for (uint32_t z = 0; z < s[2]; z++)
        for (uint32_t y = 0; y < s[1]; y++) {
            memcpy(dst, src + z * sz + y * sy, row);
            dst += row;
        }
    b->voxels = pack->data;
}

int rtp_loader_serve(struct rtp_loader_state *st, void *rep, void *ctl, struct rtp_diag *diag)
{
    struct rtp_buf out = {0}, pack = {0};
    /* a missing driver is not an error for heartbeats (they are dropped at
     * the high-water mark) */
    struct rtp_ctl me = {.role = RTP_ROLE_LOADER};
    static struct rtp_msg in, reply;
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    int rc = 0;
    uint64_t next_hb = rtp_now_us();
    while (!rtp_net_stop) {
        uint64_t now = rtp_now_us();
        if (ctl && now >= next_hb) {
            rtp_net_ctl_send(ctl, &me, RTP_MSG_HEARTBEAT, 0, NULL, NULL);
            next_hb = now + RTP_HEARTBEAT_MS * 1000u;
        }
        int wait_ms = 100;
        if (ctl) {
            uint64_t left = next_hb > now ? (next_hb - now) / 1000 : 0;
            wait_ms = left < 100 ? (int)left + 1 : 100;
        }
        struct rtp_diag d = {{0}};
        int r = rtp_net_recv(rep, &zm, &in, wait_ms, &d);
        if (r == RTP_ETIMEOUT || r == RTP_EINTR)
            continue;
        if (r == RTP_EZMQ) {
            rc = rtp_diag_set(diag, RTP_EZMQ, "loader: %s", d.msg);
            break;
        }
        if (r != 0) {
            set_error(&reply, r, "loader: malformed request refused: %s", d.msg);
        } else if (in.type == RTP_MSG_VOLUME_INFO_REQ) {
            reply.type = RTP_MSG_VOLUME_INFO;
            reply.u.volume_info = st->info;
            reply.u.volume_info.req_id = in.u.volume_info_req.req_id;
        } else if (in.type == RTP_MSG_BRICK_REQ) {
            rtp_loader_brick(st, &in.u.brick_req, &pack, &reply);
        } else if (in.type == RTP_MSG_OCC_REQ || in.type == RTP_MSG_OCC_MAX_REQ) {
            rtp_loader_occ(st, &in.u.occ_req, in.type == RTP_MSG_OCC_MAX_REQ, &reply);
        } else {
            set_error(&reply, RTP_ETYPE,
                      "loader: message type %s unexpected: want "
                      "VOLUME_INFO_REQ, BRICK_REQ, OCC_REQ or OCC_MAX_REQ",
                      rtp_msg_type_name(in.type));
        }
        r = rtp_net_send(rep, &reply, &out, 0, &d);
        if (r != 0 && reply.type != RTP_MSG_ERROR) {
            /* REP owes an answer: say why the real one failed */
            struct rtp_diag d2;
            set_error(&reply, r, "loader: cannot send the reply: %s", d.msg);
            r = rtp_net_send(rep, &reply, &out, 0, &d2);
        }
        if (r != 0 && r != RTP_EINTR)
            fprintf(stderr, "rtp-loader: send: %s\n", d.msg);
    }
    zmq_msg_close(&zm);
    rtp_buf_free(&out);
    rtp_buf_free(&pack);
    rtp_buf_free(&me.buf);
    return rc;
}

struct rtp_loader_busy {
    void *rep, *ctl;
    const char *path;
    pthread_t th;
    _Atomic(const char *) phase;
    atomic_int permille;
    atomic_bool quit;
    atomic_bool asked;                /* someone was told "loading" */
    atomic_int fail;                  /* 0, or the code loading failed with */
    char why[RTP_ERROR_TEXT_MAX + 1]; /* written before fail is set */
};

static void *busy_run(void *arg)
{
    struct rtp_loader_busy *b = arg;
    struct rtp_ctl me = {.role = RTP_ROLE_LOADER};
    struct rtp_buf out = {0};
    static struct rtp_msg in, reply;
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    uint64_t next_hb = rtp_now_us();
    while (!atomic_load(&b->quit)) {
        uint64_t now = rtp_now_us();
        if (b->ctl && now >= next_hb) {
            rtp_net_ctl_send(b->ctl, &me, RTP_MSG_HEARTBEAT, 0, NULL, NULL);
            next_hb = now + RTP_HEARTBEAT_MS * 1000u;
        }
        struct rtp_diag d = {{0}};
        /* 10 ms: rtp_loader_busy_stop waits out this timeout before the
         * loader serves, on every start's critical path */
        int r = rtp_net_recv(b->rep, &zm, &in, 10, &d);
        if (r == RTP_ETIMEOUT || r == RTP_EINTR)
            continue;
        if (r == RTP_EZMQ)
            break;
        int fail = atomic_load(&b->fail);
        if (fail)
            set_error(&reply, fail, "%s", b->why);
        else if (r != 0)
            set_error(&reply, r, "loader: malformed request refused: %s", d.msg);
        else
            set_error(&reply, RTP_EBUSY, "loading %s: %s %d %%", b->path, atomic_load(&b->phase),
                      atomic_load(&b->permille) / 10);
        if (rtp_net_send(b->rep, &reply, &out, 0, &d) == 0 && !fail)
            atomic_store(&b->asked, true);
    }
    zmq_msg_close(&zm);
    rtp_buf_free(&out);
    rtp_buf_free(&me.buf);
    return NULL;
}

struct rtp_loader_busy *rtp_loader_busy_start(void *rep, void *ctl, const char *path,
                                              struct rtp_diag *diag)
{
    assert(rep && path);
    struct rtp_loader_busy *b = calloc(1, sizeof *b);
    if (!b) {
        rtp_diag_set(diag, RTP_ENOMEM, "out of memory");
        return NULL;
    }
    b->rep = rep;
    b->ctl = ctl;
    b->path = path;
    atomic_init(&b->phase, "opening");
    int e = pthread_create(&b->th, NULL, busy_run, b);
    if (e != 0) {
        rtp_diag_set(diag, RTP_ESYS, "loader: cannot start the loading responder: %s", strerror(e));
        free(b);
        return NULL;
    }
    return b;
}

void rtp_loader_busy_progress(struct rtp_loader_busy *b, const char *phase, double fraction)
{
    if (!b)
        return;
    int pm = fraction > 0 ? fraction < 1 ? (int)(fraction * 1000.0) : 1000 : 0;
    atomic_store(&b->phase, phase);
    atomic_store(&b->permille, pm);
}

void rtp_loader_busy_stop(struct rtp_loader_busy **bp, int code, const char *why)
{
    if (!bp || !*bp)
        return;
    struct rtp_loader_busy *b = *bp;
    if (code < 0 && atomic_load(&b->asked)) {
        /* raycasters ask again every 20 ms, the driver every 100 ms:
         * 500 ms reaches each one once */
        snprintf(b->why, sizeof b->why, "%s", why ? why : rtp_strerror(code));
        atomic_store(&b->fail, code);
        struct timespec ts = {0, 500 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    atomic_store(&b->quit, true);
    pthread_join(b->th, NULL);
    free(b);
    *bp = NULL;
}
