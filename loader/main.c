/* rtp-loader: reads a volume file once, keeps it in shared memory and
 * serves VOLUME_INFO and bricks over ZeroMQ. This file only parses the
 * command line into a struct rtp_loader_desc; loader.c does the work. */
#include <float.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "loader/loader.h"

static void usage(FILE *f)
{
    fputs("usage: rtp-loader [options] FILE\n"
          "       rtp-loader --info [read options] FILE\n"
          "Reads a volume (seed raw, plain raw, NRRD, NIfTI-1/2, MetaImage, DICOM)\n"
          "into a shared-memory segment and serves VOLUME_INFO and BRICK requests.\n"
          "FILE may be a folder of DICOM slices (or one file of the series).\n"
          "\n"
          "Reading:\n"
          "  --format F          auto (default), seed, raw, nrrd, nifti, meta, dicom\n"
          "  --series UID        DICOM: the SeriesInstanceUID to read when the\n"
          "                      folder holds several\n"
          "  --signed            seed raw: voxels are signed (i8 / i16)\n"
          "  --raw-sizes XxYxZ   plain raw: sizes (implies --format raw)\n"
          "  --type T            plain raw: u8, i8, u16, i16, f32\n"
          "  --endian E          plain raw: little (default) or big\n"
          "  --skip BYTES        plain raw: header bytes before the voxels\n"
          "  --spacing X,Y,Z     voxel spacing (overrides the file's)\n"
          "Serving:\n"
          "  -q, --quantize B    true (default): serve 8 bits; false: keep\n"
          "                      precision (u8->u8, i8->u8+128, u16->u16,\n"
          "                      i16->u16+32768, f32->f32)\n"
          "  --window LO,HI      quantize [LO,HI] (data units), not the range\n"
          "  --smooth SIGMA      Gaussian of SIGMA world units (per axis\n"
          "                      SIGMA/spacing voxels) applied once before\n"
          "                      serving; 0: off (default)\n"
          "  --smooth-threads N  its threads, 1..64 (default: the CPUs)\n"
          "  -s, --sizes XxYxZ   expected (displayed) sizes, clamped to the\n"
          "                      volume's\n"
          "  --session NAME      shared memory /rtpara-<uid>-NAME (default:\n"
          "                      the pid)\n"
          "  --bind EP           REP endpoint (ipc://PATH or tcp://HOST:PORT)\n"
          "  --ctl EP            PUSH HELLO/HEARTBEAT/BYE to the driver's EP\n"
          "Other:\n"
          "  --info              print key: value lines about FILE and exit\n"
          "  --load-only         load and convert, print load_ms, exit\n"
          "  --progress B        progress bar: auto (default: when stderr is a\n"
          "                      terminal), true or false\n"
          "  --test-delay-ms MS  tests only: the load takes MS ms longer (after\n"
          "                      mapping the input, before converting it)\n"
          "  -h, --help          this text\n",
          f);
}

enum {
    OPT_FORMAT = 1000,
    OPT_SIGNED,
    OPT_RAW_SIZES,
    OPT_TYPE,
    OPT_ENDIAN,
    OPT_SKIP,
    OPT_SPACING,
    OPT_WINDOW,
    OPT_SESSION,
    OPT_BIND,
    OPT_CTL,
    OPT_INFO,
    OPT_LOAD_ONLY,
    OPT_PROGRESS,
    OPT_TEST_DELAY,
    OPT_SMOOTH,
    OPT_SMOOTH_THREADS,
    OPT_SERIES
};

static int bad(const char *flag, const char *value, const char *want)
{
    fprintf(stderr, "rtp-loader: %s '%s': want %s (see --help)\n", flag, value, want);
    return 2;
}

