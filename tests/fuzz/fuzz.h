/* tests/fuzz/fuzz: what the volume-format fuzz targets share — the libFuzzer
 * entry point, and running a reader plus the conversion on a file. */
#ifndef RTP_TESTS_FUZZ_H
#define RTP_TESTS_FUZZ_H

#include <stddef.h>
#include <stdint.h>

#include "loader/loader.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Writes data to a per-process scratch file ending in suffix, reads it with
 * opts and, when that succeeds, converts it both ways (quantized and
 * keeping the type). Never fails: crashes and sanitizer reports are the
 * findings. */
void rtp_fuzz_volume(const uint8_t *data, size_t size, const char *suffix,
                     const struct rtp_volume_read_opts *opts);

#endif
