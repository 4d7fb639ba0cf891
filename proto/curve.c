/* proto/curve: CURVE keys from a session key directory applied to tcp://
 * sockets, a ZAP thread per context that admits only allowlisted client
 * keys, and socket monitors that log peers failing the handshake. */
#include "proto/curve.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zmq.h>

#define MAX_CTX 8
#define MAX_MON 64
#define MAX_ALLOW 1024
#define MAX_SEEN 16
#define ZAP_EP "inproc://zeromq.zap.01"

struct seen {
    char what[48]; /* key prefix or "addr/reason" */
    unsigned count;
};

struct zap {
    void *ctx; /* NULL: slot free */
    void *rep; /* ZAP socket, owned by the thread once it runs */
    uint8_t (*allow)[32];
    pthread_t thread;
    void *mon[MAX_MON];       /* monitor PAIRs the thread polls */
    void *pending[MAX_MON];   /* handed over by rtp_curve_apply */
    char mon_ep[MAX_MON][96]; /* the monitored socket's endpoint */
    char pending_ep[MAX_MON][96];
    char dir[PATH_MAX];
    struct seen seen[MAX_SEEN];
    int nmon;
    int npending;
    int nallow;
    unsigned mon_serial;
    atomic_uint refused;
    atomic_int stop;
    atomic_int exited; /* the thread left (context terminated) */
    bool running;
};

static struct zap zaps[MAX_CTX];
static pthread_mutex_t zap_lock = PTHREAD_MUTEX_INITIALIZER;

static const char z85_chars[] =
    "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";

/* ---- endpoints --------------------------------------------------------- */

bool rtp_curve_is_loopback(const char *endpoint)
{
    if (!endpoint || strncmp(endpoint, "tcp://", 6) != 0)
        return false;
    const char *a = endpoint + 6;
    const char *semi = strrchr(a, ';'); /* "source;destination" on connect */
    if (semi)
        a = semi + 1;
    char host[256];
    const char *colon = strrchr(a, ':');
    if (!colon || (size_t)(colon - a) >= sizeof host)
        return false;
    memcpy(host, a, (size_t)(colon - a));
    host[colon - a] = '\0';
    char *h = host;
    size_t n = strlen(h);
    if (n >= 2 && h[0] == '[' && h[n - 1] == ']') {
        h[n - 1] = '\0';
        h++;
    }
    if (strcmp(h, "localhost") == 0)
        return true;
    struct in_addr a4;
    struct in6_addr a6;
    if (inet_pton(AF_INET, h, &a4) == 1)
        return (ntohl(a4.s_addr) >> 24) == 127;
    if (inet_pton(AF_INET6, h, &a6) == 1)
        return IN6_IS_ADDR_LOOPBACK(&a6);
    return false;
}

/* ---- key files --------------------------------------------------------- */

static int check_dir(const char *dir, struct rtp_diag *diag)
{
    struct stat st;
    if (stat(dir, &st) != 0)
        return rtp_diag_set(diag, RTP_EIO, "RTP_CURVE_DIR %s: %s", dir, strerror(errno));
    if (!S_ISDIR(st.st_mode))
        return rtp_diag_set(diag, RTP_EINVAL, "RTP_CURVE_DIR %s: not a directory", dir);
    if (st.st_uid != geteuid())
        return rtp_diag_set(diag, RTP_EAUTH,
                            "RTP_CURVE_DIR %s: owned by uid %u, not by this user (uid %u)", dir,
                            (unsigned)st.st_uid, (unsigned)geteuid());
    if (st.st_mode & 077)
        return rtp_diag_set(diag, RTP_EAUTH,
                            "RTP_CURVE_DIR %s: mode %04o lets group or others in; "
                            "the key directory must be 0700 (chmod 700 %s)",
                            dir, (unsigned)(st.st_mode & 07777), dir);
    return 0;
}

static bool z85_valid(const char *s, size_t n)
{
    if (n != RTP_CURVE_Z85_LEN)
        return false;
    for (size_t i = 0; i < n; i++)
        if (!s[i] || !strchr(z85_chars, s[i]))
            return false;
    return true;
}

/* Reads one Z85 key from dir/name into z85 (41 bytes) and key (32 bytes).
 * Secret keys must be regular files of this user with no group/other bits. */
