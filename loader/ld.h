/* loader/ld: one stored word in the file's byte order, for the loops that
 * read voxels as they are in the file (quantize.c, smooth.c); memcpy keeps
 * them free of alignment and aliasing assumptions, and they vectorize. */
#ifndef RTP_LOADER_LD_H
#define RTP_LOADER_LD_H

#include <stdbool.h>
#include <stdint.h>
#include <string.h>

static inline uint16_t rtp_ld16(const uint8_t *p, bool be)
{
    uint16_t w;
    memcpy(&w, p, 2);
    return be ? (uint16_t)(w >> 8 | w << 8) : w;
}

static inline float rtp_ldf(const uint8_t *p, bool be)
{
    uint32_t w;
    memcpy(&w, p, 4);
    if (be)
        w = __builtin_bswap32(w);
    float f;
    memcpy(&f, &w, 4);
    return f;
}

#endif
