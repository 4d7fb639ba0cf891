/* proto/curve: CURVE security for rtpara's tcp:// links. A key directory
 * (RTP_CURVE_DIR) holds the session's server keypair, client keypairs and
 * the allowlist of client public keys that a per-context ZAP thread checks. */
#ifndef RTP_CURVE_H
#define RTP_CURVE_H

#include <stdbool.h>

#include "proto/proto.h"

/* Z85 text of a 32-byte CURVE key, without the NUL. */
#define RTP_CURVE_Z85_LEN 40

/* Files inside a key directory (all one Z85 key and a newline, except the
 * allowlist: one client public key per line, then optionally blanks and a
 * '#' comment; lines starting with '#' are comments). Secret keys are
 * mode 0600, the directory 0700, both owned by the user. */
#define RTP_CURVE_SERVER_PUB "server.pub"
#define RTP_CURVE_SERVER_KEY "server.key"
#define RTP_CURVE_ALLOWLIST "allowlist"
/* Client keypairs are client-<name>.pub / client-<name>.key; a process
 * uses the name in env RTP_CURVE_CLIENT, "0" when unset. */

/* Prepares `sock` (of context ctx, not yet bound or connected) for
 * endpoint. ipc:// and inproc:// endpoints: nothing to do. tcp:// with env
 * RTP_CURVE_DIR set: a binding socket becomes a CURVE server (and the ZAP
 * handler of ctx is started on first use, before this returns), a
 * connecting one a CURVE client with the directory's server public key.
 * tcp:// without RTP_CURVE_DIR: refused with RTP_EAUTH unless env
 * RTP_INSECURE=1 and the address is loopback (127.0.0.0/8, [::1],
 * localhost). Bad key files: RTP_EFORMAT / RTP_EAUTH / RTP_EIO with diag
 * naming the file and what is wrong. Returns 0 or a negative RTP_E* code. */
int rtp_curve_apply(void *ctx, void *sock, const char *endpoint, bool bind, struct rtp_diag *diag);

/* Stops ctx's ZAP thread (if one runs) and closes its sockets; call before
 * zmq_ctx_term (which would otherwise wait for it). NULL-safe, idempotent. */
void rtp_curve_shutdown(void *ctx);

/* True for a tcp:// endpoint whose host part is a loopback address. */
bool rtp_curve_is_loopback(const char *endpoint);

/* Creates key directory dir (mode 0700; it may exist only if empty, or
 * force is set) with a server keypair, npeers client keypairs client-0 ..
 * client-(npeers-1) and an allowlist of their public keys. Returns 0 or a
 * negative RTP_E* code with diag naming the path. */
int rtp_curve_keygen(const char *dir, int npeers, bool force, struct rtp_diag *diag);

/* Refused peers seen by ctx's ZAP handler and monitors so far (tests). */
unsigned rtp_curve_refused_count(void *ctx);

#endif
