/* mmtrack's compiled condensing: the prediction and the cost of an LTV tracking problem
 * with parametrized inputs in one call (mmtrack/control/condense.py is the same maths in
 * numpy, the fallback, tested to agree to rounding).
 *
 *   [Psi_{i+1} | psi_{i+1}] = A_i [Psi_i | psi_i] + [B_i Phi_i | r_i],  psi_0 = A_0 dx0 + r_0
 *   H = sum_i w_i [Psi_i' Q_i Psi_i + Phi_i' R Phi_i + D_i' Rr D_i],  D_i = Phi_i - Phi_{i-1}
 *   f = sum_i w_i Psi_i' Q_i (psi_i - xt_i) - w_0 D_0' Rr du_prev
 *
 * Arrays are row-major doubles: A (N, nx, nx), B (N, nx, nu), r (N, nx), Q (N, nx, nx),
 * w (N), R and Rr (nu, nu), Phi (N nu, nt), dx0 (nx), du_prev (nu), xt (N, nx) or NULL.
 * Out: Psi (N, nx, nt), psi (N, nx), H (nt, nt), f (nt).
 *
 * Structure used: a column of Phi that is zero up to stage s keeps Psi's column zero up to
 * s (the hat basis' later knots), so stage i works on its first `active[i]` columns only;
 * H is one product X' Y of the stacked rows of every stage (X: Psi_i, Phi_i, D_i; Y: the
 * same weighted), upper blocks only, each block from the first stage where it is non-zero.
 * Products run on blocks of 4 rows x 8 columns held in registers (the column count padded
 * to a multiple of 8 inside). The caller gives the work memory (mm_condense_work doubles);
 * returns 0.
 */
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

/* The number of leading columns of Phi that matter from stage i on, for every i. */
static void mm_active(int N, int nu, int nt, const double* Phi, int* active) {
  for (int j = nt - 1; j >= 0; --j) {
    int first = N;
    for (int i = 0; i < N && first == N; ++i)
      for (int c = 0; c < nu; ++c)
        if (Phi[((size_t)i * nu + c) * nt + j] != 0.0) first = i;
    /* column j counts from stage `first`, and so do the columns before it */
    for (int i = first; i < N; ++i)
      if (active[i] < j + 1) active[i] = j + 1;
  }
}

typedef struct {
  int N, nx, nu, nt, ld, rows; /* ld: nt padded; rows: per stage nx + 2 nu */
  double *X, *Y;               /* (N rows, ld) stacked stage rows and their weighted twins */
  int* active;
} mm_work;

/* Stage i's rows of X (Psi_i, Phi_i, D_i) and of Y (w_i Q_i Psi_i, w_i R Phi_i, w_i Rr D_i). */
static void mm_stage_rows(const mm_work* s, int i, const double* Q, const double* w,
                          const double* R, const double* Rr, const double* Phi) {
  const int nx = s->nx, nu = s->nu, nt = s->nt, ld = s->ld;
  const int nb = (s->active[i] + MM_COLS - 1) / MM_COLS;
  double* X = s->X + (size_t)i * s->rows * ld;
  double* Y = s->Y + (size_t)i * s->rows * ld;
  double *Xu = X + (size_t)nx * ld, *Xd = Xu + (size_t)nu * ld;
  for (int c = 0; c < nu; ++c)
    for (int j = 0; j < nt; ++j) {
      const double now = Phi[((size_t)i * nu + c) * nt + j];
      Xu[(size_t)c * ld + j] = now;
      Xd[(size_t)c * ld + j] = now - (i ? Phi[((size_t)(i - 1) * nu + c) * nt + j] : 0.0);
    }
  for (int c = 0; c < nu; ++c)
    for (int j = nt; j < ld; ++j) Xu[(size_t)c * ld + j] = Xd[(size_t)c * ld + j] = 0.0;
  double Wq[nx * nx], Wr[nu * nu], Wrr[nu * nu];
  for (int a = 0; a < nx * nx; ++a) Wq[a] = w[i] * Q[(size_t)i * nx * nx + a];
  for (int a = 0; a < nu * nu; ++a) Wr[a] = w[i] * R[a], Wrr[a] = w[i] * Rr[a];
  mm_gemm(nx, nx, nb, Wq, nx, 1, X, ld, Y, 0);
  mm_gemm(nu, nu, nb, Wr, nu, 1, Xu, ld, Y + (size_t)nx * ld, 0);
  mm_gemm(nu, nu, nb, Wrr, nu, 1, Xd, ld, Y + (size_t)(nx + nu) * ld, 0);
}

/* H (nt, nt) = X' Y over every stage's rows: 4 x 8 blocks on and above the diagonal,
 * each summed from the first stage where both its columns are active, then mirrored. */
