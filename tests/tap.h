/* Minimal TAP assertions for rtpara's C tests: each check prints one numbered
 * line, "ok N - what" or "not ok N - what", as tests/lib/tap.sh does for the
 * shell tests; scripts/run-tests.sh counts those lines. */
#ifndef RTP_TESTS_TAP_H
#define RTP_TESTS_TAP_H

#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>

static int tap_count;
static int tap_failed;

/* Records one check; returns cond so callers can stop on failure. */
static inline bool tap_ok(bool cond, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static inline bool tap_ok(bool cond, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    printf("%s %d - ", cond ? "ok" : "not ok", ++tap_count);
    vprintf(fmt, ap);
    printf("\n");
    va_end(ap);
    fflush(stdout);
    if (!cond)
        tap_failed++;
    return cond;
}

/* Exit status for main(). */
static inline int tap_done(void)
{
    return tap_failed ? 1 : 0;
}

#endif
