/* mmtrack's compiled condensing: the prediction and the cost of an LTV tracking problem
 * with parametrized inputs in one call (mmtrack/control/condense.py is the same maths in
 * numpy, the fallback, tested to agree to rounding).
 *
 *   [Psi_{i+1} | psi_{i+1}] = A_i [Psi_i | psi_i] + [B_i Phi_i | r_i],  psi_0 = A_0 dx0 + r_0
 *   H = sum_i w_i [Psi_i' Q_i Psi_i + Phi_i' R Phi_i + D_i' Rr D_i],  D_i = Phi_i - Phi_{i-1}
 *   f = sum_i w_i Psi_i' Q_i (psi_i - xt_i) - w_0 D_0' Rr du_prev
 *
 * Arrays are row-major doubles: A (N, nx, nx), B (N, nx, nu), r (N, nx), U (N, nx, nx) the
 * upper Cholesky factors of Q (Q_i = U_i' U_i), w (N), Rr (nu, nu), Phi (N nu, nt),
 * S (N, nu, nu) and s (N, p) its structure (Phi_i = s_i' (x) S_i: Phi[i nu + a][m nu + c] =
 * s[i][m] S_i[a][c], nt = p nu), T (N, 3, nu, nu) the input weights in those coordinates
 * (S_i' R S_i, S_i' Rr S_i, S_i' Rr S_{i-1}; the last unused at i = 0), dx0 (nx),
 * du_prev (nu), xt (N, nx) or NULL.
 * Out: Psi (N, nx, nt), psi (N, nx), H (nt, nt), f (nt).
 *
 * Structure used: a column of Phi that is zero up to stage s keeps Psi's column zero up to
 * s (the hat basis' later knots), so stage i works on its first `active[i]` columns only;
 * the state cost is Z_i' Z_i with Z_i = sqrt(w_i) U_i Psi_i, one product Z' Z of every
 * stage's rows (upper blocks only, each from the first stage where it is non-zero); the
 * input terms are Kronecker products, (s_i s_j') (x) (S_i' R S_j), on the few non-zero
 * coefficients of s. Products run on blocks of 4 rows x 8 columns held in registers (the
 * column count padded to a multiple of 8 inside). The caller gives the work memory
 * (mm_condense_work doubles); returns 0.
 */
#include <math.h>
#include <string.h>

#define MM_COLS 8

/* 4 doubles as one value (GCC/Clang vector extension: AVX where the machine has it) */
typedef double mm_v4 __attribute__((vector_size(32)));

static inline mm_v4 mm_load(const double* p) {
  mm_v4 v;
  __builtin_memcpy(&v, p, sizeof(v));
  return v;
}

/* C (rows <= 4, 8 columns, stride ldc) (+)= sum_k M(i, k) X(k, 0:8), M(i, k) = M[i si + k sk],
 * X rows of stride ld. */
static inline __attribute__((always_inline)) void mm_block(
    const int rows, int inner, const double* restrict M, int si, int sk,
    const double* restrict X, int ld, double* restrict C, int ldc, int accumulate) {
  mm_v4 acc[4][2] = {{{0.0}}};
  for (int k = 0; k < inner; ++k) {
    const double* restrict x = X + (size_t)k * ld;
    const mm_v4 x0 = mm_load(x), x1 = mm_load(x + 4);
    for (int i = 0; i < rows; ++i) {
      const double m = M[(size_t)i * si + (size_t)k * sk];
      acc[i][0] += m * x0;
      acc[i][1] += m * x1;
    }
  }
  for (int i = 0; i < rows; ++i) {
    double* c = C + (size_t)i * ldc;
    if (accumulate) acc[i][0] += mm_load(c), acc[i][1] += mm_load(c + 4);
    __builtin_memcpy(c, &acc[i][0], sizeof(mm_v4));
    __builtin_memcpy(c + 4, &acc[i][1], sizeof(mm_v4));
  }
}

/* C (rows, 8 nb; stride ld) (+)= M X, M(i, k) = M[i si + k sk] (rows, inner), X (inner, ld) */
static void mm_gemm(int rows, int inner, int nb, const double* M, int si, int sk,
                    const double* X, int ld, double* C, int accumulate) {
  for (int r = 0; r < rows; r += 4) {
    const double* Mr = M + (size_t)r * si;
    double* Cr = C + (size_t)r * ld;
    for (int b = 0; b < nb; ++b) {
      const double* Xb = X + b * MM_COLS;
      double* Cb = Cr + b * MM_COLS;
      switch (rows - r) {
        case 1: mm_block(1, inner, Mr, si, sk, Xb, ld, Cb, ld, accumulate); break;
        case 2: mm_block(2, inner, Mr, si, sk, Xb, ld, Cb, ld, accumulate); break;
        case 3: mm_block(3, inner, Mr, si, sk, Xb, ld, Cb, ld, accumulate); break;
        default: mm_block(4, inner, Mr, si, sk, Xb, ld, Cb, ld, accumulate);
      }
    }
  }
}

