/* loader/volume_io: the io helpers below every volume reader — mapping a
 * file's voxels read-only, inflating gzip'd voxels into one buffer, freeing
 * what either made, and the counts and byte strings their messages use. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include "loader/volume_int.h"

const char *rtp_volume_bytes_str(uint64_t n, char buf[32])
{
    static const char *unit[] = {"bytes", "KiB", "MiB", "GiB", "TiB"};
    double v = (double)n;
    int u = 0;
    while (v >= 1024.0 && u < 4) {
        v /= 1024.0;
        u++;
    }
    if (u == 0)
        snprintf(buf, 32, "%llu bytes", (unsigned long long)n);
    else if (v < 10.0)
        snprintf(buf, 32, "%.1f %s", v, unit[u]);
    else
        snprintf(buf, 32, "%.0f %s", v, unit[u]);
    return buf;
}

uint64_t rtp_volume_gzip_cap(uint64_t n)
{
    /* deflate cannot beat ~1032:1; the slack covers tiny files */
    return n * 1032u + 65536u;
}

uint64_t rtp_volume_count(const struct rtp_volume *v)
{
    return (uint64_t)v->sizes[0] * v->sizes[1] * v->sizes[2];
}

/* What a file that is not a regular one is, for messages. */
static const char *kind_of(mode_t m)
{
    return S_ISFIFO(m)   ? "a FIFO"
           : S_ISCHR(m)  ? "a character device"
           : S_ISBLK(m)  ? "a block device"
           : S_ISDIR(m)  ? "a directory"
           : S_ISSOCK(m) ? "a socket"
                         : "not a regular file";
}

/* "permission denied" and "no such file or directory" read as such. */
static const char *why(int e)
{
    return e == EACCES || e == EPERM ? "permission denied" : strerror(e);
}

int rtp_volume_open(const char *path, const char *who, int *fd_out, uint64_t *size,
                    struct rtp_diag *diag)
{
    /* "hdr.nhdr: data file x.raw: ..." or "x.raw: ..." */
    char pre[2 * RTP_STR_MAX + 32];
    if (who)
        snprintf(pre, sizeof pre, "%s %s", who, path);
    else
        snprintf(pre, sizeof pre, "%s", path);
    struct stat st, fst;
    if (stat(path, &st) != 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot open: %s", pre, why(errno));
    /* a FIFO would block open() until a writer comes, a device may act on
     * open: neither is opened */
    if (!S_ISREG(st.st_mode))
        return rtp_diag_set(diag, RTP_EIO, "%s: is %s, not a regular file: refused", pre,
                            kind_of(st.st_mode));
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot open: %s", pre, why(errno));
    if (fstat(fd, &fst) != 0 || !S_ISREG(fst.st_mode) || fst.st_ino != st.st_ino ||
        fst.st_dev != st.st_dev) {
        close(fd);
        return rtp_diag_set(diag, RTP_EIO, "%s: changed while it was opened: refused", pre);
    }
    if (size)
        *size = (uint64_t)fst.st_size;
    if (fd_out)
        *fd_out = fd;
    else
        close(fd);
    return 0;
}

int rtp_volume_map(const char *path, uint64_t offset, uint64_t nbytes, struct rtp_volume *out,
                   struct rtp_diag *diag)
{
    int fd = -1;
    int rc = rtp_volume_open(path, NULL, &fd, NULL, diag);
    if (rc)
        return rc;
    rc = rtp_volume_map_fd(fd, path, offset, nbytes, out, diag);
    close(fd);
    return rc;
}

int rtp_volume_map_fd(int fd, const char *path, uint64_t offset, uint64_t nbytes,
                      struct rtp_volume *out, struct rtp_diag *diag)
{
    char b1[32], b2[32];
    int rc = 0;
    struct stat st;
    if (fstat(fd, &st) != 0) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: cannot stat: %s", path, strerror(errno));
        goto out;
    }
    if (!S_ISREG(st.st_mode)) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: not a regular file", path);
        goto out;
    }
    uint64_t fsize = (uint64_t)st.st_size;
    if (offset > fsize || nbytes > fsize - offset) {
        rc = rtp_diag_set(diag, RTP_EFORMAT,
                          "%s: data of %s at offset %llu but the file holds "
                          "%s (truncated)",
                          path, rtp_volume_bytes_str(nbytes, b1), (unsigned long long)offset,
                          rtp_volume_bytes_str(fsize, b2));
        goto out;
    }
    long page = sysconf(_SC_PAGESIZE);
    uint64_t start = offset - offset % (uint64_t)page;
    size_t len = (size_t)(offset - start + nbytes);
    void *p = mmap(NULL, len, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, (off_t)start);
    if (p == MAP_FAILED) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: cannot map %s: %s", path,
                          rtp_volume_bytes_str(len, b1), strerror(errno));
        goto out;
    }
    madvise(p, len, MADV_SEQUENTIAL);
    out->map_ = p;
    out->map_len_ = len;
    out->data = (const uint8_t *)p + (offset - start);
    out->nbytes = nbytes;
