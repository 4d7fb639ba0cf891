/* test-net-ratelog: rtp_ratelog_printf prints the first line of a cause,
 * only counts the next ones within RTP_RATELOG_US, then prints again with
 * the count; two causes do not share a limit. stderr goes to a pipe. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "proto/net.h"
#include "tests/tap.h"

static int pipefd[2], saved = -1;

static void capture(void)
{
    fflush(stderr);
    saved = dup(2);
    dup2(pipefd[1], 2);
}

/* Restores stderr and returns what was written since capture(). */
static const char *captured(char *buf, size_t cap)
{
    fflush(stderr);
    dup2(saved, 2);
    close(saved);
    ssize_t n = read(pipefd[0], buf, cap - 1);
    buf[n > 0 ? n : 0] = 0;
    return buf;
}

int main(void)
{
    char out[4096];
    struct rtp_ratelog a = {0}, b = {0};
    if (pipe(pipefd) != 0)
        return 1;
    capture();
    bool first = rtp_ratelog_printf(&a, "peer %d refused", 1);
    bool rest = false;
    for (int i = 2; i <= 5; i++)
        rest |= rtp_ratelog_printf(&a, "peer %d refused", i);
    bool other = rtp_ratelog_printf(&b, "other cause");
    captured(out, sizeof out);
    tap_ok(first && !rest, "the first line of a cause is printed, the next 4 within 1 s are not");
    tap_ok(strcmp(out, "peer 1 refused\nother cause\n") == 0 && other,
           "a second cause has its own limit (got '%s')", out);
    tap_ok(a.suppressed == 4, "4 lines counted as suppressed (%llu)",
           (unsigned long long)a.suppressed);
    usleep(RTP_RATELOG_US + 50000);
    capture();
    bool again = rtp_ratelog_printf(&a, "peer %d refused", 6);
    captured(out, sizeof out);
    tap_ok(again && strncmp(out, "peer 6 refused (4 more like it in 1.", 36) == 0 &&
               strstr(out, " s not shown)\n"),
           "after 1 s the next line is printed with the count (got '%s')", out);
    tap_ok(a.suppressed == 0, "and the count starts again");
    return tap_done();
}
