/* proto/net: ZeroMQ sockets with rtpara's settings and one-message send and
 * receive through the codec. Defaults follow DESIGN.md: short linger, small
 * high-water marks, a maximum message size and heartbeats on every socket. */
#include "proto/net.h"

#include "proto/curve.h"

#include <assert.h>
#include <errno.h>
#include <malloc.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

volatile int rtp_net_stop;

/* ipc:// endpoints this process bound: libzmq leaves their socket files
 * behind on close, so rtp_net_close removes them. */
#define IPC_BOUND_MAX 32
static struct {
    void *sock;
    char path[108];
} ipc_bound[IPC_BOUND_MAX];
static pthread_mutex_t ipc_lock = PTHREAD_MUTEX_INITIALIZER;

static void ipc_remember(void *sock, const char *endpoint)
{
    const char *path = endpoint + strlen("ipc://");
    pthread_mutex_lock(&ipc_lock);
    for (int i = 0; i < IPC_BOUND_MAX; i++) {
        if (!ipc_bound[i].sock && strlen(path) < sizeof ipc_bound[i].path) {
            ipc_bound[i].sock = sock;
            strcpy(ipc_bound[i].path, path);
            break;
        }
    }
    pthread_mutex_unlock(&ipc_lock);
}

static void ipc_forget(void *sock)
{
    pthread_mutex_lock(&ipc_lock);
    for (int i = 0; i < IPC_BOUND_MAX; i++) {
        if (ipc_bound[i].sock == sock) {
            unlink(ipc_bound[i].path);
            ipc_bound[i].sock = NULL;
        }
    }
    pthread_mutex_unlock(&ipc_lock);
}

int rtp_buf_reserve(struct rtp_buf *b, size_t need)
{
    if (b->cap >= need)
        return 0;
    uint8_t *p = realloc(b->data, need);
    if (!p)
        return RTP_ENOMEM;
    b->data = p;
    b->cap = need;
    return 0;
}

void rtp_buf_free(struct rtp_buf *b)
{
    free(b->data);
    b->data = NULL;
    b->cap = 0;
}

static void on_stop(int sig)
{
    (void)sig;
    rtp_net_stop = 1;
}

/* Messages of 256 KiB and more (frames, framelets, inline bricks) are
 * mmap'ed and given back whole when freed. glibc's default threshold moves
 * up to the size of the first such block freed, after which every frame
 * comes from the heap of the thread that received it (libzmq's I/O
 * thread's arena) and is freed into it by the main thread: over the 240 s
 * soak that fragmentation grew rtp-snap by 38 %, the compositor by 14 %. */
#define MMAP_THRESHOLD (256 << 10)

/* A fixed M_MMAP_THRESHOLD also fixes glibc's trim threshold at 128 KiB:
 * every frame then gave the heap's top back to the kernel and faulted it
 * in again (llvmpipe's per-frame scene memory; one raycaster at 512^2:
 * 1366 page faults a frame, none with this). The heap holds blocks under
 * MMAP_THRESHOLD only, so what it keeps is their working set. */
#define TRIM_THRESHOLD (64 << 20)

/* Each message of 256 KiB or more libzmq receives is a fresh mmap, and its
 * pages are faulted in (and cleared) as the socket data is copied in; on a
 * virtual machine that is dear. Kept in the heap, a frame's messages are
 * received into the last frame's pages. The head at 512^2, -r 2, 1
 * llvmpipe thread a raycaster, 2 cores: the compositor's CPU a frame 4.9
 * -> 1.0 ms, rtp-snap's 6.5 -> 1.1 ms, median fps 31.3 -> 41.6 (screen)
 * and 31.4 -> 38.0 (object); the viewer alone kept: 34.2 and 32.8. The
 * soak (150 s with faults) ends with the compositor 14-20 % over its start
 * RSS and rtp-snap 4-17 % (less its stats records) with the heap kept or
 * without it: the FRAMELETs' changing sizes leave no more behind there
 * than the fresh mappings did. */
void rtp_net_heap_keep(void)
{
    mallopt(M_MMAP_THRESHOLD, (int)RTP_NET_HEAP_KEEP);
}

void rtp_net_install_signals(void)
{
    mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD); /* a fixed value: no moving up */
    mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_stop;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
}

