/* test-net-curve: proto/curve over real ZeroMQ tcp loopback: key directories,
 * refusal of plain tcp, allowlisted / wrong-key / no-key clients, forged
 * bytes from a valid client, bad key files, and heartbeats noticing a
 * SIGSTOP'ed peer. Run with RTP_TMP set (make check sets it). */
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <zmq.h>

#include "proto/curve.h"
#include "proto/net.h"
#include "tests/tap.h"

static char tmp[512];
static char dir_a[600], dir_b[600];
static char errlog[600];
static int saved_stderr = -1;

static void capture_stderr(void)
{
    fflush(stderr);
    saved_stderr = dup(2);
    int fd = open(errlog, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    dup2(fd, 2);
    close(fd);
}

/* Restores stderr and returns what was written meanwhile (static buffer). */
static const char *release_stderr(void)
{
    static char text[8192];
    fflush(stderr);
    dup2(saved_stderr, 2);
    close(saved_stderr);
    FILE *f = fopen(errlog, "r");
    size_t n = f ? fread(text, 1, sizeof text - 1, f) : 0;
    text[n] = '\0';
    if (f)
        fclose(f);
    fputs(text, stderr); /* keep it in the test log */
    return text;
}

static void use_dir(const char *dir, const char *client)
{
    if (dir)
        setenv("RTP_CURVE_DIR", dir, 1);
    else
        unsetenv("RTP_CURVE_DIR");
    if (client)
        setenv("RTP_CURVE_CLIENT", client, 1);
    else
        unsetenv("RTP_CURVE_CLIENT");
}

static int mode_of(const char *dir, const char *name)
{
    char p[800];
    struct stat st;
    snprintf(p, sizeof p, "%s%s%s", dir, name ? "/" : "", name ? name : "");
    return stat(p, &st) == 0 ? (int)(st.st_mode & 07777) : -1;
}

static void copy_file(const char *from_dir, const char *to_dir, const char *name)
{
    char a[800], b[800], buf[256];
    snprintf(a, sizeof a, "%s/%s", from_dir, name);
    snprintf(b, sizeof b, "%s/%s", to_dir, name);
    FILE *f = fopen(a, "r");
    size_t n = f ? fread(buf, 1, sizeof buf, f) : 0;
    if (f)
        fclose(f);
    f = fopen(b, "w");
    if (f) {
        fwrite(buf, 1, n, f);
        fclose(f);
    }
    chmod(b, 0600);
}

static void write_text(const char *dir, const char *name, const char *text, mode_t mode)
{
    char p[800];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    FILE *f = fopen(p, "w");
    if (f) {
        fputs(text, f);
        fclose(f);
    }
    chmod(p, mode);
}

/* A raw socket of ctx, prepared by rtp_curve_apply and bound/connected. */
static void *open_sock(void *ctx, int type, const char *ep, bool bind, int *rc,
                       struct rtp_diag *diag)
{
    void *s = zmq_socket(ctx, type);
    int linger = 0, tmo = 2000;
    zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    zmq_setsockopt(s, ZMQ_SNDTIMEO, &tmo, sizeof tmo);
    memset(diag, 0, sizeof *diag);
    *rc = rtp_curve_apply(ctx, s, ep, bind, diag);
    if (*rc) {
        zmq_close(s);
        return NULL;
    }
    if ((bind ? zmq_bind(s, ep) : zmq_connect(s, ep)) != 0) {
        *rc = RTP_EZMQ;
        snprintf(diag->msg, sizeof diag->msg, "%s: %s", ep, zmq_strerror(errno));
        zmq_close(s);
        return NULL;
    }
    return s;
}

static void last_ep(void *s, char *out, size_t cap)
{
    size_t n = cap;
    zmq_getsockopt(s, ZMQ_LAST_ENDPOINT, out, &n);
}

/* Waits up to ms for one frame on s; returns its size or -1. */
static int recv_within(void *s, uint8_t *buf, size_t cap, int ms)
{
    zmq_pollitem_t it = {.socket = s, .events = ZMQ_POLLIN};
    if (zmq_poll(&it, 1, ms) <= 0)
        return -1;
    return zmq_recv(s, buf, cap, ZMQ_DONTWAIT);
}

static size_t encode_hello(uint8_t *buf, size_t cap, const char *text)
{
    struct rtp_msg m;
    size_t len = 0;
    rtp_net_hello(&m, RTP_MSG_HELLO, RTP_ROLE_TOOL, 7, text);
    struct rtp_diag d;
    if (rtp_msg_encode(&m, buf, cap, &len, &d) != 0)
        return 0;
    return len;
}

static void test_keygen(void)
{
    struct rtp_diag d = {{0}};
    tap_ok(rtp_curve_keygen(dir_a, 3, false, &d) == 0, "keygen makes %s (%s)", dir_a, d.msg);
    tap_ok(mode_of(dir_a, NULL) == 0700, "key directory is mode 0700 (%04o)",
           (unsigned)mode_of(dir_a, NULL));
    tap_ok(mode_of(dir_a, "server.key") == 0600 && mode_of(dir_a, "client-2.key") == 0600,
           "secret key files are mode 0600");
    char p[800];
    snprintf(p, sizeof p, "%s/allowlist", dir_a);
    FILE *f = fopen(p, "r");
    int keys = 0;
    char line[256];
    while (f && fgets(line, sizeof line, f))
        keys += line[0] != '#';
    if (f)
        fclose(f);
    tap_ok(keys == 3, "allowlist lists the 3 client keys (%d)", keys);
    tap_ok(rtp_curve_keygen(dir_a, 3, false, &d) == RTP_EEXIST && strstr(d.msg, dir_a),
           "keygen refuses to overwrite keys without force: %s", d.msg);
    tap_ok(rtp_curve_keygen(dir_b, 1, false, &d) == 0, "second session's key directory");
    /* session B's client knows A's server key: its handshake reaches ZAP */
    copy_file(dir_a, dir_b, "server.pub");
}

static void test_plain_refused(void *ctx)
{
    struct rtp_diag d;
    int rc;
    use_dir(NULL, NULL);
    unsetenv("RTP_INSECURE");
    void *s = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH && strstr(d.msg, "RTP_CURVE_DIR"),
           "plain tcp bind without CURVE refused, saying how to enable it: %s", d.msg);
    s = open_sock(ctx, ZMQ_PUSH, "tcp://127.0.0.1:5999", false, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH, "plain tcp connect without CURVE refused too");
    setenv("RTP_INSECURE", "1", 1);
    s = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(s != NULL, "RTP_INSECURE=1 allows plain tcp on 127.0.0.1 (%s)", d.msg);
    zmq_close(s);
    s = open_sock(ctx, ZMQ_PULL, "tcp://*:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH && strstr(d.msg, "loopback"),
           "RTP_INSECURE=1 still refuses tcp://*: %s", d.msg);
    s = open_sock(ctx, ZMQ_PULL, "tcp://10.77.0.1:5999", true, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH, "RTP_INSECURE=1 refuses a non-loopback address");
    unsetenv("RTP_INSECURE");
    void *raw = zmq_socket(ctx, ZMQ_PULL);
    int mech = -1;
    size_t sz = sizeof mech;
    rc = rtp_curve_apply(ctx, raw, "ipc:///tmp/x", true, &d);
    zmq_getsockopt(raw, ZMQ_MECHANISM, &mech, &sz);
    tap_ok(rc == 0 && mech == ZMQ_NULL, "ipc:// socket left with the NULL mechanism");
    rc = rtp_curve_apply(ctx, raw, "inproc://x", false, &d);
    tap_ok(rc == 0, "inproc:// left alone");
    zmq_close(raw);
    static const struct {
        const char *ep;
        bool lo;
    } cases[] = {
        {"tcp://127.0.0.1:1", true},
        {"tcp://127.9.8.7:1", true},
        {"tcp://localhost:1", true},
        {"tcp://[::1]:1", true},
        {"tcp://128.0.0.1:1", false},
        {"tcp://*:1", false},
        {"tcp://eth0:1", false},
        {"tcp://10.0.0.1;127.0.0.1:1", true},
        {"tcp://127.0.0.1;10.0.0.1:1", false},
        {"ipc://127.0.0.1:1", false},
    };
    bool all = true;
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        if (rtp_curve_is_loopback(cases[i].ep) != cases[i].lo) {
            all = false;
            printf("# loopback(%s) wrong\n", cases[i].ep);
        }
    tap_ok(all, "loopback classification of 10 endpoints");
}