int main(int argc, char **argv)
{
    static const struct option longs[] = {
        {"format", required_argument, NULL, OPT_FORMAT},
        {"signed", no_argument, NULL, OPT_SIGNED},
        {"raw-sizes", required_argument, NULL, OPT_RAW_SIZES},
        {"type", required_argument, NULL, OPT_TYPE},
        {"endian", required_argument, NULL, OPT_ENDIAN},
        {"skip", required_argument, NULL, OPT_SKIP},
        {"spacing", required_argument, NULL, OPT_SPACING},
        {"quantize", required_argument, NULL, 'q'},
        {"window", required_argument, NULL, OPT_WINDOW},
        {"sizes", required_argument, NULL, 's'},
        {"session", required_argument, NULL, OPT_SESSION},
        {"bind", required_argument, NULL, OPT_BIND},
        {"ctl", required_argument, NULL, OPT_CTL},
        {"info", no_argument, NULL, OPT_INFO},
        {"load-only", no_argument, NULL, OPT_LOAD_ONLY},
        {"progress", required_argument, NULL, OPT_PROGRESS},
        {"test-delay-ms", required_argument, NULL, OPT_TEST_DELAY},
        {"smooth", required_argument, NULL, OPT_SMOOTH},
        {"smooth-threads", required_argument, NULL, OPT_SMOOTH_THREADS},
        {"series", required_argument, NULL, OPT_SERIES},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    struct rtp_loader_desc d = {0};
    bool q = true;
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":q:s:h", longs, NULL)) != -1) {
        char *end = NULL;
        switch (c) {
        case OPT_FORMAT:
            d.read.format = rtp_volume_format_parse(optarg);
            if (d.read.format == RTP_VOLUME_FORMAT_COUNT)
                return bad("--format", optarg, "auto, seed, raw, nrrd, nifti, meta, dicom");
            break;
        case OPT_SERIES:
            if (!*optarg || strlen(optarg) > 64 || strspn(optarg, "0123456789.") != strlen(optarg))
                return bad("--series", optarg, "a SeriesInstanceUID (digits and dots)");
            d.read.series = optarg;
            break;
        case OPT_SIGNED:
            d.read.is_signed = true;
            break;
        case OPT_RAW_SIZES:
            if (rtp_parse_dims3(optarg, d.read.raw_sizes) != 0)
                return bad("--raw-sizes", optarg, "XxYxZ, each > 0");
            if (d.read.format == RTP_VOLUME_FORMAT_UNKNOWN)
                d.read.format = RTP_VOLUME_FORMAT_RAW;
            break;
        case OPT_TYPE:
            d.read.raw_type = rtp_voxel_parse(optarg);
            if (rtp_voxel_size(d.read.raw_type) == 0)
                return bad("--type", optarg, "u8, i8, u16, i16 or f32");
            break;
        case OPT_ENDIAN:
            if (strcmp(optarg, "little") == 0)
                d.read.raw_big_endian = false;
            else if (strcmp(optarg, "big") == 0)
                d.read.raw_big_endian = true;
            else
                return bad("--endian", optarg, "little or big");
            break;
        case OPT_SKIP:
            d.read.raw_skip = strtoull(optarg, &end, 10);
            if (!*optarg || *end || optarg[0] == '-')
                return bad("--skip", optarg, "a byte count");
            break;
        case OPT_SPACING:
            if (rtp_parse_vec3(optarg, d.read.spacing) != 0 ||
                !(d.read.spacing[0] > 0 && d.read.spacing[1] > 0 && d.read.spacing[2] > 0))
                return bad("--spacing", optarg, "X,Y,Z, each > 0");
            break;
        case 'q':
            if (rtp_parse_bool(optarg, &q) != 0)
                return bad("-q", optarg, "true or false");
            d.serve.keep_type = !q;
            break;
        case OPT_WINDOW: {
            double lo, hi;
            char tail;
            /* floats: the viewer's isovalue lies in the window */
            if (sscanf(optarg, "%lf,%lf%c", &lo, &hi, &tail) != 2 || !(hi > lo) ||
                !(fabs(lo) <= FLT_MAX && fabs(hi) <= FLT_MAX && hi - lo <= FLT_MAX))
                return bad("--window", optarg, "LO,HI with LO < HI, floats");
            d.serve.window = true;
            d.serve.window_lo = lo;
            d.serve.window_hi = hi;
            break;
        }
        case 's':
            if (rtp_parse_dims3(optarg, d.expected) != 0)
                return bad("-s", optarg, "XxYxZ, each > 0");
            break;
        case OPT_SESSION:
            if (!rtp_shm_session_ok(optarg))
                return bad("--session", optarg, "1 to 40 characters of A-Z a-z 0-9 . _ -");
            d.session = optarg;
            break;
        case OPT_BIND:
            d.bind = optarg;
            break;
        case OPT_CTL:
            d.ctl = optarg;
            break;
        case OPT_INFO:
            d.info = true;
            break;
        case OPT_LOAD_ONLY:
            d.load_only = true;
            break;
        case OPT_PROGRESS: {
            bool b;
            if (strcmp(optarg, "auto") == 0)
                d.progress = 0;
            else if (rtp_parse_bool(optarg, &b) == 0)
                d.progress = b ? 1 : -1;
            else
                return bad("--progress", optarg, "auto, true or false");
            break;
        }
        case OPT_TEST_DELAY: {
            long v = strtol(optarg, &end, 10);
            if (!*optarg || *end || v < 0 || v > 3600000)
                return bad("--test-delay-ms", optarg, "0..3600000 ms");
            d.test_delay_ms = (int)v;
            break;
        }
        case OPT_SMOOTH:
            /* the upper bound (the volume's extent) is checked once it is read */
            d.smooth = strtod(optarg, &end);
            if (!*optarg || *end || !isfinite(d.smooth) || d.smooth < 0)
                return bad("--smooth", optarg, "SIGMA >= 0 in world units (0: off)");
            break;
        case OPT_SMOOTH_THREADS: {
            long v = strtol(optarg, &end, 10);
            if (!*optarg || *end || v < 1 || v > 64)
                return bad("--smooth-threads", optarg, "1..64");
            d.smooth_threads = (int)v;
            break;
        }
        case 'h':
            usage(stdout);
            return 0;
        case ':':
            fprintf(stderr, "rtp-loader: %s needs a value (see --help)\n", argv[optind - 1]);
            return 2;
        default:
            fprintf(stderr, "rtp-loader: unknown option '%s' (see --help)\n", argv[optind - 1]);
            return 2;
        }
    }
    if (optind != argc - 1) {
        fprintf(stderr,
                "rtp-loader: want exactly one volume FILE, got %d "
                "(see --help)\n",
                argc - optind);
        return 2;
    }
    d.path = argv[optind];
    if (d.read.format == RTP_VOLUME_FORMAT_RAW &&
        (d.read.raw_sizes[0] == 0 || rtp_voxel_size(d.read.raw_type) == 0)) {
        fprintf(stderr, "rtp-loader: --format raw needs --raw-sizes XxYxZ and --type\n");
        return 2;
    }
    if (!d.info && !d.load_only && !d.bind) {
        fprintf(stderr, "rtp-loader: give --bind EP (or --info, "
                        "--load-only); see --help\n");
        return 2;
    }
    struct rtp_diag diag = {{0}};
    int rc = rtp_loader_run(&d, &diag);
    if (rc == RTP_EINTR)
        fprintf(stderr, "rtp-loader: interrupted while loading\n");
    else if (rc)
        fprintf(stderr, "rtp-loader: %s\n", diag.msg);
    /* 2 for a bad flag found once the file is read (--smooth beyond the
     * volume's extent): the launcher does not restart what would fail again */
    return rc == 0 ? 0 : rc == RTP_EINVAL ? 2 : 1;
}
