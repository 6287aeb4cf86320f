/* Positive control of verify/static.py: one known defect per analyser. Never compiled into anything. */
#include <stdlib.h>

int canary_swappable(int lo, int hi);
int canary_double_free(int n);

int canary_swappable(int lo, int hi)
{
    if (lo > hi) return hi;
    goto out;
out:
    return lo;
}

int canary_double_free(int n)
{
    int *p = malloc(sizeof *p);
    if (p == NULL) {
        return 0;
    }
    free(p);
    free(p);
    return n;
}
