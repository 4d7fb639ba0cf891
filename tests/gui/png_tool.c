/* tests/gui/png_tool: small PNG checks for the GUI tests (no imagemagick):
 *   png_tool size A            -> "W H"
 *   png_tool diff A B [X Y W H] -> pixels that differ (in the rectangle)
 *   png_tool pixel A X Y       -> "R G B"
 *   png_tool unlike A X Y W H  -> pixels in the rectangle unlike its first
 *   png_tool far A B TOL       -> pixels with a channel more than TOL apart */
#include <png.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static unsigned char *load(const char *path, png_image *img)
{
    memset(img, 0, sizeof *img);
    img->version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(img, path)) {
        fprintf(stderr, "png_tool: %s: %s\n", path, img->message);
        return NULL;
    }
    img->format = PNG_FORMAT_RGB;
    unsigned char *buf = malloc(PNG_IMAGE_SIZE(*img));
    if (!buf || !png_image_finish_read(img, NULL, buf, 0, NULL)) {
        fprintf(stderr, "png_tool: %s: %s\n", path, img->message);
        free(buf);
        return NULL;
    }
    return buf;
}

int main(int argc, char **argv)
{
    png_image a, b;
    unsigned char *pa, *pb;
    if (argc >= 3 && !strcmp(argv[1], "size")) {
        if (!(pa = load(argv[2], &a)))
            return 1;
        printf("%u %u\n", a.width, a.height);
        free(pa);
        return 0;
    }
    if (argc == 5 && !strcmp(argv[1], "pixel")) {
        if (!(pa = load(argv[2], &a)))
            return 1;
        unsigned x = (unsigned)atoi(argv[3]), y = (unsigned)atoi(argv[4]);
        if (x >= a.width || y >= a.height) {
            fprintf(stderr, "png_tool: %u,%u outside %ux%u\n", x, y, a.width, a.height);
            free(pa);
            return 1;
        }
        unsigned char *p = pa + 3 * ((size_t)y * a.width + x);
        printf("%u %u %u\n", p[0], p[1], p[2]);
        free(pa);
        return 0;
    }
    if (argc == 7 && !strcmp(argv[1], "unlike")) {
        if (!(pa = load(argv[2], &a)))
            return 1;
        long x0 = atol(argv[3]), y0 = atol(argv[4]), n = 0;
        long x1 = x0 + atol(argv[5]), y1 = y0 + atol(argv[6]);
        if (x0 < 0 || y0 < 0 || x1 > (long)a.width || y1 > (long)a.height || x1 <= x0 || y1 <= y0) {
            fprintf(stderr, "png_tool: rectangle outside %ux%u\n", a.width, a.height);
            free(pa);
            return 1;
        }
        const unsigned char *ref = pa + 3 * ((size_t)y0 * a.width + (size_t)x0);
        for (long y = y0; y < y1; y++)
            for (long x = x0; x < x1; x++)
                if (memcmp(pa + 3 * ((size_t)y * a.width + (size_t)x), ref, 3) != 0)
                    n++;
        printf("%ld\n", n);
        free(pa);
        return 0;
    }
    if (argc == 5 && !strcmp(argv[1], "far")) {
        if (!(pa = load(argv[2], &a)))
            return 1;
        if (!(pb = load(argv[3], &b))) {
            free(pa);
            return 1;
        }
        int tol = atoi(argv[4]);
        long n = 0;
        if (a.width != b.width || a.height != b.height) {
            printf("size %ux%u vs %ux%u\n", a.width, a.height, b.width, b.height);
            free(pa);
            free(pb);
            return 1;
        }
        for (size_t i = 0; i < (size_t)a.width * a.height; i++) {
            bool far = false;
            for (int c = 0; c < 3; c++)
                far = far || abs((int)pa[3 * i + c] - (int)pb[3 * i + c]) > tol;
            n += far;
        }
        printf("%ld\n", n);
        free(pa);
        free(pb);
        return 0;
    }
    if ((argc == 4 || argc == 8) && !strcmp(argv[1], "diff")) {
        if (!(pa = load(argv[2], &a)))
            return 1;
        if (!(pb = load(argv[3], &b))) {
            free(pa);
            return 1;
        }
        if (a.width != b.width || a.height != b.height) {
            printf("size %ux%u vs %ux%u\n", a.width, a.height, b.width, b.height);
            free(pa);
            free(pb);
            return 1;
        }
        long x0 = 0, y0 = 0, w = a.width, h = a.height, n = 0;
        if (argc == 8) {
            x0 = atol(argv[4]);
            y0 = atol(argv[5]);
            w = atol(argv[6]);
            h = atol(argv[7]);
        }
        for (long y = y0; y < y0 + h && y < (long)a.height; y++)
            for (long x = x0; x < x0 + w && x < (long)a.width; x++)
                if (x >= 0 && y >= 0 &&
                    memcmp(pa + 3 * ((size_t)y * a.width + x), pb + 3 * ((size_t)y * a.width + x),
                           3) != 0)
                    n++;
        printf("%ld\n", n);
        free(pa);
        free(pb);
        return 0;
    }
    fprintf(stderr, "usage: png_tool size A | diff A B [X Y W H] | pixel A X Y | "
                    "unlike A X Y W H | far A B TOL\n");
    return 2;
}
