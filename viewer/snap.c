/* viewer/snap: rtp-snap's run — handshake, an orbit of FRAME_REQs through
 * the driver (a bounded number in flight), a PNG/PFM set per frame through
 * the writer thread (viewer/writer.c), stats.tsv and the summary line. */
#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/net.h"
#include "viewer/snap.h"
#include "viewer/writer.h"

struct row {
    float total_ms, composite_ms, interval_ms;
    bool done;
    uint8_t flags;
};

/* Rotates p about the axis through c along unit k by angle a (Rodrigues). */
static void orbit(const float eye[3], const float c[3], const float up[3], double a, float out[3])
{
    double k[3] = {up[0], up[1], up[2]};
    double kl = sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2]);
    double v[3] = {eye[0] - c[0], eye[1] - c[1], eye[2] - c[2]};
    if (kl <= 0) {
        memcpy(out, eye, 3 * sizeof(float));
        return;
    }
    for (int i = 0; i < 3; i++)
        k[i] /= kl;
    double kv[3] = {k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2],
                    k[0] * v[1] - k[1] * v[0]};
    double kd = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
    double ca = cos(a), sa = sin(a);
    for (int i = 0; i < 3; i++)
        out[i] = (float)(c[i] + v[i] * ca + kv[i] * sa + k[i] * kd * (1 - ca));
}

struct snap {
    struct rtp_snap_desc desc; /* defaults resolved (snap_def) */
    struct rtp_driver *drv;
    struct rtp_writer *writer; /* NULL with --no-files or --no-images */
    uint32_t nranks;
    struct row *rows;
    struct rtp_rank_time *cost; /* frames x nranks; render_ms NAN: missing */
    char *missing;              /* frames x 64 chars */
    char *out;                  /* frames x 64 chars: ranks not in the frame's table */
};

/* Whether v shows anything but the one default surface (several, or one
 * translucent or coloured): stats.tsv then records them. */
static bool custom_surfaces(const struct rtp_view *v)
{
    return v->nsurf > 1 || v->surf[0].opacity != 1.0f ||
           memcmp(v->surf[0].rgb, rtp_surf_palette[0], sizeof v->surf[0].rgb) != 0;
}

static int write_stats(struct snap *s, const struct rtp_view *v, uint32_t n, struct rtp_diag *diag)
{
    char path[4096], tmp[4200];
    snprintf(path, sizeof path, "%s/stats.tsv", s->desc.out_dir);
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return rtp_diag_set(diag, RTP_EIO, "%s: %s", tmp, strerror(errno));
    if (custom_surfaces(v)) {
        /* a header comment with the flags that reproduce the surfaces
         * (one default surface: the file as before, header first) */
        char flags[512];
        rtp_view_surfaces_flags(v, flags, sizeof flags);
        fprintf(f, "# surfaces: %s\n", flags);
    }
    fprintf(f, "frame\ttotal_ms\tcomposite_ms");
    for (uint32_t r = 0; r < s->nranks; r++)
        fprintf(f, "\trender_ms_%u\tcpu_ms_%u\tpixels_%u", r, r, r);
    fprintf(f, "\tout\tmissing\n");
    for (uint32_t i = 0; i < n; i++) {
        const struct row *w = &s->rows[i];
        if (!w->done)
            continue;
        fprintf(f, "%u\t%.3f\t%.3f", i, w->total_ms, w->composite_ms);
        for (uint32_t r = 0; r < s->nranks; r++) {
            const struct rtp_rank_time *c = &s->cost[(size_t)i * s->nranks + r];
            if (isnan(c->render_ms))
                fprintf(f, "\t-\t-\t-");
            else
                fprintf(f, "\t%.3f\t%.3f\t%u", c->render_ms, c->cpu_ms, (unsigned)c->pixels);
        }
        const char *o = s->out + (size_t)i * 64;
        const char *m = s->missing + (size_t)i * 64;
        fprintf(f, "\t%s\t%s\n", o[0] ? o : "-", m[0] ? m : "-");
    }
    int rc = 0;
    if (fclose(f))
        rc = rtp_diag_set(diag, RTP_EIO, "%s: %s", tmp, strerror(errno));
    if (!rc && rename(tmp, path))
        rc = rtp_diag_set(diag, RTP_EIO, "rename %s: %s", path, strerror(errno));
    return rc;
}