static void test_bad_keys(void *ctx)
{
    struct rtp_diag d;
    int rc;
    char bad[700];
    snprintf(bad, sizeof bad, "%s/bad", tmp);
    rtp_curve_keygen(bad, 1, false, &d);
    use_dir(bad, NULL);

    chmod(bad, 0755);
    void *s = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH && strstr(d.msg, bad) && strstr(d.msg, "0755"),
           "key directory mode 0755 refused: %s", d.msg);
    chmod(bad, 0700);

    char key[800];
    snprintf(key, sizeof key, "%s/server.key", bad);
    chmod(key, 0644);
    s = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH && strstr(d.msg, key) && strstr(d.msg, "0644"),
           "world-readable server.key refused naming it: %s", d.msg);
    chmod(key, 0600);
    snprintf(key, sizeof key, "%s/client-0.key", bad);
    chmod(key, 0640);
    s = open_sock(ctx, ZMQ_PUSH, "tcp://127.0.0.1:5999", false, &rc, &d);
    tap_ok(!s && rc == RTP_EAUTH && strstr(d.msg, "client-0.key"),
           "group-readable client key refused: %s", d.msg);
    chmod(key, 0600);

    write_text(bad, "server.pub", "not a key\n", 0600);
    s = open_sock(ctx, ZMQ_PUSH, "tcp://127.0.0.1:5999", false, &rc, &d);
    tap_ok(!s && rc == RTP_EFORMAT && strstr(d.msg, "server.pub"), "malformed server.pub named: %s",
           d.msg);
    write_text(bad, "server.pub", "0000000000000000000000000000000000000000\n", 0600);
    s = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EFORMAT && strstr(d.msg, "does not match"),
           "server.pub not matching server.key refused: %s", d.msg);
    copy_file(dir_a, bad, "server.pub");
    copy_file(dir_a, bad, "server.key");

    use_dir(bad, "7");
    s = open_sock(ctx, ZMQ_PUSH, "tcp://127.0.0.1:5999", false, &rc, &d);
    tap_ok(!s && rc == RTP_EIO && strstr(d.msg, "client-7.pub"),
           "missing client key file named: %s", d.msg);
    use_dir(bad, "../x");
    s = open_sock(ctx, ZMQ_PUSH, "tcp://127.0.0.1:5999", false, &rc, &d);
    tap_ok(!s && rc == RTP_EINVAL, "RTP_CURVE_CLIENT with a path refused: %s", d.msg);

    /* a fresh context so that the ZAP handler loads this allowlist */
    void *ctx2 = zmq_ctx_new();
    use_dir(bad, NULL);
    write_text(bad, "allowlist", "# ok\nshort-key\n", 0600);
    s = open_sock(ctx2, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EFORMAT && strstr(d.msg, "allowlist:2"),
           "malformed allowlist line named: %s", d.msg);
    write_text(bad, "allowlist", "# nothing\n", 0600);
    s = open_sock(ctx2, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(!s && rc == RTP_EFORMAT && strstr(d.msg, "no client"), "empty allowlist refused: %s",
           d.msg);
    rtp_curve_shutdown(ctx2);
    zmq_ctx_term(ctx2);
    unsetenv("RTP_CURVE_CLIENT");
}