static void mm_hessian(const mm_work* s, double* H) {
  const int nt = s->nt, ld = s->ld;
  double block[4 * MM_COLS];
  for (int a = 0; a < nt; a += 4)
    for (int b = (a / MM_COLS) * MM_COLS; b < nt; b += MM_COLS) {
      int first = 0;
      while (first < s->N && s->active[first] <= (a > b ? a : b)) ++first;
      const int rows = (s->N - first) * s->rows;
      const size_t start = (size_t)first * s->rows * ld;
      const int h = nt - a < 4 ? nt - a : 4;
      /* M(i, k) = X[k][a + i]: si = 1, sk = ld */
      switch (h) {
        case 1: mm_block(1, rows, s->X + start + a, 1, ld, s->Y + start + b, ld, block, MM_COLS, 0); break;
        case 2: mm_block(2, rows, s->X + start + a, 1, ld, s->Y + start + b, ld, block, MM_COLS, 0); break;
        case 3: mm_block(3, rows, s->X + start + a, 1, ld, s->Y + start + b, ld, block, MM_COLS, 0); break;
        default: mm_block(4, rows, s->X + start + a, 1, ld, s->Y + start + b, ld, block, MM_COLS, 0);
      }
      for (int i = 0; i < h; ++i)
        for (int j = 0; j < MM_COLS && b + j < nt; ++j)
          if (b + j >= a + i) H[(size_t)(a + i) * nt + b + j] = block[i * MM_COLS + j];
    }
  for (int a = 0; a < nt; ++a)
    for (int b = 0; b < a; ++b) H[(size_t)a * nt + b] = H[(size_t)b * nt + a];
}

/* The size of mm_condense's work memory, in doubles. */
long mm_condense_work(int N, int nx, int nu, int nt) {
  const long ld = (nt + MM_COLS - 1) / MM_COLS * MM_COLS;
  return 2L * N * (nx + 2 * nu) * ld + (long)nu * ld + N;
}

int mm_condense(int N, int nx, int nu, int nt, const double* A, const double* B,
                const double* r, const double* dx0, const double* Q, const double* w,
                const double* R, const double* Rr, const double* Phi, const double* du_prev,
                const double* xt, double* Psi, double* psi, double* H, double* f,
                double* work) {
  mm_work s = {N, nx, nu, nt, (nt + MM_COLS - 1) / MM_COLS * MM_COLS, nx + 2 * nu, 0, 0, 0};
  const size_t size = (size_t)N * s.rows * s.ld;
  s.X = work, s.Y = work + size;
  double* Phip = s.Y + size;
  s.active = (int*)(Phip + (size_t)nu * s.ld); /* N ints in N doubles */
  memset(Phip, 0, sizeof(double) * (size_t)nu * s.ld);
  memset(s.active, 0, sizeof(int) * (size_t)N);
  mm_active(N, nu, nt, Phi, s.active);
  memset(f, 0, sizeof(double) * (size_t)nt);
  double e[nx];
  for (int i = 0; i < N; ++i) {
    const int nb = (s.active[i] + MM_COLS - 1) / MM_COLS, valid = nb * MM_COLS;
    const double* Ai = A + (size_t)i * nx * nx;
    double* Xi = s.X + (size_t)i * s.rows * s.ld; /* Psi_i, padded */
    /* prediction: Psi_i = A_i Psi_{i-1} + B_i Phi_i, psi_i = A_i psi_{i-1} + r_i */
    for (int c = 0; c < nu; ++c)
      memcpy(Phip + (size_t)c * s.ld, Phi + ((size_t)i * nu + c) * nt, sizeof(double) * nt);
    mm_gemm(nx, nu, nb, B + (size_t)i * nx * nu, nu, 1, Phip, s.ld, Xi, 0);
    if (i) mm_gemm(nx, nx, nb, Ai, nx, 1, Xi - (size_t)s.rows * s.ld, s.ld, Xi, 1);
    for (int a = 0; a < nx; ++a)
      memset(Xi + (size_t)a * s.ld + valid, 0, sizeof(double) * (size_t)(s.ld - valid));
    const double* prev = i ? psi + (size_t)(i - 1) * nx : dx0;
    double* psii = psi + (size_t)i * nx;
    for (int a = 0; a < nx; ++a) {
      double v = r[(size_t)i * nx + a];
      for (int k = 0; k < nx; ++k) v += Ai[(size_t)a * nx + k] * prev[k];
      psii[a] = v;
    }
    for (int a = 0; a < nx; ++a)
      memcpy(Psi + ((size_t)i * nx + a) * nt, Xi + (size_t)a * s.ld, sizeof(double) * nt);
    mm_stage_rows(&s, i, Q, w, R, Rr, Phi);
    /* f += Y_state' (psi_i - xt_i), Y_state = w_i Q_i Psi_i */
    for (int a = 0; a < nx; ++a) e[a] = psii[a] - (xt ? xt[(size_t)i * nx + a] : 0.0);
    const double* Yi = s.Y + (size_t)i * s.rows * s.ld;
    for (int a = 0; a < nx; ++a)
      for (int j = 0; j < valid && j < nt; ++j) f[j] += e[a] * Yi[(size_t)a * s.ld + j];
    if (i == 0) { /* f -= w_0 D_0' Rr du_prev: the rate's rows of stage 0 in Y */
      const double* Yrate = Yi + (size_t)(nx + nu) * s.ld;
      for (int c = 0; c < nu; ++c)
        for (int j = 0; j < valid && j < nt; ++j) f[j] -= du_prev[c] * Yrate[(size_t)c * s.ld + j];
    }
  }
  mm_hessian(&s, H);
  return 0;
}
