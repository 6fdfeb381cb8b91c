/* export.c: a flat C API over the core library for foreign callers (the Python harness's ctypes
 * binding, used by tests and benchmarks). Only these functions are exported from libkamdtw.
 * Not part of the FMUs. Each returns 0 on success, -1 on bad arguments or missing memory. */
#include <stdlib.h>
#include <string.h>

#include "kamdtw/detector.h"
#include "kamdtw/strips.h"
#include "kamdtw/kinematics.h"
#include "kamdtw/matching.h"
#include "kamdtw/motion_filter.h"
#include "kamdtw/reference_csv.h"

#if defined(_WIN32)
#define KAMDTW_API __declspec(dllexport)
#else
#define KAMDTW_API __attribute__((visibility("default")))
#endif

static int make_chain(int n, int convention, const double *a, const double *alpha, const double *d,
                      const double *offset, const int *type, const double *tool_xyz_rpy, KamdtwChain *chain)
{
    int k;
    if (n < 1 || n > KAMDTW_MAX_JOINTS || (convention != 0 && convention != 1))
        return -1;
    memset(chain, 0, sizeof *chain);
    chain->n_joints = n;
    chain->convention = convention ? KAMDTW_DH_MODIFIED : KAMDTW_DH_STANDARD;
    for (k = 0; k < n; k++) {
        chain->a[k] = a[k];
        chain->alpha[k] = alpha[k];
        chain->d[k] = d[k];
        chain->offset[k] = offset[k];
        chain->type[k] = type[k] ? KAMDTW_PRISMATIC : KAMDTW_REVOLUTE;
    }
    kamdtw_pose_from_xyz_rpy(&chain->tool, tool_xyz_rpy[0], tool_xyz_rpy[1], tool_xyz_rpy[2], tool_xyz_rpy[3],
                             tool_xyz_rpy[4], tool_xyz_rpy[5]);
    return 0;
}

/* Lever lengths of n_samples configurations q (row-major n_samples x n) into lever (same shape). */
KAMDTW_API int kamdtw_api_lever_lengths(int n, int convention, const double *a, const double *alpha,
                                        const double *d, const double *offset, const int *type,
                                        const double *tool_xyz_rpy, int force_frame, const double *force,
                                        const double *q, int n_samples, double *lever)
{
    KamdtwChain chain;
    KamdtwForce f;
    int s;
    if (make_chain(n, convention, a, alpha, d, offset, type, tool_xyz_rpy, &chain) != 0 ||
        (force_frame != 0 && force_frame != 1))
        return -1;
    f.frame = force_frame ? KAMDTW_FORCE_TOOL : KAMDTW_FORCE_BASE;
    memcpy(f.direction, force, sizeof f.direction);
    if (!kamdtw_normalize(f.direction))
        return -1;
    for (s = 0; s < n_samples; s++)
        kamdtw_lever_lengths(&chain, &f, q + (size_t)s * n, lever + (size_t)s * n);
    return 0;
}

/* The payload's levers (force.mode 1) of n_samples states q, qd, qdd (row-major n_samples x n each) for
 * gravity of magnitude gravity along down (base frame, normalized here) into lever (n_samples x n),
 * and the TCP point's accelerations into acceleration (n_samples x 3). */
KAMDTW_API int kamdtw_api_payload_levers(int n, int convention, const double *a, const double *alpha,
                                         const double *d, const double *offset, const int *type,
                                         const double *tool_xyz_rpy, const double *down, double gravity,
                                         const double *q, const double *qd, const double *qdd, int n_samples,
                                         double *lever, double *acceleration)
{
    KamdtwChain chain;
    double g[3];
    int s;
    if (make_chain(n, convention, a, alpha, d, offset, type, tool_xyz_rpy, &chain) != 0 || !(gravity > 0.0))
        return -1;
    memcpy(g, down, sizeof g);
    if (!kamdtw_normalize(g))
        return -1;
    for (s = 0; s < n_samples; s++)
        kamdtw_payload_levers(&chain, g, gravity, q + (size_t)s * n, qd + (size_t)s * n, qdd + (size_t)s * n,
                              lever + (size_t)s * n, acceleration + (size_t)s * 3);
    return 0;
}

