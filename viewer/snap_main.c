/* rtp-snap: command line. The shared flags through viewer/opts.c, the
 * orbit's and the files' own here, into a struct rtp_snap_desc; runs the
 * orbit (see snap.h). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/net.h"
#include "proto/proto.h"
#include "viewer/snap.h"
#include "viewer/view.h"

static void usage(FILE *f)
{
    fputs("usage: rtp-snap --pub EP --frame-ep EP --ctl EP --loader EP [options]\n"
          "Renders an orbit of frames without a window: PNG, PFM depth, stats.tsv\n"
          "and a summary with the median fps.\n"
          "Flags shared with rtp-viewer:\n",
          f);
    rtp_view_opts_usage(f);
    fputs("  (in flight, every orbit frame is rendered in order, none skipped: up\n"
          "   to 3; a second hides transfer, compositing and file writing behind\n"
          "   the next render; --timeout-ms also limits the silence between\n"
          "   frames)\n"
          "rtp-snap's own:\n"
          "  --out DIR            write frame-NNNN.png/.pfm and stats.tsv here\n"
          "  --frames N           orbit of N frames about the centre (default 1)\n"
          "  --up X,Y,Z           up vector and orbit axis (default 0,0,1)\n"
          "  --no-files           write nothing, print the summary only\n"
          "  --no-images          write stats.tsv only (with --out)\n"
          "  -h, --help           this text\n",
          f);
}

enum { O_HELP = 1, O_OUT, O_FRAMES, O_UP, O_NOFILES, O_NOIMAGES };

static const struct rtp_view_flag own[] = {
    {"--help", "-h", false, O_HELP},        {"--out", NULL, true, O_OUT},
    {"--frames", NULL, true, O_FRAMES},     {"--up", NULL, true, O_UP},
    {"--no-files", NULL, false, O_NOFILES}, {"--no-images", NULL, false, O_NOIMAGES},
};

static int own_flag(void *ctx, int id, const char *flag, const char *v, struct rtp_diag *diag)
{
    struct rtp_snap_desc *d = ctx;
    switch (id) {
    case O_HELP:
        return 1;
    case O_OUT:
        d->out_dir = v;
        return 0;
    case O_FRAMES:
        /* tests/pipeline/launcher.sh pins this wording */
        if (rtp_parse_u32(v, 1, 100000, &d->frames))
            return rtp_diag_set(diag, RTP_EINVAL, "%s %s: want 1..100000", flag, v);
        return 0;
    case O_UP:
        if (rtp_parse_vec3(v, d->up) || (d->up[0] == 0 && d->up[1] == 0 && d->up[2] == 0))
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': want X,Y,Z not all 0", flag, v);
        d->have_up = true;
        return 0;
    case O_NOFILES:
        d->no_files = true;
        return 0;
    case O_NOIMAGES:
        d->no_images = true;
        return 0;
    default:
        return RTP_EINVAL;
    }
}

int main(int argc, char **argv)
{
    struct rtp_snap_desc d;
    struct rtp_diag diag = {{0}};
    memset(&d, 0, sizeof d);
    int rc = rtp_view_opts_parse(&d.view, argc, argv, own, sizeof own / sizeof own[0], own_flag, &d,
                                 &diag);
    if (rc > 0) {
        usage(stdout);
        return 0;
    }
    if (!rc)
        rc = rtp_view_opts_check(&d.view, &diag);
    if (!rc && !d.out_dir && !d.no_files)
        rc = rtp_diag_set(&diag, RTP_EINVAL, "--out DIR is required (or --no-files)");
    if (rc) {
        fprintf(stderr, "rtp-snap: %s (see --help)\n", diag.msg);
        return 2;
    }
    rtp_net_install_signals();
    rtp_net_heap_keep(); /* each FRAME reuses the last one's pages */
    rc = rtp_snap_run(&d, &diag);
    if (rc) {
        fprintf(stderr, "rtp-snap: %s\n", diag.msg[0] ? diag.msg : rtp_strerror(rc));
        return 1;
    }
    return 0;
}
