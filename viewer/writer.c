/* viewer/writer: rtp-snap's writer thread. The orbit copies each frame into
 * one of RTP_WRITER_SLOTS buffers and goes on requesting frames; the thread
 * writes PNG, PFM depth and curvature (viewer/image.c, atomic) in order. */
#include <assert.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "viewer/view.h"
#include "viewer/writer.h"

struct slot {
    uint32_t idx, width, height;
    bool has_curv;
    uint8_t *bgr;  /* w*h*3, swapped to RGB in place by the thread */
    float *depth;  /* w*h */
    uint8_t *curv; /* w*h*8 (k1, k2 f32) when desc.curv */
};

struct rtp_writer {
    struct rtp_writer_desc desc;
    size_t px_cap;
    float *curv3; /* the thread's: k1, k2, mean per pixel */
    pthread_t thread;
    pthread_mutex_t mu;
    pthread_cond_t cv_job;  /* a slot queued, or stop */
    pthread_cond_t cv_free; /* a slot written (or an error) */
    struct slot slot[RTP_WRITER_SLOTS];
    uint32_t head, count; /* queued slots: slot[head], slot[head+1], ... */
    bool stop;
    int rc; /* the first error */
    struct rtp_diag diag;
};

/* Writes one frame's files; 0 or an error with diag naming the file. */
static int write_slot(struct rtp_writer *w, struct slot *s, struct rtp_diag *diag)
{
    size_t px = (size_t)s->width * s->height;
    char path[4096];
    int rc;
    for (size_t i = 0; i < px; i++) { /* FRAME is BGR, PNG RGB */
        uint8_t b = s->bgr[3 * i];
        s->bgr[3 * i] = s->bgr[3 * i + 2];
        s->bgr[3 * i + 2] = b;
    }
    snprintf(path, sizeof path, "%s/frame-%04u.png", w->desc.out_dir, s->idx);
    rc = rtp_view_write_png(path, s->bgr, s->width, s->height, (ptrdiff_t)s->width * 3, diag);
    if (rc)
        return rc;
    snprintf(path, sizeof path, "%s/frame-%04u.pfm", w->desc.out_dir, s->idx);
    rc = rtp_view_write_pfm(path, s->depth, s->width, s->height, 1, diag);
    if (rc || !w->desc.curv)
        return rc;
    for (size_t i = 0; i < px; i++) {
        float k[2] = {INFINITY, INFINITY};
        bool hit = isfinite(s->depth[i]);
        if (s->has_curv && hit)
            memcpy(k, s->curv + 8 * i, 8);
        w->curv3[3 * i] = k[0];
        w->curv3[3 * i + 1] = k[1];
        w->curv3[3 * i + 2] = hit ? 0.5f * (k[0] + k[1]) : INFINITY;
    }
    snprintf(path, sizeof path, "%s/frame-%04u-curv.pfm", w->desc.out_dir, s->idx);
    return rtp_view_write_pfm(path, w->curv3, s->width, s->height, 3, diag);
}

/* The thread: writes queued slots in order until stop with none queued.
 * After the first error it only frees slots, so rtp_writer_put never waits
 * for good. */
static void *writer_main(void *arg)
{
    struct rtp_writer *w = arg;
    pthread_mutex_lock(&w->mu);
    for (;;) {
        while (!w->count && !w->stop)
            pthread_cond_wait(&w->cv_job, &w->mu);
        if (!w->count)
            break;
        struct slot *s = &w->slot[w->head];
        bool failed = w->rc != 0;
        pthread_mutex_unlock(&w->mu);
        struct rtp_diag d = {{0}};
        int rc = failed ? 0 : write_slot(w, s, &d);
        pthread_mutex_lock(&w->mu);
        if (rc && !w->rc) {
            w->rc = rc;
            w->diag = d;
        }
        w->head = (w->head + 1) % RTP_WRITER_SLOTS;
        w->count--;
        pthread_cond_signal(&w->cv_free);
    }
    pthread_mutex_unlock(&w->mu);
    return NULL;
}

static void writer_free(struct rtp_writer *w)
{
    for (int i = 0; i < RTP_WRITER_SLOTS; i++) {
        free(w->slot[i].bgr);
        free(w->slot[i].depth);
        free(w->slot[i].curv);
    }
    free(w->curv3);
    free(w);
}