/* The payload's whole wrench's levers (force.mode 2) of n_samples states q, qd, qdd (row-major
 * n_samples x n each) for a payload of centre of mass com[3] (tool frame) and inertia per unit mass
 * inertia[6] (xx, xy, xz, yy, yz, zz, tool frame), gravity as kamdtw_api_payload_levers, into lever
 * (n_samples x n); the tool frame's angular velocity and acceleration into omega and alpha
 * (n_samples x 3 each). */
KAMDTW_API int kamdtw_api_wrench_levers(int n, int convention, const double *a, const double *alpha,
                                        const double *d, const double *offset, const int *type,
                                        const double *tool_xyz_rpy, const double *com, const double *inertia,
                                        const double *down, double gravity, const double *q, const double *qd,
                                        const double *qdd, int n_samples, double *lever, double *omega,
                                        double *angular_acceleration)
{
    KamdtwChain chain;
    KamdtwPayload payload;
    double g[3];
    int s;
    if (make_chain(n, convention, a, alpha, d, offset, type, tool_xyz_rpy, &chain) != 0 || !(gravity > 0.0))
        return -1;
    memcpy(g, down, sizeof g);
    if (!kamdtw_normalize(g))
        return -1;
    memcpy(payload.com, com, sizeof payload.com);
    memcpy(payload.inertia, inertia, sizeof payload.inertia);
    for (s = 0; s < n_samples; s++) {
        const double *qs = q + (size_t)s * n, *qds = qd + (size_t)s * n, *qdds = qdd + (size_t)s * n;
        kamdtw_wrench_levers(&chain, &payload, g, gravity, qs, qds, qdds, lever + (size_t)s * n);
        kamdtw_tool_rotation(&chain, qs, qds, qdds, omega + (size_t)s * 3, angular_acceleration + (size_t)s * 3);
    }
    return 0;
}

/* The motion filter (motion_filter.h) over n_samples positions q (row-major n_samples x n): the
 * estimates qd and qdd at every sample, as the detector makes them. */
KAMDTW_API int kamdtw_api_motion_filter(int n, int window, double sample_time, const double *q, int n_samples,
                                        double *qd, double *qdd)
{
    KamdtwMotionFilter filter;
    int s;
    if (n < 1 || n > KAMDTW_MAX_JOINTS || window < KAMDTW_FILTER_MIN_WINDOW || window > KAMDTW_FILTER_MAX_WINDOW ||
        !(sample_time > 0.0))
        return -1;
    kamdtw_motion_filter_init(&filter, window, sample_time);
    for (s = 0; s < n_samples; s++)
        kamdtw_motion_filter_push(&filter, n, q + (size_t)s * n, qd + (size_t)s * n, qdd + (size_t)s * n);
    return 0;
}

/* Forward kinematics: TCP pose (R row-major then p) of one configuration. */
KAMDTW_API int kamdtw_api_tcp_pose(int n, int convention, const double *a, const double *alpha, const double *d,
                                   const double *offset, const int *type, const double *tool_xyz_rpy,
                                   const double *q, double *R, double *p)
{
    KamdtwChain chain;
    KamdtwPose tcp;
    double dir[KAMDTW_MAX_JOINTS][3], point[KAMDTW_MAX_JOINTS][3];
    if (make_chain(n, convention, a, alpha, d, offset, type, tool_xyz_rpy, &chain) != 0)
        return -1;
    kamdtw_forward(&chain, q, dir, point, &tcp);
    memcpy(R, tcp.R, sizeof tcp.R);
    memcpy(p, tcp.p, sizeof tcp.p);
    return 0;
}

/* mDTW of a (m) against b (n): full != 0 uses the stored-matrix procedure, else the O(n) one. */
KAMDTW_API int kamdtw_api_mdtw(const double *a, int m, const double *b, int n, int full, double *cost, int *start,
                               int *end)
{
    KamdtwMatch match;
    void *work;
    if (m < 2 || n < 2)
        return -1;
    work = full ? malloc(sizeof(double) * (size_t)m * (size_t)n) : malloc(kamdtw_mdtw_workspace_size(n));
    if (work == NULL)
        return -1;
    if (full)
        kamdtw_mdtw_full(a, m, b, n, (double *)work, &match);
    else
        kamdtw_mdtw(a, m, b, n, work, &match);
    free(work);
    *cost = match.cost;
    *start = match.start;
    *end = match.end;
    return 0;
}

