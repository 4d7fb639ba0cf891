/* rtp-compositor: command line. Parses the flags into a
 * struct rtp_compositor_desc and runs it; see compositor.h. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "compositor/compositor.h"
#include "proto/net.h"
#include "proto/proto.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: rtp-compositor --framereq EP --bind EP --frame EP --ctl EP\n"
            "                      [--max-msg-mb N] [-v] [--help]\n"
            "  --framereq EP   SUB: FRAME_REQ from the viewer (connect)\n"
            "  --bind EP       PULL: FRAMELETs from the raycasters (bind)\n"
            "  --frame EP      PUSH: FRAMEs to the viewer (connect)\n"
            "  --ctl EP        PUSH: HELLO/HEARTBEAT/BYE to the viewer (connect)\n"
            "  --max-msg-mb N  largest framelet accepted, MiB (default %d)\n"
            "  -v, --verbose   a line per frame on stderr\n",
            RTP_COMPOSITOR_MSG_MB_DEFAULT);
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"framereq", required_argument, NULL, 'r'},
        {"bind", required_argument, NULL, 'b'},
        {"frame", required_argument, NULL, 'f'},
        {"ctl", required_argument, NULL, 'c'},
        {"max-msg-mb", required_argument, NULL, 'm'},
        {"verbose", no_argument, NULL, 'v'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    struct rtp_compositor_desc desc;
    memset(&desc, 0, sizeof desc);
    int c;
    while ((c = getopt_long(argc, argv, "vh", opts, NULL)) != -1) {
        switch (c) {
        case 'r':
            desc.framereq_ep = optarg;
            break;
        case 'b':
            desc.bind_ep = optarg;
            break;
        case 'f':
            desc.frame_ep = optarg;
            break;
        case 'c':
            desc.ctl_ep = optarg;
            break;
        case 'm':
            if (rtp_parse_u32(optarg, 1, RTP_COMPOSITOR_MSG_MB_MAX, &desc.max_msg_mb)) {
                fprintf(stderr, "rtp-compositor: --max-msg-mb %s: want 1..%d\n", optarg,
                        RTP_COMPOSITOR_MSG_MB_MAX);
                return 2;
            }
            break;
        case 'v':
            desc.verbose = 1;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "rtp-compositor: unexpected argument '%s'\n", argv[optind]);
        usage(stderr);
        return 2;
    }
    if (!desc.framereq_ep || !desc.bind_ep || !desc.frame_ep || !desc.ctl_ep) {
        fprintf(stderr, "rtp-compositor: --framereq, --bind, --frame and --ctl "
                        "are required\n");
        usage(stderr);
        return 2;
    }
    rtp_net_install_signals();
    rtp_net_heap_keep(); /* each frame's FRAMELETs reuse the last ones' pages */
    struct rtp_diag diag = {{0}};
    int rc = rtp_compositor_run(&desc, &diag);
    if (rc) {
        fprintf(stderr, "rtp-compositor: %s\n", diag.msg[0] ? diag.msg : rtp_strerror(rc));
        return 1;
    }
    return 0;
}
