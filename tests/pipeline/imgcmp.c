/* imgcmp: compares two PNG (8-bit RGB) or two PFM images for the pipeline
 * tests and says what differs: the share of pixels within a tolerance, the
 * largest difference and where, and pixels that are background in one only. */
#include <math.h>
#include <png.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct img {
    unsigned w, h, ch;
    float *px; /* rows top first */
};

static int read_png(const char *path, struct img *im)
{
    png_image p;
    memset(&p, 0, sizeof p);
    p.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&p, path)) {
        fprintf(stderr, "imgcmp: %s: %s\n", path, p.message);
        return -1;
    }
    p.format = PNG_FORMAT_RGB;
    size_t n = PNG_IMAGE_SIZE(p);
    uint8_t *b = malloc(n);
    if (!b || !png_image_finish_read(&p, NULL, b, 0, NULL)) {
        fprintf(stderr, "imgcmp: %s: %s\n", path, b ? p.message : "no memory");
        free(b);
        png_image_free(&p);
        return -1;
    }
    im->w = p.width;
    im->h = p.height;
    im->ch = 3;
    im->px = calloc(n, sizeof(float));
    for (size_t i = 0; im->px && i < n; i++)
        im->px[i] = b[i];
    free(b);
    return im->px ? 0 : -1;
}

static int read_pfm(const char *path, struct img *im)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return -1;
    }
    char tag[3] = {0};
    float scale;
    int rc = -1;
    if (fscanf(f, "%2s %u %u %f", tag, &im->w, &im->h, &scale) != 4 || fgetc(f) != '\n' ||
        (strcmp(tag, "Pf") != 0 && strcmp(tag, "PF") != 0) || !im->w || !im->h || im->w > 16384 ||
        im->h > 16384 || scale >= 0) {
        fprintf(stderr, "imgcmp: %s: not a little-endian PFM header\n", path);
        goto out;
    }
    im->ch = tag[1] == 'F' ? 3 : 1;
    size_t row = (size_t)im->w * im->ch;
    im->px = calloc(row * im->h, sizeof(float));
    if (!im->px)
        goto out;
    for (uint32_t y = im->h; y-- > 0;)
        if (fread(im->px + y * row, sizeof(float), row, f) != row) {
            fprintf(stderr, "imgcmp: %s: truncated at row %u\n", path, y);
            goto out;
        }
    rc = 0;
out:
    fclose(f);
    return rc;
}

static int load(const char *path, struct img *im)
{
    size_t n = strlen(path);
    if (n > 4 && strcmp(path + n - 4, ".pfm") == 0)
        return read_pfm(path, im);
    return read_png(path, im);
}

int main(int argc, char **argv)
{
    double tol = 2, frac = 0.999;
    bool rel = false;
    int i = 1;
    for (; i < argc && argv[i][0] == '-' && argv[i][1] == '-'; i += 2) {
        if (i + 1 >= argc)
            break;
        if (strcmp(argv[i], "--tol") == 0)
            tol = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--frac") == 0)
            frac = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--rel") == 0)
            rel = atoi(argv[i + 1]) != 0;
        else
            break;
    }
    if (argc - i != 2) {
        fprintf(stderr, "usage: imgcmp [--tol T] [--frac F] [--rel 0|1] A B "
                        "(PNG or PFM; T absolute, or relative with --rel 1)\n");
        return 2;
    }
    struct img a = {0}, b = {0};
    if (load(argv[i], &a) || load(argv[i + 1], &b)) {
        free(a.px);
        free(b.px);
        return 2;
    }
    if (a.w != b.w || a.h != b.h || a.ch != b.ch) {
        printf("imgcmp: sizes differ: %ux%ux%u vs %ux%ux%u\n", a.w, a.h, a.ch, b.w, b.h, b.ch);
        free(a.px);
        free(b.px);
        return 1;
    }
    size_t n = (size_t)a.w * a.h, good = 0, bg_only = 0;
    double worst = 0;
    size_t worst_at = 0;
    for (size_t p = 0; p < n; p++) {
        double m = 0;
        bool bg = false;
        for (uint32_t c = 0; c < a.ch; c++) {
            double x = a.px[p * a.ch + c], y = b.px[p * a.ch + c];
            if (isinf(x) || isinf(y)) {
                if (x != y) {
                    bg = true;
                    m = INFINITY;
                }
                continue;
            }
            double dd = fabs(x - y);
            if (rel)
                dd /= fmax(fabs(x), 1e-6);
            if (dd > m)
                m = dd;
        }
        if (bg)
            bg_only++;
        if (m <= tol)
            good++;
        if (m > worst) {
            worst = m;
            worst_at = p;
        }
    }
    double share = (double)good / n;
    printf("imgcmp: %zu pixels, %zu within %g (%.3f%%), %zu background in one "
           "only, largest difference %g at (%zu, %zu)\n",
           n, good, tol, 100 * share, bg_only, worst, worst_at % a.w, worst_at / a.w);
    free(a.px);
    free(b.px);
    return share >= frac ? 0 : 1;
}