static int read_key(const char *dir, const char *name, bool secret, char z85[41], uint8_t key[32],
                    struct rtp_diag *diag)
{
    char path[PATH_MAX];
    char text[128];
    int rc = 0;
    if (snprintf(path, sizeof path, "%s/%s", dir, name) >= (int)sizeof path)
        return rtp_diag_set(diag, RTP_EINVAL, "%s/%s: path too long", dir, name);
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot open %s key: %s", path,
                            secret ? "secret" : "public", strerror(errno));
    struct stat st;
    if (fstat(fd, &st) != 0) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: fstat: %s", path, strerror(errno));
        goto out_close;
    }
    if (!S_ISREG(st.st_mode)) {
        rc = rtp_diag_set(diag, RTP_EFORMAT, "%s: not a regular file", path);
        goto out_close;
    }
    if (secret && st.st_uid != geteuid()) {
        rc = rtp_diag_set(diag, RTP_EAUTH, "%s: secret key owned by uid %u, not this user", path,
                          (unsigned)st.st_uid);
        goto out_close;
    }
    if (secret && (st.st_mode & 077)) {
        rc = rtp_diag_set(diag, RTP_EAUTH,
                          "%s: mode %04o lets group or others read the secret key "
                          "(chmod 600 %s)",
                          path, (unsigned)(st.st_mode & 07777), path);
        goto out_close;
    }
    ssize_t n = read(fd, text, sizeof text - 1);
    if (n < 0) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: read: %s", path, strerror(errno));
        goto out_close;
    }
    while (n > 0 && (text[n - 1] == '\n' || text[n - 1] == '\r' || text[n - 1] == ' '))
        n--;
    text[n] = '\0';
    if (!z85_valid(text, (size_t)n) || !zmq_z85_decode(key, text)) {
        rc = rtp_diag_set(diag, RTP_EFORMAT,
                          "%s: not a Z85 CURVE key (%zd bytes, expected %d characters "
                          "of the Z85 alphabet)",
                          path, n, RTP_CURVE_Z85_LEN);
        goto out_close;
    }
    memcpy(z85, text, RTP_CURVE_Z85_LEN + 1);
out_close:
    close(fd);
    return rc;
}

/* Loads dir/allowlist into z->allow. */
static int load_allowlist(struct zap *z, const char *dir, struct rtp_diag *diag)
{
    char path[PATH_MAX];
    char line[256];
    int rc = 0;
    unsigned lineno = 0;
    snprintf(path, sizeof path, "%s/%s", dir, RTP_CURVE_ALLOWLIST);
    FILE *f = fopen(path, "re");
    if (!f)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot open the allowlist: %s", path,
                            strerror(errno));
    z->allow = calloc(MAX_ALLOW, sizeof *z->allow);
    if (!z->allow) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: no memory", path);
        goto out_close;
    }
    z->nallow = 0;
    while (fgets(line, sizeof line, f)) {
        lineno++;
        char *p = line;
        while (*p == ' ' || *p == '\t')
            p++;
        /* '#' is a Z85 character: a comment starts a line or follows a blank */
        size_t n = strcspn(p, " \t\r\n");
        if (n == 0 || p[0] == '#')
            continue;
        char *rest = p + n;
        rest += strspn(rest, " \t\r\n");
        if (*rest && *rest != '#') {
            rc = rtp_diag_set(diag, RTP_EFORMAT, "%s:%u: text after the key: '%.32s'", path, lineno,
                              rest);
            goto out_free;
        }
        p[n] = '\0';
        if (!z85_valid(p, n) || z->nallow >= MAX_ALLOW || !zmq_z85_decode(z->allow[z->nallow], p)) {
            rc = rtp_diag_set(diag, RTP_EFORMAT, "%s:%u: '%.48s' is not a Z85 CURVE public key%s",
                              path, lineno, p, z->nallow >= MAX_ALLOW ? " (too many keys)" : "");
            goto out_free;
        }
        z->nallow++;
    }
    if (z->nallow == 0) {
        rc = rtp_diag_set(diag, RTP_EFORMAT, "%s: no client public key listed", path);
        goto out_free;
    }
    goto out_close;
out_free:
    free(z->allow);
    z->allow = NULL;
    z->nallow = 0;
out_close:
    fclose(f);
    return rc;
}

