/* catchmap's vision hot path in C: the operations of image.py, detector.py,
 * and triangulation.py that run on every frame, done without an array per
 * operation. The Python modules are the reference; catchmap.perception.native compiles
 * this file (gcc, -ffp-contract=off) and falls back to them without a compiler.
 *
 * Image formation and blob moments are the reference's operations in the reference's
 * order, so they are bit for bit the same; triangulation solves its small systems
 * directly instead of through LAPACK, so it agrees to rounding. (The ball's filter is the
 * real-time core's: core/src/estimator.cpp.) */

#include <math.h>

/* --- image formation (image.Frame.pixels) ------------------------------------------- */

/* The window [v0, v0 + rows) x [u0, u0 + cols) of an image (already clipped to it): the
 * background's pixels (bg points at the window's first, rows bg_stride apart; NULL: black),
 * plus 1/n times each of the n discs' coverage (u, v, rho) counted on s x s sub-pixel
 * samples, plus sigma times the standard normal noise (rows x cols, NULL: none), added as
 * 0 + sigma z, which is what NumPy's normal(0, sigma) draws from the same z. */
enum { MAX_BOX = 256, MAX_SUPERSAMPLE = 16 };

/* Returns 1, or 0 (out unfinished) for a disc box or supersampling beyond the bounds. */
int cm_window(double *out, int rows, int cols, int u0, int v0, const double *bg,
              int bg_stride, const double *discs, int n, int s, double sigma,
              const double *noise)
{
    for (int r = 0; r < rows; r++)
        for (int c = 0; c < cols; c++)
            out[r * cols + c] = bg ? bg[r * bg_stride + c] : 0.0;
    if (n > 0) {
        const double weight = 1.0 / n, samples = (double)(s * s);
        for (int k = 0; k < n; k++) {
            const double u = discs[3 * k], v = discs[3 * k + 1], rho = discs[3 * k + 2];
            long a0 = (long)floor(u - rho) - 1, b0 = (long)floor(v - rho) - 1;
            long a1 = (long)ceil(u + rho) + 1, b1 = (long)ceil(v + rho) + 1;
            if (a0 < u0) a0 = u0;
            if (b0 < v0) b0 = v0;
            if (a1 > u0 + cols) a1 = u0 + cols;
            if (b1 > v0 + rows) b1 = v0 + rows;
            if (!(a1 > a0 && b1 > b0)) continue;
            const double rho2 = rho * rho;
            /* The samples' squared offsets along u (per pixel column and sample) and v,
             * each the reference's (a0 + (i + (j + 1/2) / s)) - u, squared. */
            double du2[MAX_BOX * MAX_SUPERSAMPLE], dv2[MAX_BOX * MAX_SUPERSAMPLE];
            const long w = a1 - a0, h = b1 - b0;
            if (w > MAX_BOX || h > MAX_BOX || s > MAX_SUPERSAMPLE) return 0;
            for (long i = 0; i < w; i++)
                for (int j = 0; j < s; j++) {
                    const double d = ((double)a0 + ((double)i + ((double)j + 0.5) / s)) - u;
                    du2[i * s + j] = d * d;
                }
            for (long i = 0; i < h; i++)
                for (int j = 0; j < s; j++) {
                    const double d = ((double)b0 + ((double)i + ((double)j + 0.5) / s)) - v;
                    dv2[i * s + j] = d * d;
                }
            for (long b = 0; b < h; b++) {
                double *row = out + (b + b0 - v0) * cols + (a0 - u0);
                for (long a = 0; a < w; a++) {
                    int count = 0;
                    for (int jv = 0; jv < s; jv++) {
                        const double dv = dv2[b * s + jv];
                        if (dv > rho2) continue; /* no sample of this row is inside */
                        for (int ju = 0; ju < s; ju++) count += (du2[a * s + ju] + dv) <= rho2;
                    }
                    row[a] += weight * ((double)count / samples);
                }
            }
        }
    }
    if (noise)
        for (int i = 0; i < rows * cols; i++) out[i] += 0.0 + sigma * noise[i];
    return 1;
}

