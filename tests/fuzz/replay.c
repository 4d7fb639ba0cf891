/* tests/fuzz/replay: runs a fuzz target without libFuzzer over saved
 * corpora (SQLite fuzzcheck style): every file of every directory given
 * is fed to LLVMFuzzerTestOneInput once; one TAP line per directory. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "tests/fuzz/fuzz.h"

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static int replay_dir(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return -1;
    char **names = NULL;
    size_t n = 0, cap = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.')
            continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            char **nn = realloc(names, cap * sizeof *names);
            if (!nn)
                break;
            names = nn;
        }
        names[n++] = strdup(e->d_name);
    }
    closedir(d);
    if (n)
        qsort(names, n, sizeof *names, by_name);
    int count = 0;
    for (size_t i = 0; i < n; i++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        FILE *f = fopen(path, "rb");
        struct stat st;
        if (f && fstat(fileno(f), &st) == 0 && S_ISREG(st.st_mode)) {
            size_t len = (size_t)st.st_size;
            uint8_t *buf = malloc(len ? len : 1);
            if (buf && fread(buf, 1, len, f) == len) {
                LLVMFuzzerTestOneInput(buf, len);
                count++;
            }
            free(buf);
        }
        if (f)
            fclose(f);
        free(names[i]);
    }
    free(names);
    return count;
}

int main(int argc, char **argv)
{
    int failed = 0;
    if (argc < 2) {
        fprintf(stderr, "usage: %s CORPUS_DIR...\n", argv[0]);
        return 2;
    }
    for (int i = 1; i < argc; i++) {
        const char *name = strrchr(argv[i], '/');
        name = name && name[1] ? name + 1 : argv[i];
        int n = replay_dir(argv[i]);
        if (n > 0) {
            printf("ok - fuzz %s corpus (%d inputs)\n", name, n);
        } else {
            printf("not ok - fuzz %s corpus: %s\n", name,
                   n < 0 ? "cannot open the directory" : "no inputs");
            failed++;
        }
        fflush(stdout);
    }
    return failed ? 1 : 0;
}