/* An ipc:// endpoint we are about to bind: refuse a live one (a second bind
 * would silently take it over), remove a stale socket file. */
static int ipc_prepare(const char *endpoint, struct rtp_diag *diag)
{
    const char *path = endpoint + strlen("ipc://");
    struct stat st;
    if (lstat(path, &st) != 0)
        return 0;
    if (!S_ISSOCK(st.st_mode))
        return rtp_diag_set(diag, RTP_EEXIST, "%s: exists and is not a socket", endpoint);
    struct sockaddr_un sa;
    memset(&sa, 0, sizeof sa);
    sa.sun_family = AF_UNIX;
    if (strlen(path) >= sizeof sa.sun_path)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: path longer than %zu bytes", endpoint,
                            sizeof sa.sun_path - 1);
    strcpy(sa.sun_path, path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return rtp_diag_set(diag, RTP_ESYS, "%s: socket: %s", endpoint, strerror(errno));
    int live = connect(fd, (struct sockaddr *)&sa, sizeof sa) == 0;
    close(fd);
    if (live)
        return rtp_diag_set(diag, RTP_EEXIST, "%s: another process is serving this endpoint",
                            endpoint);
    if (unlink(path) != 0 && errno != ENOENT)
        return rtp_diag_set(diag, RTP_ESYS, "%s: cannot remove stale socket: %s", endpoint,
                            strerror(errno));
    return 0;
}

static int setopt_int(void *s, int opt, int v)
{
    return zmq_setsockopt(s, opt, &v, sizeof v);
}

void *rtp_net_socket(void *ctx, int type, const char *endpoint, bool bind,
                     const struct rtp_sock_opts *opts, struct rtp_diag *diag)
{
    static const struct rtp_sock_opts defaults;
    if (!opts)
        opts = &defaults;
    if (!endpoint || !*endpoint) {
        rtp_diag_set(diag, RTP_EINVAL, "no endpoint given");
        return NULL;
    }
    if (bind && strncmp(endpoint, "ipc://", 6) == 0 && ipc_prepare(endpoint, diag))
        return NULL;
    void *s = zmq_socket(ctx, type);
    if (!s) {
        rtp_diag_set(diag, RTP_EZMQ, "%s: zmq_socket: %s", endpoint, zmq_strerror(errno));
        return NULL;
    }
    /* A SUB's queue must never fill: libzmq 4.3.4 aborts when a heartbeat
     * arrives while a full pipe has stopped input (zeromq/libzmq#3937), and
     * a busy raycaster lets FRAME_REQs and heartbeats queue up. They are
     * small, so a deep queue costs little; the newest one wins anyway. */
    int hwm = opts->hwm > 0 ? opts->hwm : type == ZMQ_SUB ? 1000 : 8;
    int linger = opts->linger_ms > 0 ? opts->linger_ms : opts->linger_ms < 0 ? 0 : 100;
    int64_t maxmsg = opts->maxmsg > 0 ? opts->maxmsg : (int64_t)RTP_MSG_SIZE_MAX;
    int hb = opts->heartbeat_ms > 0   ? opts->heartbeat_ms
             : opts->heartbeat_ms < 0 ? 0
                                      : RTP_HEARTBEAT_MS;
    int rc = setopt_int(s, ZMQ_SNDHWM, hwm);
    rc |= setopt_int(s, ZMQ_RCVHWM, hwm);
    rc |= setopt_int(s, ZMQ_LINGER, linger);
    rc |= zmq_setsockopt(s, ZMQ_MAXMSGSIZE, &maxmsg, sizeof maxmsg);
    if (hb > 0) {
        rc |= setopt_int(s, ZMQ_HEARTBEAT_IVL, hb);
        rc |= setopt_int(s, ZMQ_HEARTBEAT_TIMEOUT, 4 * hb);
        rc |= setopt_int(s, ZMQ_HEARTBEAT_TTL, 4 * hb);
    }
    rc |= setopt_int(s, ZMQ_HANDSHAKE_IVL, 2000);
    if (opts->immediate && type != ZMQ_PUB && type != ZMQ_SUB)
        rc |= setopt_int(s, ZMQ_IMMEDIATE, 1);
    if (opts->conflate)
        rc |= setopt_int(s, ZMQ_CONFLATE, 1);
    if (type == ZMQ_SUB)
        rc |= zmq_setsockopt(s, ZMQ_SUBSCRIBE, "", 0);
    if (type == ZMQ_REQ) {
        /* A lost reply must not wedge the socket: allow a resend. */
        rc |= setopt_int(s, ZMQ_REQ_RELAXED, 1);
        rc |= setopt_int(s, ZMQ_REQ_CORRELATE, 1);
    }
    if (rc) {
        rtp_diag_set(diag, RTP_EZMQ, "%s: setsockopt: %s", endpoint, zmq_strerror(errno));
        zmq_close(s);
        return NULL;
    }
    /* tcp:// links are CURVE-encrypted with the session's keys, or refused
     * (proto/curve.h); ipc:// stays on this host and needs nothing. */
    if (rtp_curve_apply(ctx, s, endpoint, bind, diag)) {
        zmq_close(s);
        return NULL;
    }
    rc = bind ? zmq_bind(s, endpoint) : zmq_connect(s, endpoint);
    if (rc) {
        rtp_diag_set(diag, RTP_EZMQ, "%s: %s: %s", endpoint, bind ? "bind" : "connect",
                     zmq_strerror(errno));
        zmq_close(s);
        return NULL;
    }
    if (bind && strncmp(endpoint, "ipc://", 6) == 0)
        ipc_remember(s, endpoint);
    return s;
}

