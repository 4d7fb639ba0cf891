/* tests/fuzz/fuzz_nifti: libFuzzer target for the NIfTI-1/-2 reader; a
 * gzip magic makes the scratch file a .nii.gz. */
#include "tests/fuzz/fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct rtp_volume_read_opts o = {.format = RTP_VOLUME_FORMAT_NIFTI};
    bool gz = size >= 2 && data[0] == 0x1f && data[1] == 0x8b;
    rtp_fuzz_volume(data, size, gz ? ".nii.gz" : ".nii", &o);
    return 0;
}
