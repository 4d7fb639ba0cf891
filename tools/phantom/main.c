/* rtp-phantom: command line of the synthetic-volume writer; parses flags
 * into a struct rtp_phantom_tool_desc and runs it. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tools/phantom/phantom_tool.h"

static void usage(FILE *f)
{
    fputs("usage: rtp-phantom --kind KIND --out FILE [options]\n"
          "Writes a deterministic synthetic volume.\n"
          "  --kind head|sphere|torus|shells|ml   what to generate\n"
          "  --out FILE        .dat (seed raw, u8/u16), .raw, .nrrd, .nhdr,\n"
          "                    .nii, .nii.gz, .mha, .mhd (MetaImage); written\n"
          "                    atomically; DIR/ (a\n"
          "                    trailing slash): a DICOM series, one file per\n"
          "                    slice; .dcm: one multi-frame DICOM file\n"
          "  --sizes XxYxZ     voxels (default 64x64x64, head 256x256x128)\n"
          "  --type T          u8|u16|i16|f32 (default u16)\n"
          "  --spacing X,Y,Z   world units per voxel (default 1,1,1)\n"
          "  --range LO,HI     values mapped onto [0, type max] (default 0,1;\n"
          "                    head: CT values as they are in u16/i16,\n"
          "                    0,4095 in u8)\n"
          "  --gzip            gzip encoding (.nrrd, .nhdr); zlib, CompressedData\n"
          "                    = True (.mha, .mhd)\n"
          "  --list            .mhd: one file per z-slice (ElementDataFile = LIST)\n"
          "  --radius R        sphere / torus ring / shells outer radius\n"
          "  --tube R          torus tube radius\n"
          "  --shells N        number of shells (1..8)\n"
          "  --period P        shell period (world units)\n"
          "  --edge W          width of the tanh edge (world units)\n"
          "  --threads N       generating threads, 1..64 (default: the online\n"
          "                    CPUs); any size streams by slabs of 16 MiB\n"
          "  --dicom-syntax S  DICOM transfer syntax: raw (default), rle,\n"
          "                    jpeg-lossless, jpegls, j2k\n"
          "  --dicom-prefix P  DICOM slice files P0000.dcm ... (default IM)\n"
          "  --dicom-reverse   InstanceNumber counts down as z goes up\n"
          "  --dicom-tilt DEG  gantry tilt: slices shift along y\n"
          "  --dicom-rotate DEG  rows and columns turned about z\n"
          "  --dicom-rgb       u8 as RGB (three equal samples)\n"
          "  --dicom-description D  SeriesDescription\n"
          "  --dicom-series UID  SeriesInstanceUID (default: a new one)\n"
          "  --dicom-rescale S,I i16: store signed round((v-I)/S) with\n"
          "                    RescaleSlope S, RescaleIntercept I\n"
          "  --dicom-bits12    with --dicom-rescale: BitsStored 12, junk in\n"
          "                    the 4 high bits\n"
          "  --quiet           no summary line\n"
          "  --help            this text\n"
          "Head values: air 0, skin 1100, bone 2400, brain 1040, CSF 1010,\n"
          "eyes 1020; isovalues skin 550, skull 1750. Other kinds: [0,1],\n"
          "iso 0.5. See docs/TESTDATA.md.\n",
          f);
}

/* Parses "X,Y,Z" doubles. */
static bool parse_d3(const char *s, double out[3])
{
    char *end;
    for (int a = 0; a < 3; a++) {
        out[a] = strtod(s, &end);
        if (end == s || !isfinite(out[a]))
            return false;
        if (a < 2) {
            if (*end != ',')
                return false;
            s = end + 1;
        }
    }
    return *end == '\0';
}

static bool parse_d(const char *s, double *out)
{
    char *end;
    *out = strtod(s, &end);
    return end != s && *end == '\0' && isfinite(*out);
}