/* The number of leading columns of Phi that matter from stage i on, for every i: the
 * columns of basis function m (m nu ... m nu + nu - 1) from its first non-zero stage. */
static void mm_active(int N, int nu, int p, const double* scalar, int* active) {
  for (int i = 0; i < N; ++i) active[i] = 0;
  for (int m = p - 1; m >= 0; --m) {
    int first = 0;
    while (first < N && scalar[(size_t)first * p + m] == 0.0) ++first;
    for (int i = first; i < N; ++i)
      if (active[i] < (m + 1) * nu) active[i] = (m + 1) * nu;
  }
}

/* H (nt, nt) += scale (x (p) y') (x) T, T (nu, nu), on the non-zero entries of x and y */
static void mm_kron_acc(int p, int nu, double scale, const double* x, const double* y,
                        const double* T, int transpose, double* H) {
  const int nt = p * nu;
  for (int m = 0; m < p; ++m) {
    if (x[m] == 0.0) continue;
    for (int n = 0; n < p; ++n) {
      const double g = scale * x[m] * y[n];
      if (g == 0.0) continue;
      for (int a = 0; a < nu; ++a) {
        double* h = H + (size_t)(m * nu + a) * nt + n * nu;
        for (int c = 0; c < nu; ++c) h[c] += g * (transpose ? T[c * nu + a] : T[a * nu + c]);
      }
    }
  }
}

/* The input effort and rate of stage i in H, and at i = 0 the rate's term in f; T: stage
 * i's (S_i' R S_i, S_i' Rr S_i, S_i' Rr S_{i-1}), T - 3 nu^2 the previous stage's. */
static void mm_input_cost(int i, int p, int nu, double w, const double* Rr, const double* S,
                          const double* T, const double* scalar, const double* du_prev,
                          double* H, double* f) {
  const double* s = scalar + (size_t)i * p;
  const size_t n2 = (size_t)nu * nu;
  mm_kron_acc(p, nu, w, s, s, T, 0, H);
  mm_kron_acc(p, nu, w, s, s, T + n2, 0, H);
  if (i) { /* D_i = s_i (x) S_i - s_{i-1} (x) S_{i-1} */
    const double* sp = s - p;
    mm_kron_acc(p, nu, -w, s, sp, T + 2 * n2, 0, H);
    mm_kron_acc(p, nu, -w, sp, s, T + 2 * n2, 1, H);
    mm_kron_acc(p, nu, w, sp, sp, T - 2 * n2, 0, H);
    return;
  }
  for (int c = 0; c < nu; ++c) { /* f -= w_0 D_0' Rr du_prev, D_0 = s_0 (x) S_0 */
    double v = 0.0;             /* (S_0' Rr du_prev)[c] */
    for (int a = 0; a < nu; ++a) {
      double Rd = 0.0;
      for (int b = 0; b < nu; ++b) Rd += Rr[a * nu + b] * du_prev[b];
      v += S[a * nu + c] * Rd;
    }
    for (int m = 0; m < p; ++m) f[m * nu + c] -= w * s[m] * v;
  }
}

/* H (nt, nt) = Z' Z over the rows of every stage (nx each, stride ld): 4 x 8 blocks on and
 * above the diagonal, each summed from the first stage where its columns are active. */
static void mm_gram(int N, int nx, int nt, int ld, const double* Z, const int* active,
                    double* H) {
  double block[4 * MM_COLS];
  for (int a = 0; a < nt; a += 4)
    for (int b = (a / MM_COLS) * MM_COLS; b < nt; b += MM_COLS) {
      int first = 0;
      while (first < N && active[first] <= (a > b ? a : b)) ++first;
      const int rows = (N - first) * nx;
      const double* X = Z + (size_t)first * nx * ld;
      const int h = nt - a < 4 ? nt - a : 4;
      /* M(i, k) = Z[k][a + i]: si = 1, sk = ld */
      switch (h) {
        case 1: mm_block(1, rows, X + a, 1, ld, X + b, ld, block, MM_COLS, 0); break;
        case 2: mm_block(2, rows, X + a, 1, ld, X + b, ld, block, MM_COLS, 0); break;
        case 3: mm_block(3, rows, X + a, 1, ld, X + b, ld, block, MM_COLS, 0); break;
        default: mm_block(4, rows, X + a, 1, ld, X + b, ld, block, MM_COLS, 0);
      }
      for (int i = 0; i < h; ++i)
        for (int j = 0; j < MM_COLS && b + j < nt; ++j)
          if (b + j >= a + i) H[(size_t)(a + i) * nt + b + j] += block[i * MM_COLS + j];
    }
}

/* The size of mm_condense's work memory, in doubles. */
long mm_condense_work(int N, int nx, int nu, int nt) {
  const long ld = (nt + MM_COLS - 1) / MM_COLS * MM_COLS;
  return 2L * N * nx * ld + (long)nu * ld + N;
}

