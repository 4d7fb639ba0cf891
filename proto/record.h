/* proto/record: the recorded-message file (.rtprec): a sequence of messages,
 * each with the channel it was seen on, its direction and its time.
 * Format in docs/PROTOCOL.md ("Recorded messages"). */
#ifndef RTP_RECORD_H
#define RTP_RECORD_H

#include <stdio.h>

#include "proto/proto.h"

#define RTP_REC_MAGIC "RTPREC01"
#define RTP_REC_CHANNEL_MAX 31

/* X(NAME, "name"), as the enums of proto.h; the value is the entry's byte
 * on disk. */
#define RTP_REC_DIR_LIST(X)                                                                        \
    X(IN, "in")   /* 1: the recorded endpoint received it (stimulus) */                            \
    X(OUT, "out") /* 2: the recorded endpoint sent it (expectation) */

#define RTP_REC_DIR_MEMBER_(name, text) RTP_REC_DIR_##name,
enum rtp_rec_dir {
    RTP_REC_DIR_UNKNOWN = 0,
    RTP_REC_DIR_LIST(RTP_REC_DIR_MEMBER_) RTP_REC_DIR_COUNT
};
#undef RTP_REC_DIR_MEMBER_

/* "in", "out" ("unknown" for 0); NULL if out of range. */
const char *rtp_rec_dir_name(int dir);
/* RTP_REC_DIR_UNKNOWN for anything but "in" and "out". */
enum rtp_rec_dir rtp_rec_dir_parse(const char *s);

struct rtp_rec_entry {
    uint64_t t_us;                         /* since the start of the recording */
    uint8_t dir;                           /* enum rtp_rec_dir */
    char channel[RTP_REC_CHANNEL_MAX + 1]; /* e.g. "framereq", "brick" */
    uint32_t len;                          /* message bytes */
    uint8_t *data;                         /* owned by the reader; valid until the next read */
};

struct rtp_rec_writer;
struct rtp_rec_reader;

/* Creates path (atomically: written to path.tmp, renamed on close). */
struct rtp_rec_writer *rtp_rec_create(const char *path, struct rtp_diag *diag);
int rtp_rec_write(struct rtp_rec_writer *w, uint64_t t_us, enum rtp_rec_dir dir,
                  const char *channel, const uint8_t *msg, size_t len, struct rtp_diag *diag);
/* Finishes and renames the file; frees *w and sets it to NULL. */
int rtp_rec_close(struct rtp_rec_writer **w, struct rtp_diag *diag);
/* Drops the unfinished file; frees *w and sets it to NULL. */
void rtp_rec_abort(struct rtp_rec_writer **w);

struct rtp_rec_reader *rtp_rec_open(const char *path, struct rtp_diag *diag);
/* Reads the next entry. Returns 1 with *e filled, 0 at the end, or an error
 * (truncated or malformed file: diag names the file, entry and field). */
int rtp_rec_read(struct rtp_rec_reader *r, struct rtp_rec_entry *e, struct rtp_diag *diag);
void rtp_rec_free(struct rtp_rec_reader **r);

#endif
