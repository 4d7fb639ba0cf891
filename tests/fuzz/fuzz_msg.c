/* Fuzz target for the message decoder: whatever decodes must validate and
 * re-encode to exactly the same bytes (the encoding is canonical). */
#include <stdlib.h>
#include <string.h>

#include "proto/proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct rtp_msg m;
    struct rtp_diag diag;
    if (rtp_msg_decode(data, size, &m, &diag) != 0)
        return 0;
    size_t need = rtp_msg_encoded_size(&m);
    uint8_t *buf = malloc(need ? need : 1);
    size_t len = 0;
    if (!buf)
        return 0;
    if (need != size || rtp_msg_encode(&m, buf, need, &len, &diag) != 0 || len != size ||
        memcmp(buf, data, size) != 0)
        abort();
    free(buf);
    return 0;
}