int mm_condense(int N, int nx, int nu, int p, const double* A, const double* B,
                const double* r, const double* dx0, const double* U, const double* w,
                const double* Rr, const double* Phi, const double* S, const double* T,
                const double* scalar, const double* du_prev, const double* xt, double* Psi,
                double* psi, double* H, double* f, double* work) {
  const int nt = p * nu, ld = (nt + MM_COLS - 1) / MM_COLS * MM_COLS;
  double* P = work;                        /* (N, nx, ld) Psi, padded */
  double* Z = P + (size_t)N * nx * ld;     /* (N, nx, ld) sqrt(w) U Psi */
  double* Phip = Z + (size_t)N * nx * ld;  /* (nu, ld) Phi_i, padded */
  int* active = (int*)(Phip + (size_t)nu * ld); /* N ints in N doubles */
  memset(Phip, 0, sizeof(double) * (size_t)nu * ld);
  memset(H, 0, sizeof(double) * (size_t)nt * nt);
  memset(f, 0, sizeof(double) * (size_t)nt);
  mm_active(N, nu, p, scalar, active);
  double e[nx], Ue[nx];
  for (int i = 0; i < N; ++i) {
    const int nb = (active[i] + MM_COLS - 1) / MM_COLS, valid = nb * MM_COLS;
    const double* Ai = A + (size_t)i * nx * nx;
    const double* Ui = U + (size_t)i * nx * nx;
    double* Pi = P + (size_t)i * nx * ld;
    double* Zi = Z + (size_t)i * nx * ld;
    /* prediction: Psi_i = A_i Psi_{i-1} + B_i Phi_i, psi_i = A_i psi_{i-1} + r_i */
    for (int c = 0; c < nu; ++c)
      memcpy(Phip + (size_t)c * ld, Phi + ((size_t)i * nu + c) * nt, sizeof(double) * nt);
    mm_gemm(nx, nu, nb, B + (size_t)i * nx * nu, nu, 1, Phip, ld, Pi, 0);
    if (i) mm_gemm(nx, nx, nb, Ai, nx, 1, Pi - (size_t)nx * ld, ld, Pi, 1);
    for (int a = 0; a < nx; ++a)
      memset(Pi + (size_t)a * ld + valid, 0, sizeof(double) * (size_t)(ld - valid));
    const double* prev = i ? psi + (size_t)(i - 1) * nx : dx0;
    double* psii = psi + (size_t)i * nx;
    for (int a = 0; a < nx; ++a) {
      double v = r[(size_t)i * nx + a];
      for (int k = 0; k < nx; ++k) v += Ai[(size_t)a * nx + k] * prev[k];
      psii[a] = v;
    }
    for (int a = 0; a < nx; ++a)
      memcpy(Psi + ((size_t)i * nx + a) * nt, Pi + (size_t)a * ld, sizeof(double) * nt);
    /* state cost: Z_i = sqrt(w_i) U_i Psi_i (U upper: row a from column a), f += Z_i' Ue */
    const double root = sqrt(w[i]);
    double Uw[nx * nx];
    for (int a = 0; a < nx * nx; ++a) Uw[a] = root * Ui[a];
    for (int a = 0; a < nx; a += 4) { /* rows a..a+3 need columns >= a only */
      const int h = nx - a < 4 ? nx - a : 4;
      mm_gemm(h, nx - a, nb, Uw + (size_t)a * nx + a, nx, 1, Pi + (size_t)a * ld, ld,
              Zi + (size_t)a * ld, 0);
    }
    for (int a = 0; a < nx; ++a) {
      memset(Zi + (size_t)a * ld + valid, 0, sizeof(double) * (size_t)(ld - valid));
      e[a] = psii[a] - (xt ? xt[(size_t)i * nx + a] : 0.0);
    }
    for (int a = 0; a < nx; ++a) {
      double v = 0.0;
      for (int k = a; k < nx; ++k) v += Uw[(size_t)a * nx + k] * e[k];
      Ue[a] = v;
    }
    for (int a = 0; a < nx; ++a)
      for (int j = 0; j < valid && j < nt; ++j) f[j] += Ue[a] * Zi[(size_t)a * ld + j];
    mm_input_cost(i, p, nu, w[i], Rr, S, T + (size_t)i * 3 * nu * nu, scalar, du_prev, H, f);
  }
  /* H holds the input terms (both triangles); add Z' Z on the upper one, then mirror */
  for (int a = 0; a < nt; ++a)
    for (int b = 0; b < a; ++b) H[(size_t)b * nt + a] = 0.5 * (H[(size_t)b * nt + a] + H[(size_t)a * nt + b]);
  mm_gram(N, nx, nt, ld, Z, active, H);
  for (int a = 0; a < nt; ++a)
    for (int b = 0; b < a; ++b) H[(size_t)a * nt + b] = H[(size_t)b * nt + a];
  return 0;
}
