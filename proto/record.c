/* proto/record: reading and writing recorded-message files (.rtprec).
 * Layout: a 16-byte file header, then entries of a 16-byte entry header,
 * the channel name and the message bytes (docs/PROTOCOL.md). */
#include "proto/record.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define REC_VERSION 1u
#define ENTRY_HEADER 16

#define DIR_NAME_(name, text) text,
static const char *const dir_names[RTP_REC_DIR_COUNT] = {"unknown", RTP_REC_DIR_LIST(DIR_NAME_)};
#undef DIR_NAME_
_Static_assert(RTP_REC_DIR_IN == 1 && RTP_REC_DIR_OUT == 2, "directions are bytes on disk");

const char *rtp_rec_dir_name(int dir)
{
    return dir >= 0 && dir < RTP_REC_DIR_COUNT ? dir_names[dir] : NULL;
}

enum rtp_rec_dir rtp_rec_dir_parse(const char *s)
{
    for (int i = 1; s && i < RTP_REC_DIR_COUNT; i++)
        if (strcmp(dir_names[i], s) == 0)
            return (enum rtp_rec_dir)i;
    return RTP_REC_DIR_UNKNOWN;
}

struct rtp_rec_writer {
    FILE *f;
    char *path;
    char *tmp;
};

struct rtp_rec_reader {
    FILE *f;
    char *path;
    uint64_t size, pos;
    unsigned index;
    uint8_t *data;
    size_t cap;
};

struct rtp_rec_writer *rtp_rec_create(const char *path, struct rtp_diag *diag)
{
    struct rtp_rec_writer *w = calloc(1, sizeof *w);
    if (!w)
        goto out_nomem;
    w->path = strdup(path);
    w->tmp = malloc(strlen(path) + 5);
    if (!w->path || !w->tmp)
        goto out_free;
    sprintf(w->tmp, "%s.tmp", path);
    w->f = fopen(w->tmp, "wb");
    if (!w->f) {
        rtp_diag_set(diag, RTP_EIO, "%s: cannot create: %s", w->tmp, strerror(errno));
        goto out_free;
    }
    uint8_t head[16] = {0};
    /* The magic's 8 bytes go to disk without their NUL. */
    memcpy(head, RTP_REC_MAGIC, 8); // NOLINT(bugprone-not-null-terminated-result)
    uint32_t v = REC_VERSION;
    memcpy(head + 8, &v, 4);
    if (fwrite(head, 1, 16, w->f) != 16) {
        rtp_diag_set(diag, RTP_EIO, "%s: write failed", w->tmp);
        fclose(w->f);
        unlink(w->tmp);
        goto out_free;
    }
    return w;
out_free:
    free(w->path);
    free(w->tmp);
    free(w);
    return NULL;
out_nomem:
    rtp_diag_set(diag, RTP_ENOMEM, "out of memory");
    return NULL;
}

int rtp_rec_write(struct rtp_rec_writer *w, uint64_t t_us, enum rtp_rec_dir dir,
                  const char *channel, const uint8_t *msg, size_t len, struct rtp_diag *diag)
{
    size_t cl = strlen(channel);
    if (cl == 0 || cl > RTP_REC_CHANNEL_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "channel name '%s' must have 1..%d bytes", channel,
                            RTP_REC_CHANNEL_MAX);
    if (dir == RTP_REC_DIR_UNKNOWN || dir >= RTP_REC_DIR_COUNT)
        return rtp_diag_set(diag, RTP_EINVAL, "direction %d is unknown", (int)dir);
    if (len > RTP_MSG_SIZE_MAX)
        return rtp_diag_set(diag, RTP_ERANGE, "message of %zu bytes is too large", len);
    uint8_t h[ENTRY_HEADER] = {0};
    uint32_t l = (uint32_t)len;
    memcpy(h, &t_us, 8);
    h[8] = (uint8_t)dir;
    h[9] = (uint8_t)cl;
    memcpy(h + 12, &l, 4);
    if (fwrite(h, 1, sizeof h, w->f) != sizeof h || fwrite(channel, 1, cl, w->f) != cl ||
        fwrite(msg, 1, len, w->f) != len)
        return rtp_diag_set(diag, RTP_EIO, "%s: write failed: %s", w->tmp, strerror(errno));
    return 0;
}

static void writer_free(struct rtp_rec_writer **w)
{
    free((*w)->path);
    free((*w)->tmp);
    free(*w);
    *w = NULL;
}

int rtp_rec_close(struct rtp_rec_writer **w, struct rtp_diag *diag)
{
    if (!w || !*w)
        return 0;
    int rc = 0;
    if (fflush((*w)->f) != 0 || fsync(fileno((*w)->f)) != 0) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: flush failed: %s", (*w)->tmp, strerror(errno));
    }
    if (fclose((*w)->f) != 0 && !rc)
        rc = rtp_diag_set(diag, RTP_EIO, "%s: close failed", (*w)->tmp);
    if (!rc && rename((*w)->tmp, (*w)->path) != 0)
        rc = rtp_diag_set(diag, RTP_EIO, "%s: rename failed: %s", (*w)->path, strerror(errno));
    if (rc)
        unlink((*w)->tmp);
    writer_free(w);
    return rc;
}