int main(int argc, char **argv)
{
    enum {
        O_KIND = 1,
        O_SIZES,
        O_TYPE,
        O_SPACING,
        O_OUT,
        O_GZIP,
        O_RANGE,
        O_RADIUS,
        O_TUBE,
        O_SHELLS,
        O_PERIOD,
        O_EDGE,
        O_QUIET,
        O_THREADS,
        O_LIST,
        O_DSYNTAX,
        O_DPREFIX,
        O_DREVERSE,
        O_DTILT,
        O_DDESC,
        O_DSERIES,
        O_DRESCALE,
        O_DBITS12,
        O_DROTATE,
        O_DRGB,
        O_HELP
    };
    static const struct option opts[] = {
        {"kind", required_argument, NULL, O_KIND},
        {"sizes", required_argument, NULL, O_SIZES},
        {"type", required_argument, NULL, O_TYPE},
        {"spacing", required_argument, NULL, O_SPACING},
        {"out", required_argument, NULL, O_OUT},
        {"gzip", no_argument, NULL, O_GZIP},
        {"range", required_argument, NULL, O_RANGE},
        {"radius", required_argument, NULL, O_RADIUS},
        {"tube", required_argument, NULL, O_TUBE},
        {"shells", required_argument, NULL, O_SHELLS},
        {"period", required_argument, NULL, O_PERIOD},
        {"edge", required_argument, NULL, O_EDGE},
        {"quiet", no_argument, NULL, O_QUIET},
        {"threads", required_argument, NULL, O_THREADS},
        {"list", no_argument, NULL, O_LIST},
        {"dicom-syntax", required_argument, NULL, O_DSYNTAX},
        {"dicom-prefix", required_argument, NULL, O_DPREFIX},
        {"dicom-reverse", no_argument, NULL, O_DREVERSE},
        {"dicom-tilt", required_argument, NULL, O_DTILT},
        {"dicom-description", required_argument, NULL, O_DDESC},
        {"dicom-series", required_argument, NULL, O_DSERIES},
        {"dicom-rescale", required_argument, NULL, O_DRESCALE},
        {"dicom-bits12", no_argument, NULL, O_DBITS12},
        {"dicom-rotate", required_argument, NULL, O_DROTATE},
        {"dicom-rgb", no_argument, NULL, O_DRGB},
        {"help", no_argument, NULL, O_HELP},
        {NULL, 0, NULL, 0},
    };
    struct rtp_phantom_tool_desc d;
    memset(&d, 0, sizeof d);
    const char *bad = NULL, *badval = NULL, *want = NULL;
    int c;
    opterr = 0;
    while (!bad && (c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        double r[3], x;
        switch (c) {
        case O_KIND:
            d.phantom.kind = rtp_phantom_kind_parse(optarg);
            if (!d.phantom.kind)
                bad = "--kind", want = "head, sphere, torus, shells or ml";
            break;
        case O_SIZES:
            if (rtp_parse_dims3(optarg, d.phantom.sizes) < 0)
                bad = "--sizes", want = "XxYxZ, each > 0";
            break;
        case O_TYPE:
            d.type = rtp_voxel_parse(optarg);
            if (d.type != RTP_VOXEL_U8 && d.type != RTP_VOXEL_U16 && d.type != RTP_VOXEL_I16 &&
                d.type != RTP_VOXEL_F32)
                bad = "--type", want = "u8, u16, i16 or f32";
            break;
        case O_SPACING:
            if (!parse_d3(optarg, r) || !(r[0] > 0 && r[1] > 0 && r[2] > 0))
                bad = "--spacing", want = "X,Y,Z, each > 0";
            else
                memcpy(d.phantom.spacing, r, sizeof r);
            break;
        case O_OUT:
            d.out = optarg;
            break;
        case O_GZIP:
            d.gzip = true;
            break;
        case O_LIST:
            d.list = true;
            break;
        case O_RANGE: {
            double lohi[3] = {0, 0, 0};
            char buf[256];
            snprintf(buf, sizeof buf, "%s,0", optarg);
            if (!parse_d3(buf, lohi) || !(lohi[1] > lohi[0])) {
                bad = "--range", want = "LO,HI with LO < HI";
            } else {
                d.have_range = true;
                d.range[0] = lohi[0];
                d.range[1] = lohi[1];
            }
            break;
        }
        case O_RADIUS:
        case O_TUBE:
        case O_PERIOD:
        case O_EDGE:
            if (!parse_d(optarg, &x) || !(x > 0)) {
                bad = c == O_RADIUS   ? "--radius"
                      : c == O_TUBE   ? "--tube"
                      : c == O_PERIOD ? "--period"
                                      : "--edge";
                want = "a number > 0";
            } else if (c == O_RADIUS) {
                d.phantom.radius = x;
            } else if (c == O_TUBE) {
                d.phantom.tube = x;
            } else if (c == O_PERIOD) {
                d.phantom.period = x;
            } else {
                d.phantom.edge = x;
            }
            break;
        case O_SHELLS:
            if (!parse_d(optarg, &x) || x < 1 || x > RTP_PHANTOM_SHELLS_MAX || x != floor(x))
                bad = "--shells", want = "an integer in 1..8";
            else
                d.phantom.nshells = (uint32_t)x;
            break;
        case O_QUIET:
            d.quiet = true;
            break;
        case O_THREADS:
            if (!parse_d(optarg, &x) || x < 1 || x > RTP_PHANTOM_THREADS_MAX || x != floor(x))
                bad = "--threads", want = "an integer in 1..64";
            else
                d.threads = (unsigned)x;
            break;
        case O_DSYNTAX:
            d.dicom.syntax = rtp_dicom_syntax_parse(optarg);
            if (d.dicom.syntax == RTP_DICOM_SYNTAX_COUNT)
                bad = "--dicom-syntax", want = "raw, rle, jpeg-lossless, jpegls or j2k";
            break;
        case O_DPREFIX:
            if (!*optarg || strchr(optarg, '/'))
                bad = "--dicom-prefix", want = "a file name prefix without '/'";
            d.dicom.prefix = optarg;
            break;
        case O_DREVERSE:
            d.dicom.reverse_numbers = true;
            break;
        case O_DTILT:
            if (!parse_d(optarg, &x) || !(fabs(x) < 60))
                bad = "--dicom-tilt", want = "degrees, -60 < DEG < 60";
            d.dicom.tilt_deg = x;
            break;
        case O_DDESC:
            d.dicom.description = optarg;
            break;
        case O_DRESCALE: {
            double si[3] = {0, 0, 0};
            char buf[256];
            snprintf(buf, sizeof buf, "%s,0", optarg);
            if (!parse_d3(buf, si) || si[0] == 0) {
                bad = "--dicom-rescale", want = "SLOPE,INTERCEPT with SLOPE != 0";
            } else {
                d.dicom.slope = si[0];
                d.dicom.inter = si[1];
            }
            break;
        }
        case O_DROTATE:
            if (!parse_d(optarg, &x))
                bad = "--dicom-rotate", want = "degrees";
            d.dicom.rotate_deg = x;
            break;
        case O_DRGB:
            d.dicom.rgb = true;
            break;
        case O_DBITS12:
            d.dicom.bits_stored = 12;
            break;
        case O_DSERIES:
            if (!*optarg || strlen(optarg) > 64 || strspn(optarg, "0123456789.") != strlen(optarg))
                bad = "--dicom-series", want = "a UID: digits and dots, at most 64";
            d.dicom.series_uid = optarg;
            break;
        case O_HELP:
            usage(stdout);
            return 0;
        default:
            fprintf(stderr,
                    "rtp-phantom: unknown or incomplete option '%s' "
                    "(see --help)\n",
                    argv[optind - 1]);
            return 2;
        }
        if (bad)
            badval = optarg;
    }
    if (bad) {
        fprintf(stderr, "rtp-phantom: %s '%s': want %s\n", bad, badval, want);
        return 2;
    }
    if (optind < argc) {
        fprintf(stderr, "rtp-phantom: unexpected argument '%s' (see --help)\n", argv[optind]);
        return 2;
    }
    if (!d.phantom.kind) {
        fprintf(stderr, "rtp-phantom: --kind is required (see --help)\n");
        return 2;
    }
    if (!d.out) {
        fprintf(stderr, "rtp-phantom: --out is required (see --help)\n");
        return 2;
    }
    struct rtp_diag diag = {{0}};
    int rc = rtp_phantom_tool_run(&d, &diag);
    if (rc < 0) {
        fprintf(stderr, "rtp-phantom: %s (%s)\n", diag.msg, rtp_strerror(rc));
        return 1;
    }
    return 0;
}
