/* tests/loader/util: small helpers the loader's tests share — scratch paths
 * under $RTP_TMP, writing files, and checks on diagnostics. */
#ifndef RTP_TESTS_LOADER_UTIL_H
#define RTP_TESTS_LOADER_UTIL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"

/* "$RTP_TMP/loader-<pid>-name" (or /tmp when RTP_TMP is unset). */
const char *tu_path(const char *name);
/* Removes every file tu_path made for this process (call at the end). */
void tu_cleanup(void);
/* Writes len bytes to path; returns 0 or -1. */
int tu_write(const char *path, const void *data, size_t len);
/* Reads the whole file into a malloc'ed buffer; NULL on failure. */
uint8_t *tu_read(const char *path, size_t *len);
/* True when diag's text contains every one of the strings, ended by TU_END. */
#define TU_END ((const char *)NULL)
bool tu_diag_has(const struct rtp_diag *diag, ...);
/* The seed raw header followed by count voxels of vsize bytes from data. */
int tu_write_seed(const char *path, uint16_t x, uint16_t y, uint16_t z, uint8_t bits,
                  const void *data);

#endif
