/* One stereo exposure in one call: what stereo.StereoVision._expose does with its two
 * cameras' BallDetectors, frame by frame, done in C (compiled after vision.c, in the same
 * translation unit). The Python modules are the reference; this file repeats their
 * operations in their order, so an exposure is bit for bit theirs:
 *
 *   for each camera: a frame lost (the generator's next uniform below frame_loss)? else its
 *   exposure's instant off by the generator's next normal times the jitter (none at 0), the
 *   ball moved along its velocity by it; the ball hidden (mj_ray from the real camera to it
 *   meets another geom first)? else its smeared discs through the real camera (cm_discs); the detector's look at its window (the full frame while it
 *   searches), formed with the generator's next normals (cm_window_blobs), its choice of
 *   blob; then the two centroids corrected by the calibrated cameras' lens model
 *   (undistort) and triangulated through them
 *   (cm_triangulate), the pair refused by its reprojection error or a disc cut by the image
 *   border, the point's covariance. The real cameras form the images; the calibrated ones
 *   (their model, off by the calibration error) are what the triangulation knows.
 *
 * The noise comes from NumPy's own random_standard_normal_fill and the loss from
 * random_standard_uniform (libnpyrandom, linked statically) on the Generator's bit
 * generator, so the stream is the one that Generator.standard_normal(out=...) and
 * Generator.random() draw. The true ball is read from mjData here, as image.py reads it:
 * this is image formation, the one place in perception that may. */

#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <mujoco/mujoco.h>

typedef struct bitgen {
    void *state;
    uint64_t (*next_uint64)(void *st);
    uint32_t (*next_uint32)(void *st);
    double (*next_double)(void *st);
    uint64_t (*next_raw)(void *st);
} bitgen_t; /* numpy/random/bitgen.h */

void random_standard_normal_fill(bitgen_t *bitgen_state, intptr_t cnt, double *out);
double random_standard_uniform(bitgen_t *bitgen_state);
double random_standard_normal(bitgen_t *bitgen_state);

/* detector.MIN_FILL: a ball's image fills at least this share of its bounding box. */
#define MIN_FILL 0.3

typedef struct {
    int tracking;      /* track is not None */
    double track[2];   /* last centroid, or the coasted prediction [px] */
    double vel[2];     /* [px / frame] */
    int misses;
    int has_previous;  /* _previous is not None */
    int n_previous;
    double *previous;  /* the last search's ball-like blobs, (u, v) each */
} detector_t;

typedef struct {
    int width, height, blur, supersample, window, lost_frames, ball_geom, ball_qpos, ball_dof;
    double exposure, noise, threshold, frame_loss, reach, max_area, max_reprojection;
    double sigma_px, nominal_radius, jitter;
    double cams[2 * CAM];       /* the calibration: what the triangulation knows */
    double real_cams[2 * CAM];  /* the real cameras: what forms the images */
    const double *background[2]; /* NULL: black; else width x height */
    detector_t det[2];
    double *image, *noise_buf, *blobs, *discs, *area;
    int *work;
    bitgen_t *rng; /* this exposure's generator */
} stereo_t;

void cm_stereo_free(stereo_t *st);

/* The settings, in this order: width, height, blur, supersample, window, lost_frames,
 * ball_geom, ball_qpos, ball_dof (ints, as doubles), exposure, noise, threshold,
 * frame_loss, reach, max_area, max_reprojection, sigma_px, nominal_radius, jitter. cams:
 * the calibrated cameras, real_cams: the real ones. Returns NULL where the images are
 * beyond cm_window's bounds or memory is short. */