out:
    return rc;
}

int rtp_volume_inflate(const char *name, int fd, uint64_t file_offset, uint64_t offset,
                       uint64_t nbytes, const struct rtp_volume_read_opts *o,
                       struct rtp_volume *out, struct rtp_diag *diag)
{
    char b1[32];
    int rc = 0;
    const char *iname = name;
    int gfd = -1;
    if (fd >= 0 && (gfd = dup(fd)) < 0)
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot open: %s", name, strerror(errno));
    if (fd < 0) {
        rc = rtp_volume_open(name, NULL, &gfd, NULL, diag);
        if (rc)
            return rc;
    }
    if (lseek(gfd, (off_t)file_offset, SEEK_SET) < 0) {
        close(gfd);
        return rtp_diag_set(diag, RTP_EIO, "%s: cannot seek to %llu", name,
                            (unsigned long long)file_offset);
    }
    gzFile g = gzdopen(gfd, "rb"); /* owns gfd from here */
    if (!g) {
        close(gfd);
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: cannot start inflating", name);
    }
    gzbuffer(g, 1u << 17);
    uint8_t *buf = malloc(nbytes ? (size_t)nbytes : 1);
    if (!buf) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: no memory for %s", iname,
                          rtp_volume_bytes_str(nbytes, b1));
        goto out_close;
    }
    uint64_t skipped = 0;
    uint8_t scratch[4096];
    while (skipped < offset) {
        uint64_t want = offset - skipped;
        unsigned chunk = want > sizeof scratch ? (unsigned)sizeof scratch : (unsigned)want;
        int n = gzread(g, scratch, chunk);
        if (n <= 0)
            break;
        skipped += (uint64_t)n;
        if (o && o->stop && *o->stop && skipped % (1u << 24) < sizeof scratch) {
            rc = rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", iname);
            free(buf);
            goto out_close;
        }
    }
    uint64_t got = 0;
    while (skipped == offset && got < nbytes) {
        uint64_t want = nbytes - got;
        unsigned chunk = want > (1u << 24) ? (1u << 24) : (unsigned)want;
        int n = gzread(g, buf + got, chunk);
        if (n <= 0)
            break;
        got += (uint64_t)n;
        if (o && o->progress)
            o->progress(o->progress_user, (double)got / (double)nbytes);
        if (o && o->stop && *o->stop) {
            rc = rtp_diag_set(diag, RTP_EINTR, "%s: interrupted", iname);
            free(buf);
            goto out_close;
        }
    }
    if (got != nbytes) {
        int zerr = 0;
        const char *why = gzerror(g, &zerr);
        /* zlib names the descriptor ("<fd:4>: ..."): keep the reason */
        if (why && strncmp(why, "<fd:", 4) == 0 && strstr(why, ": "))
            why = strstr(why, ": ") + 2;
        rc = rtp_diag_set(diag, RTP_EFORMAT,
                          "%s: gzip data truncated or corrupt (%s): got %llu "
                          "of %llu bytes%s",
                          iname, zerr != Z_OK && why ? why : "stream ends early",
                          (unsigned long long)got, (unsigned long long)nbytes,
                          skipped < offset ? " (ended in the skipped part)" : "");
        free(buf);
        goto out_close;
    }
    out->heap_ = buf;
    out->data = buf;
    out->nbytes = nbytes;
out_close:
    gzclose(g);
    return rc;
}

void rtp_volume_free(struct rtp_volume *v)
{
    if (!v)
        return;
    if (v->map_)
        munmap(v->map_, v->map_len_);
    free(v->heap_);
    v->map_ = NULL;
    v->heap_ = NULL;
    v->data = NULL;
    v->nbytes = 0;
}