static void test_exchange(void *ctx)
{
    struct rtp_diag d;
    int rc;
    uint8_t buf[2048], msg[1024];
    char ep[256];
    use_dir(dir_a, NULL);
    void *srv = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    if (!tap_ok(srv != NULL, "CURVE server bound (%s)", d.msg))
        return;
    last_ep(srv, ep, sizeof ep);
    int mech = 0, is_server = 0;
    size_t sz = sizeof mech;
    zmq_getsockopt(srv, ZMQ_MECHANISM, &mech, &sz);
    sz = sizeof is_server;
    zmq_getsockopt(srv, ZMQ_CURVE_SERVER, &is_server, &sz);
    tap_ok(mech == ZMQ_CURVE && is_server, "binding socket is a CURVE server");

    void *cctx = zmq_ctx_new(); /* the clients stand for other processes */
    use_dir(dir_a, "1");
    void *good = open_sock(cctx, ZMQ_PUSH, ep, false, &rc, &d);
    tap_ok(good != NULL, "listed client connects (%s)", d.msg);
    size_t len = encode_hello(msg, sizeof msg, "listed");
    zmq_send(good, msg, len, 0);
    int n = recv_within(srv, buf, sizeof buf, 3000);
    struct rtp_msg m;
    tap_ok(n == (int)len && rtp_msg_decode(buf, (size_t)n, &m, &d) == 0 &&
               m.type == RTP_MSG_HELLO && strcmp(m.u.hello.text, "listed") == 0,
           "listed client's HELLO arrives over CURVE (%d bytes)", n);

    /* wrong key: session B's client key, knowing session A's server key */
    capture_stderr();
    unsigned before = rtp_curve_refused_count(ctx);
    use_dir(dir_b, "0");
    void *wrong = open_sock(cctx, ZMQ_PUSH, ep, false, &rc, &d);
    len = encode_hello(msg, sizeof msg, "wrong-key");
    int dontwait = ZMQ_DONTWAIT;
    zmq_send(wrong, msg, len, dontwait);
    n = recv_within(srv, buf, sizeof buf, 1200);
    unsigned after_wrong = rtp_curve_refused_count(ctx);

    /* no key at all */
    void *plain = zmq_socket(cctx, ZMQ_PUSH);
    int zero = 0;
    zmq_setsockopt(plain, ZMQ_LINGER, &zero, sizeof zero);
    zmq_connect(plain, ep);
    len = encode_hello(msg, sizeof msg, "no-key");
    zmq_send(plain, msg, len, ZMQ_DONTWAIT);
    int n2 = recv_within(srv, buf, sizeof buf, 1200);
    unsigned after_plain = rtp_curve_refused_count(ctx);
    const char *log = release_stderr();
    char wrong_pub[64] = "";
    char p[800];
    snprintf(p, sizeof p, "%s/client-0.pub", dir_b);
    FILE *f = fopen(p, "r");
    if (f) {
        if (!fgets(wrong_pub, 9, f))
            wrong_pub[0] = '\0';
        fclose(f);
    }
    tap_ok(wrong != NULL && n < 0, "wrong-key client delivers nothing within 1.2 s");
    tap_ok(after_wrong > before, "wrong-key client counted as refused (%u)", after_wrong);
    tap_ok(strstr(log, "refused peer 127.0.0.1") && wrong_pub[0] && strstr(log, wrong_pub),
           "wrong-key client logged with address and key prefix %s", wrong_pub);
    tap_ok(n2 < 0, "client without a key delivers nothing within 1.2 s");
    tap_ok(after_plain > after_wrong &&
               (strstr(log, "without a CURVE key") || strstr(log, "no CURVE key")),
           "client without a key logged (%u refusals)", after_plain);

    /* the listed client still works, and forged bytes from it do nothing */
    static const struct {
        const char *what;
        size_t cut;
        int flip;
    } forged[] = {
        {"bad magic", 0, 0},        {"bad version", 0, 4},  {"truncated", 9, -1},
        {"bad length field", 0, 8}, {"unknown type", 0, 6},
    };
    len = encode_hello(msg, sizeof msg, "listed");
    for (size_t i = 0; i < sizeof forged / sizeof forged[0]; i++) {
        uint8_t fb[1024] = {0};
        memcpy(fb, msg, len);
        size_t flen = forged[i].cut ? forged[i].cut : len;
        if (forged[i].flip >= 0)
            fb[forged[i].flip] ^= 0x5a;
        zmq_send(good, fb, flen, 0);
        n = recv_within(srv, buf, sizeof buf, 3000);
        memset(&d, 0, sizeof d);
        rc = n >= 0 ? rtp_msg_decode(buf, (size_t)n, &m, &d) : 1;
        tap_ok(n == (int)flen && rc < 0 && d.msg[0],
               "forged message (%s) from a listed key refused by the decoder: %s", forged[i].what,
               d.msg);
    }
    struct rtp_msg fr;
    memset(&fr, 0, sizeof fr);
    fr.type = RTP_MSG_FRAMELET;
    fr.u.framelet.frame_id = 3;
    fr.u.framelet.decomp = RTP_DECOMP_SCREEN;
    fr.u.framelet.nlayers = 1;
    fr.u.framelet.width = fr.u.framelet.height = 4;
    fr.u.framelet.w = fr.u.framelet.h = 4;
    uint8_t px[4 * 4 * 3] = {0};
    float depth[16] = {0};
    fr.u.framelet.bgr = px;
    fr.u.framelet.depth = (const uint8_t *)depth;
    size_t flen = 0;
    uint8_t fbuf[1024];
    rc = rtp_msg_encode(&fr, fbuf, sizeof fbuf, &flen, &d);
    uint8_t lie[1024];
    memcpy(lie, fbuf, flen);
    /* header 16, frame_id 8, rank 4, three u8, width, height: then x (LE) */
    lie[16 + 8 + 4 + 3 + 4 + 4 + 3] = 0xff; /* x = huge: tile outside the image */
    zmq_send(good, lie, flen, 0);
    n = recv_within(srv, buf, sizeof buf, 3000);
    int rc_lie = n >= 0 ? rtp_msg_decode(buf, (size_t)n, &m, &d) : 1;
    tap_ok(rc == 0 && n == (int)flen && rc_lie < 0,
           "framelet with a tile outside the image refused: %s", d.msg);
    zmq_send(good, msg, len, 0);
    n = recv_within(srv, buf, sizeof buf, 3000);
    tap_ok(n == (int)len && rtp_msg_decode(buf, (size_t)n, &m, &d) == 0,
           "listed client's next good message still decodes");

    zmq_close(good);
    zmq_close(wrong);
    zmq_close(plain);
    zmq_ctx_term(cctx);
    zmq_close(srv);
}

