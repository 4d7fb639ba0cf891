/* proto/net: ZeroMQ sockets with rtpara's settings (linger, high-water
 * marks, maximum message size, heartbeats) and one-message send/receive
 * through the codec. Every stage opens its sockets here. */
#ifndef RTP_NET_H
#define RTP_NET_H

#include <zmq.h>

#include "proto/proto.h"

/* A reusable byte buffer: sized once, grown rarely, never per frame. */
struct rtp_buf {
    uint8_t *data;
    size_t cap;
};

/* Ensures cap >= need. Returns 0 or RTP_ENOMEM. */
int rtp_buf_reserve(struct rtp_buf *b, size_t need);
void rtp_buf_free(struct rtp_buf *b);

/* The heartbeat period: of ZMQ_HEARTBEAT_IVL on every socket (the timeout is
 * 4x) and of the HEARTBEAT messages every stage sends on its control link. */
#define RTP_HEARTBEAT_MS 250

/* Options for rtp_net_socket; the zero value means rtpara's defaults:
 * HWM 8 messages, linger 100 ms, max message RTP_MSG_SIZE_MAX, heartbeat
 * every RTP_HEARTBEAT_MS with a 4x timeout, no receive timeout. */
struct rtp_sock_opts {
    int hwm;          /* send and receive high-water mark, messages */
    int linger_ms;    /* 0 means 100; use -1 for "drop at once" */
    int64_t maxmsg;   /* bytes */
    int heartbeat_ms; /* ZMQ_HEARTBEAT_IVL; TIMEOUT = TTL = 4x; -1: none
                         from this side (peers' PINGs are still answered) */
    bool immediate;   /* ZMQ_IMMEDIATE: queue only to live peers */
    bool conflate;    /* keep only the newest message (SUB of FRAME_REQ) */
};

/* Opens a socket of `type` (ZMQ_PUB, ...), binds or connects it to
 * endpoint, subscribing to everything for ZMQ_SUB. For an ipc:// bind it
 * refuses to take over a live endpoint (another process answers there) and
 * removes a stale socket file. Returns the socket or NULL with diag set. */
void *rtp_net_socket(void *ctx, int type, const char *endpoint, bool bind,
                     const struct rtp_sock_opts *opts, struct rtp_diag *diag);

/* Closes *sock (NULL-safe) and sets it to NULL; the socket file of an
 * ipc:// endpoint it bound is removed. */
void rtp_net_close(void **sock);

/* Encodes m into buf and sends it as one frame. flags: 0 or ZMQ_DONTWAIT.
 * Returns 0, RTP_ETIMEOUT when DONTWAIT would block, or an error. */
int rtp_net_send(void *sock, const struct rtp_msg *m, struct rtp_buf *buf, int flags,
                 struct rtp_diag *diag);

/* Buffers handed to libzmq without a copy (zmq_msg_init_data) for the
 * large messages a stage sends every frame (FRAMELET, FRAME): a buffer is
 * busy from its send until libzmq has written it and lets it go (on its
 * I/O thread), then serves a later send. Kept buffers fault in no fresh
 * pages, where a copy into a new message of 256 KiB or more is a fresh
 * mmap each time (MMAP_THRESHOLD, proto/net.c). At most RTP_TXPOOL_N are
 * busy at once; beyond that rtp_txpool_get returns NULL (send a copy).
 * One thread sends through a pool. */
#define RTP_TXPOOL_N 4
struct rtp_txslot;
struct rtp_txpool {
    struct rtp_txslot *slot[RTP_TXPOOL_N];
};

/* A free buffer of at least need bytes, busy until rtp_net_send_slot hands
 * it on; NULL when all are busy or memory runs out. */
uint8_t *rtp_txpool_get(struct rtp_txpool *p, size_t need, struct rtp_txslot **slot);
/* Gives back a buffer from rtp_txpool_get that is not to be sent. */
void rtp_txslot_put(struct rtp_txslot *slot);
/* Sends the first len bytes of slot's buffer as one frame, without a copy
 * (on failure the buffer is free again at once). */
int rtp_net_send_slot(void *sock, struct rtp_txslot *slot, size_t len, int flags,
                      struct rtp_diag *diag);
/* m encoded for a send through p: into a free buffer of p of at least room
 * bytes (0, or less than m's encoded size: that size), else into buf. On
 * success *data and *len hold the bytes and *slot the pool's buffer (NULL:
 * buf's); send them with rtp_net_send_encoded, or give *slot back with
 * rtp_txslot_put. On failure nothing is held. */
int rtp_net_encode_pooled(const struct rtp_msg *m, struct rtp_txpool *p, size_t room,
                          struct rtp_buf *buf, uint8_t **data, size_t *len,
                          struct rtp_txslot **slot, struct rtp_diag *diag);
/* Sends what rtp_net_encode_pooled gave: slot's buffer without a copy, or
 * (slot NULL) the bytes copied. */
int rtp_net_send_encoded(void *sock, uint8_t *data, size_t len, struct rtp_txslot *slot, int flags,
                         struct rtp_diag *diag);
/* rtp_net_send through p: encoded into a free buffer of p and sent
 * without a copy, or into buf and copied when none is free. */
int rtp_net_send_pooled(void *sock, const struct rtp_msg *m, struct rtp_txpool *p,
                        struct rtp_buf *buf, int flags, struct rtp_diag *diag);
