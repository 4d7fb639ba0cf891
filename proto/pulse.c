/* The heartbeat thread of a stage: HEARTBEATs on a PUSH socket of its own
 * while the stage's thread is busy in one long step (a brick upload, a
 * render of seconds), so "alive" means the process runs, and the driver's
 * deadlines alone judge whether it keeps up (docs/ARCHITECTURE.md). */
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <zmq.h>

#include "proto/net.h"

/* how often the thread looks at its stop flag: bounds rtp_net_pulse_stop */
#define PULSE_SLICE_MS 10

struct rtp_pulse {
    pthread_t thread;
    void *sock;
    struct rtp_ctl me;
    atomic_bool stop;
};

static void *pulse_main(void *arg)
{
    struct rtp_pulse *p = arg;
    while (!atomic_load(&p->stop)) {
        /* a full queue (no driver) drops it: the next one is 250 ms away */
        rtp_net_ctl_send(p->sock, &p->me, RTP_MSG_HEARTBEAT, 0, NULL, NULL);
        for (int t = 0; t < RTP_HEARTBEAT_MS / PULSE_SLICE_MS && !atomic_load(&p->stop); t++) {
            struct timespec ts = {0, PULSE_SLICE_MS * 1000L * 1000L};
            nanosleep(&ts, NULL);
        }
    }
    return NULL;
}

struct rtp_pulse *rtp_net_pulse_start(void *zctx, const char *ctl, enum rtp_role role,
                                      uint32_t rank, struct rtp_diag *diag)
{
    struct rtp_sock_opts opts = {.immediate = true};
    struct rtp_pulse *p = calloc(1, sizeof *p);
    if (!p) {
        rtp_diag_set(diag, RTP_ENOMEM, "heartbeat thread: out of memory");
        return NULL;
    }
    p->me.role = role;
    p->me.rank = rank;
    atomic_init(&p->stop, false);
    p->sock = rtp_net_socket(zctx, ZMQ_PUSH, ctl, false, &opts, diag);
    if (!p->sock)
        goto out_free;
    /* signals stay with the stage's thread: its waits are the ones that
     * must end with EINTR on SIGTERM */
    sigset_t all, old;
    sigfillset(&all);
    pthread_sigmask(SIG_SETMASK, &all, &old);
    int rc = pthread_create(&p->thread, NULL, pulse_main, p);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (rc == 0)
        return p;
    rtp_diag_set(diag, RTP_ENOMEM, "heartbeat thread: pthread_create: %s", strerror(rc));
    rtp_net_close(&p->sock);
out_free:
    free(p);
    return NULL;
}

void rtp_net_pulse_stop(struct rtp_pulse **pp)
{
    struct rtp_pulse *p = pp ? *pp : NULL;
    if (!p)
        return;
    atomic_store(&p->stop, true);
    pthread_join(p->thread, NULL);
    rtp_net_close(&p->sock);
    rtp_buf_free(&p->me.buf);
    free(p);
    *pp = NULL;
}