void rtp_net_close(void **sock)
{
    if (sock && *sock) {
        zmq_close(*sock);
        ipc_forget(*sock);
        *sock = NULL;
    }
}

/* What a failed zmq send with errno e means; 0 for an EINTR to retry. */
static int send_failed(int e, struct rtp_diag *diag)
{
    if (e == EAGAIN)
        return rtp_diag_set(diag, RTP_ETIMEOUT, "send would block (peer not keeping up)");
    if (e == EINTR)
        return rtp_net_stop ? rtp_diag_set(diag, RTP_EINTR, "send interrupted") : 0;
    return rtp_diag_set(diag, RTP_EZMQ, "send: %s", zmq_strerror(e));
}

int rtp_net_send_bytes(void *sock, const uint8_t *bytes, size_t len, int flags,
                       struct rtp_diag *diag)
{
    for (;;) {
        if (zmq_send(sock, bytes, len, flags) >= 0)
            return 0;
        int rc = send_failed(errno, diag);
        if (rc)
            return rc;
    }
}

int rtp_net_send(void *sock, const struct rtp_msg *m, struct rtp_buf *buf, int flags,
                 struct rtp_diag *diag)
{
    size_t need = rtp_msg_encoded_size(m);
    if (need == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: cannot be encoded", rtp_msg_type_name(m->type));
    if (rtp_buf_reserve(buf, need))
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: cannot allocate %zu bytes",
                            rtp_msg_type_name(m->type), need);
    size_t len;
    int rc = rtp_msg_encode(m, buf->data, buf->cap, &len, diag);
    if (rc)
        return rc;
    return rtp_net_send_bytes(sock, buf->data, len, flags, diag);
}

/* A pool buffer's state: TX_BUSY from rtp_txpool_get until libzmq lets it
 * go, TX_ORPHAN once its pool is freed; whichever of the two ends sees the
 * other's bit gone frees it. */
enum { TX_BUSY = 1, TX_ORPHAN = 2 };
struct rtp_txslot {
    atomic_int state;
    uint8_t *data;
    size_t cap;
};

static void tx_release(void *data, void *hint)
{
    (void)data;
    struct rtp_txslot *s = hint;
    if (atomic_fetch_and(&s->state, ~TX_BUSY) & TX_ORPHAN) {
        free(s->data);
        free(s);
    }
}

void rtp_txslot_put(struct rtp_txslot *slot)
{
    tx_release(slot->data, slot);
}