stereo_t *cm_stereo_new(const double *settings, const double *cams, const double *real_cams,
                        const double *bg0, const double *bg1)
{
    const int width = (int)settings[0], height = (int)settings[1];
    if (width > MAX_BOX || height > MAX_BOX || (int)settings[3] > MAX_SUPERSAMPLE) return NULL;
    stereo_t *st = calloc(1, sizeof(stereo_t));
    if (!st) return NULL;
    int *ints[] = {&st->width, &st->height, &st->blur, &st->supersample, &st->window,
                   &st->lost_frames, &st->ball_geom, &st->ball_qpos, &st->ball_dof};
    for (int i = 0; i < 9; i++) *ints[i] = (int)settings[i];
    double *reals[] = {&st->exposure, &st->noise, &st->threshold, &st->frame_loss,
                       &st->reach, &st->max_area, &st->max_reprojection, &st->sigma_px,
                       &st->nominal_radius, &st->jitter};
    for (int i = 0; i < 10; i++) *reals[i] = settings[9 + i];
    for (int i = 0; i < 2 * CAM; i++) st->cams[i] = cams[i], st->real_cams[i] = real_cams[i];
    st->background[0] = bg0, st->background[1] = bg1;
    const int pixels = width * height;
    st->image = malloc(sizeof(double) * pixels);
    st->noise_buf = malloc(sizeof(double) * pixels);
    st->blobs = malloc(sizeof(double) * 8 * pixels);
    st->work = malloc(sizeof(int) * 2 * pixels);
    st->discs = malloc(sizeof(double) * 3 * st->blur);
    st->area = malloc(sizeof(double) * pixels);
    /* Two searches' blobs, each at most one per two pixels (4-connected components). */
    for (int k = 0; k < 2; k++) st->det[k].previous = malloc(sizeof(double) * 4 * pixels);
    if (!st->image || !st->noise_buf || !st->blobs || !st->work || !st->discs || !st->area ||
        !st->det[0].previous || !st->det[1].previous) {
        cm_stereo_free(st);
        return NULL;
    }
    return st;
}

void cm_stereo_free(stereo_t *st)
{
    if (!st) return;
    free(st->image), free(st->noise_buf), free(st->blobs), free(st->work), free(st->discs);
    free(st->area);
    free(st->det[0].previous), free(st->det[1].previous);
    free(st);
}

/* BallDetector.reset: forget the ball. */
static void detector_reset(detector_t *det)
{
    det->tracking = 0;
    det->vel[0] = det->vel[1] = 0.0;
    det->misses = 0;
    det->has_previous = 0;
}

void cm_stereo_reset(stereo_t *st)
{
    detector_reset(&st->det[0]);
    detector_reset(&st->det[1]);
}

/* np.linalg.norm of a 2-vector: the square root of its dot product with itself. */
static double norm2(double a, double b) { return sqrt(a * a + b * b); }

/* StereoVision._occluded: the arm or hand hides the ball from (real) camera k. */
static int occluded(const stereo_t *st, const mjModel *m, mjData *d, int k, const double p[3])
{
    const double *c = st->real_cams + CAM * k + 21;
    double direction[3];
    for (int i = 0; i < 3; i++) direction[i] = p[i] - c[i];
    const double distance = sqrt(direction[0] * direction[0] + direction[1] * direction[1] +
                                 direction[2] * direction[2]);
    for (int i = 0; i < 3; i++) direction[i] = direction[i] / distance;
    int geom = -1;
    const double hit = mj_ray(m, d, c, direction, NULL, 1, -1, &geom, NULL);
    const double radius = m->geom_size[3 * st->ball_geom];
    return hit >= 0 && geom != st->ball_geom && hit < distance - radius;
}

/* Image.Frame.blob_table of camera k's frame at the window [v0, v1) x [u0, u1) (clipped):
 * the number of blobs in st->blobs (6 numbers each). */
static int look(stereo_t *st, int k, int n_discs, long u0, long v0, long u1, long v1)
{
    if (u0 < 0) u0 = 0;
    if (v0 < 0) v0 = 0;
    if (u1 > st->width) u1 = st->width;
    if (u1 < u0) u1 = u0;
    if (v1 > st->height) v1 = st->height;
    if (v1 < v0) v1 = v0;
    const int rows = (int)(v1 - v0), cols = (int)(u1 - u0);
    const double *noise = NULL;
    if (st->noise > 0 && rows > 0 && cols > 0) {
        random_standard_normal_fill(st->rng, rows * cols, st->noise_buf);
        noise = st->noise_buf;
    }
    const double *bg = st->background[k] ? st->background[k] + v0 * st->width + u0 : NULL;
    const int n = cm_window_blobs(st->image, rows, cols, (int)u0, (int)v0, bg, st->width,
                                  n_discs ? st->discs : NULL, n_discs, st->supersample,
                                  st->noise, noise, st->threshold, st->work, st->blobs);
    return n < 0 ? 0 : n;
}

