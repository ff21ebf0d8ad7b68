/* FP64 throughput of one core: independent chains of vector FMAs (and of mul + add, what a
   kernel without FMA contraction can issue), zmm (8 doubles) and ymm (4 doubles).
   Returns flops per second; bench/kernel.py calls it through ctypes. Built with -march=native:
   the zmm functions exist only where the host has AVX-512 (vector_doubles() says which). */
#include <immintrin.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

#define CHAINS 12

#ifdef __AVX512F__
int vector_doubles(void) { return 8; }

double peak_zmm_fma(long iters, double *sink) {
    __m512d a[CHAINS], b = _mm512_set1_pd(0.999999), c = _mm512_set1_pd(1e-7);
    for (int i = 0; i < CHAINS; i++) a[i] = _mm512_set1_pd(1.0 + i);
    double t = now();
    for (long k = 0; k < iters; k++)
        for (int i = 0; i < CHAINS; i++) a[i] = _mm512_fmadd_pd(a[i], b, c);
    t = now() - t;
    __m512d s = a[0];
    for (int i = 1; i < CHAINS; i++) s = _mm512_add_pd(s, a[i]);
    *sink = _mm512_reduce_add_pd(s);
    return (double)iters * CHAINS * 8 * 2 / t;
}

double peak_zmm_muladd(long iters, double *sink) {
    __m512d a[CHAINS], m[CHAINS], b = _mm512_set1_pd(0.999999), c = _mm512_set1_pd(1e-7);
    for (int i = 0; i < CHAINS; i++) { a[i] = _mm512_set1_pd(1.0 + i); m[i] = _mm512_set1_pd(2.0 + i); }
    double t = now();
    for (long k = 0; k < iters; k++)
        for (int i = 0; i < CHAINS; i++) { a[i] = _mm512_add_pd(a[i], c); m[i] = _mm512_mul_pd(m[i], b); }
    t = now() - t;
    __m512d s = a[0];
    for (int i = 1; i < CHAINS; i++) s = _mm512_add_pd(_mm512_add_pd(s, a[i]), m[i]);
    *sink = _mm512_reduce_add_pd(s);
    return (double)iters * CHAINS * 8 * 2 / t;
}

#else
int vector_doubles(void) { return 4; }
#endif

double peak_ymm_fma(long iters, double *sink) {
    __m256d a[CHAINS], b = _mm256_set1_pd(0.999999), c = _mm256_set1_pd(1e-7);
    for (int i = 0; i < CHAINS; i++) a[i] = _mm256_set1_pd(1.0 + i);
    double t = now();
    for (long k = 0; k < iters; k++)
        for (int i = 0; i < CHAINS; i++) a[i] = _mm256_fmadd_pd(a[i], b, c);
    t = now() - t;
    double out[4];
    __m256d s = a[0];
    for (int i = 1; i < CHAINS; i++) s = _mm256_add_pd(s, a[i]);
    _mm256_storeu_pd(out, s);
    *sink = out[0] + out[1] + out[2] + out[3];
    return (double)iters * CHAINS * 4 * 2 / t;
}