uint8_t *rtp_txpool_get(struct rtp_txpool *p, size_t need, struct rtp_txslot **slot)
{
    for (int i = 0; i < RTP_TXPOOL_N; i++) {
        struct rtp_txslot *s = p->slot[i];
        if (!s) {
            s = calloc(1, sizeof *s);
            if (!s)
                return NULL;
            atomic_init(&s->state, 0);
            p->slot[i] = s;
        }
        int idle = 0;
        if (!atomic_compare_exchange_strong(&s->state, &idle, TX_BUSY))
            continue;
        if (s->cap < need) {
            uint8_t *d = realloc(s->data, need);
            if (!d) {
                atomic_store(&s->state, 0);
                return NULL;
            }
            s->data = d;
            s->cap = need;
        }
        *slot = s;
        return s->data;
    }
    return NULL;
}

int rtp_net_send_slot(void *sock, struct rtp_txslot *slot, size_t len, int flags,
                      struct rtp_diag *diag)
{
    zmq_msg_t zm;
    if (zmq_msg_init_data(&zm, slot->data, len, tx_release, slot) != 0) {
        tx_release(slot->data, slot);
        return rtp_diag_set(diag, RTP_EZMQ, "send: %s", zmq_strerror(errno));
    }
    for (;;) {
        if (zmq_msg_send(&zm, sock, flags) >= 0)
            return 0; /* libzmq holds the buffer now */
        int rc = send_failed(errno, diag);
        if (rc) {
            zmq_msg_close(&zm); /* the buffer is free again */
            return rc;
        }
    }
}