static void record(struct snap *s, uint32_t idx, const struct rtp_frame *f, float latency,
                   float interval)
{
    struct row *w = &s->rows[idx];
    w->done = true;
    w->total_ms = latency;
    w->composite_ms = f->composite_ms;
    w->interval_ms = interval;
    w->flags = f->flags;
    for (uint32_t r = 0; r < s->nranks; r++)
        s->cost[(size_t)idx * s->nranks + r] = (struct rtp_rank_time){.rank = r, .render_ms = NAN};
    for (uint32_t i = 0; i < f->nranks; i++)
        if (f->ranks[i].rank < s->nranks)
            s->cost[(size_t)idx * s->nranks + f->ranks[i].rank] = f->ranks[i];
    char *m = s->missing + (size_t)idx * 64;
    size_t len = 0;
    m[0] = 0;
    for (uint32_t i = 0; i < f->nmissing && len + 12 < 64; i++)
        len += (size_t)snprintf(m + len, 64 - len, "%s%u", i ? "," : "", f->missing[i]);
    /* The frame's table is its ranks and its missing: the rest were out. */
    char *o = s->out + (size_t)idx * 64;
    len = 0;
    o[0] = 0;
    for (uint32_t r = 0; r < s->nranks && len + 12 < 64; r++) {
        bool in = false;
        for (uint32_t i = 0; i < f->nranks && !in; i++)
            in = f->ranks[i].rank == r;
        for (uint32_t i = 0; i < f->nmissing && !in; i++)
            in = f->missing[i] == r;
        if (!in)
            len += (size_t)snprintf(o + len, 64 - len, "%s%u", len ? "," : "", r);
    }
}

/* mkdir -p: 0 or -1 with errno. */
static int mkdir_p(const char *path)
{
    char buf[4096];
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof buf) {
        errno = ENAMETOOLONG;
        return -1;
    }
    memcpy(buf, path, n + 1);
    for (size_t i = 1; i <= n; i++) {
        if (buf[i] != '/' && buf[i] != 0)
            continue;
        char c = buf[i];
        buf[i] = 0;
        if (mkdir(buf, 0755) && errno != EEXIST)
            return -1;
        buf[i] = c;
    }
    struct stat st;
    if (stat(path, &st))
        return -1;
    if (!S_ISDIR(st.st_mode)) {
        errno = ENOTDIR;
        return -1;
    }
    return 0;
}

/* Submits orbit frames while the in-flight window has room. */
static int submit_more(struct snap *s, struct rtp_view *v, const float eye0[3], uint32_t n,
                       uint32_t *submitted, struct rtp_diag *diag)
{
    /* RTP_FRAME_KEEP: a raycaster renders every orbit frame in order
     * instead of only the newest, so frames in flight skip none. */
    v->flags |= RTP_FRAME_KEEP;
    while (*submitted < n && rtp_driver_can_submit(s->drv)) {
        orbit(eye0, v->center, v->up, 2 * M_PI * *submitted / n, v->eye);
        uint64_t id;
        int rc = rtp_driver_submit(s->drv, v, &id, diag);
        if (rc)
            return rc;
        (*submitted)++;
    }
    return 0;
}

/* The longest wait for a frame (the silence between two, and a frame's
 * time past its deadline) when --timeout-ms is not given. Every stage must
 * survive a peer paused for 30 s (issue 13): the handshake's 30 s would end
 * the orbit just as such a pause ends (the 240 s soak's rtp-snap did);
 * 60 s holds the pause, the reconnect and the frames in flight twice over,
 * and is what the launcher passes (its --ready-timeout default). */