/* ---- the ZAP thread ---------------------------------------------------- */

/* Counts a refusal and says whether to log it: the first, 10th, 100th... */
static bool note_refusal(struct zap *z, const char *what, unsigned *count)
{
    atomic_fetch_add(&z->refused, 1);
    struct seen *slot = NULL;
    for (int i = 0; i < MAX_SEEN; i++) {
        if (z->seen[i].count && strcmp(z->seen[i].what, what) == 0) {
            slot = &z->seen[i];
            break;
        }
        if (!slot && !z->seen[i].count)
            slot = &z->seen[i];
    }
    if (!slot)
        slot = &z->seen[0];
    if (strcmp(slot->what, what) != 0) {
        snprintf(slot->what, sizeof slot->what, "%s", what);
        slot->count = 0;
    }
    *count = ++slot->count;
    unsigned c = slot->count;
    while (c % 10 == 0)
        c /= 10;
    return c == 1;
}

static int recv_part(void *s, char *buf, size_t cap, size_t *len, bool *more)
{
    int n = zmq_recv(s, buf, cap, 0);
    if (n < 0)
        return -1;
    *len = (size_t)n < cap ? (size_t)n : cap;
    int m = 0;
    size_t sz = sizeof m;
    zmq_getsockopt(s, ZMQ_RCVMORE, &m, &sz);
    *more = m != 0;
    return 0;
}

static void zap_handle(struct zap *z)
{
    char part[8][128] = {{0}};
    size_t len[8] = {0};
    int nparts = 0;
    bool more = true;
    while (more) {
        char scratch[128] = {0};
        size_t l = 0;
        if (recv_part(z->rep, nparts < 8 ? part[nparts] : scratch, 128, &l, &more) != 0)
            return;
        if (nparts < 8)
            len[nparts] = l;
        nparts++;
    }
    /* version, request id, domain, address, identity, mechanism, credentials */
    bool ok = false;
    const char *reason = "malformed ZAP request";
    char addr[64] = "?";
    char prefix[12] = "-";
    if (nparts >= 6) {
        snprintf(addr, sizeof addr, "%.*s", (int)len[3], part[3]);
        if (len[5] == 5 && memcmp(part[5], "CURVE", 5) == 0 && nparts >= 7 && len[6] == 32) {
            char z85[41];
            if (zmq_z85_encode(z85, (const uint8_t *)part[6], 32))
                snprintf(prefix, sizeof prefix, "%.8s", z85);
            reason = "key not in the allowlist";
            for (int i = 0; i < z->nallow && !ok; i++)
                ok = memcmp(z->allow[i], part[6], 32) == 0;
        } else {
            reason = "mechanism is not CURVE";
        }
    }
    const char *version = "1.0";
    zmq_send(z->rep, version, 3, ZMQ_SNDMORE);
    zmq_send(z->rep, nparts >= 2 ? part[1] : "", nparts >= 2 ? len[1] : 0, ZMQ_SNDMORE);
    zmq_send(z->rep, ok ? "200" : "400", 3, ZMQ_SNDMORE);
    zmq_send(z->rep, ok ? "OK" : reason, strlen(ok ? "OK" : reason), ZMQ_SNDMORE);
    zmq_send(z->rep, "", 0, ZMQ_SNDMORE);
    zmq_send(z->rep, "", 0, 0);
    if (!ok) {
        unsigned count;
        if (note_refusal(z, prefix, &count))
            fprintf(stderr,
                    "rtpara: CURVE: refused peer %s with client key %s... (%s of %s) "
                    "[%u time%s]\n",
                    addr, prefix, reason, z->dir, count, count == 1 ? "" : "s");
    }
}

