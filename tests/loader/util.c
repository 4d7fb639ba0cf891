/* tests/loader/util: helpers shared by the loader's tests (see util.h). */
#include <dirent.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tests/loader/util.h"

const char *tu_path(const char *name)
{
    static char buf[8][512];
    static int next;
    char *b = buf[next++ % 8];
    const char *t = getenv("RTP_TMP");
    snprintf(b, 512, "%s/loader-%d-%s", t && *t ? t : "/tmp", (int)getpid(), name);
    return b;
}

void tu_cleanup(void)
{
    const char *t = getenv("RTP_TMP");
    const char *dir = t && *t ? t : "/tmp";
    char prefix[64];
    int n = snprintf(prefix, sizeof prefix, "loader-%d-", (int)getpid());
    DIR *d = opendir(dir);
    if (!d)
        return;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (strncmp(e->d_name, prefix, (size_t)n) != 0)
            continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        unlink(path);
    }
    closedir(d);
}

int tu_write(const char *path, const void *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    size_t n = len ? fwrite(data, 1, len, f) : 0;
    return fclose(f) == 0 && n == len ? 0 : -1;
}

uint8_t *tu_read(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *b = malloc(n > 0 ? (size_t)n : 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    *len = (size_t)n;
    return b;
}

bool tu_diag_has(const struct rtp_diag *diag, ...)
{
    va_list ap;
    va_start(ap, diag);
    bool ok = true;
    const char *s;
    while ((s = va_arg(ap, const char *)) != NULL)
        if (!strstr(diag->msg, s))
            ok = false;
    va_end(ap);
    if (!ok)
        printf("# diag was: %s\n", diag->msg);
    return ok;
}

int tu_write_seed(const char *path, uint16_t x, uint16_t y, uint16_t z, uint8_t bits,
                  const void *data)
{
    size_t n = (size_t)x * y * z * (bits / 8);
    uint8_t *b = malloc(7 + n);
    if (!b)
        return -1;
    uint16_t s[3] = {x, y, z};
    for (int i = 0; i < 3; i++) {
        b[2 * i] = (uint8_t)(s[i] & 0xff);
        b[2 * i + 1] = (uint8_t)(s[i] >> 8);
    }
    b[6] = bits;
    memcpy(b + 7, data, n);
    int rc = tu_write(path, b, 7 + n);
    free(b);
    return rc;
}
