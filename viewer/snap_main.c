/* rtp-snap: command line. Parses the flags into a struct rtp_snap_desc and
 * runs the orbit; see snap.h. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/net.h"
#include "proto/proto.h"
#include "viewer/snap.h"

static void usage(FILE *f)
{
    fputs("usage: rtp-snap --pub EP --frame-ep EP --ctl EP --loader EP [options]\n"
          "  --out DIR            write frame-NNNN.png/.pfm and stats.tsv here\n"
          "  --frames N           orbit of N frames about the centre (default 1)\n"
          "  --eye X,Y,Z          first eye position (world units)\n"
          "  --center X,Y,Z       orbit centre (default: the region's centre)\n"
          "  --up X,Y,Z           up vector and orbit axis (default 0,0,1)\n"
          "  --fov DEG            vertical field of view (default 45)\n"
          "  --iso VALUE          isovalue in the data's units (default: Otsu's\n"
          "                       threshold of the loader's histogram)\n"
          "  --nth N              show the N-th intersection (default 1)\n"
          "  --shade MODE         phong normals depth curv-mean curv-gauss curv-2d\n"
          "                       curvature-raw (default phong)\n"
          "  --filter F           cubic|trilinear (default cubic)\n"
          "  --step S             march step in voxels (default 0.5)\n"
          "  --size WxH           image size (default 512x512)\n"
          "  --region X,Y,Z,W,H,D displayed region origin and size in voxels\n"
          "                       (default: origin 0, the loader's expected sizes)\n"
          "  --decomp screen|object  (default screen)\n"
          "  --raycasters N       raycaster ranks 0..N-1 (default 1)\n"
          "  --in-flight N        FRAME_REQs outstanding at most (default 1; 2 hides\n"
          "                       transfer and compositing behind the next render;\n"
          "                       the first frame goes alone; raycasters keep only\n"
          "                       the newest FRAME_REQ, so more would skip frames)\n"
          "  --deadline-ms MS     compositor deadline (default adaptive)\n"
          "  --timeout-ms MS      handshake / frame silence limit (default 30000)\n"
          "  --pub EP             PUB bind: FRAME_REQ to raycasters, compositor\n"
          "  --frame-ep EP        PULL bind: FRAMEs from the compositor\n"
          "  --ctl EP             PULL bind: HELLO/HEARTBEAT/BYE from every stage\n"
          "  --loader EP          REQ connect: the loader\n"
          "  --no-files           write nothing, print the summary only\n"
          "  --no-images          write stats.tsv only (with --out)\n"
          "  -v, --verbose        a line per frame\n",
          f);
}

static int bad(const char *flag, const char *val, const char *want)
{
    fprintf(stderr, "rtp-snap: %s %s: want %s\n", flag, val, want);
    return 2;
}

int main(int argc, char **argv)
{
    enum {
        O_OUT = 256,
        O_FRAMES,
        O_EYE,
        O_CENTER,
        O_UP,
        O_FOV,
        O_ISO,
        O_NTH,
        O_SHADE,
        O_FILTER,
        O_STEP,
        O_SIZE,
        O_DECOMP,
        O_RC,
        O_PUB,
        O_FEP,
        O_CTL,
        O_LOADER,
        O_TIMEOUT,
        O_DEADLINE,
        O_INFLIGHT,
        O_REGION,
        O_NOFILES,
        O_NOIMAGES
    };
    static const struct option opts[] = {
        {"out", required_argument, NULL, O_OUT},
        {"frames", required_argument, NULL, O_FRAMES},
        {"eye", required_argument, NULL, O_EYE},
        {"center", required_argument, NULL, O_CENTER},
        {"up", required_argument, NULL, O_UP},
        {"fov", required_argument, NULL, O_FOV},
        {"iso", required_argument, NULL, O_ISO},
        {"nth", required_argument, NULL, O_NTH},
        {"shade", required_argument, NULL, O_SHADE},
        {"filter", required_argument, NULL, O_FILTER},
        {"step", required_argument, NULL, O_STEP},
        {"size", required_argument, NULL, O_SIZE},
        {"decomp", required_argument, NULL, O_DECOMP},
        {"raycasters", required_argument, NULL, O_RC},
        {"pub", required_argument, NULL, O_PUB},
        {"frame-ep", required_argument, NULL, O_FEP},
        {"ctl", required_argument, NULL, O_CTL},
        {"loader", required_argument, NULL, O_LOADER},
        {"timeout-ms", required_argument, NULL, O_TIMEOUT},
        {"deadline-ms", required_argument, NULL, O_DEADLINE},
        {"in-flight", required_argument, NULL, O_INFLIGHT},
        {"region", required_argument, NULL, O_REGION},
        {"no-files", no_argument, NULL, O_NOFILES},
        {"no-images", no_argument, NULL, O_NOIMAGES},
        {"verbose", no_argument, NULL, 'v'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    struct rtp_snap_desc d;
    memset(&d, 0, sizeof d);
    int c;
    char *end;
    uint32_t u;
    uint32_t dims[2];
    int li;
    char flag[40];
    while ((li = -1, c = getopt_long(argc, argv, "vh", opts, &li)) != -1) {
        /* the option's own name: with "--frames 0" argv[optind - 1] is the
         * value */
        snprintf(flag, sizeof flag, "--%s", li >= 0 ? opts[li].name : "?");
        switch (c) {
        case O_OUT:
            d.out_dir = optarg;
            break;
        case O_FRAMES:
            if (rtp_parse_u32(optarg, 1, 100000, &d.frames))
                return bad(flag, optarg, "1..100000");
            break;
        case O_EYE:
            if (rtp_parse_vec3(optarg, d.eye))
                return bad(flag, optarg, "X,Y,Z");
            d.have_eye = true;
            break;
        case O_CENTER:
            if (rtp_parse_vec3(optarg, d.center))
                return bad(flag, optarg, "X,Y,Z");
            d.have_center = true;
            break;
        case O_UP:
            if (rtp_parse_vec3(optarg, d.up) || (d.up[0] == 0 && d.up[1] == 0 && d.up[2] == 0))
                return bad(flag, optarg, "X,Y,Z not all 0");
            d.have_up = true;
            break;
        case O_FOV:
            d.fov_deg = strtof(optarg, &end);
            if (*end || !(d.fov_deg > 0 && d.fov_deg < 180))
                return bad(flag, optarg, "degrees in (0, 180)");
            break;
        case O_ISO:
            d.iso = strtof(optarg, &end);
            if (*end || end == optarg || d.iso != d.iso)
                return bad(flag, optarg, "a number");
            d.have_iso = true;
            break;
        case O_NTH:
            if (rtp_parse_u32(optarg, 1, RTP_HITS_MAX, &d.nth))
                return bad(flag, optarg, "1..8");
            break;
        case O_SHADE: {
            char buf[64];
            d.shade = rtp_shade_parse(optarg);
            if (!d.shade && strncmp(optarg, "curvature-", 10) == 0) {
                snprintf(buf, sizeof buf, "curv-%s", optarg + 10);
                d.shade = rtp_shade_parse(buf);
            }
            if (!d.shade)
                return bad(flag, optarg,
                           "phong|normals|depth|curv-mean|curv-gauss|"
                           "curv-2d|curvature-raw");
            break;
        }
        case O_FILTER:
            d.filter = rtp_filter_parse(optarg);
            if (!d.filter)
                return bad(flag, optarg, "cubic|trilinear");
            break;
        case O_STEP:
            d.step = strtof(optarg, &end);
            if (*end || !(d.step > 0 && d.step <= 8))
                return bad(flag, optarg, "voxels in (0, 8]");
            break;
        case O_SIZE:
            if (rtp_parse_dims2(optarg, dims) || dims[0] > RTP_IMAGE_DIM_MAX ||
                dims[1] > RTP_IMAGE_DIM_MAX)
                return bad(flag, optarg, "WxH, each 1..8192");
            d.width = dims[0];
            d.height = dims[1];
            break;
        case O_DECOMP:
            d.decomp = rtp_decomp_parse(optarg);
            if (!d.decomp)
                return bad(flag, optarg, "screen|object");
            break;
        case O_RC:
            if (rtp_parse_u32(optarg, 1, RTP_ASSIGN_MAX, &d.drv.nraycasters))
                return bad(flag, optarg, "1..256");
            break;
        case O_PUB:
            d.drv.pub_ep = optarg;
            break;
        case O_FEP:
            d.drv.frames_ep = optarg;
            break;
        case O_CTL:
            d.drv.ctl_ep = optarg;
            break;
        case O_LOADER:
            d.drv.loader_ep = optarg;
            break;
        case O_TIMEOUT:
            if (rtp_parse_u32(optarg, 1, 3600000, &u))
                return bad(flag, optarg, "milliseconds 1..3600000");
            d.timeout_ms = (int)u;
            break;
        case O_DEADLINE:
            if (rtp_parse_u32(optarg, 1, 600000, &d.deadline_ms))
                return bad(flag, optarg, "milliseconds 1..600000");
            break;
        case O_INFLIGHT:
            if (rtp_parse_u32(optarg, 1, 16, &d.drv.max_in_flight))
                return bad(flag, optarg, "1..16");
            break;
        case O_REGION: {
            unsigned a[6];
            int k = 0;
            if (sscanf(optarg, "%u,%u,%u,%u,%u,%u%n", &a[0], &a[1], &a[2], &a[3], &a[4], &a[5],
                       &k) != 6 ||
                optarg[k] || !a[3] || !a[4] || !a[5])
                return bad(flag, optarg, "X,Y,Z,W,H,D (sizes > 0)");
            for (int i = 0; i < 3; i++) {
                d.region_origin[i] = a[i];
                d.region_size[i] = a[3 + i];
            }
            d.have_region = true;
            break;
        }
        case O_NOFILES:
            d.no_files = true;
            break;
        case O_NOIMAGES:
            d.no_images = true;
            break;
        case 'v':
            d.verbose = 1;
            d.drv.verbose = 1;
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
        fprintf(stderr, "rtp-snap: unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    if (!d.drv.pub_ep || !d.drv.frames_ep || !d.drv.ctl_ep || !d.drv.loader_ep) {
        fprintf(stderr, "rtp-snap: --pub, --frame-ep, --ctl and --loader are required\n");
        usage(stderr);
        return 2;
    }
    if (!d.out_dir && !d.no_files) {
        fprintf(stderr, "rtp-snap: --out DIR is required (or --no-files)\n");
        return 2;
    }
    if (!d.drv.max_in_flight)
        d.drv.max_in_flight = 1;
    rtp_net_install_signals();
    struct rtp_diag diag = {{0}};
    int rc = rtp_snap_run(&d, &diag);
    if (rc) {
        fprintf(stderr, "rtp-snap: %s\n", diag.msg[0] ? diag.msg : rtp_strerror(rc));
        return 1;
    }
    return 0;
}