/* One monitor event: the 6-byte (event, value) frame and the endpoint. */
static void mon_handle(struct zap *z, int i)
{
    uint8_t head[6];
    char ep[96];
    size_t l;
    bool more;
    if (recv_part(z->mon[i], (char *)head, sizeof head, &l, &more) != 0)
        return;
    ep[0] = '\0';
    if (more && recv_part(z->mon[i], ep, sizeof ep - 1, &l, &more) == 0)
        ep[l] = '\0';
    while (more) {
        char scratch[64];
        if (recv_part(z->mon[i], scratch, sizeof scratch, &l, &more) != 0)
            break;
    }
    uint16_t ev;
    uint32_t val;
    memcpy(&ev, head, 2);
    memcpy(&val, head + 2, 4);
    if (ev == ZMQ_EVENT_MONITOR_STOPPED) {
        zmq_close(z->mon[i]);
        z->mon[i] = NULL;
        return;
    }
    const char *why = NULL;
    if (ev == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL)
        why = "peer left during the handshake (no CURVE key, or not an rtpara peer)";
    else if (ev == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL)
        why = val == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH
                  ? "peer without a CURVE key (mechanism mismatch)"
              : val == ZMQ_PROTOCOL_ERROR_ZMTP_CRYPTOGRAPHIC
                  ? "peer failed the CURVE handshake (wrong server key or forged data)"
                  : "peer broke the handshake protocol";
    if (!why)
        return; /* HANDSHAKE_FAILED_AUTH: the ZAP handler logged it */
    char what[48];
    snprintf(what, sizeof what, "%.20s/%08x", z->mon_ep[i], (unsigned)val);
    unsigned count;
    if (note_refusal(z, what, &count))
        fprintf(stderr, "rtpara: CURVE: refused a peer on %s: %s [%u time%s]\n",
                ep[0] ? ep : z->mon_ep[i], why, count, count == 1 ? "" : "s");
}

static void *zap_main(void *arg)
{
    struct zap *z = arg;
    zmq_pollitem_t items[1 + MAX_MON];
    int owner[1 + MAX_MON];
    while (!atomic_load(&z->stop)) {
        pthread_mutex_lock(&zap_lock);
        for (int p = 0; p < z->npending; p++) {
            for (int i = 0; i < MAX_MON; i++) {
                if (!z->mon[i]) {
                    z->mon[i] = z->pending[p];
                    memcpy(z->mon_ep[i], z->pending_ep[p], sizeof z->mon_ep[i]);
                    if (i >= z->nmon)
                        z->nmon = i + 1;
                    z->pending[p] = NULL;
                    break;
                }
            }
            if (z->pending[p]) { /* no slot: stop watching it */
                zmq_close(z->pending[p]);
                z->pending[p] = NULL;
            }
        }
        z->npending = 0;
        pthread_mutex_unlock(&zap_lock);
        int n = 0;
        items[n] = (zmq_pollitem_t){.socket = z->rep, .events = ZMQ_POLLIN};
        owner[n++] = -1;
        for (int i = 0; i < z->nmon; i++) {
            if (z->mon[i]) {
                items[n] = (zmq_pollitem_t){.socket = z->mon[i], .events = ZMQ_POLLIN};
                owner[n++] = i;
            }
        }
        int rc = zmq_poll(items, n, 50);
        if (rc < 0) {
            if (errno == ETERM)
                break;
            continue;
        }
        for (int k = 0; k < n && rc > 0; k++) {
            if (!(items[k].revents & ZMQ_POLLIN))
                continue;
            if (owner[k] < 0)
                zap_handle(z);
            else
                mon_handle(z, owner[k]);
        }
    }
    for (int i = 0; i < z->nmon; i++) {
        if (z->mon[i]) {
            zmq_close(z->mon[i]);
            z->mon[i] = NULL;
        }
    }
    pthread_mutex_lock(&zap_lock);
    for (int p = 0; p < z->npending; p++)
        if (z->pending[p])
            zmq_close(z->pending[p]);
    z->npending = 0;
    pthread_mutex_unlock(&zap_lock);
    zmq_close(z->rep);
    z->rep = NULL;
    atomic_store(&z->exited, 1);
    return NULL;
}

/* The ZAP slot of ctx, started if needed (zap_lock held). The REP socket is
 * bound here, before the server socket exists, so no handshake can happen
 * without the allowlist check. */
