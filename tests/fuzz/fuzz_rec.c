/* Fuzz target for the recorded-message reader: any file content is read to
 * its end or refused with an error, never a crash or an oversized read. */
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "proto/record.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[] = "/tmp/rtp-fuzz-rec.XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0)
        return 0;
    if (write(fd, data, size) != (ssize_t)size) {
        close(fd);
        unlink(path);
        return 0;
    }
    close(fd);
    struct rtp_diag diag;
    struct rtp_rec_reader *r = rtp_rec_open(path, &diag);
    struct rtp_rec_entry e;
    while (r && rtp_rec_read(r, &e, &diag) == 1)
        ;
    rtp_rec_free(&r);
    unlink(path);
    return 0;
}
