/* rtp-raycaster / rtp-raycaster-egl: parses options into a
 * struct rtp_raycaster_desc and runs the ray-caster process (loop.c). The
 * same file links against ctx_osmesa.c or ctx_egl.c. */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "proto/proto.h"
#include "raycaster/raycaster.h"

static void usage(FILE *out, const char *prog)
{
    fprintf(out,
            "usage: %s --rank N --loader EP --framereq EP --framelet EP "
            "--ctl EP\n"
            "          [--gpu N] [--list-devices] [--no-shm] "
            "[--loader-timeout MS] [--max-msg-mb N] [--help]\n"
            "Renders this rank's tile or brick of every FRAME_REQ from EP "
            "--framereq\n(SUB) and pushes FRAMELETs to --framelet; bricks "
            "come from the loader\n(REQ) by shared memory, inline with "
            "--no-shm. GL context: %s.\n"
            "  --gpu N            EGL device (default: SLURM_LOCALID mod "
            "devices, else 0)\n"
            "  --list-devices     print the usable devices and exit\n"
            "  --loader-timeout   loader reply timeout, ms (default %d)\n"
            "  --max-msg-mb N     the compositor's message limit, MiB: a larger "
            "framelet is\n                     an ERROR, not sent (default %d)\n"
            "  --test-delay-ms N  tests only: every frame's render lasts N ms longer\n",
            prog, rtp_ctx_kind(), RTP_RAYCASTER_LOADER_TIMEOUT_MS, RTP_RAYCASTER_MSG_MB_DEFAULT);
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"rank", required_argument, 0, 'r'},
        {"loader", required_argument, 0, 'l'},
        {"framereq", required_argument, 0, 'f'},
        {"framelet", required_argument, 0, 'o'},
        {"ctl", required_argument, 0, 'c'},
        {"gpu", required_argument, 0, 'g'},
        {"list-devices", no_argument, 0, 'L'},
        {"no-shm", no_argument, 0, 'S'},
        {"loader-timeout", required_argument, 0, 't'},
        {"max-msg-mb", required_argument, 0, 'm'},
        {"test-delay-ms", required_argument, 0, 'D'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    struct rtp_raycaster_desc d;
    bool have_rank = false, list = false;
    uint32_t v;
    int c;

    memset(&d, 0, sizeof d);
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'r':
            if (rtp_parse_u32(optarg, 0, UINT32_MAX, &d.rank)) {
                fprintf(stderr, "%s: --rank: '%s' is not a rank\n", argv[0], optarg);
                return 2;
            }
            have_rank = true;
            break;
        case 'l':
            d.loader = optarg;
            break;
        case 'f':
            d.framereq = optarg;
            break;
        case 'o':
            d.framelet = optarg;
            break;
        case 'c':
            d.ctl = optarg;
            break;
        case 'g':
            if (rtp_parse_u32(optarg, 0, 1024, &v)) {
                fprintf(stderr, "%s: --gpu: '%s' is not a device index\n", argv[0], optarg);
                return 2;
            }
            d.ctx.gpu = (int)v;
            d.ctx.gpu_given = true;
            break;
        case 'L':
            list = true;
            break;
        case 'S':
            d.no_shm = true;
            break;
        case 't':
            if (rtp_parse_u32(optarg, 1, 600000, &v)) {
                fprintf(stderr,
                        "%s: --loader-timeout: '%s' not in 1..600000 "
                        "ms\n",
                        argv[0], optarg);
                return 2;
            }
            d.loader_timeout_ms = (int)v;
            break;
        case 'm':
            if (rtp_parse_u32(optarg, 1, RTP_RAYCASTER_MSG_MB_MAX, &d.max_msg_mb)) {
                fprintf(stderr, "%s: --max-msg-mb: '%s' not in 1..%d MiB\n", argv[0], optarg,
                        RTP_RAYCASTER_MSG_MB_MAX);
                return 2;
            }
            break;
        case 'D':
            if (rtp_parse_u32(optarg, 0, 600000, &d.test_delay_ms)) {
                fprintf(stderr, "%s: --test-delay-ms: '%s' not in 0..600000 ms\n", argv[0], optarg);
                return 2;
            }
            break;
        case 'h':
            usage(stdout, argv[0]);
            return 0;
        default:
            usage(stderr, argv[0]);
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "%s: unexpected argument '%s'\n", argv[0], argv[optind]);
        return 2;
    }
    if (list) {
        struct rtp_diag diag = {{0}};
        if (rtp_ctx_list_devices(stdout, &diag)) {
            fprintf(stderr, "%s: %s\n", argv[0], diag.msg);
            return 1;
        }
        return 0;
    }
    if (!have_rank || !d.loader || !d.framereq || !d.framelet || !d.ctl) {
        fprintf(stderr, "%s: missing %s\n", argv[0],
                !have_rank    ? "--rank"
                : !d.loader   ? "--loader"
                : !d.framereq ? "--framereq"
                : !d.framelet ? "--framelet"
                              : "--ctl");
        usage(stderr, argv[0]);
        return 2;
    }
    struct rtp_diag diag = {{0}};
    if (rtp_raycaster_run(&d, &diag)) {
        fprintf(stderr, "rtp-raycaster %u: %s\n", d.rank, diag.msg);
        return 1;
    }
    return 0;
}