static int zap_get(void *ctx, const char *dir, struct zap **out, struct rtp_diag *diag)
{
    struct zap *free_slot = NULL;
    int rc;
    for (int i = 0; i < MAX_CTX; i++) {
        struct zap *y = &zaps[i];
        if (y->ctx && atomic_load(&y->exited)) {
            /* its context was terminated without rtp_curve_shutdown: a new
             * context may have the same address and must get a live
             * handler, or CURVE would accept any key */
            pthread_join(y->thread, NULL);
            for (int p = 0; p < y->npending; p++)
                if (y->pending[p])
                    zmq_close(y->pending[p]);
            free(y->allow);
            memset(y, 0, sizeof *y);
        }
        if (y->ctx == ctx) {
            *out = y;
            return 0;
        }
        if (!y->ctx && !free_slot)
            free_slot = y;
    }
    if (!free_slot)
        return rtp_diag_set(diag, RTP_ENOMEM, "CURVE: more than %d ZeroMQ contexts", MAX_CTX);
    struct zap *z = free_slot;
    memset(z, 0, sizeof *z);
    snprintf(z->dir, sizeof z->dir, "%s", dir);
    if ((rc = load_allowlist(z, dir, diag)))
        return rc;
    z->rep = zmq_socket(ctx, ZMQ_REP);
    int linger = 0;
    if (!z->rep || zmq_setsockopt(z->rep, ZMQ_LINGER, &linger, sizeof linger) != 0 ||
        zmq_bind(z->rep, ZAP_EP) != 0) {
        rc = rtp_diag_set(diag, RTP_EZMQ, "CURVE: cannot bind the ZAP handler on %s: %s", ZAP_EP,
                          zmq_strerror(errno));
        goto out_free;
    }
    if (pthread_create(&z->thread, NULL, zap_main, z) != 0) {
        rc = rtp_diag_set(diag, RTP_ESYS, "CURVE: cannot start the ZAP thread");
        goto out_free;
    }
    z->running = true;
    z->ctx = ctx;
    *out = z;
    return 0;
out_free:
    if (z->rep)
        zmq_close(z->rep);
    z->rep = NULL;
    free(z->allow);
    z->allow = NULL;
    return rc;
}

/* Watches a server socket's failed handshakes from the ZAP thread. */
static int watch(void *ctx, struct zap *z, void *sock, const char *endpoint, struct rtp_diag *diag)
{
    char ep[96];
    snprintf(ep, sizeof ep, "inproc://rtp-curve-mon.%p.%u", (void *)z, z->mon_serial++);
    if (zmq_socket_monitor(sock, ep,
                           ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL |
                               ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                               ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) != 0)
        return rtp_diag_set(diag, RTP_EZMQ, "%s: zmq_socket_monitor: %s", endpoint,
                            zmq_strerror(errno));
    if (z->npending >= MAX_MON)
        return 0; /* unwatched: ZAP still refuses, only the no-key log is lost */
    void *pair = zmq_socket(ctx, ZMQ_PAIR);
    int linger = 0;
    if (!pair || zmq_setsockopt(pair, ZMQ_LINGER, &linger, sizeof linger) != 0 ||
        zmq_connect(pair, ep) != 0) {
        if (pair)
            zmq_close(pair);
        return rtp_diag_set(diag, RTP_EZMQ, "%s: monitor connect: %s", endpoint,
                            zmq_strerror(errno));
    }
    z->pending[z->npending] = pair;
    snprintf(z->pending_ep[z->npending], sizeof z->pending_ep[0], "%s", endpoint);
    z->npending++;
    return 0;
}

/* ---- public ------------------------------------------------------------ */

static int client_name(const char **out, struct rtp_diag *diag)
{
    const char *name = getenv("RTP_CURVE_CLIENT");
    if (!name || !*name)
        name = "0";
    size_t n = strlen(name);
    if (n > 64 ||
        strspn(name, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                     "0123456789_.-") != n ||
        name[0] == '.')
        return rtp_diag_set(diag, RTP_EINVAL,
                            "RTP_CURVE_CLIENT '%.64s': use letters, digits, '_', '.', '-'", name);
    *out = name;
    return 0;
}