/* --- blobs (detector.find_blobs) ---------------------------------------------------- */

static int find_root(int *parent, int i)
{
    while (parent[i] != i) {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    return i;
}

/* The 4-connected components of the pixels above threshold, numbered in raster order of
 * their first pixel (as scipy.ndimage.label numbers them), with their moments summed in
 * raster order. out[6 k ..]: u, v (intensity-weighted centroid + origin), area, and the
 * bounding box's rows and columns. work: 2 rows cols ints. Returns the number of blobs. */
int cm_blobs(const double *img, int rows, int cols, double threshold, double ou, double ov,
             int *work, double *out)
{
    int *label = work, *parent = work + rows * cols;
    int n = 0;
    for (int r = 0, i = 0; r < rows; r++)
        for (int c = 0; c < cols; c++, i++) {
            label[i] = -1;
            if (!(img[i] > threshold)) continue;
            const int up = r > 0 ? label[i - cols] : -1, left = c > 0 ? label[i - 1] : -1;
            if (up < 0 && left < 0) {
                parent[n] = n;
                label[i] = n++;
            } else if (up < 0 || left < 0) {
                label[i] = up < 0 ? left : up;
            } else {
                const int a = find_root(parent, up), b = find_root(parent, left);
                if (a != b) parent[a > b ? a : b] = a < b ? a : b;
                label[i] = up;
            }
        }
    /* Provisional labels are created in raster order and every union keeps the smaller
     * root, so a component's root is its first pixel's label: number the roots in turn. */
    int blobs = 0;
    for (int k = 0; k < n; k++) parent[k] = find_root(parent, k);
    int *number = work + rows * cols; /* parent[k] == k marks a root; reuse as numbers */
    for (int k = 0; k < n; k++) number[k] = parent[k] == k ? blobs++ : number[parent[k]];
    double *m00 = out + 6 * blobs; /* scratch after the blobs (room for rows cols blobs) */
    for (int b = 0; b < blobs; b++) {
        m00[b] = 0.0;
        out[6 * b] = out[6 * b + 1] = out[6 * b + 2] = 0.0;
        out[6 * b + 3] = out[6 * b + 4] = 1e9, out[6 * b + 5] = -1.0;
    }
    double *last_col = m00 + blobs;
    for (int b = 0; b < blobs; b++) last_col[b] = -1.0;
    for (int r = 0, i = 0; r < rows; r++)
        for (int c = 0; c < cols; c++, i++) {
            if (label[i] < 0) continue;
            const int b = number[label[i]];
            const double w = img[i];
            m00[b] += w;
            out[6 * b] += w * ((double)c + 0.5);
            out[6 * b + 1] += w * ((double)r + 0.5);
            out[6 * b + 2] += 1.0;
            if (r < out[6 * b + 3]) out[6 * b + 3] = r;
            if (r > out[6 * b + 5]) out[6 * b + 5] = r;
            if (c < out[6 * b + 4]) out[6 * b + 4] = c;
            if (c > last_col[b]) last_col[b] = c;
        }
    for (int b = 0; b < blobs; b++) {
        const double box = (out[6 * b + 5] + 1 - out[6 * b + 3]) *
                           (last_col[b] + 1 - out[6 * b + 4]);
        out[6 * b] = out[6 * b] / m00[b] + ou;
        out[6 * b + 1] = out[6 * b + 1] / m00[b] + ov;
        out[6 * b + 3] = out[6 * b + 2] / box; /* fill */
    }
    return blobs;
}

/* cm_window, then cm_blobs on it with the window's clipped origin (u0, v0): one frame's
 * look at a window in one call. image: rows x cols scratch. Returns the number of blobs, or
 * -1 where cm_window refused (nothing drawn into `out`). */
int cm_window_blobs(double *image, int rows, int cols, int u0, int v0, const double *bg,
                    int bg_stride, const double *discs, int n, int s, double sigma,
                    const double *noise, double threshold, int *work, double *out)
{
    if (!cm_window(image, rows, cols, u0, v0, bg, bg_stride, discs, n, s, sigma, noise))
        return -1;
    return cm_blobs(image, rows, cols, threshold, u0, v0, work, out);
}

/* --- triangulation (triangulation.triangulate) -------------------------------------- */

/* Solve the 3 x 3 system A x = b by Gaussian elimination with partial pivoting; returns 0
 * if A is singular. A and b are overwritten. */
static int solve3(double A[3][3], double b[3], double x[3])
{
    for (int k = 0; k < 3; k++) {
        int p = k;
        for (int i = k + 1; i < 3; i++)
            if (fabs(A[i][k]) > fabs(A[p][k])) p = i;
        if (!(fabs(A[p][k]) > 0.0)) return 0;
        if (p != k) {
            for (int j = 0; j < 3; j++) {
                const double t = A[k][j];
                A[k][j] = A[p][j], A[p][j] = t;
            }
            const double t = b[k];
            b[k] = b[p], b[p] = t;
        }
        for (int i = k + 1; i < 3; i++) {
            const double f = A[i][k] / A[k][k];
            for (int j = k; j < 3; j++) A[i][j] -= f * A[k][j];
            b[i] -= f * b[k];
        }
    }
    for (int k = 2; k >= 0; k--) {
        double s = b[k];
        for (int j = k + 1; j < 3; j++) s -= A[k][j] * x[j];
        x[k] = s / A[k][k];
    }
    return 1;
}

/* A camera: P (3 x 4, row-major), R (3 x 3, world to camera), c (3), f, cx, cy, its
 * lens's radial distortion k1, k2 and the r^2 of its fold (camera.PinholeCamera.packed). */
enum { CAM = 30 };

/* camera.PinholeCamera._radial: the normalized point x, y of pixel uv, its r2, and the
 * lens's scale 1 + k1 r2 + k2 r2^2 there. */
static double radial(const double *cam, const double uv[2], double *x, double *y, double *r2)
{
    *x = (uv[0] - cam[25]) / cam[24], *y = (uv[1] - cam[26]) / cam[24];
    *r2 = *x * *x + *y * *y;
    return 1.0 + *r2 * (cam[27] + *r2 * cam[28]);
}

/* camera.PinholeCamera.distort: the lens's image of the pinhole's pixel uv, in place;
 * returns the lens's scale there (0: past the fold, not imaged). */
static double distort(const double *cam, double uv[2])
{
    const double f = cam[24], cx = cam[25], cy = cam[26];
    if (cam[27] == 0.0 && cam[28] == 0.0) return 1.0;
    double x, y, r2;
    const double s = radial(cam, uv, &x, &y, &r2);
    if (r2 > cam[29]) return 0.0;
    uv[0] = cx + f * (x * s), uv[1] = cy + f * (y * s);
    return s;
}

/* camera.UNDISTORT_STEPS */
enum { UNDISTORT_STEPS = 10 };

/* camera.PinholeCamera.undistort: the pinhole's pixel of the lens's image point uv, in
 * place. */
static void undistort(const double *cam, double uv[2])
{
    const double f = cam[24], cx = cam[25], cy = cam[26], k1 = cam[27], k2 = cam[28];
    if (k1 == 0.0 && k2 == 0.0) return;
    const double x = (uv[0] - cx) / f, y = (uv[1] - cy) / f;
    const double rd = sqrt(x * x + y * y);
    double r = rd;
    for (int i = 0; i < UNDISTORT_STEPS; i++) {
        const double r2 = r * r;
        const double g = r * (1.0 + r2 * (k1 + r2 * k2)) - rd;
        r = r - g / (1.0 + r2 * (3.0 * k1 + 5.0 * k2 * r2));
    }
    const double s = rd > 0.0 ? r / rd : 1.0;
    uv[0] = cx + f * (x * s), uv[1] = cy + f * (y * s);
}

/* camera.PinholeCamera.scale_at_image: the lens's scale at its image point uv. */
static double scale_at_image(const double *cam, const double uv[2])
{
    if (cam[27] == 0.0 && cam[28] == 0.0) return 1.0;
    double ideal[2] = {uv[0], uv[1]}, x, y, r2;
    undistort(cam, ideal);
    return radial(cam, ideal, &x, &y, &r2);
}

static void project(const double *cam, const double p[3], double uv[2], double x[3])
{
    const double *R = cam + 12, *c = cam + 21;
    for (int i = 0; i < 3; i++)
        x[i] = R[3 * i] * (p[0] - c[0]) + R[3 * i + 1] * (p[1] - c[1]) +
               R[3 * i + 2] * (p[2] - c[2]);
    uv[0] = cam[25] + cam[24] * x[0] / x[2];
    uv[1] = cam[26] + cam[24] * x[1] / x[2];
}

/* project, with the Jacobian of (u, v) with respect to the world point: J (2 x 3). */
static void project_jacobian(const double *cam, const double p[3], double uv[2], double J[2][3])
{
    const double *R = cam + 12;
    double x[3];
    project(cam, p, uv, x);
    const double s = cam[24] / x[2];
    for (int row = 0; row < 2; row++)
        for (int j = 0; j < 3; j++) J[row][j] = s * (R[3 * row + j] - x[row] / x[2] * R[6 + j]);
}

/* The ball's discs (u, v, rho) [px] over an exposure, as stereo.StereoVision.frame forms
 * them: at `blur` positions p - v lag, lag = exposure j / max(blur - 1, 1), those in front
 * of the camera, through its lens (image.projected_disc). Returns how many were written to out. */
int cm_discs(const double *cam, const double *p, const double *v, double exposure, int blur,
             double radius, double *out)
{
    int n = 0;
    for (int j = 0; j < blur; j++) {
        const double lag = exposure * ((double)j / (double)(blur > 1 ? blur - 1 : 1));
        double q[3], uv[2], x[3];
        for (int i = 0; i < 3; i++) q[i] = p[i] - v[i] * lag;
        project(cam, q, uv, x);
        if (x[2] <= radius) continue;
        double d2 = x[2] * x[2] - radius * radius;
        if (!(d2 > 1e-12)) d2 = 1e-12;
        const double rho = cam[24] * radius / sqrt(d2), scale = distort(cam, uv);
        if (scale <= 0.0) continue; /* past the lens's fold */
        out[3 * n] = uv[0], out[3 * n + 1] = uv[1], out[3 * n + 2] = rho * scale;
        n++;
    }
    return n;
}

/* The right singular vector of the smallest singular value of the m x 4 matrix A (row-major,
 * overwritten), by one-sided Jacobi rotations (Hestenes), as accurate as LAPACK's SVD. */
static void smallest_right_vector(double *A, int m, double X[4])
{
    double V[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
    for (int sweep = 0; sweep < 60; sweep++) {
        int rotated = 0;
        for (int i = 0; i < 3; i++)
            for (int j = i + 1; j < 4; j++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (int k = 0; k < m; k++) {
                    alpha += A[4 * k + i] * A[4 * k + i];
                    beta += A[4 * k + j] * A[4 * k + j];
                    gamma += A[4 * k + i] * A[4 * k + j];
                }
                if (!(fabs(gamma) > 1e-15 * sqrt(alpha * beta))) continue;
                rotated = 1;
                const double zeta = (beta - alpha) / (2.0 * gamma);
                const double t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                const double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
                for (int k = 0; k < m; k++) {
                    const double ai = A[4 * k + i], aj = A[4 * k + j];
                    A[4 * k + i] = c * ai - s * aj, A[4 * k + j] = s * ai + c * aj;
                }
                for (int k = 0; k < 4; k++) {
                    const double vi = V[k][i], vj = V[k][j];
                    V[k][i] = c * vi - s * vj, V[k][j] = s * vi + c * vj;
                }
            }
        if (!rotated) break;
    }
    int smallest = 0;
    double least = INFINITY;
    for (int j = 0; j < 4; j++) {
        double norm = 0.0;
        for (int k = 0; k < m; k++) norm += A[4 * k + j] * A[4 * k + j];
        if (norm < least) least = norm, smallest = j;
    }
    for (int k = 0; k < 4; k++) X[k] = V[k][smallest];
}

enum { MAX_CAMERAS = 8 };

/* The point seen at uvs (n x 2) by n <= MAX_CAMERAS cameras: the linear (DLT) point, then
 * up to `refine` Gauss-Newton steps on the reprojection error. p: the point; returns the
 * RMS reprojection error [px] (NaN where the geometry is degenerate). */
double cm_triangulate(const double *cams, const double *uvs, int n, int refine, double *p)
{
    if (n < 2 || n > MAX_CAMERAS) return NAN;
    double A[2 * MAX_CAMERAS * 4], X[4];
    for (int k = 0; k < n; k++) {
        const double *P = cams + CAM * k;
        for (int row = 0; row < 2; row++)
            for (int j = 0; j < 4; j++)
                A[4 * (2 * k + row) + j] = uvs[2 * k + row] * P[8 + j] - P[4 * row + j];
    }
    smallest_right_vector(A, 2 * n, X);
    for (int i = 0; i < 3; i++) p[i] = X[i] / X[3];
    for (int it = 0; it < refine; it++) {
        double H[3][3] = {{0}}, g[3] = {0}, step[3];
        for (int k = 0; k < n; k++) {
            double uv[2], J[2][3];
            project_jacobian(cams + CAM * k, p, uv, J);
            for (int row = 0; row < 2; row++) {
                const double res = uv[row] - uvs[2 * k + row];
                for (int i = 0; i < 3; i++) {
                    for (int j = 0; j < 3; j++) H[i][j] += J[row][i] * J[row][j];
                    g[i] -= J[row][i] * res;
                }
            }
        }
        if (!solve3(H, g, step)) return NAN;
        for (int i = 0; i < 3; i++) p[i] += step[i];
        if (sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2]) < 1e-12) break;
    }
    double sum = 0.0;
    for (int k = 0; k < n; k++) {
        double uv[2], x[3];
        project(cams + CAM * k, p, uv, x);
        for (int row = 0; row < 2; row++) {
            const double d = uv[row] - uvs[2 * k + row];
            sum += d * d;
        }
    }
    return sqrt(sum / (2 * n));
}