/* The same by the strips (isa: 1 AVX2, 2 AVX-512, KamdtwStripsIsa), pruned by an upper bound of the
 * cost (+inf: none; strips.h); -1 where this CPU lacks them. */
KAMDTW_API int kamdtw_api_mdtw_strips(int isa, const double *a, int m, const double *b, int n, double bound,
                                      double *cost, int *start, int *end)
{
    KamdtwMatch match;
    double *stored;
    void *work;
    int j;
    if (m < 2 || n < 2 || !kamdtw_strips_supported((KamdtwStripsIsa)isa))
        return -1;
    stored = (double *)calloc(kamdtw_strips_reference_size(n), sizeof(double));
    work = calloc(1, kamdtw_strips_workspace_size(m, n));
    if (stored != NULL && work != NULL) {
        for (j = 0; j < n; j++)
            kamdtw_strips_reference_put(stored, n, j, b[j]);
        (void)kamdtw_mdtw_strips((KamdtwStripsIsa)isa, &a, m, &b, (const double *const *)&stored, n, n, 1, &bound, work,
                           &match);
        *cost = match.cost;
        *start = match.start;
        *end = match.end;
    }
    free(stored);
    free(work);
    return stored != NULL && work != NULL ? 0 : -1;
}

KAMDTW_API int kamdtw_api_dtw(const double *a, int m, const double *b, int n, double *cost)
{
    double *work;
    if (m < 1 || n < 1)
        return -1;
    work = (double *)malloc(sizeof(double) * 2 * (size_t)n);
    if (work == NULL)
        return -1;
    *cost = kamdtw_dtw(a, m, b, n, work);
    free(work);
    return 0;
}

/* A whole detector, for benchmarks and tests of the step without the FMI layer. */
/* A detector of the FMU's configuration: every parameter that kamdtw_detector_init takes (the
 * enumerated ones as the FMU's numbers); NULL for one it refuses. */
KAMDTW_API KamdtwDetector *kamdtw_api_detector_new(int n, int convention, const double *a, const double *alpha,
                                                   const double *d, const double *offset, const int *type,
                                                   const double *tool_xyz_rpy, int force_frame, const double *force,
                                                   int window, int method, double lever_min, int lever_mode,
                                                   int capacity, int matcher, int force_mode, double gravity,
                                                   int motion_source, int filter_window, double sample_time,
                                                   int force_channel, int deviation_filter, double payload_mass,
                                                   const double *payload_com, const double *payload_inertia,
                                                   double force_lever_scale)
{
    KamdtwConfig config;
    KamdtwDetector *det;
    char err[256];
    memset(&config, 0, sizeof config);
    if (make_chain(n, convention, a, alpha, d, offset, type, tool_xyz_rpy, &config.chain) != 0)
        return NULL;
    config.force.frame = force_frame ? KAMDTW_FORCE_TOOL : KAMDTW_FORCE_BASE;
    memcpy(config.force.direction, force, sizeof config.force.direction);
    if (!kamdtw_normalize(config.force.direction))
        return NULL;
    config.window = window;
    config.force_lever_scale = force_lever_scale;
    config.method = method ? KAMDTW_METHOD_MDTW : KAMDTW_METHOD_KA_MDTW;
    config.lever_min = lever_min;
    config.lever_mode = (KamdtwLeverMode)lever_mode;
    config.capacity = capacity;
    config.matcher = (KamdtwMatcher)matcher;
    config.force_mode = (KamdtwForceMode)force_mode;
    if (KAMDTW_FORCE_MOVES(config.force_mode)) {     /* unused otherwise: kept zero, as the FMU does */
        config.gravity = gravity;
        config.motion_source = (KamdtwMotionSource)motion_source;
        config.filter_window = filter_window;
        config.sample_time = sample_time;
    }
    if (config.force_mode == KAMDTW_FORCE_WRENCH) {
        if (!(payload_mass > 0.0))
            return NULL;
        kamdtw_payload_per_mass(payload_mass, payload_com, payload_inertia, &config.payload);
    }
    config.force_channel = (KamdtwForceChannel)force_channel;
    config.deviation_filter = (KamdtwDeviationFilter)deviation_filter;
    det = (KamdtwDetector *)calloc(1, sizeof *det);
    if (det == NULL || kamdtw_detector_init(det, &config, err, sizeof err) != 0) {
        free(det);
        return NULL;
    }
    return det;
}