int rtp_curve_apply(void *ctx, void *sock, const char *endpoint, bool bind, struct rtp_diag *diag)
{
    if (!endpoint)
        return rtp_diag_set(diag, RTP_EINVAL, "no endpoint given");
    if (strncmp(endpoint, "tcp://", 6) != 0)
        return 0;
    const char *dir = getenv("RTP_CURVE_DIR");
    if (!dir || !*dir) {
        const char *insecure = getenv("RTP_INSECURE");
        bool allow = insecure && strcmp(insecure, "1") == 0;
        if (allow && rtp_curve_is_loopback(endpoint))
            return 0;
        if (allow)
            return rtp_diag_set(diag, RTP_EAUTH,
                                "%s: RTP_INSECURE=1 allows plain tcp only on loopback "
                                "(127.0.0.0/8, [::1], localhost); set RTP_CURVE_DIR to a "
                                "key directory (rtp-keygen --dir DIR) for other addresses",
                                endpoint);
        return rtp_diag_set(diag, RTP_EAUTH,
                            "%s: tcp without CURVE refused; set RTP_CURVE_DIR to a key "
                            "directory made by 'rtp-keygen --dir DIR --peers N' "
                            "(or RTP_INSECURE=1 for plain tcp on loopback)",
                            endpoint);
    }
    int rc = check_dir(dir, diag);
    if (rc)
        return rc;
    char pub_z85[41], sec_z85[41], srv_z85[41];
    uint8_t pub[32], sec[32], srv[32];
    int one = 1;
    if (bind) {
        if ((rc = read_key(dir, RTP_CURVE_SERVER_KEY, true, sec_z85, sec, diag)) ||
            (rc = read_key(dir, RTP_CURVE_SERVER_PUB, false, pub_z85, pub, diag)))
            return rc;
        char derived[41];
        if (zmq_curve_public(derived, sec_z85) != 0 || strcmp(derived, pub_z85) != 0)
            return rtp_diag_set(diag, RTP_EFORMAT, "%s/%s does not match %s/%s", dir,
                                RTP_CURVE_SERVER_PUB, dir, RTP_CURVE_SERVER_KEY);
        pthread_mutex_lock(&zap_lock);
        struct zap *z = NULL;
        rc = zap_get(ctx, dir, &z, diag);
        if (!rc && strcmp(z->dir, dir) != 0)
            rc =
                rtp_diag_set(diag, RTP_EINVAL,
                             "RTP_CURVE_DIR changed from %s to %s within one process", z->dir, dir);
        if (!rc && (zmq_setsockopt(sock, ZMQ_CURVE_SERVER, &one, sizeof one) != 0 ||
                    zmq_setsockopt(sock, ZMQ_CURVE_SECRETKEY, sec, 32) != 0 ||
                    zmq_setsockopt(sock, ZMQ_ZAP_DOMAIN, "rtpara", 6) != 0))
            rc = rtp_diag_set(diag, RTP_EZMQ, "%s: CURVE server options: %s", endpoint,
                              zmq_strerror(errno));
        if (!rc)
            rc = watch(ctx, z, sock, endpoint, diag);
        pthread_mutex_unlock(&zap_lock);
        return rc;
    }
    const char *name = "0";
    char pub_name[96], sec_name[96];
    if ((rc = client_name(&name, diag)))
        return rc;
    snprintf(pub_name, sizeof pub_name, "client-%s.pub", name);
    snprintf(sec_name, sizeof sec_name, "client-%s.key", name);
    if ((rc = read_key(dir, RTP_CURVE_SERVER_PUB, false, srv_z85, srv, diag)) ||
        (rc = read_key(dir, pub_name, false, pub_z85, pub, diag)) ||
        (rc = read_key(dir, sec_name, true, sec_z85, sec, diag)))
        return rc;
    if (zmq_setsockopt(sock, ZMQ_CURVE_SERVERKEY, srv, 32) != 0 ||
        zmq_setsockopt(sock, ZMQ_CURVE_PUBLICKEY, pub, 32) != 0 ||
        zmq_setsockopt(sock, ZMQ_CURVE_SECRETKEY, sec, 32) != 0)
        return rtp_diag_set(diag, RTP_EZMQ, "%s: CURVE client options: %s", endpoint,
                            zmq_strerror(errno));
    return 0;
}

void rtp_curve_shutdown(void *ctx)
{
    if (!ctx)
        return;
    pthread_mutex_lock(&zap_lock);
    struct zap *z = NULL;
    for (int i = 0; i < MAX_CTX; i++)
        if (zaps[i].ctx == ctx)
            z = &zaps[i];
    pthread_mutex_unlock(&zap_lock);
    if (!z)
        return;
    atomic_store(&z->stop, 1);
    if (z->running)
        pthread_join(z->thread, NULL);
    pthread_mutex_lock(&zap_lock);
    for (int p = 0; p < z->npending; p++)
        if (z->pending[p])
            zmq_close(z->pending[p]);
    free(z->allow);
    memset(z, 0, sizeof *z);
    pthread_mutex_unlock(&zap_lock);
}