struct rtp_writer *rtp_writer_create(const struct rtp_writer_desc *desc, struct rtp_diag *diag)
{
    assert(desc && desc->out_dir && desc->width && desc->height && diag);
    struct rtp_writer *w = calloc(1, sizeof *w);
    size_t px;
    sigset_t all, old;
    bool ok;
    if (!w)
        goto out_nomem;
    w->desc = *desc;
    px = w->px_cap = (size_t)desc->width * desc->height;
    ok = !desc->curv || (w->curv3 = malloc(px * 3 * sizeof(float)));
    for (int i = 0; i < RTP_WRITER_SLOTS && ok; i++) {
        struct slot *s = &w->slot[i];
        s->bgr = malloc(px * 3);
        s->depth = malloc(px * sizeof(float));
        s->curv = desc->curv ? malloc(px * 8) : NULL;
        ok = s->bgr && s->depth && (!desc->curv || s->curv);
    }
    if (!ok)
        goto out_nomem;
    pthread_mutex_init(&w->mu, NULL);
    pthread_cond_init(&w->cv_job, NULL);
    pthread_cond_init(&w->cv_free, NULL);
    /* SIGINT and SIGTERM must reach the main thread, whose handler stops
     * the orbit (rtp_net_stop); the thread inherits this mask. */
    sigfillset(&all);
    pthread_sigmask(SIG_SETMASK, &all, &old);
    int err = pthread_create(&w->thread, NULL, writer_main, w);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (err) {
        rtp_diag_set(diag, RTP_ENOMEM, "%s: writer thread: %s", desc->out_dir, strerror(err));
        goto out_sync;
    }
    return w;
out_sync:
    pthread_cond_destroy(&w->cv_free);
    pthread_cond_destroy(&w->cv_job);
    pthread_mutex_destroy(&w->mu);
    writer_free(w);
    return NULL;
out_nomem:
    rtp_diag_set(diag, RTP_ENOMEM, "no memory for %d frame buffers of %ux%u", RTP_WRITER_SLOTS,
                 desc->width, desc->height);
    if (w)
        writer_free(w);
    return NULL;
}

int rtp_writer_put(struct rtp_writer *w, uint32_t idx, const struct rtp_frame *f,
                   struct rtp_diag *diag)
{
    assert(w && f && diag);
    size_t px = (size_t)f->width * f->height;
    int rc = 0;
    if (px > w->px_cap)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "frame %u from the compositor: %ux%u, asked for %zu pixels", idx,
                            f->width, f->height, w->px_cap);
    pthread_mutex_lock(&w->mu);
    while (w->count == RTP_WRITER_SLOTS && !w->rc)
        pthread_cond_wait(&w->cv_free, &w->mu);
    if (w->rc) {
        rc = rtp_diag_set(diag, w->rc, "%s", w->diag.msg);
        goto out_unlock;
    }
    /* the slot after the queued ones is the thread's no longer */
    struct slot *s = &w->slot[(w->head + w->count) % RTP_WRITER_SLOTS];
    pthread_mutex_unlock(&w->mu);
    s->idx = idx;
    s->width = f->width;
    s->height = f->height;
    s->has_curv = f->has_curv && f->curv;
    memcpy(s->bgr, f->bgr, px * 3);
    memcpy(s->depth, f->depth, px * sizeof(float));
    if (w->desc.curv && s->has_curv)
        memcpy(s->curv, f->curv, px * 8);
    pthread_mutex_lock(&w->mu);
    w->count++;
    pthread_cond_signal(&w->cv_job);
out_unlock:
    pthread_mutex_unlock(&w->mu);
    return rc;
}

int rtp_writer_finish(struct rtp_writer **wp, struct rtp_diag *diag)
{
    struct rtp_writer *w = wp ? *wp : NULL;
    int rc = 0;
    if (!w)
        return 0;
    pthread_mutex_lock(&w->mu);
    w->stop = true;
    pthread_cond_signal(&w->cv_job);
    pthread_mutex_unlock(&w->mu);
    pthread_join(w->thread, NULL);
    if (w->rc)
        rc = rtp_diag_set(diag, w->rc, "%s", w->diag.msg);
    pthread_cond_destroy(&w->cv_free);
    pthread_cond_destroy(&w->cv_job);
    pthread_mutex_destroy(&w->mu);
    writer_free(w);
    *wp = NULL;
    return rc;
}