void rtp_rec_abort(struct rtp_rec_writer **w)
{
    if (!w || !*w)
        return;
    fclose((*w)->f);
    unlink((*w)->tmp);
    writer_free(w);
}

struct rtp_rec_reader *rtp_rec_open(const char *path, struct rtp_diag *diag)
{
    struct rtp_rec_reader *r = calloc(1, sizeof *r);
    if (!r || !(r->path = strdup(path))) {
        rtp_diag_set(diag, RTP_ENOMEM, "out of memory");
        goto out_free;
    }
    r->f = fopen(path, "rb");
    if (!r->f) {
        rtp_diag_set(diag, RTP_EIO, "%s: cannot open: %s", path, strerror(errno));
        goto out_free;
    }
    struct stat st;
    if (fstat(fileno(r->f), &st) != 0 || !S_ISREG(st.st_mode)) {
        rtp_diag_set(diag, RTP_EIO, "%s: not a regular file", path);
        goto out_close;
    }
    r->size = (uint64_t)st.st_size;
    uint8_t head[16];
    if (fread(head, 1, 16, r->f) != 16) {
        rtp_diag_set(diag, RTP_ETRUNC, "%s: file of %llu bytes has no 16-byte header", path,
                     (unsigned long long)r->size);
        goto out_close;
    }
    if (memcmp(head, RTP_REC_MAGIC, 8) != 0) {
        rtp_diag_set(diag, RTP_EMAGIC, "%s: magic is not \"%s\"", path, RTP_REC_MAGIC);
        goto out_close;
    }
    uint32_t v;
    memcpy(&v, head + 8, 4);
    if (v != REC_VERSION) {
        rtp_diag_set(diag, RTP_EVERSION, "%s: version is %u, expected %u", path, (unsigned)v,
                     REC_VERSION);
        goto out_close;
    }
    r->pos = 16;
    return r;
out_close:
    fclose(r->f);
out_free:
    if (r)
        free(r->path);
    free(r);
    return NULL;
}

int rtp_rec_read(struct rtp_rec_reader *r, struct rtp_rec_entry *e, struct rtp_diag *diag)
{
    if (r->pos == r->size)
        return 0;
    uint8_t h[ENTRY_HEADER];
    if (r->size - r->pos < ENTRY_HEADER || fread(h, 1, sizeof h, r->f) != sizeof h)
        return rtp_diag_set(diag, RTP_ETRUNC, "%s: entry %u: header truncated at byte %llu",
                            r->path, r->index + 1, (unsigned long long)r->pos);
    memset(e, 0, sizeof *e);
    memcpy(&e->t_us, h, 8);
    e->dir = h[8];
    uint8_t cl = h[9];
    memcpy(&e->len, h + 12, 4);
    if (e->dir == RTP_REC_DIR_UNKNOWN || e->dir >= RTP_REC_DIR_COUNT)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: entry %u: direction is %u", r->path, r->index,
                            (unsigned)e->dir);
    if (cl == 0 || cl > RTP_REC_CHANNEL_MAX || h[10] || h[11])
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: entry %u: channel length is %u", r->path,
                            r->index + 1, (unsigned)cl);
    uint64_t left = r->size - r->pos - ENTRY_HEADER;
    if ((uint64_t)cl + e->len > left)
        return rtp_diag_set(
            diag, RTP_ETRUNC, "%s: entry %u: message of %u bytes but only %llu remain", r->path,
            r->index + 1, (unsigned)e->len, (unsigned long long)(left > cl ? left - cl : 0));
    if (fread(e->channel, 1, cl, r->f) != cl)
        return rtp_diag_set(diag, RTP_EIO, "%s: entry %u: read failed", r->path, r->index + 1);
    e->channel[cl] = '\0';
    if (memchr(e->channel, 0, cl))
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: entry %u: channel has a NUL byte", r->path,
                            r->index + 1);
    if (e->len > r->cap) {
        uint8_t *p = realloc(r->data, e->len ? e->len : 1);
        if (!p)
            return rtp_diag_set(diag, RTP_ENOMEM, "%s: entry %u: out of memory", r->path,
                                r->index + 1);
        r->data = p;
        r->cap = e->len;
    }
    if (e->len && fread(r->data, 1, e->len, r->f) != e->len)
        return rtp_diag_set(diag, RTP_EIO, "%s: entry %u: read failed", r->path, r->index + 1);
    e->data = r->data;
    r->pos += ENTRY_HEADER + cl + e->len;
    r->index++;
    return 1;
}

void rtp_rec_free(struct rtp_rec_reader **r)
{
    if (!r || !*r)
        return;
    fclose((*r)->f);
    free((*r)->path);
    free((*r)->data);
    free(*r);
    *r = NULL;
}
