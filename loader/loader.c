/* loader/loader: the rtp-loader stage — read the file, convert it into the
 * shared-memory segment, describe it (VOLUME_INFO), then serve bricks until
 * SIGINT/SIGTERM; every exit path unlinks the segment. */
#include <assert.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "loader/loader.h"
#include "proto/net.h"

/* sokol's _sg_def: a zero field of the desc means the default. */

/* --progress auto draws no conversion bar for a volume smaller than this:
 * converting it takes well under a second. */
#define PROGRESS_AUTO_MIN_BYTES (32u << 20)

/* The desc with its defaults resolved once, before any work (sokol's
 * _sg_desc_defaults): nothing below reads a zero field as "default". */
struct loader_cfg {
    struct rtp_loader_desc d; /* d.session: never NULL */
    char session[32];         /* the default session: the pid */
    bool bar_read;            /* progress bar while inflating */
    uint64_t bar_convert_min; /* ... while converting at least this many bytes */
};

static void cfg_resolve(struct loader_cfg *c, const struct rtp_loader_desc *desc)
{
    c->d = *desc;
    snprintf(c->session, sizeof c->session, "%d", (int)getpid());
    c->d.session = RTP_DEF(desc->session, c->session);
    bool tty = desc->progress == 0 && isatty(2);
    c->bar_read = desc->progress > 0 || tty;
    c->bar_convert_min = desc->progress > 0 ? 0 : tty ? PROGRESS_AUTO_MIN_BYTES : UINT64_MAX;
}

/* Progress: told to the loading responder (busy, may be NULL) and drawn
 * as a bar on stderr (when bar), redrawn when the percentage changes. */
struct progress {
    const char *name;
    int last;
    bool bar;
    struct rtp_loader_busy *busy;
    const char *phase;
};

static void progress_draw(void *user, double f)
{
    struct progress *p = user;
    rtp_loader_busy_progress(p->busy, p->phase, f);
    if (!p->bar)
        return;
    int pct = (int)(f * 100.0 + 0.5);
    if (pct == p->last)
        return;
    p->last = pct;
    char bar[41];
    int n = pct * 40 / 100;
    for (int i = 0; i < 40; i++)
        bar[i] = i < n ? '#' : '.';
    bar[40] = 0;
    fprintf(stderr, "\rrtp-loader: loading %s [%s] %3d%%", p->name, bar, pct);
    if (pct >= 100)
        fputc('\n', stderr);
    fflush(stderr);
}

/* --test-delay-ms: the load takes ms longer (tests of slow inputs); the
 * input is mapped and the segment made, so a file truncated meanwhile
 * faults in the conversion. SIGINT/SIGTERM end it. */
