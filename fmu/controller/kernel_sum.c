/* LS-SVM kernel expansion f(z) = sum_i coef_i K(z, s_i) of the native feed-forward controller.
 *
 * Template: lsffc_cosim.control.native.kernel_sum_native fills the @FIELDS@ (the model's support vectors and
 * coefficients become static const arrays). CasADi's Importer compiles the filled file for evaluation in Python,
 * and code generation inlines the body between the CASADIEXTERNAL markers into model_gen.c, so the FMU and the
 * Python reference run the same C.
 *
 * Kernels (lsffc_cosim.learning.kernels): KIND 0 = RBF exp(-|z - s|^2 / (2 sigma2)), with the distance taken as
 * max(|s|^2 - 2 s.z + |z|^2, 0) and |s|^2 precomputed, as the Python model does it; KIND 1 = poly (s.z + coef0)^p.
 *
 * Speed: the work is M x D multiply-adds of s_i.z. Support vectors are row-major (each one contiguous) and taken
 * eight at a time, each with two partial sums (even and odd features): with GCC/clang on x86_64 one SSE2 register
 * per support vector, eight independent chains (a single running sum, as CasADi's own loop has, is bound by the
 * add latency and does not vectorise without -ffast-math); elsewhere, or with -DLSFFC_KERNEL_PLAIN_C, plain C
 * with the same partial sums. The order of every sum is fixed by this source, so both paths and any optimisation
 * level give the same bits (tests), and no instruction beyond baseline x86_64 (SSE2) is used.
 * RBF terms whose exponent is below -746 are skipped: exp underflows to exactly 0 there (exp(-745.14) is already
 * below half the smallest subnormal), so the skip is exact. Comparisons are written so that NaN propagates.
 */
