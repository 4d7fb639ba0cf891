/* tests/fuzz/fuzz_meta: libFuzzer target for the MetaImage reader; the
 * bytes are an .mha (header, then attached or compressed voxels). */
#include "tests/fuzz/fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct rtp_volume_read_opts o = {.format = RTP_VOLUME_FORMAT_META};
    rtp_fuzz_volume(data, size, ".mha", &o);
    return 0;
}
