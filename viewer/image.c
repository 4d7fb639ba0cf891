/* viewer/image: the PNG (libpng) writer of rtp-snap's frames and
 * rtp-viewer's screenshots, and rtp-snap's PFM writer; each file written to
 * a temporary name and renamed into place. */
#include <assert.h>
#include <errno.h>
#include <png.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "viewer/view.h"

/* Closes the temporary file and renames it into place; on any error (rc
 * from the writer, or the close or rename failing) removes it, so a reader
 * never sees half a file. */
static int finish(FILE *f, const char *tmp, const char *path, int rc, struct rtp_diag *diag)
{
    if (fclose(f) && !rc)
        rc = rtp_diag_set(diag, RTP_EIO, "%s: %s", tmp, strerror(errno));
    if (!rc && rename(tmp, path))
        rc = rtp_diag_set(diag, RTP_EIO, "rename %s: %s", path, strerror(errno));
    if (rc)
        unlink(tmp);
    return rc;
}

int rtp_view_write_png(const char *path, const uint8_t *rgb, uint32_t w, uint32_t h,
                       ptrdiff_t stride, struct rtp_diag *diag)
{
    char tmp[4200];
    volatile int rc = 0;
    assert(path && rgb && w && h);
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return rtp_diag_set(diag, RTP_EIO, "%s: %s", tmp, strerror(errno));
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!png || !info) {
        rc = rtp_diag_set(diag, RTP_ENOMEM, "%s: libpng setup failed", path);
        goto out_png;
    }
    if (setjmp(png_jmpbuf(png))) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: libpng write failed", path);
        goto out_png;
    }
    png_init_io(png, f);
    png_set_compression_level(png, 1);
    png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (uint32_t y = 0; y < h; y++)
        png_write_row(png, rgb + (ptrdiff_t)y * stride);
    png_write_end(png, NULL);
out_png:
    png_destroy_write_struct(png ? &png : NULL, info ? &info : NULL);
    return finish(f, tmp, path, rc, diag);
}

int rtp_view_write_pfm(const char *path, const float *px, uint32_t w, uint32_t h, int channels,
                       struct rtp_diag *diag)
{
    char tmp[4200];
    int rc = 0;
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return rtp_diag_set(diag, RTP_EIO, "%s: %s", tmp, strerror(errno));
    fprintf(f, "%s\n%u %u\n-1.0\n", channels == 3 ? "PF" : "Pf", w, h);
    size_t row = (size_t)w * channels;
    for (uint32_t y = h; y-- > 0;)
        if (fwrite(px + y * row, sizeof(float), row, f) != row)
            rc = rtp_diag_set(diag, RTP_EIO, "%s: %s", tmp, strerror(errno));
    return finish(f, tmp, path, rc, diag);
}
