/* proto/util: small helpers every stage uses: the clock, the grow-only
 * buffer and the parsers for command-line values ("512x512x128", "1,2,3",
 * "true"). */
#include "proto/proto.h"

#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

uint64_t rtp_now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

void rtp_prefault(const void *p, size_t n, bool write)
{
    if (n == 0)
        return;
    uintptr_t page = (uintptr_t)sysconf(_SC_PAGESIZE);
    uint8_t *a = (uint8_t *)p - (uintptr_t)p % page;
    size_t len = (size_t)((const uint8_t *)p + n - a);
#if defined(MADV_POPULATE_WRITE) && defined(MADV_POPULATE_READ)
    madvise(a, len, write ? MADV_POPULATE_WRITE : MADV_POPULATE_READ);
#else
    (void)a;
    (void)len;
    (void)write;
#endif
}

int rtp_grow(void **p, size_t *cap, size_t need)
{
    void *q;
    assert(p && cap);
    if (need == 0 || need <= *cap)
        return 0;
    q = realloc(*p, need);
    if (!q)
        return RTP_ENOMEM;
    *p = q;
    *cap = need;
    return 0;
}

/* Parses n unsigned integers > 0 separated by 'x' or ','. */
static int parse_dims(const char *s, uint32_t *out, int n)
{
    if (!s)
        return RTP_EINVAL;
    const char *p = s;
    for (int i = 0; i < n; i++) {
        if (*p < '0' || *p > '9')
            return RTP_EINVAL;
        errno = 0;
        char *end;
        unsigned long v = strtoul(p, &end, 10);
        if (errno || v == 0 || v > UINT32_MAX)
            return RTP_EINVAL;
        out[i] = (uint32_t)v;
        p = end;
        if (i < n - 1) {
            if (*p != 'x' && *p != 'X' && *p != ',')
                return RTP_EINVAL;
            p++;
        }
    }
    return *p ? RTP_EINVAL : 0;
}

int rtp_parse_dims3(const char *s, uint32_t out[3])
{
    return parse_dims(s, out, 3);
}
int rtp_parse_dims2(const char *s, uint32_t out[2])
{
    return parse_dims(s, out, 2);
}

int rtp_parse_u32(const char *s, uint32_t lo, uint32_t hi, uint32_t *out)
{
    if (!s || *s < '0' || *s > '9')
        return RTP_EINVAL;
    errno = 0;
    char *end;
    unsigned long v = strtoul(s, &end, 10);
    if (errno || *end || v < lo || v > hi)
        return RTP_EINVAL;
    *out = (uint32_t)v;
    return 0;
}

int rtp_parse_f32(const char *s, float lo, float hi, unsigned open, float *out)
{
    if (!s)
        return RTP_EINVAL;
    errno = 0;
    char *end;
    float v = strtof(s, &end);
    if (errno || end == s || *end || !isfinite(v))
        return RTP_EINVAL;
    if ((open & RTP_OPEN_LO) ? !(v > lo) : !(v >= lo))
        return RTP_EINVAL;
    if ((open & RTP_OPEN_HI) ? !(v < hi) : !(v <= hi))
        return RTP_EINVAL;
    *out = v;
    return 0;
}

int rtp_parse_vec3(const char *s, float out[3])
{
    if (!s)
        return RTP_EINVAL;
    const char *p = s;
    for (int i = 0; i < 3; i++) {
        errno = 0;
        char *end;
        float v = strtof(p, &end);
        if (end == p || errno || !isfinite(v))
            return RTP_EINVAL;
        out[i] = v;
        p = end;
        if (i < 2) {
            if (*p != ',')
                return RTP_EINVAL;
            p++;
        }
    }
    return *p ? RTP_EINVAL : 0;
}

int rtp_parse_bool(const char *s, bool *out)
{
    static const char *const yes[] = {"true", "yes", "1", "on"};
    static const char *const no[] = {"false", "no", "0", "off"};
    if (!s)
        return RTP_EINVAL;
    for (size_t i = 0; i < 4; i++) {
        if (strcasecmp(s, yes[i]) == 0) {
            *out = true;
            return 0;
        }
        if (strcasecmp(s, no[i]) == 0) {
            *out = false;
            return 0;
        }
    }
    return RTP_EINVAL;
}

void rtp_answered_add(struct rtp_answered *a, uint64_t id)
{
    a->id[a->next] = id;
    a->next = (a->next + 1) % RTP_ANSWERED_MAX;
    if (a->n < RTP_ANSWERED_MAX)
        a->n++;
}

bool rtp_answered_has(const struct rtp_answered *a, uint64_t id)
{
    for (uint32_t i = 0; i < a->n; i++)
        if (a->id[i] == id)
            return true;
    return false;
}