/* Appends rows samples (row-major rows x n) to the reference; -1 if it does not fit, -2 for a sample
 * the detector refuses (kamdtw_detector_observe). With the payload's levers each sample's qd and qdd
 * are ref_qd, ref_qdd (row-major, as a reference file's columns) where given (not NULL) and the
 * detector takes measured motion (velocity.source 1), else estimated from the reference's q, as the
 * FMU does for a reference file. */
KAMDTW_API int kamdtw_api_detector_reference(KamdtwDetector *det, const double *q, const double *deviation,
                                             const double *ref_qd, const double *ref_qdd, int rows)
{
    int r, n = det->config.chain.n_joints;
    int given = ref_qd != NULL && ref_qdd != NULL && det->config.motion_source == KAMDTW_MOTION_INPUTS;
    double qd[KAMDTW_MAX_JOINTS], qdd[KAMDTW_MAX_JOINTS];
    for (r = 0; r < rows; r++) {
        if (KAMDTW_FORCE_MOVES(det->config.force_mode)) {
            kamdtw_motion_filter_push(&det->ref_motion, n, q + (size_t)r * n, qd, qdd);
            if (given) {
                memcpy(qd, ref_qd + (size_t)r * n, sizeof(double) * (size_t)n);
                memcpy(qdd, ref_qdd + (size_t)r * n, sizeof(double) * (size_t)n);
            }
        }
        if (kamdtw_detector_observe_motion(det, q + (size_t)r * n, qd, qdd, deviation + (size_t)r * n, NULL) != 0)
            return -2;
        if (kamdtw_detector_append_observed(det, q + (size_t)r * n) != 0)
            return -1;
    }
    kamdtw_detector_clear_window(det);
    return 0;
}

/* One step, as the FMU's: with the payload's levers, qd and qdd are the given ones where the
 * detector takes them (velocity.source 1; qd, qdd not NULL), else estimated from q by the live
 * motion filter, which keeps the sample only if it is accepted. Out: per joint cost/start/end, the
 * realistic (unscaled DTW) cost, lever and scaled deviation; force[4] the task force, its channel's
 * cost, start and end; the cells computed. Returns ready (a refused sample changes nothing: the
 * outputs are then the last accepted sample's). */
KAMDTW_API int kamdtw_api_detector_step(KamdtwDetector *det, const double *q, const double *qd, const double *qdd,
                                        const double *deviation, double *cost, int *start, int *end,
                                        double *raw_cost, double *lever, double *scaled, double *force, double *cells)
{
    int k, n = det->config.chain.n_joints;
    double est_qd[KAMDTW_MAX_JOINTS], est_qdd[KAMDTW_MAX_JOINTS], filtered[KAMDTW_MAX_JOINTS];
    double q_at[KAMDTW_MAX_JOINTS], qd_at[KAMDTW_MAX_JOINTS], qdd_at[KAMDTW_MAX_JOINTS];
    KamdtwMotionFilter motion = det->motion;
    KamdtwDespike despike = det->despike, channels = det->channels;
    KamdtwMotionDelay delay = det->delay;
    int inputs = KAMDTW_FORCE_MOVES(det->config.force_mode) && det->config.motion_source == KAMDTW_MOTION_INPUTS &&
                 qd != NULL && qdd != NULL;
    /* the motion the levers are computed from: the sample before's with the median of three */
    kamdtw_detector_delay_motion(det, &delay, q, inputs ? qd : NULL, inputs ? qdd : NULL, q_at, qd_at, qdd_at);
    q = q_at;
    qd = inputs ? qd_at : NULL;
    qdd = inputs ? qdd_at : NULL;
    if (KAMDTW_FORCE_MOVES(det->config.force_mode)) {
        kamdtw_motion_filter_push(&motion, n, q, est_qd, est_qdd);
        if (det->config.motion_source != KAMDTW_MOTION_INPUTS || qd == NULL || qdd == NULL) {
            qd = est_qd;
            qdd = est_qdd;
        }
    }
    if (kamdtw_detector_filter_deviation(det, &despike, deviation, filtered, NULL) == 0 &&
        kamdtw_detector_observe_motion(det, q, qd, qdd, filtered, NULL) == 0) {
        kamdtw_detector_filter_channels(det, &channels);
        det->motion = motion;
        det->despike = despike;
        det->delay = delay;
        det->channels = channels;
        kamdtw_detector_push_observed(det);
    }
    for (k = 0; k < n; k++) {
        cost[k] = det->match[k].cost;
        start[k] = det->match[k].start;
        end[k] = det->match[k].end;
        raw_cost[k] = det->raw_cost[k];
        lever[k] = det->lever[k];
        scaled[k] = det->scaled[k];
    }
    force[0] = det->force_estimate;
    force[1] = det->force_match.cost;
    force[2] = det->force_match.start;
    force[3] = det->force_match.end;
    force[4] = det->ref_force != NULL ? det->force_value : 0.0;
    *cells = (double)det->cells;
    return det->ready;
}