/* A context terminated without rtp_curve_shutdown must not hang, and a
 * later context (perhaps at the same address) still gets the allowlist. */
static void test_ctx_reuse(void)
{
    struct rtp_diag d;
    int rc;
    char ep[256];
    uint8_t buf[256], msg[256];
    use_dir(dir_a, NULL);
    for (int round = 0; round < 2; round++) {
        void *ctx = zmq_ctx_new();
        void *srv = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
        if (!srv) {
            tap_ok(false, "round %d: CURVE server bound (%s)", round, d.msg);
            zmq_ctx_term(ctx);
            return;
        }
        last_ep(srv, ep, sizeof ep);
        void *cctx = zmq_ctx_new();
        use_dir(dir_b, "0"); /* session B's key: not allowlisted */
        void *wrong = open_sock(cctx, ZMQ_PUSH, ep, false, &rc, &d);
        size_t len = encode_hello(msg, sizeof msg, "wrong");
        zmq_send(wrong, msg, len, ZMQ_DONTWAIT);
        int n = recv_within(srv, buf, sizeof buf, 800);
        tap_ok(n < 0 && rtp_curve_refused_count(ctx) > 0,
               "round %d: wrong key still refused by ZAP in a fresh context", round);
        zmq_close(wrong);
        zmq_ctx_term(cctx);
        use_dir(dir_a, NULL);
        zmq_close(srv);
        tap_ok(zmq_ctx_term(ctx) == 0, "round %d: zmq_ctx_term without rtp_curve_shutdown returns",
               round);
    }
}

