/* tests/bench/loader_mkvol: writes a seed raw u16 volume of N^3 voxels (a
 * smooth CT-like field with noise) for the loader benchmark.
 * usage: loader-bench-mkvol FILE N */
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv)
{
    if (argc != 3)
        return 2;
    long n = atol(argv[2]);
    if (n < 1 || n > 4096)
        return 2;
    FILE *f = fopen(argv[1], "wb");
    if (!f)
        return 1;
    unsigned char h[7] = {(unsigned char)(n & 255),
                          (unsigned char)(n >> 8),
                          (unsigned char)(n & 255),
                          (unsigned char)(n >> 8),
                          (unsigned char)(n & 255),
                          (unsigned char)(n >> 8),
                          16};
    fwrite(h, 1, 7, f);
    unsigned short *row = malloc((size_t)n * 2);
    unsigned seed = 1;
    for (long z = 0; z < n; z++)
        for (long y = 0; y < n; y++) {
            for (long x = 0; x < n; x++) {
                long dx = x - n / 2, dy = y - n / 2, dz = z - n / 2;
                long r2 = dx * dx + dy * dy + dz * dz;
                seed = seed * 1103515245u + 12345u;
                long v = r2 < n * n / 9 ? 3000 : r2 < n * n / 5 ? 1200 : 50;
                v += (long)((seed >> 16) & 63);
                row[x] = (unsigned short)v;
            }
            fwrite(row, 2, (size_t)n, f);
        }
    free(row);
    return fclose(f) == 0 ? 0 : 1;
}
