/* tests/bench/loader_brick: times BRICK_REQ round trips against a running
 * rtp-loader and prints "brick_ms MEDIAN MIN bytes BYTES".
 * usage: loader-bench-brick EP shm|inline SIZE COUNT */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/net.h"

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv)
{
    if (argc != 5)
        return 2;
    bool shm = strcmp(argv[2], "shm") == 0;
    uint32_t s = (uint32_t)atoi(argv[3]);
    int count = atoi(argv[4]);
    if (count < 1 || count > 1000 || s < 1)
        return 2;
    struct rtp_diag d;
    void *ctx = zmq_ctx_new();
    void *req = rtp_net_socket(ctx, ZMQ_REQ, argv[1], false, NULL, &d);
    if (!req) {
        fprintf(stderr, "loader-bench-brick: %s\n", d.msg);
        return 1;
    }
    struct rtp_buf buf = {0};
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    static struct rtp_msg q, a;
    q.type = RTP_MSG_BRICK_REQ;
    q.u.brick_req.size[0] = q.u.brick_req.size[1] = q.u.brick_req.size[2] = s;
    q.u.brick_req.xfer = shm ? RTP_XFER_SHM : RTP_XFER_INLINE;
    double *ms = calloc((size_t)count, sizeof *ms);
    size_t bytes = 0;
    int rc = 0;
    for (int i = 0; i <= count && rc == 0; i++) {
        q.u.brick_req.req_id = (uint32_t)i;
        uint64_t t0 = rtp_now_us();
        rc = rtp_net_send(req, &q, &buf, 0, &d);
        if (!rc)
            rc = rtp_net_recv(req, &zm, &a, 10000, &d);
        uint64_t t1 = rtp_now_us();
        if (!rc && a.type != RTP_MSG_BRICK) {
            fprintf(stderr, "loader-bench-brick: reply %s: %s\n", rtp_msg_type_name(a.type),
                    a.type == RTP_MSG_ERROR ? a.u.error.text : "");
            rc = 1;
        }
        bytes = zmq_msg_size(&zm);
        if (i > 0) /* the first round trip connects */
            ms[i - 1] = (double)(t1 - t0) / 1000.0;
    }
    if (rc) {
        fprintf(stderr, "loader-bench-brick: %s\n", d.msg);
    } else {
        qsort(ms, (size_t)count, sizeof *ms, cmp);
        printf("brick_ms %.3f %.3f bytes %zu\n", ms[count / 2], ms[0], bytes);
    }
    free(ms);
    zmq_msg_close(&zm);
    rtp_net_close(&req);
    rtp_buf_free(&buf);
    zmq_ctx_term(ctx);
    return rc ? 1 : 0;
}