/* BallDetector._follow: the nearest blob to the prediction within the window. */
static int follow(stereo_t *st, int k, int n_discs, double uv[2])
{
    detector_t *det = &st->det[k];
    const double pu = det->track[0] + det->vel[0], pv = det->track[1] + det->vel[1];
    const int w = st->window;
    const long u0 = (long)floor(pu) - w, v0 = (long)floor(pv) - w;
    const int n = look(st, k, n_discs, u0, v0, u0 + 2 * w + 1, v0 + 2 * w + 1);
    int best = -1;
    double best_distance = 0.0;
    for (int b = 0; b < n; b++) {
        const double *blob = st->blobs + 6 * b;
        if (!(blob[2] <= st->max_area)) continue;
        const double distance = norm2(blob[0] - pu, blob[1] - pv);
        if (!(distance <= w)) continue;
        if (best < 0 || distance < best_distance) best = b, best_distance = distance;
    }
    if (best >= 0) {
        const double *blob = st->blobs + 6 * best;
        det->vel[0] = blob[0] - det->track[0], det->vel[1] = blob[1] - det->track[1];
        det->track[0] = blob[0], det->track[1] = blob[1];
        det->misses = 0;
        uv[0] = blob[0], uv[1] = blob[1];
        return 1;
    }
    det->misses++;
    if (det->misses > st->lost_frames) {
        detector_reset(det);
    } else {
        det->track[0] = pu, det->track[1] = pv; /* coast on the prediction */
    }
    return 0;
}

/* BallDetector._acquire: a ball-like blob of the full frame that moved since the last. */
static int acquire(stereo_t *st, int k, int n_discs, double uv[2])
{
    detector_t *det = &st->det[k];
    const int n = look(st, k, n_discs, 0, 0, st->width, st->height);
    /* This search's ball-like blobs, after the last search's in det->previous. */
    const int had = det->has_previous, n_before = det->n_previous;
    double *now = det->previous + 2 * n_before;
    double *area = st->area;
    int kept = 0;
    for (int b = 0; b < n; b++) {
        const double *blob = st->blobs + 6 * b;
        if (1 <= blob[2] && blob[2] <= st->max_area && blob[3] >= MIN_FILL) {
            now[2 * kept] = blob[0], now[2 * kept + 1] = blob[1], area[kept++] = blob[2];
        }
    }
    int found = 0, best = -1, best_before = -1;
    if (had) {
        for (int b = 0; b < kept; b++) {
            int nearest = -1;
            double nearest_distance = 0.0;
            for (int j = 0; j < n_before; j++) {
                const double *p = det->previous + 2 * j;
                const double distance = norm2(p[0] - now[2 * b], p[1] - now[2 * b + 1]);
                if (nearest < 0 || distance < nearest_distance)
                    nearest = j, nearest_distance = distance;
            }
            if (nearest >= 0 && !(nearest_distance > 0.05)) continue; /* it did not move */
            if (best < 0 || area[b] > area[best]) best = b, best_before = nearest;
        }
        if (best >= 0) {
            const double u = now[2 * best], v = now[2 * best + 1];
            det->vel[0] = det->vel[1] = 0.0;
            if (best_before >= 0) {
                const double *p = det->previous + 2 * best_before;
                if (norm2(p[0] - u, p[1] - v) <= st->reach)
                    det->vel[0] = u - p[0], det->vel[1] = v - p[1];
            }
            det->tracking = 1, det->track[0] = u, det->track[1] = v, det->misses = 0;
            uv[0] = u, uv[1] = v;
            found = 1;
        }
    }
    memmove(det->previous, now, sizeof(double) * 2 * kept);
    det->n_previous = kept, det->has_previous = 1;
    return found;
}

