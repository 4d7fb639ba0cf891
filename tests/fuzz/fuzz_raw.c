/* tests/fuzz/fuzz_raw: libFuzzer target for plain raw; the first 6 bytes
 * choose the flags (sizes 1..16 each, type, endian, skip), the rest is the
 * file. */
#include "tests/fuzz/fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 6)
        return 0;
    struct rtp_volume_read_opts o = {.format = RTP_VOLUME_FORMAT_RAW};
    for (int i = 0; i < 3; i++)
        o.raw_sizes[i] = (uint32_t)(data[i] % 16) + 1;
    o.raw_type = (enum rtp_voxel)(data[3] % (RTP_VOXEL_COUNT - 1) + 1);
    o.raw_big_endian = data[4] & 1;
    o.raw_skip = data[5] % 32;
    rtp_fuzz_volume(data + 6, size - 6, ".bin", &o);
    return 0;
}