#define SNAP_FRAME_WAIT_MS 60000u

/* The desc with its defaults filled in, once (sokol's _sg_def). */
static struct rtp_snap_desc snap_def(const struct rtp_snap_desc *desc)
{
    struct rtp_snap_desc d = *desc;
    struct rtp_view_opts *o = &d.view;
    if (!d.frames)
        d.frames = 1;
    bool timeout_given = o->timeout_ms != 0;
    o->timeout_ms = rtp_view_opts_timeout_ms(o);
    if (!o->drv.frame_grace_ms)
        o->drv.frame_grace_ms = timeout_given || o->timeout_ms > SNAP_FRAME_WAIT_MS
                                    ? o->timeout_ms
                                    : SNAP_FRAME_WAIT_MS;
    if (!o->drv.nraycasters)
        o->drv.nraycasters = 1;
    if (!o->drv.max_in_flight)
        o->drv.max_in_flight = RTP_VIEW_IN_FLIGHT;
    if (!o->view.width || !o->view.height) {
        o->view.width = RTP_VIEW_SIZE;
        o->view.height = RTP_VIEW_SIZE;
    }
    return d;
}

/* Tables for n frames and the writer (its buffers of the desc's size),
 * set up once. */
static int snap_alloc(struct snap *s, float **tmp, struct rtp_diag *diag)
{
    const struct rtp_snap_desc *desc = &s->desc;
    uint32_t n = desc->frames, w = desc->view.view.width, h = desc->view.view.height;
    s->nranks = desc->view.drv.nraycasters;
    s->rows = calloc(n, sizeof *s->rows);
    s->cost = calloc((size_t)n * s->nranks, sizeof *s->cost);
    s->missing = calloc(n, 64);
    s->out = calloc(n, 64);
    *tmp = calloc(n, sizeof(float));
    if (!s->rows || !s->cost || !s->missing || !s->out || !*tmp)
        return rtp_diag_set(diag, RTP_ENOMEM, "no memory for %u frames of %ux%u", n, w, h);
    if (!desc->no_files && !desc->no_images) {
        struct rtp_writer_desc wd = {
            .out_dir = desc->out_dir,
            .width = w,
            .height = h,
            .curv = desc->view.view.shade == RTP_SHADE_CURV_RAW,
        };
        s->writer = rtp_writer_create(&wd, diag);
        if (!s->writer)
            return RTP_ENOMEM;
    }
    return 0;
}

/* The orbit: submits, polls, records and writes until every frame is back.
 * *received counts the frames seen, *ndegraded the degraded ones. */
