/* viewer/gui_main: rtp-viewer's command line: the shared flags through
 * viewer/opts.c, the window's own here, into a struct rtp_gui_desc; runs the
 * GUI (viewer/gui_app.c). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/proto.h"
#include "viewer/gui.h"
#include "viewer/view.h"

static void usage(FILE *f)
{
    fputs("usage: rtp-viewer --pub EP --frame-ep EP --ctl EP --loader EP [options]\n"
          "The rtpara GUI: a window showing the newest frame, with the seed's\n"
          "sliders, navigator and information; drives the pipeline's frames.\n"
          "Flags shared with rtp-snap (--size is the window size; key t switches\n"
          "the decomposition, c the shading):\n",
          f);
    rtp_view_opts_usage(f);
    fputs("  (in flight, the newest frame wins: raycasters skip older requests)\n"
          "the window's own:\n"
          "  --no-lowres            no preview frames while dragging\n"
          "  --lowres-div N         preview = window size / N (default 4)\n"
          "  --max-fps F            redraw rate cap (default 60)\n"
          "  --screenshot-dir DIR   where s/F12 writes rtp-viewer-NNNN.png (.)\n"
          "  --trace-file PATH      append one text line per FRAME_REQ sent\n"
          "  --stats-file PATH      rewrite counters and widget layout 4x/s\n"
          "  --quit-after S         exit after S seconds (tests)\n"
          "  -h, --help             this text\n"
          "keys: h/F1 help, m hide GUI, c shading, t decomposition, s/F12\n"
          "screenshot, r reset view, q/Esc quit; drag rotates, right/middle or\n"
          "shift drag pans, wheel zooms.\n",
          f);
}

enum {
    O_HELP = 1,
    O_NO_LOWRES,
    O_LOWRES_DIV,
    O_MAX_FPS,
    O_QUIT_AFTER,
    O_SHOT_DIR,
    O_TRACE,
    O_STATS,
    O_FRAMES
};

static const struct rtp_view_flag own[] = {
    {"--help", "-h", false, O_HELP},
    {"--no-lowres", NULL, false, O_NO_LOWRES},
    {"--lowres-div", NULL, true, O_LOWRES_DIV},
    {"--max-fps", NULL, true, O_MAX_FPS},
    {"--quit-after", NULL, true, O_QUIT_AFTER},
    {"--screenshot-dir", NULL, true, O_SHOT_DIR},
    {"--trace-file", NULL, true, O_TRACE},
    {"--stats-file", NULL, true, O_STATS},
    {"--frames", NULL, true, O_FRAMES},
};

static int own_flag(void *ctx, int id, const char *flag, const char *v, struct rtp_diag *diag)
{
    struct rtp_gui_desc *d = ctx;
    float q;
    switch (id) {
    case O_HELP:
        return 1;
    case O_NO_LOWRES:
        d->no_lowres = true;
        return 0;
    case O_LOWRES_DIV:
        if (rtp_parse_u32(v, 1, 64, &d->lowres_div))
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': want 1..64", flag, v);
        return 0;
    case O_MAX_FPS:
        if (rtp_parse_f32(v, 1.0f, 1000.0f, 0, &d->max_fps))
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': want 1..1000", flag, v);
        return 0;
    case O_QUIT_AFTER:
        if (rtp_parse_f32(v, 0.01f, 1e6f, 0, &q))
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': want seconds > 0", flag, v);
        d->quit_after_s = q;
        return 0;
    case O_SHOT_DIR:
        d->screenshot_dir = v;
        return 0;
    case O_TRACE:
        d->trace_file = v;
        return 0;
    case O_STATS:
        d->stats_file = v;
        return 0;
    case O_FRAMES:
        /* --frames is rtp-snap's frame count; it once named this
         * program's FRAME endpoint */
        return rtp_diag_set(diag, RTP_EINVAL,
                            "%s '%s': rtp-viewer has no frame count (--frames is rtp-snap's); "
                            "the FRAME endpoint is --frame-ep",
                            flag, v);
    default:
        return RTP_EINVAL;
    }
}

int main(int argc, char **argv)
{
    struct rtp_gui_desc d;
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
    if (rc) {
        fprintf(stderr, "rtp-viewer: %s (see --help)\n", diag.msg);
        return 2;
    }
    rc = rtp_gui_run(&d, &diag);
    if (rc) {
        fprintf(stderr, "rtp-viewer: %s\n", diag.msg[0] ? diag.msg : rtp_strerror(rc));
        return 1;
    }
    return 0;
}