static void test_delay(int ms, struct progress *p)
{
    uint64_t t0 = rtp_now_us(), total = (uint64_t)ms * 1000u;
    for (uint64_t t = 0; t < total && !rtp_net_stop; t = rtp_now_us() - t0) {
        rtp_loader_busy_progress(p->busy, "test delay", (double)t / (double)total);
        struct timespec ts = {0, 10 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
}

static void print_info(const struct rtp_volume *v, const double range[2], uint64_t nonfinite)
{
    printf("file: %s\n", v->source);
    printf("format: %s\n", v->format);
    printf("sizes: %u %u %u\n", v->sizes[0], v->sizes[1], v->sizes[2]);
    printf("type: %s\n", rtp_voxel_name(v->type));
    printf("bits: %zu\n", 8 * rtp_voxel_size(v->type));
    printf("endian: %s\n", v->big_endian ? "big" : "little");
    printf("spacing: %.9g %.9g %.9g\n", (double)v->spacing[0], (double)v->spacing[1],
           (double)v->spacing[2]);
    printf("range: %.9g %.9g\n", range[0], range[1]);
    printf("value_scale: %.9g %.9g\n", v->slope, v->inter);
    printf("voxels: %llu\n", (unsigned long long)rtp_volume_count(v));
    printf("bytes: %llu\n", (unsigned long long)v->nbytes);
    if (nonfinite)
        printf("nonfinite: %llu\n", (unsigned long long)nonfinite);
    fputs(v->info_extra, stdout);
}

static void fill_info(struct rtp_loader_state *st, const struct rtp_volume *v,
                      const struct rtp_served *s, const uint32_t want[3])
{
    struct rtp_volume_info *in = &st->info;
    memset(in, 0, sizeof *in);
    snprintf(in->source, sizeof in->source, "%s", v->source);
    snprintf(in->format, sizeof in->format, "%s", v->format);
    memcpy(in->sizes, v->sizes, sizeof in->sizes);
    rtp_loader_expected(v->sizes, want, in->expected);
    in->orig_type = (uint8_t)v->type;
    in->orig_bits = (uint8_t)(8 * rtp_voxel_size(v->type));
    in->served_type = (uint8_t)s->type;
    in->served_bits = s->bits;
    memcpy(in->spacing, v->spacing, sizeof in->spacing);
    in->range[0] = s->range[0];
    in->range[1] = s->range[1];
    in->scale = s->scale;
    in->offset = s->offset;
    in->nbins = RTP_LOADER_HIST_BINS;
    in->hist_lo = s->hist_lo;
    in->hist_hi = s->hist_hi;
    for (int i = 0; i < RTP_LOADER_HIST_BINS; i++)
        for (int k = 0; k < 4; k++)
            st->hist_le[4 * i + k] = (uint8_t)(s->hist[i] >> (8 * k));
    in->hist = st->hist_le;
}

int rtp_loader_run(const struct rtp_loader_desc *desc_in, struct rtp_diag *diag)
{
    assert(desc_in && diag);
    assert(desc_in->path);
    assert(desc_in->info || desc_in->load_only || desc_in->bind);
    assert(!desc_in->serve.window || desc_in->serve.window_hi > desc_in->serve.window_lo);
    struct loader_cfg cfg;
    const struct rtp_loader_desc *desc = &cfg.d;
    struct rtp_loader_state st = {0};
    struct rtp_served served = {0};
    struct rtp_volume vol = {0};
    struct rtp_shm shm = {.fd = -1};
    struct rtp_occ occ = {0};
    struct rtp_ctl me = {.role = RTP_ROLE_LOADER}; /* HELLO/BYE/ERROR on ctl */
    void *zctx = NULL, *rep = NULL, *ctl = NULL;
    struct rtp_loader_busy *busy = NULL; /* answers "loading" meanwhile */
    int rc = 0;

    cfg_resolve(&cfg, desc_in);
    rtp_net_install_signals();
    if (!desc->info)
        rtp_shm_reap();
    if (desc->ctl) {
        zctx = zmq_ctx_new();
        if (!zctx) {
            rc = rtp_diag_set(diag, RTP_EZMQ, "zmq_ctx_new: %s", zmq_strerror(errno));
            goto out;
        }
        ctl = rtp_net_socket(zctx, ZMQ_PUSH, desc->ctl, false, NULL, diag);
        if (!ctl) {
            rc = RTP_EZMQ;
            goto out;
        }
    }
    if (!desc->info && !desc->load_only) {
        /* bound before loading: clients hear "loading NN %" instead of
         * waiting for a reply with a fixed timeout */
        if (!zctx && !(zctx = zmq_ctx_new())) {
            rc = rtp_diag_set(diag, RTP_EZMQ, "zmq_ctx_new: %s", zmq_strerror(errno));
            goto out;
        }
        rep = rtp_net_socket(zctx, ZMQ_REP, desc->bind, true, NULL, diag);
        if (!rep) {
            rc = RTP_EZMQ;
            goto out;
        }
        busy = rtp_loader_busy_start(rep, ctl, desc->path, diag);
        if (!busy) {
            rc = RTP_ESYS;
            goto out;
        }
    }
    uint64_t t0 = rtp_now_us();
    struct rtp_volume_read_opts ro = desc->read;
    struct progress inflating = {
        .name = desc->path, .last = -1, .bar = cfg.bar_read, .busy = busy, .phase = "reading"};
    if (cfg.bar_read || busy) {
        ro.progress = progress_draw;
        ro.progress_user = &inflating;
    }
    rtp_loader_busy_progress(busy, "reading", 0);
    ro.stop = &rtp_net_stop;
    rc = rtp_volume_read(desc->path, &ro, &vol, diag);
    if (rc)
        goto out;
    enum rtp_voxel src_type = vol.type; /* smoothing may make it F32 */
    if (vol.note[0])
        fprintf(stderr, "rtp-loader: note: %s\n", vol.note);
    if (desc->info) {
        double range[2];
        uint64_t nonfinite = 0;
        rc = rtp_volume_range(&vol, range, &nonfinite, diag);
        if (rc)
            goto out;
        print_info(&vol, range, nonfinite);
        goto out;
    }
    struct rtp_smoothed sm = {.threads = 0};
    if (desc->smooth > 0) {
        /* floats, whatever -q: rounding back to the file's u16 raised the
         * phantom's mean-curvature noise by 24 % at SIGMA 3 and 82 % at 6
         * (docs/LOADER.md, "Smoothing"); -q true quantizes the floats once */
        struct progress smoothing = {.name = desc->path,
                                     .last = -1,
                                     .bar = vol.nbytes >= cfg.bar_convert_min,
                                     .busy = busy,
                                     .phase = "smoothing"};
        rc = rtp_volume_smooth(&vol, desc->smooth, RTP_VOXEL_F32, desc->smooth_threads, &sm,
                               smoothing.bar || busy ? progress_draw : NULL, &smoothing,
                               &rtp_net_stop, diag);
        if (rc)
            goto out;
    }
    uint64_t generation = rtp_now_us();
    enum rtp_voxel stype = rtp_served_type(&vol, &desc->serve);
    rc = rtp_shm_create(&shm, desc->session, vol.sizes, stype, generation, diag);
    if (rc && shm.nospace && stype != RTP_VOXEL_U8) {
        char b1[32];
        uint32_t one[3] = {vol.sizes[0], vol.sizes[1], vol.sizes[2]};
        rtp_diag_set(diag, rc, "%s; or -q true serves 8 bits in %s", diag->msg,
                     rtp_volume_bytes_str(rtp_shm_segment_size(one, RTP_VOXEL_U8), b1));
    }
    if (rc)
        goto out;
    struct progress prog = {.name = desc->path,
                            .last = -1,
                            .bar = vol.nbytes >= cfg.bar_convert_min,
                            .busy = busy,
                            .phase = "converting"};
    if (desc->test_delay_ms > 0)
        test_delay(desc->test_delay_ms, &prog);
    /* the source is read once more, by the conversion: its pages go as
     * they are converted (peak RSS one volume, not two) */
    struct rtp_serve_opts so = desc->serve;
    so.release_source = true;
    rc = rtp_volume_serve(&vol, &so, shm.voxels, &served, prog.bar || busy ? progress_draw : NULL,
                          &prog, &rtp_net_stop, diag);
    if (rc)
        goto out;
    shm.hdr->ready = 1;
    rtp_volume_free(&vol); /* the source is not needed any more */
    /* RTP_LOADER_NO_OCC=1: no grid, OCC_REQ refused as by a loader before
     * it (tests/pipeline/occ.sh) */
    const char *no_occ = getenv("RTP_LOADER_NO_OCC");
    if (!(no_occ && *no_occ && strcmp(no_occ, "0") != 0)) {
        rtp_loader_busy_progress(busy, "occlusion grid", 0);
        rc = rtp_occ_build(&occ, shm.voxels, served.type, vol.sizes, rtp_occ_block_for(vol.sizes),
                           0, diag);
        if (rc)
            goto out;
    }
    uint64_t t1 = rtp_now_us();
    fill_info(&st, &vol, &served, desc->expected);
    st.info.orig_type = (uint8_t)src_type; /* the file's, smoothed or not */
    st.info.orig_bits = (uint8_t)(8 * rtp_voxel_size(src_type));
    st.shm = &shm;
    st.voxels = shm.voxels;
    st.generation = generation;
    st.occ = occ.mins_le ? &occ : NULL;
    char smoothed[160] = "";
    if (sm.ms > 0)
        snprintf(smoothed, sizeof smoothed,
                 "; smoothed sigma %g = %.3g,%.3g,%.3g voxels in %.1f ms, %d threads", desc->smooth,
                 sm.sigma_vox[0], sm.sigma_vox[1], sm.sigma_vox[2], sm.ms, sm.threads);
    fprintf(stderr, "rtp-loader: %s: %s %ux%ux%u %s -> %s in %s (%.1f ms%s)\n", desc->path,
            vol.format, vol.sizes[0], vol.sizes[1], vol.sizes[2], rtp_voxel_name(src_type),
            rtp_voxel_name(served.type), shm.name, (double)(t1 - t0) / 1000.0, smoothed);
    if (st.occ)
        fprintf(stderr, "rtp-loader: occlusion grid %ux%ux%u blocks of %u in %.1f ms\n",
                occ.dims[0], occ.dims[1], occ.dims[2], occ.block, occ.ms);
    if (desc->load_only) {
        printf("load_ms: %.3f\n", (double)(t1 - t0) / 1000.0);
        printf("occ_ms: %.3f\n", occ.ms);
        if (sm.ms > 0)
            printf("smooth_ms: %.3f\n", sm.ms);
        printf("shm: %s\n", shm.name);
        goto out;
    }
    rtp_loader_busy_stop(&busy, 0, NULL); /* rep and ctl are ours again */
    if (ctl) {
        rtp_net_ctl_send(ctl, &me, RTP_MSG_HELLO, 0, "rtp-loader", diag);
    }
    rc = rtp_loader_serve(&st, rep, ctl, diag);
    if (ctl) {
        /* best effort, and never over the error main() prints */
        rtp_net_ctl_send(ctl, &me, RTP_MSG_BYE, 0, rc ? "error" : "stopped", NULL);
    }
out:
    rtp_loader_busy_stop(&busy, rc == RTP_EINTR ? 0 : rc, diag->msg);
    if (rc && rc != RTP_EINTR && ctl) /* tell the driver why we stop (best effort) */
        rtp_net_ctl_send(ctl, &me, RTP_MSG_ERROR, rc, diag->msg, NULL);
    rtp_net_close(&rep);
    rtp_net_close(&ctl);
    rtp_net_ctx_term(&zctx);
    rtp_buf_free(&me.buf);
    rtp_shm_destroy(&shm);
    rtp_volume_free(&vol);
    rtp_occ_free(&occ);
    return rc;
}
