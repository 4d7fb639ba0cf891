/* tests/fuzz/fuzz_seed: libFuzzer target for the seed raw reader; the
 * first byte's low bit picks --signed. */
#include "tests/fuzz/fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct rtp_volume_read_opts o = {.format = RTP_VOLUME_FORMAT_SEED};
    o.is_signed = size > 6 && (data[6] & 0x80);
    rtp_fuzz_volume(data, size, ".raw", &o);
    return 0;
}
