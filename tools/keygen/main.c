/* rtp-keygen: makes a CURVE key directory for an rtpara session (server
 * keypair, client keypairs, allowlist), used through RTP_CURVE_DIR.
 * Usage: rtp-keygen --dir DIR [--peers N] [--force] */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/curve.h"
#include "proto/proto.h"

struct rtp_keygen_desc {
    const char *dir;
    int peers; /* 0 means 1 */
    bool force;
};

static int rtp_keygen_run(const struct rtp_keygen_desc *d)
{
    struct rtp_diag diag = {{0}};
    int rc = rtp_curve_keygen(d->dir, d->peers > 0 ? d->peers : 1, d->force, &diag);
    if (rc)
        fprintf(stderr, "rtp-keygen: %s\n", diag.msg[0] ? diag.msg : rtp_strerror(rc));
    return rc;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: rtp-keygen --dir DIR [--peers N] [--force]\n"
               "  --dir DIR    key directory to create (mode 0700)\n"
               "  --peers N    client keypairs client-0 .. client-(N-1), all allowlisted "
               "(default 1)\n"
               "  --force      replace the keys of an existing directory\n"
               "Then run every stage with RTP_CURVE_DIR=DIR (and RTP_CURVE_CLIENT=i).\n");
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"dir", required_argument, NULL, 'd'},
        {"peers", required_argument, NULL, 'n'},
        {"force", no_argument, NULL, 'f'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    struct rtp_keygen_desc d = {0};
    int c;
    while ((c = getopt_long(argc, argv, "d:n:fh", opts, NULL)) != -1) {
        switch (c) {
        case 'd':
            d.dir = optarg;
            break;
        case 'n': {
            uint32_t n;
            if (rtp_parse_u32(optarg, 1, INT32_MAX, &n)) {
                fprintf(stderr, "rtp-keygen: --peers '%s': need a count >= 1\n", optarg);
                return 2;
            }
            d.peers = (int)n;
            break;
        }
        case 'f':
            d.force = true;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (!d.dir || optind != argc) {
        fprintf(stderr, "rtp-keygen: %s\n",
                !d.dir ? "--dir DIR is required" : "unexpected argument");
        usage(stderr);
        return 2;
    }
    return rtp_keygen_run(&d) ? 1 : 0;
}