#include <math.h>
/*CASADIMETA
:@NAME@_N_IN 1
:@NAME@_N_OUT 1
:@NAME@_NAME_IN[0] z
:@NAME@_NAME_OUT[0] f
:@NAME@_SPARSITY_IN[0] @SPARSITY_IN@
:@NAME@_SPARSITY_OUT[0] 1 1 0 1 0
*/
/*CASADIEXTERNAL @NAME@ inline=1 */
int @NAME@(const double **arg, double **res, long long int *iw, double *w, int mem) {
  enum { M = @M@, MP = @MP@, D = @D@, KIND = @KIND@, DEGREE = @DEGREE@ };  /* MP: M rounded up to 8 */
  /* beyond 1.5 MiB of support vectors (more than most x86_64 L2 caches hold) prefetch the next block: FMU step
   * at 2000 x 102 38 -> 32 us, 3000 x 102 82 -> 62 us; at 1500 x 102 (1.2 MiB, still in a 2 MiB L2) it cost 13% */
  enum { PREFETCH = MP * D > 196608 };
  static const double sv[MP * D] = {@SV@};  /* s_i = sv[i*D .. i*D+D-1]; rows M..MP-1 are zero */
  static const double sq[MP] = {@SQ@};      /* |s_i|^2 */
  static const double coef[MP] = {@COEF@};
  static const double zeros[D] = {0.0};
  const double neg_gamma = @NEG_GAMMA@, coef0 = @COEF0@;
  const double *z = arg[0] ? arg[0] : zeros;
  double f = 0.0, zz, q0 = 0.0, q1 = 0.0;
  int i, j, k;
  for (j = 0; j + 2 <= D; j += 2) { q0 += z[j] * z[j]; q1 += z[j + 1] * z[j + 1]; }
  if (D & 1) q0 += z[D - 1] * z[D - 1];
  zz = q0 + q1;
  for (i = 0; i < MP; i += 8) {
    double g[8];
#if defined(__GNUC__) && defined(__SSE2__) && !defined(LSFFC_KERNEL_PLAIN_C)
    /* GCC/clang vector extension (SSE2, in every x86_64): lane 0 sums the even features, lane 1 the odd ones */
    typedef double v2 __attribute__((vector_size(16)));
    const double *r = sv + (long)i * D;
    v2 a0 = {0.0, 0.0}, a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0, zj, s;
    const int ahead = PREFETCH && i + 8 < MP;
#define LSFFC_MAC(acc, row) (__builtin_memcpy(&s, r + (row) * D + j, sizeof s), acc += s * zj)
    for (j = 0; j + 2 <= D; j += 2) {
      if (ahead && (j & 7) == 0) {       /* one cache line of each row of the next block */
        for (k = 8; k < 16; k++) __builtin_prefetch(r + k * D + j);
      }
      __builtin_memcpy(&zj, z + j, sizeof zj);
      LSFFC_MAC(a0, 0); LSFFC_MAC(a1, 1); LSFFC_MAC(a2, 2); LSFFC_MAC(a3, 3);
      LSFFC_MAC(a4, 4); LSFFC_MAC(a5, 5); LSFFC_MAC(a6, 6); LSFFC_MAC(a7, 7);
    }
#undef LSFFC_MAC
    if (D & 1) {
      const double zl = z[D - 1];
      a0[0] += r[D - 1] * zl; a1[0] += r[2 * D - 1] * zl; a2[0] += r[3 * D - 1] * zl; a3[0] += r[4 * D - 1] * zl;
      a4[0] += r[5 * D - 1] * zl; a5[0] += r[6 * D - 1] * zl; a6[0] += r[7 * D - 1] * zl; a7[0] += r[8 * D - 1] * zl;
    }
    g[0] = a0[0] + a0[1]; g[1] = a1[0] + a1[1]; g[2] = a2[0] + a2[1]; g[3] = a3[0] + a3[1];
    g[4] = a4[0] + a4[1]; g[5] = a5[0] + a5[1]; g[6] = a6[0] + a6[1]; g[7] = a7[0] + a7[1];
#else
    /* plain C, the same sums in the same order: a* over the even features, b* over the odd ones */
    for (k = 0; k < 8; k += 4) {
      const double *r0 = sv + (long)(i + k) * D, *r1 = r0 + D, *r2 = r1 + D, *r3 = r2 + D;
      double a0 = 0.0, b0 = 0.0, a1 = 0.0, b1 = 0.0, a2 = 0.0, b2 = 0.0, a3 = 0.0, b3 = 0.0;
      for (j = 0; j + 2 <= D; j += 2) {
        const double zj = z[j], zk = z[j + 1];
        a0 += r0[j] * zj; b0 += r0[j + 1] * zk;
        a1 += r1[j] * zj; b1 += r1[j + 1] * zk;
        a2 += r2[j] * zj; b2 += r2[j + 1] * zk;
        a3 += r3[j] * zj; b3 += r3[j + 1] * zk;
      }
      if (D & 1) {
        const double zl = z[D - 1];
        a0 += r0[D - 1] * zl; a1 += r1[D - 1] * zl; a2 += r2[D - 1] * zl; a3 += r3[D - 1] * zl;
      }
      g[k] = a0 + b0; g[k + 1] = a1 + b1; g[k + 2] = a2 + b2; g[k + 3] = a3 + b3;
    }
#endif
    for (k = 0; k < 8 && i + k < M; k++) {
      if (KIND == 0) {
        double d2 = sq[i + k] - 2.0 * g[k] + zz, e;
        if (d2 < 0.0) d2 = 0.0;
        e = d2 * neg_gamma;
        if (!(e < -746.0)) f += coef[i + k] * exp(e);
      } else {
        const double t = g[k] + coef0;
        f += coef[i + k] * (DEGREE == 1 ? t : DEGREE == 2 ? t * t : pow(t, (double)DEGREE));
      }
    }
  }
  if (res[0]) res[0][0] = f;
/*CASADIEXTERNAL*/
  (void)iw; (void)w; (void)mem;
  return 0;
}