/* triangulation.point_covariance: sigma^2 (J^T J)^-1 of the point p seen by n cameras, J
 * the stacked projection Jacobians at p, into cov (3 x 3, row-major). Returns 0 where J^T J
 * is singular (cov untouched). */
/* camera.PinholeCamera.lens_jacobian times J (2 x 3), in place: the Jacobian of the lens's
 * image of the point whose pinhole pixel is uv. */
static void lens_jacobian(const double *cam, const double uv[2], double J[2][3])
{
    const double k1 = cam[27], k2 = cam[28];
    if (k1 == 0.0 && k2 == 0.0) return;
    double x, y, r2;
    const double s = radial(cam, uv, &x, &y, &r2);
    const double ds = 2.0 * k1 + 4.0 * k2 * r2;
    const double M[2][2] = {{s + ds * x * x, ds * x * y}, {ds * x * y, s + ds * y * y}};
    for (int j = 0; j < 3; j++) {
        const double a = J[0][j], b = J[1][j];
        J[0][j] = M[0][0] * a + M[0][1] * b, J[1][j] = M[1][0] * a + M[1][1] * b;
    }
}

int cm_point_covariance(const double *cams, int n, const double *p, double sigma, double *cov)
{
    double H[3][3] = {{0}};
    for (int k = 0; k < n; k++) {
        double uv[2], J[2][3];
        project_jacobian(cams + CAM * k, p, uv, J);
        lens_jacobian(cams + CAM * k, uv, J); /* the centroid's error is the lens's pixels' */
        for (int row = 0; row < 2; row++)
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) H[i][j] += J[row][i] * J[row][j];
    }
    double C[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            C[j][i] = H[i1][j1] * H[i2][j2] - H[i1][j2] * H[i2][j1]; /* the adjugate */
        }
    const double det = H[0][0] * C[0][0] + H[0][1] * C[1][0] + H[0][2] * C[2][0];
    if (!(det > 0.0) || !isfinite(det)) return 0;
    const double scale = sigma * sigma / det;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) cov[3 * i + j] = scale * C[i][j];
    return 1;
}