unsigned rtp_curve_refused_count(void *ctx)
{
    unsigned n = 0;
    pthread_mutex_lock(&zap_lock);
    for (int i = 0; i < MAX_CTX; i++)
        if (zaps[i].ctx == ctx)
            n = atomic_load(&zaps[i].refused);
    pthread_mutex_unlock(&zap_lock);
    return n;
}

/* ---- key generation ---------------------------------------------------- */

static int write_file(const char *dir, const char *name, const char *text, mode_t mode,
                      struct rtp_diag *diag)
{
    char path[PATH_MAX];
    int rc = 0;
    if (snprintf(path, sizeof path, "%s/%s", dir, name) >= (int)sizeof path)
        return rtp_diag_set(diag, RTP_EINVAL, "%s/%s: path too long", dir, name);
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, mode);
    if (fd < 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: %s", path, strerror(errno));
    size_t n = strlen(text);
    if (fchmod(fd, mode) != 0 || write(fd, text, n) != (ssize_t)n)
        rc = rtp_diag_set(diag, RTP_EIO, "%s: write: %s", path, strerror(errno));
    if (close(fd) != 0 && !rc)
        rc = rtp_diag_set(diag, RTP_EIO, "%s: close: %s", path, strerror(errno));
    return rc;
}

static int write_pair(const char *dir, const char *stem, char pub_out[41], struct rtp_diag *diag)
{
    char pub[41], sec[41], name[96], line[48];
    if (zmq_curve_keypair(pub, sec) != 0)
        return rtp_diag_set(diag, RTP_EUNSUP, "zmq_curve_keypair: %s (libzmq built without CURVE?)",
                            zmq_strerror(errno));
    int rc;
    snprintf(name, sizeof name, "%s.key", stem);
    snprintf(line, sizeof line, "%s\n", sec);
    if ((rc = write_file(dir, name, line, 0600, diag)))
        return rc;
    snprintf(name, sizeof name, "%s.pub", stem);
    snprintf(line, sizeof line, "%s\n", pub);
    if ((rc = write_file(dir, name, line, 0600, diag)))
        return rc;
    if (pub_out)
        memcpy(pub_out, pub, sizeof pub);
    return 0;
}

int rtp_curve_keygen(const char *dir, int npeers, bool force, struct rtp_diag *diag)
{
    if (!dir || !*dir)
        return rtp_diag_set(diag, RTP_EINVAL, "no key directory given");
    if (npeers < 1 || npeers > MAX_ALLOW)
        return rtp_diag_set(diag, RTP_ERANGE, "--peers %d: must be 1..%d", npeers, MAX_ALLOW);
    if (mkdir(dir, 0700) != 0) {
        if (errno != EEXIST)
            return rtp_diag_set(diag, RTP_EIO, "%s: mkdir: %s", dir, strerror(errno));
        char probe[PATH_MAX];
        snprintf(probe, sizeof probe, "%s/%s", dir, RTP_CURVE_SERVER_KEY);
        if (!force && access(probe, F_OK) == 0)
            return rtp_diag_set(diag, RTP_EEXIST,
                                "%s: already holds keys (use --force to replace them)", dir);
    }
    if (chmod(dir, 0700) != 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: chmod 700: %s", dir, strerror(errno));
    int rc = check_dir(dir, diag);
    if (rc)
        return rc;
    if ((rc = write_pair(dir, "server", NULL, diag)))
        return rc;
    size_t cap = (size_t)npeers * 64 + 128;
    char *allow = malloc(cap);
    if (!allow)
        return rtp_diag_set(diag, RTP_ENOMEM, "no memory for %d keys", npeers);
    size_t used = (size_t)snprintf(allow, cap, "# rtpara CURVE client keys allowed\n");
    for (int i = 0; i < npeers && !rc; i++) {
        char stem[32], pub[41];
        snprintf(stem, sizeof stem, "client-%d", i);
        rc = write_pair(dir, stem, pub, diag);
        if (!rc)
            used += (size_t)snprintf(allow + used, cap - used, "%s # %s\n", pub, stem);
    }
    if (!rc)
        rc = write_file(dir, RTP_CURVE_ALLOWLIST, allow, 0600, diag);
    free(allow);
    return rc;
}
