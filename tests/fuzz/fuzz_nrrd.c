/* tests/fuzz/fuzz_nrrd: libFuzzer target for the NRRD reader (Teem). */
#include "tests/fuzz/fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct rtp_volume_read_opts o = {.format = RTP_VOLUME_FORMAT_NRRD};
    rtp_fuzz_volume(data, size, ".nrrd", &o);
    return 0;
}