/* rtp_net_ctx_term stops the context's ZAP handler, then terminates it, and
 * clears the pointer, so a second call is harmless. */
static void test_ctx_term(void)
{
    struct rtp_diag d;
    int rc;
    use_dir(dir_a, NULL);
    void *ctx = zmq_ctx_new();
    void *srv = open_sock(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, &rc, &d);
    tap_ok(srv != NULL, "rtp_net_ctx_term: a CURVE server starts the ZAP handler (%s)",
           srv ? "bound" : d.msg);
    if (srv)
        zmq_close(srv);
    rtp_net_ctx_term(&ctx);
    rtp_net_ctx_term(&ctx);
    tap_ok(ctx == NULL, "rtp_net_ctx_term: returns with the handler running, clears the context");
}

/* Child mode: connect a PUSH with rtp_net_socket and idle until killed. */
static int child_main(const char *ep)
{
    void *ctx = zmq_ctx_new();
    struct rtp_diag d;
    void *s = rtp_net_socket(ctx, ZMQ_PUSH, ep, false, NULL, &d);
    if (!s) {
        fprintf(stderr, "child: %s\n", d.msg);
        return 1;
    }
    for (int i = 0; i < 600; i++)
        usleep(100000);
    return 0;
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* Waits for a monitor event of mask; returns seconds waited or -1. */
static double wait_event(void *mon, int mask, double limit)
{
    double t0 = now_s();
    while (now_s() - t0 < limit) {
        zmq_pollitem_t it = {.socket = mon, .events = ZMQ_POLLIN};
        if (zmq_poll(&it, 1, 50) <= 0)
            continue;
        uint8_t head[6];
        char ep[128];
        int more = 0;
        size_t sz = sizeof more;
        zmq_recv(mon, head, sizeof head, 0);
        zmq_getsockopt(mon, ZMQ_RCVMORE, &more, &sz);
        if (more)
            zmq_recv(mon, ep, sizeof ep, 0);
        uint16_t ev;
        memcpy(&ev, head, 2);
        if (ev & mask)
            return now_s() - t0;
    }
    return -1;
}

static void test_heartbeat(void *ctx, const char *self)
{
    struct rtp_diag d;
    char ep[256];
    /* rtp_net_socket's own settings; plain loopback or CURVE, whichever
     * this build's rtp_net_socket applies */
    use_dir(dir_a, "2");
    setenv("RTP_INSECURE", "1", 1);
    memset(&d, 0, sizeof d);
    void *srv = rtp_net_socket(ctx, ZMQ_PULL, "tcp://127.0.0.1:*", true, NULL, &d);
    if (!tap_ok(srv != NULL, "rtp_net_socket binds tcp loopback (%s)", d.msg))
        return;
    last_ep(srv, ep, sizeof ep);
    zmq_socket_monitor(srv, "inproc://test-hb-mon",
                       ZMQ_EVENT_HANDSHAKE_SUCCEEDED | ZMQ_EVENT_DISCONNECTED);
    void *mon = zmq_socket(ctx, ZMQ_PAIR);
    zmq_connect(mon, "inproc://test-hb-mon");
    pid_t pid = fork();
    if (pid == 0) {
        execl(self, self, "--child", ep, (char *)NULL);
        _exit(127);
    }
    double up = wait_event(mon, ZMQ_EVENT_HANDSHAKE_SUCCEEDED, 5);
    tap_ok(up >= 0, "peer process connected over tcp (%.2f s)", up);
    kill(pid, SIGSTOP);
    double gone = wait_event(mon, ZMQ_EVENT_DISCONNECTED, 3);
    tap_ok(gone >= 0 && gone <= 1.5,
           "SIGSTOP'ed peer noticed by heartbeats in %.2f s "
           "(limit 1.5 s)",
           gone);
    kill(pid, SIGKILL);
    kill(pid, SIGCONT);
    waitpid(pid, NULL, 0);
    zmq_socket_monitor(srv, NULL, 0);
    zmq_close(mon);
    zmq_close(srv);
    unsetenv("RTP_INSECURE");
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "--child") == 0)
        return child_main(argv[2]);
    alarm(120);
    const char *base = getenv("RTP_TMP");
    snprintf(tmp, sizeof tmp, "%s/net-curve.%d", base && *base ? base : "/tmp", (int)getpid());
    if (mkdir(tmp, 0700) != 0 && errno != EEXIST) {
        perror(tmp);
        return 1;
    }
    snprintf(dir_a, sizeof dir_a, "%s/keys-a", tmp);
    snprintf(dir_b, sizeof dir_b, "%s/keys-b", tmp);
    snprintf(errlog, sizeof errlog, "%s/stderr.log", tmp);
    void *ctx = zmq_ctx_new();
    test_keygen();
    test_plain_refused(ctx);
    test_bad_keys(ctx);
    capture_stderr();
    test_ctx_reuse();
    release_stderr();
    test_ctx_term();
    test_exchange(ctx);
    /* argv[0], not /proc/self/exe, which is valgrind's under memcheck */
    test_heartbeat(ctx, strchr(argv[0], '/') ? argv[0] : "/proc/self/exe");
    rtp_curve_shutdown(ctx);
    rtp_curve_shutdown(ctx);
    tap_ok(zmq_ctx_term(ctx) == 0, "context terminates after rtp_curve_shutdown");
    char cmd[700];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmp);
    if (system(cmd) != 0)
        fprintf(stderr, "cannot remove %s\n", tmp);
    return tap_done();
}