static int snap_orbit(struct snap *s, struct rtp_view *v, uint32_t *received, uint32_t *ndegraded,
                      struct rtp_diag *diag)
{
    const struct rtp_snap_desc *desc = &s->desc;
    uint32_t n = desc->frames, submitted = 0;
    int timeout = (int)desc->view.drv.frame_grace_ms;
    bool verbose = desc->view.drv.verbose;
    float eye0[3];
    memcpy(eye0, v->eye, sizeof eye0);
    /* the orbit's first views, for the brick split's axes */
    struct rtp_view ahead[8];
    uint32_t na = n < 8 ? n : 8;
    for (uint32_t k = 0; k < na; k++) {
        ahead[k] = *v;
        orbit(eye0, v->center, v->up, 2 * M_PI * k / n, ahead[k].eye);
    }
    rtp_driver_expect_views(s->drv, ahead, na);
    uint64_t t_last = 0, t_quiet = rtp_now_us();
    while (*received < n) {
        if (rtp_net_stop)
            return rtp_diag_set(diag, RTP_EINTR, "interrupted after %u frames", *received);
        int rc = submit_more(s, v, eye0, n, &submitted, diag);
        if (rc)
            return rc;
        rc = rtp_driver_poll(s->drv, 100, diag);
        if (rc < 0)
            return rc;
        uint64_t now = rtp_now_us();
        if (rc == 0) {
            if (now - t_quiet > (uint64_t)timeout * 1000u) {
                char miss[512];
                rtp_driver_missing(s->drv, miss, sizeof miss);
                return rtp_diag_set(diag, RTP_ETIMEOUT, "no frame for %d ms after %u frames%s%s",
                                    timeout, *received, miss[0] ? "; missing: " : "", miss);
            }
            continue;
        }
        t_quiet = now;
        float lat;
        const struct rtp_frame *f = rtp_driver_frame(s->drv, &lat);
        if (f->frame_id >= n)
            continue;
        uint32_t idx = (uint32_t)f->frame_id;
        float interval = t_last ? (float)(now - t_last) / 1000.0f : lat;
        t_last = now;
        record(s, idx, f, lat, interval);
        if (f->flags & RTP_FRAME_DEGRADED)
            (*ndegraded)++;
        /* The next request goes out before this frame is handed over. */
        rc = submit_more(s, v, eye0, n, &submitted, diag);
        if (rc)
            return rc;
        if (s->writer) {
            rc = rtp_writer_put(s->writer, idx, f, diag);
            if (rc)
                return rc;
        }
        if (verbose) {
            printf("frame %u latency %.1f ms composite %.2f ms%s", idx, lat, f->composite_ms,
                   f->flags & RTP_FRAME_DEGRADED ? " DEGRADED" : "");
            if (f->nmissing)
                printf(" missing %s", s->missing + (size_t)idx * 64);
            if (s->out[(size_t)idx * 64])
                printf(" out %s", s->out + (size_t)idx * 64);
            printf("\n");
            fflush(stdout);
        }
        *received = idx + 1 > *received ? idx + 1 : *received;
    }
    return 0;
}

/* The rank with the most framelet CPU over the frames that came back
 * (*rank) and its share of all ranks' CPU, 0..1; -1 when no CPU was
 * reported. */
static double busiest_share(const struct snap *s, uint32_t n, uint32_t *rank)
{
    double total = 0, best = -1;
    for (uint32_t r = 0; r < s->nranks; r++) {
        double sum = 0;
        for (uint32_t i = 0; i < n; i++) {
            const struct rtp_rank_time *c = &s->cost[(size_t)i * s->nranks + r];
            if (s->rows[i].done && !isnan(c->render_ms))
                sum += c->cpu_ms;
        }
        total += sum;
        if (sum > best) {
            best = sum;
            *rank = r;
        }
    }
    return total > 0 ? best / total : -1;
}

/* stats.tsv and the summary line over the frames that came back; keeps rc
 * (the orbit's result) unless it was 0 and stats.tsv fails. */
