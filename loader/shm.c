/* loader/shm: the POSIX shared-memory segment holding the served volume —
 * created O_EXCL 0600 under a per-user, per-session name, with a header page
 * that lets a later loader recognise and reap segments of dead loaders. */
#include <assert.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include "loader/loader.h"

bool rtp_shm_session_ok(const char *session)
{
    size_t n = session ? strlen(session) : 0;
    if (n == 0 || n > 40)
        return false;
    for (size_t i = 0; i < n; i++) {
        char c = session[i];
        bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                  c == '.' || c == '_' || c == '-';
        if (!ok)
            return false;
    }
    return true;
}

int rtp_shm_name(const char *session, char name[RTP_SHM_NAME_MAX + 1], struct rtp_diag *diag)
{
    if (!rtp_shm_session_ok(session))
        return rtp_diag_set(diag, RTP_EINVAL,
                            "--session '%s': want 1 to 40 characters of "
                            "A-Z a-z 0-9 . _ -",
                            session ? session : "");
    snprintf(name, RTP_SHM_NAME_MAX + 1, "/rtpara-%u-%s", (unsigned)getuid(), session);
    return 0;
}

/* Start time of a process (clock ticks since boot, /proc/PID/stat field
 * 22), 0 when unknown. Tells a reused pid from the segment's creator. */
static uint64_t proc_start(pid_t pid)
{
    char path[64], buf[1024];
    snprintf(path, sizeof path, "/proc/%d/stat", (int)pid);
    FILE *f = fopen(path, "r");
    if (!f)
        return 0;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    char *p = strrchr(buf, ')');
    if (!p)
        return 0;
    p++;
    /* after ")": field 3 (state) ... field 22 (starttime) */
    for (int field = 3; field < 22 && *p; field++) {
        while (*p == ' ')
            p++;
        while (*p && *p != ' ')
            p++;
    }
    return strtoull(p, NULL, 10);
}

/* True when the segment's creator is gone (or its pid was reused). */
static bool creator_dead(const struct rtp_shm_header *h)
{
    pid_t pid = (pid_t)h->creator_pid;
    if (pid <= 0 || (uint64_t)pid != h->creator_pid)
        return true;
    if (kill(pid, 0) != 0 && errno == ESRCH)
        return true;
    if (h->creator_start != 0) {
        uint64_t now = proc_start(pid);
        if (now != 0 && now != h->creator_start)
            return true;
    }
    return false;
}

/* Reads and checks a segment's header; false if it is not one of ours. */
static bool read_header(const char *name, struct rtp_shm_header *h)
{
    bool ok = false;
    int fd = shm_open(name, O_RDONLY | O_NOFOLLOW, 0);
    if (fd < 0)
        return false;
    struct stat st;
    if (fstat(fd, &st) != 0 || st.st_uid != getuid() || (uint64_t)st.st_size < RTP_SHM_HEADER_SIZE)
        goto out_close;
    if (pread(fd, h, sizeof *h, 0) != (ssize_t)sizeof *h)
        goto out_close;
    ok = rtp_shm_header_magic_ok(h);
out_close:
    close(fd);
    return ok;
}

/* Where shm_open puts segments (glibc). */
#define SHM_DIR "/dev/shm"

int rtp_shm_reap(void)
{
    char prefix[48];
    int n = snprintf(prefix, sizeof prefix, "rtpara-%u-", (unsigned)getuid());
    int reaped = 0;
    DIR *d = opendir(SHM_DIR);
    if (!d)
        return 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (strncmp(e->d_name, prefix, (size_t)n) != 0 || strlen(e->d_name) > RTP_SHM_NAME_MAX - 1)
            continue;
        char name[RTP_SHM_NAME_MAX + 2];
        snprintf(name, sizeof name, "/%s", e->d_name);
        struct rtp_shm_header h;
        if (!read_header(name, &h) || !creator_dead(&h))
            continue;
        if (shm_unlink(name) == 0) {
            fprintf(stderr,
                    "rtp-loader: reaped stale segment %s (creator pid %llu "
                    "is gone)\n",
                    name, (unsigned long long)h.creator_pid);
            reaped++;
        }
    }
    closedir(d);
    return reaped;
}