int rtp_net_encode_pooled(const struct rtp_msg *m, struct rtp_txpool *p, size_t room,
                          struct rtp_buf *buf, uint8_t **data, size_t *len,
                          struct rtp_txslot **slot, struct rtp_diag *diag)
{
    size_t need = rtp_msg_encoded_size(m);
    *data = NULL;
    *len = 0;
    *slot = NULL;
    if (need == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: cannot be encoded", rtp_msg_type_name(m->type));
    *data = rtp_txpool_get(p, room > need ? room : need, slot);
    if (!*data) {
        if (rtp_buf_reserve(buf, need))
            return rtp_diag_set(diag, RTP_ENOMEM, "%s: cannot allocate %zu bytes",
                                rtp_msg_type_name(m->type), need);
        *data = buf->data;
    }
    int rc = rtp_msg_encode(m, *data, need, len, diag);
    if (rc && *slot)
        rtp_txslot_put(*slot);
    return rc;
}

int rtp_net_send_encoded(void *sock, uint8_t *data, size_t len, struct rtp_txslot *slot, int flags,
                         struct rtp_diag *diag)
{
    return slot ? rtp_net_send_slot(sock, slot, len, flags, diag)
                : rtp_net_send_bytes(sock, data, len, flags, diag);
}

int rtp_net_send_pooled(void *sock, const struct rtp_msg *m, struct rtp_txpool *p,
                        struct rtp_buf *buf, int flags, struct rtp_diag *diag)
{
    uint8_t *data;
    size_t len;
    struct rtp_txslot *slot;
    int rc = rtp_net_encode_pooled(m, p, 0, buf, &data, &len, &slot, diag);
    return rc ? rc : rtp_net_send_encoded(sock, data, len, slot, flags, diag);
}

void rtp_txpool_free(struct rtp_txpool *p)
{
    for (int i = 0; i < RTP_TXPOOL_N; i++) {
        struct rtp_txslot *s = p->slot[i];
        p->slot[i] = NULL;
        if (s && !(atomic_fetch_or(&s->state, TX_ORPHAN) & TX_BUSY)) {
            free(s->data);
            free(s);
        }
    }
}

int rtp_net_recv(void *sock, zmq_msg_t *zm, struct rtp_msg *out, int timeout_ms,
                 struct rtp_diag *diag)
{
    zmq_pollitem_t item = {.socket = sock, .events = ZMQ_POLLIN};
    int n = zmq_poll(&item, 1, timeout_ms);
    if (n < 0) {
        if (errno == EINTR)
            return rtp_diag_set(diag, RTP_EINTR, "interrupted");
        return rtp_diag_set(diag, RTP_EZMQ, "poll: %s", zmq_strerror(errno));
    }
    if (n == 0)
        return rtp_diag_set(diag, RTP_ETIMEOUT, "no message within %d ms", timeout_ms);
    if (zmq_msg_recv(zm, sock, ZMQ_DONTWAIT) < 0) {
        if (errno == EAGAIN)
            return rtp_diag_set(diag, RTP_ETIMEOUT, "no message");
        if (errno == EINTR)
            return rtp_diag_set(diag, RTP_EINTR, "interrupted");
        return rtp_diag_set(diag, RTP_EZMQ, "recv: %s", zmq_strerror(errno));
    }
    if (zmq_msg_more(zm)) {
        /* rtpara never sends multipart: drain it and refuse it whole. */
        int parts = 1;
        while (zmq_msg_more(zm) && zmq_msg_recv(zm, sock, ZMQ_DONTWAIT) >= 0)
            parts++;
        return rtp_diag_set(diag, RTP_EFORMAT, "multipart message of %d frames refused", parts);
    }
    return rtp_msg_decode(zmq_msg_data(zm), zmq_msg_size(zm), out, diag);
}

void rtp_net_hello(struct rtp_msg *m, enum rtp_msg_type type, enum rtp_role role, uint32_t rank,
                   const char *text)
{
    memset(m, 0, sizeof *m);
    m->type = type;
    m->u.hello.role = (uint8_t)role;
    m->u.hello.rank = rank;
    m->u.hello.pid = (uint32_t)getpid();
    if (gethostname(m->u.hello.host, sizeof m->u.hello.host - 1) != 0)
        strcpy(m->u.hello.host, "?");
    snprintf(m->u.hello.text, sizeof m->u.hello.text, "%s", text ? text : "");
}

void rtp_net_ctl_msg(struct rtp_msg *out, struct rtp_ctl *c, enum rtp_msg_type type, int code,
                     const char *text)
{
    assert(out && c);
    assert(c->role > RTP_ROLE_UNKNOWN && c->role < RTP_ROLE_COUNT);
    switch (type) {
    case RTP_MSG_HELLO:
    case RTP_MSG_BYE:
        rtp_net_hello(out, type, c->role, c->rank, text);
        break;
    case RTP_MSG_HEARTBEAT:
        memset(out, 0, sizeof *out);
        out->type = RTP_MSG_HEARTBEAT;
        out->u.heartbeat.role = (uint8_t)c->role;
        out->u.heartbeat.rank = c->rank;
        out->u.heartbeat.seq = c->seq++;
        out->u.heartbeat.time_us = rtp_now_us();
        break;
    case RTP_MSG_ERROR:
        memset(out, 0, sizeof *out);
        out->type = RTP_MSG_ERROR;
        out->u.error.code = code;
        out->u.error.role = (uint8_t)c->role;
        out->u.error.rank = c->rank;
        snprintf(out->u.error.text, sizeof out->u.error.text, "%s", text ? text : "");
        break;
    default:
        assert(!"rtp_net_ctl_msg: not a control message type");
        memset(out, 0, sizeof *out);
        break;
    }
}

int rtp_net_ctl_send(void *sock, struct rtp_ctl *c, enum rtp_msg_type type, int code,
                     const char *text, struct rtp_diag *diag)
{
    struct rtp_msg m;
    assert(sock);
    rtp_net_ctl_msg(&m, c, type, code, text);
    int rc = rtp_net_send(sock, &m, &c->buf, ZMQ_DONTWAIT, diag);
    if (rc == 0 && type == RTP_MSG_HELLO)
        c->hello = true;
    return rc;
}

bool rtp_ratelog_printf(struct rtp_ratelog *rl, const char *fmt, ...)
{
    assert(rl && fmt);
    uint64_t now = rtp_now_us();
    if (rl->last_us && now - rl->last_us < RTP_RATELOG_US) {
        rl->suppressed++;
        return false;
    }
    char line[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (rl->suppressed)
        fprintf(stderr, "%s (%llu more like it in %.1f s not shown)\n", line,
                (unsigned long long)rl->suppressed, (double)(now - rl->last_us) / 1e6);
    else
        fprintf(stderr, "%s\n", line);
    rl->last_us = now;
    rl->suppressed = 0;
    return true;
}

void rtp_net_ctx_term(void **ctx)
{
    if (!ctx || !*ctx)
        return;
    rtp_curve_shutdown(*ctx);
    zmq_ctx_term(*ctx);
    *ctx = NULL;
}