static int snap_summary(struct snap *s, const struct rtp_view *v, float *tmp, uint32_t ndegraded,
                        uint64_t t_start, int rc, struct rtp_diag *diag)
{
    const struct rtp_snap_desc *desc = &s->desc;
    uint32_t n = desc->frames, ndone = 0, nint = 0;
    for (uint32_t i = 0; i < n; i++) {
        if (!s->rows[i].done)
            continue;
        ndone++;
        if (i > 0 || n == 1)
            tmp[nint++] = s->rows[i].interval_ms;
    }
    if (!desc->no_files && desc->out_dir && ndone) {
        struct rtp_diag d2 = {{0}};
        int rc2 = write_stats(s, v, n, &d2);
        if (rc2 && !rc)
            rc = rtp_diag_set(diag, rc2, "%s", d2.msg);
    }
    if (ndone) {
        float med = rtp_driver_median(tmp, nint);
        for (uint32_t i = 0, k = 0; i < n; i++)
            if (s->rows[i].done)
                tmp[k++] = s->rows[i].total_ms;
        float medlat = rtp_driver_median(tmp, ndone);
        double secs = (double)(rtp_now_us() - t_start) / 1e6;
        uint32_t busy = 0;
        double share = busiest_share(s, n, &busy);
        char busiest[64] = "";
        if (share >= 0)
            snprintf(busiest, sizeof busiest, ", busiest rank %u: %.0f %% of CPU", busy,
                     100.0 * share);
        printf("rtp-snap: %u frames %ux%u %s, %u raycaster%s: median %.2f fps "
               "(median frame latency %.1f ms, %.1f s in all), %u degraded, "
               "%llu reassignments, %llu re-published%s%s%s\n",
               ndone, v->width, v->height,
               rtp_decomp_name(v->decomp ? v->decomp : RTP_DECOMP_SCREEN), s->nranks,
               s->nranks == 1 ? "" : "s", med > 0 ? 1000.0 / med : 0.0, medlat, secs, ndegraded,
               (unsigned long long)rtp_driver_reassignments(s->drv),
               (unsigned long long)rtp_driver_republished(s->drv), busiest,
               desc->no_files ? "" : "; files in ", desc->no_files ? "" : desc->out_dir);
        fflush(stdout);
    }
    return rc;
}

int rtp_snap_run(const struct rtp_snap_desc *desc, struct rtp_diag *diag)
{
    assert(desc && diag);
    assert((desc->out_dir || desc->no_files) && "rtp-snap needs --out DIR or --no-files");
    struct snap s;
    memset(&s, 0, sizeof s);
    s.desc = snap_def(desc);
    float *tmp = NULL;
    int rc = 0;
    if (!s.desc.no_files && mkdir_p(s.desc.out_dir))
        return rtp_diag_set(diag, RTP_EIO, "--out %s: %s", s.desc.out_dir, strerror(errno));
    rc = snap_alloc(&s, &tmp, diag);
    if (rc)
        goto out_free;
    s.drv = rtp_driver_create(&s.desc.view.drv, diag);
    if (!s.drv) {
        rc = RTP_EZMQ;
        goto out_free;
    }
    rc = rtp_driver_wait_ready(s.drv, (int)s.desc.view.timeout_ms, diag);
    if (rc)
        goto out_driver;
    struct rtp_view v;
    rtp_view_opts_view(&s.desc.view, s.drv, &v);
    if (s.desc.have_up)
        memcpy(v.up, s.desc.up, sizeof v.up);
    if (s.desc.view.drv.verbose)
        printf("snap: eye %g,%g,%g center %g,%g,%g up %g,%g,%g fov %g iso %g\n", v.eye[0], v.eye[1],
               v.eye[2], v.center[0], v.center[1], v.center[2], v.up[0], v.up[1], v.up[2],
               v.fov_deg, v.surf[0].iso);
    if (s.desc.view.drv.verbose && custom_surfaces(&v)) {
        char flags[512];
        rtp_view_surfaces_flags(&v, flags, sizeof flags);
        printf("snap: surfaces %s\n", flags);
    }
    uint32_t received = 0, ndegraded = 0;
    uint64_t t_start = rtp_now_us();
    rc = snap_orbit(&s, &v, &received, &ndegraded, diag);
    /* every file is in place before the summary says so */
    struct rtp_diag wdiag = {{0}};
    int wrc = rtp_writer_finish(&s.writer, &wdiag);
    if (wrc && !rc)
        rc = rtp_diag_set(diag, wrc, "%s", wdiag.msg);
    rc = snap_summary(&s, &v, tmp, ndegraded, t_start, rc, diag);
out_driver:
    rtp_driver_destroy(&s.drv);
out_free:
    rtp_writer_finish(&s.writer, &(struct rtp_diag){{0}});
    free(tmp);
    free(s.missing);
    free(s.out);
    free(s.cost);
    free(s.rows);
    return rc;
}