/* Lets p's buffers go: those libzmq still holds are freed when it lets
 * them go. */
void rtp_txpool_free(struct rtp_txpool *p);

/* Sends raw, already encoded bytes as one frame. */
int rtp_net_send_bytes(void *sock, const uint8_t *bytes, size_t len, int flags,
                       struct rtp_diag *diag);

/* Receives one message, waiting at most timeout_ms (-1: forever, 0: poll).
 * zm must be initialised by the caller (zmq_msg_init) and holds the bytes
 * that out's pointers refer to until the next call or zmq_msg_close.
 * Multipart messages are drained and rejected. Returns 0, RTP_ETIMEOUT,
 * RTP_EINTR (a signal), or the decoder's error (diag names the field). */
int rtp_net_recv(void *sock, zmq_msg_t *zm, struct rtp_msg *out, int timeout_ms,
                 struct rtp_diag *diag);

/* Fills a HELLO/BYE message for this process. */
void rtp_net_hello(struct rtp_msg *m, enum rtp_msg_type type, enum rtp_role role, uint32_t rank,
                   const char *text);

/* A stage's side of the control link: who it is, its heartbeat count and an
 * encoding buffer. Zero it, set role and rank; rtp_buf_free(&c.buf) at the
 * end. The socket is the caller's (a PUSH to the driver's ctl, or the
 * viewer's PUB). */
struct rtp_ctl {
    enum rtp_role role;
    uint32_t rank;      /* raycaster rank; 0 for singletons */
    uint64_t seq;       /* the next HEARTBEAT's sequence number */
    bool hello;         /* a HELLO has been queued by rtp_net_ctl_send */
    struct rtp_buf buf; /* owned */
};

/* Fills *out with a control message from c: HELLO or BYE (text: program
 * name or reason), HEARTBEAT (seq, then c->seq is incremented; time now) or
 * ERROR (code, text). Any other type is a caller mistake. */
void rtp_net_ctl_msg(struct rtp_msg *out, struct rtp_ctl *c, enum rtp_msg_type type, int code,
                     const char *text);

/* Fills as rtp_net_ctl_msg and sends on sock (not NULL) without waiting
 * (ZMQ_DONTWAIT: a missing or slow driver must not stall a stage). Returns
 * 0 once queued, else rtp_net_send's error. With ZMQ_IMMEDIATE a message
 * finds no queue while the connection is still being (re)established, so
 * c->hello is set only when a HELLO was queued: callers retry until then. */
int rtp_net_ctl_send(void *sock, struct rtp_ctl *c, enum rtp_msg_type type, int code,
                     const char *text, struct rtp_diag *diag);

/* A thread that sends HEARTBEAT as (role, rank) every RTP_HEARTBEAT_MS on
 * a PUSH socket of its own, connected to ctl, from start to stop, so a
 * stage busy for seconds in one step still shows it runs (a stopped or
 * dead process sends none). Signals stay blocked in it. NULL with diag on
 * failure (socket, thread). */
struct rtp_pulse;
struct rtp_pulse *rtp_net_pulse_start(void *zctx, const char *ctl, enum rtp_role role,
                                      uint32_t rank, struct rtp_diag *diag);
/* Stops the thread (within ~10 ms), closes its socket, frees; NULL-safe,
 * sets *p to NULL. Call it before the stage's BYE. */
void rtp_net_pulse_stop(struct rtp_pulse **p);

/* Ends a ZeroMQ context: stops its CURVE ZAP handler (rtp_curve_shutdown),
 * then zmq_ctx_term. Every socket of it must be closed. NULL-safe; sets
 * *ctx to NULL. */
void rtp_net_ctx_term(void **ctx);

/* A rate limit for log lines that a peer can cause at will (a refused,
 * forged or unexpected message): one struct per cause, zeroed. */
struct rtp_ratelog {
    uint64_t last_us;    /* when the last line of this cause was printed */
    uint64_t suppressed; /* lines of this cause not printed since */
};
#define RTP_RATELOG_US 1000000u /* at most one line a second per cause */

/* Prints fmt (one line, no newline needed) to stderr unless a line of the
 * same cause (*rl) was printed within RTP_RATELOG_US; then only counts it.
 * A printed line ends with how many were suppressed before it, if any.
 * Returns true when the line was printed. */
bool rtp_ratelog_printf(struct rtp_ratelog *rl, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

/* Set by the stages' SIGINT/SIGTERM handlers; polled by their loops. */
extern volatile int rtp_net_stop;
/* Installs handlers for SIGINT, SIGTERM (set rtp_net_stop) and ignores
 * SIGPIPE; every stage calls it first, so it also fixes malloc's mmap
 * threshold at 256 KiB (a message that large goes back to the system when
 * freed; net.c says why). */
void rtp_net_install_signals(void);
/* After rtp_net_install_signals, in a stage that receives frames or
 * framelets every frame (compositor, viewers) or refetches bricks
 * (raycaster): blocks up to RTP_NET_HEAP_KEEP come from the heap and stay
 * there when freed, for the next ones, instead of fresh pages each time
 * (net.c says what that costs). */
#define RTP_NET_HEAP_KEEP (32u << 20)
void rtp_net_heap_keep(void);

#endif