/* StereoVision._cut: a camera's disc of the nominal ball at p, through the lens, reaches
 * the image border. */
static int cut(const stereo_t *st, const double uvs[4], const double p[3])
{
    for (int k = 0; k < 2; k++) {
        const double *cam = st->cams + CAM * k, *R2 = cam + 12 + 6, *c = cam + 21;
        const double depth = R2[0] * (p[0] - c[0]) + R2[1] * (p[1] - c[1]) + R2[2] * (p[2] - c[2]);
        const double u = uvs[2 * k], v = uvs[2 * k + 1];
        const double s = scale_at_image(cam, uvs + 2 * k);
        const double margin =
            depth > 0 ? cam[24] * st->nominal_radius / depth * s + 0.5 : INFINITY;
        double nearest = u;
        if (v < nearest) nearest = v;
        if (st->width - u < nearest) nearest = st->width - u;
        if (st->height - v < nearest) nearest = st->height - v;
        if (nearest < margin) return 1;
    }
    return 0;
}

/* One exposure of both cameras now. out: seen0, u0, v0, seen1, u1, v1, has_point, p (3),
 * rms, has_cov, cov (9) — 21 numbers; rms NaN unless both cameras saw the ball; the point
 * is refused as StereoVision._expose refuses it. Returns 1. */
int cm_stereo_expose(stereo_t *st, bitgen_t *rng, const mjModel *m, mjData *d, double *out)
{
    st->rng = rng;
    const double *p_now = d->qpos + st->ball_qpos, *v = d->qvel + st->ball_dof;
    const double radius = m->geom_size[3 * st->ball_geom];
    double uvs[4];
    int seen = 0;
    for (int k = 0; k < 2; k++) {
        int found = 0;
        const int lost = st->frame_loss > 0 && random_standard_uniform(rng) < st->frame_loss;
        if (!lost) {
            /* StereoVision.frame: this exposure's own instant (p + v * (jitter * z)). */
            double p[3] = {p_now[0], p_now[1], p_now[2]};
            if (st->jitter > 0) {
                const double lag = st->jitter * random_standard_normal(rng);
                for (int i = 0; i < 3; i++) p[i] = p_now[i] + v[i] * lag;
            }
            int n_discs = 0;
            if (!occluded(st, m, d, k, p))
                n_discs = cm_discs(st->real_cams + CAM * k, p, v, st->exposure, st->blur,
                                   radius, st->discs);
            found = st->det[k].tracking ? follow(st, k, n_discs, uvs + 2 * k)
                                        : acquire(st, k, n_discs, uvs + 2 * k);
        }
        out[3 * k] = found;
        out[3 * k + 1] = found ? uvs[2 * k] : NAN, out[3 * k + 2] = found ? uvs[2 * k + 1] : NAN;
        seen += found;
    }
    out[6] = 0.0, out[10] = NAN, out[11] = 0.0;
    if (seen < 2) return 1;
    /* The centroids corrected by the calibration's lens model, then triangulated. */
    double point[3], ideal[4] = {uvs[0], uvs[1], uvs[2], uvs[3]};
    for (int k = 0; k < 2; k++) undistort(st->cams + CAM * k, ideal + 2 * k);
    const double rms = cm_triangulate(st->cams, ideal, 2, 5, point);
    out[10] = rms;
    if (!(rms <= st->max_reprojection) || cut(st, uvs, point)) return 1;
    out[6] = 1.0;
    for (int i = 0; i < 3; i++) out[7 + i] = point[i];
    if (st->sigma_px > 0) {
        out[11] = 1.0;
        if (!cm_point_covariance(st->cams, 2, point, st->sigma_px, out + 12))
            for (int i = 0; i < 9; i++) out[12 + i] = NAN;
    }
    return 1;
}
