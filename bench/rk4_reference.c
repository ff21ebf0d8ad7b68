/* Yardstick for bench/kernel.py: the same RK4 step of Eq. (18) (fixed regimes, tabulated
   coefficients, N planets) written as plain C, compiled with -O2. Not used by the product. */
#include <math.h>
#include <string.h>

static void rhs(int n, const double *y, const double *c, const long *regime, const double *m, double *out) {
    double fs[16], fr[16];
    double d1 = m[8], d2 = m[9], zs = m[10], zr = m[11];
    for (int i = 0; i < n; i++) {
        long r = regime[i];
        fs[i] = r == 1 ? c[i] * (y[i] - d1) + zs * y[n + i] : (r == -1 ? c[i] * (y[i] + d1) + zs * y[n + i] : 0.0);
        r = regime[n + i];
        fr[i] = r == 1 ? c[n + i] * (y[2 * n + i] - d2) + zr * y[3 * n + i]
              : (r == -1 ? c[n + i] * (y[2 * n + i] + d2) + zr * y[3 * n + i] : 0.0);
    }
    double s1 = 0, s2 = 0, s3 = 0;
    for (int i = 0; i < n; i++) { s1 += c[2 * n + i] * fs[i]; s3 += c[4 * n + i] * fs[i]; s2 += c[5 * n + i] * fr[i]; }
    double cw = c[7 * n];
    double bs = m[4] - m[6] * cw - (m[1] * s1 + m[3] * s2);
    double br = m[5] - m[7] * cw - (m[3] * s3 + m[3] * s2);
    for (int i = 0; i < n; i++) {
        double planet = m[2] * (c[3 * n + i] * fs[i] - c[6 * n + i] * fr[i]);
        out[i] = y[n + i]; out[n + i] = bs - planet; out[2 * n + i] = y[3 * n + i]; out[3 * n + i] = br + planet;
    }
}

/* table: (n_steps, 3, ncoef); returns nothing, advances y over `periods` periods */
void run_rk4(int n, double *y, const double *table, int n_steps, int ncoef, const double *dt,
             const double *model, int periods) {
    int nd = 4 * n;
    double k1[64], k2[64], k3[64], k4[64], tmp[64];
    long regime[32];
    for (int i = 0; i < 2 * n; i++) regime[i] = 1;
    for (int p = 0; p < periods; p++)
        for (int s = 0; s < n_steps; s++) {
            const double *c0 = table + (long)s * 3 * ncoef, *cm = c0 + ncoef, *c1 = cm + ncoef;
            double h = dt[s];
            rhs(n, y, c0, regime, model, k1);
            for (int q = 0; q < nd; q++) tmp[q] = y[q] + 0.5 * h * k1[q];
            rhs(n, tmp, cm, regime, model, k2);
            for (int q = 0; q < nd; q++) tmp[q] = y[q] + 0.5 * h * k2[q];
            rhs(n, tmp, cm, regime, model, k3);
            for (int q = 0; q < nd; q++) tmp[q] = y[q] + h * k3[q];
            rhs(n, tmp, c1, regime, model, k4);
            for (int q = 0; q < nd; q++) y[q] += h / 6.0 * (k1[q] + 2 * k2[q] + 2 * k3[q] + k4[q]);
        }
}