KAMDTW_API void kamdtw_api_strips_hide(unsigned isas)
{
    kamdtw_strips_hide(isas);
}

/* 0: the strips ignore their bounds (the unpruned pass), 1: they prune (kamdtw_strips_prune). */
KAMDTW_API void kamdtw_api_strips_prune(int enabled)
{
    kamdtw_strips_prune(enabled);
}

/* kamdtw_mdtw_line_bound, with its arguments checked: -1 unless m, n >= 2 and 0 <= j0 <= j1 < n. */
KAMDTW_API int kamdtw_api_mdtw_line_bound(const double *a, int m, const double *b, int n, int j0, int j1,
                                          double *bound)
{
    if (m < 2 || n < 2 || j0 < 0 || j0 > j1 || j1 >= n)
        return -1;
    *bound = kamdtw_mdtw_line_bound(a, m, b, n, j0, j1);
    return 0;
}

/* A detector's snapshot (as an FMU state holds it): its size, and writing it into out if out_size
 * is at least that. */
KAMDTW_API double kamdtw_api_detector_save(const KamdtwDetector *det, unsigned char *out, double out_size)
{
    size_t size = kamdtw_detector_state_size(det);
    if (out != NULL && out_size >= (double)size)
        kamdtw_detector_save(det, out);
    return (double)size;
}

/* Rebuilds det from a snapshot; 0, or -1 with the reason in err. */
KAMDTW_API int kamdtw_api_detector_restore(KamdtwDetector *det, const unsigned char *in, double size, char *err,
                                           int err_size)
{
    return kamdtw_detector_restore(det, in, (size_t)size, err, (size_t)err_size);
}

/* isa: 1 AVX2, 2 AVX-512 (KamdtwStripsIsa). */
KAMDTW_API int kamdtw_api_strips_supported(int isa)
{
    return kamdtw_strips_supported((KamdtwStripsIsa)isa);
}

/* The matcher the detector runs (KamdtwMatcher, never AUTO). */
KAMDTW_API int kamdtw_api_detector_matcher(const KamdtwDetector *det)
{
    return (int)det->matcher;
}

/* Restarts the detector's helper threads for `threads` (0 auto, 1..8); 0, or -1 with the reason in err. */
KAMDTW_API int kamdtw_api_detector_set_threads(KamdtwDetector *det, int threads, char *err, int err_size)
{
    return kamdtw_detector_set_threads(det, threads, err, (size_t)err_size);
}

/* The threads the detector's steps match with. */
KAMDTW_API int kamdtw_api_detector_threads(const KamdtwDetector *det)
{
    return kamdtw_detector_threads(det);
}

KAMDTW_API double kamdtw_api_detector_memory(const KamdtwDetector *det)
{
    return (double)(kamdtw_detector_memory(&det->config) + sizeof *det);
}

KAMDTW_API void kamdtw_api_detector_free(KamdtwDetector *det)
{
    if (det != NULL)
        kamdtw_detector_free(det);
    free(det);
}

/* Reads a reference file with a given row limit; 0, or -1 with the parser's message in err. */
KAMDTW_API int kamdtw_api_reference_check(const char *path, int n_joints, int max_rows, int *rows, char *err,
                                          int err_size)
{
    KamdtwReferenceTable table;
    int rc = kamdtw_reference_read(path, n_joints, max_rows, &table, err, (size_t)err_size);
    *rows = rc == 0 ? table.rows : 0;
    kamdtw_reference_table_free(&table);
    return rc;
}