int rtp_shm_create(struct rtp_shm *shm, const char *session, const uint32_t sizes[3],
                   enum rtp_voxel type, uint64_t generation, struct rtp_diag *diag)
{
    assert(shm && sizes);
    char b1[32];
    memset(shm, 0, sizeof *shm);
    shm->fd = -1;
    int rc = rtp_shm_name(session, shm->name, diag);
    if (rc)
        return rc;
    shm->size = rtp_shm_segment_size(sizes, type);
    /* tmpfs gives pages on first touch: a segment bigger than the free
     * space (Docker's default /dev/shm is 64 MiB) would die of SIGBUS
     * halfway through the conversion */
    struct statvfs fs;
    if (statvfs(SHM_DIR, &fs) == 0) {
        uint64_t avail = (uint64_t)fs.f_bavail * fs.f_frsize;
        if (avail < shm->size) {
            char b2[32], b3[32];
            shm->nospace = true;
            return rtp_diag_set(diag, RTP_ESHM,
                                "shared memory %s needs %s but %s has %s free (of %s): make "
                                "%s larger (docker run --shm-size, or mount -o remount,size=N "
                                "%s)",
                                shm->name, rtp_volume_bytes_str(shm->size, b1), SHM_DIR,
                                rtp_volume_bytes_str(avail, b2),
                                rtp_volume_bytes_str((uint64_t)fs.f_blocks * fs.f_frsize, b3),
                                SHM_DIR, SHM_DIR);
        }
    }
    shm->fd = shm_open(shm->name, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (shm->fd < 0) {
        struct rtp_shm_header h;
        if (errno == EEXIST && read_header(shm->name, &h))
            return rtp_diag_set(diag, RTP_EEXIST,
                                "shared memory %s exists and belongs to live "
                                "pid %llu: choose another --session",
                                shm->name, (unsigned long long)h.creator_pid);
        if (errno == EEXIST)
            return rtp_diag_set(diag, RTP_EEXIST,
                                "shared memory %s exists and is not a "
                                "loader's: remove it or choose another "
                                "--session",
                                shm->name);
        return rtp_diag_set(diag, RTP_ESHM, "shm_open %s: %s", shm->name, strerror(errno));
    }
    shm->linked = true;
    if (ftruncate(shm->fd, (off_t)shm->size) != 0) {
        rc = rtp_diag_set(diag, RTP_ESHM, "shared memory %s: size %s: %s", shm->name,
                          rtp_volume_bytes_str(shm->size, b1), strerror(errno));
        goto out_destroy;
    }
    /* every page now, so a full tmpfs (another writer since statvfs) is an
     * error here and not a SIGBUS later */
    int e = posix_fallocate(shm->fd, 0, (off_t)shm->size);
    if (e != 0 && e != EOPNOTSUPP && e != EINVAL) {
        shm->nospace = e == ENOSPC;
        rc = rtp_diag_set(diag, RTP_ESHM, "shared memory %s: cannot allocate %s in %s: %s",
                          shm->name, rtp_volume_bytes_str(shm->size, b1), SHM_DIR, strerror(e));
        goto out_destroy;
    }
    /* no MAP_POPULATE: mapped a chunk at a time as the conversion writes
     * (loader/quantize.c, rtp_prefault), so the loader's RSS grows with the
     * segment while the source's pages go (rtp_serve_opts.release_source):
     * one volume at the peak, not two */
    void *p = mmap(NULL, (size_t)shm->size, PROT_READ | PROT_WRITE, MAP_SHARED, shm->fd, 0);
    if (p == MAP_FAILED) {
        rc = rtp_diag_set(diag, RTP_ESHM, "shared memory %s: map %s: %s", shm->name,
                          rtp_volume_bytes_str(shm->size, b1), strerror(errno));
        goto out_destroy;
    }
    shm->base = p;
    shm->hdr = p;
    shm->voxels = shm->base + RTP_SHM_HEADER_SIZE;
    struct rtp_shm_header *h = shm->hdr;
    rtp_shm_header_init(h, sizes, type, generation); /* ready = 0 */
    h->creator_pid = (uint64_t)getpid();
    h->creator_start = proc_start(getpid());
    h->uid = (uint32_t)getuid();
    return 0;
out_destroy:
    rtp_shm_destroy(shm);
    return rc;
}

void rtp_shm_destroy(struct rtp_shm *shm)
{
    if (!shm)
        return;
    if (shm->base)
        munmap(shm->base, (size_t)shm->size);
    shm->base = NULL;
    shm->hdr = NULL;
    shm->voxels = NULL;
    if (shm->fd >= 0)
        close(shm->fd);
    shm->fd = -1;
    if (shm->linked)
        shm_unlink(shm->name);
    shm->linked = false;
}
