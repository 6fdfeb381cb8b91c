/* detector.c: see detector.h. */
#include "kamdtw/detector.h"
#include "kamdtw/strips.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Whether the task force is matched as a channel of its own: KA-mDTW in lever.mode RESIDUAL (mDTW
 * matches the deviations as they are, whatever the lever mode; the harness's
 * DetectorSettings.has_force_channel is this rule). */
static int has_force_channel(const KamdtwConfig *c)
{
    return c->method == KAMDTW_METHOD_KA_MDTW && c->lever_mode == KAMDTW_LEVER_RESIDUAL;
}

/* Channels the matcher runs: the joints, and with the force channel the task force after them
 * (channel n_joints: lane n_joints of the lanes, the last stored reference of the strips). */
static int channels_of(const KamdtwConfig *c)
{
    return c->chain.n_joints + has_force_channel(c);
}
typedef char kamdtw_force_lane_fits[KAMDTW_MAX_JOINTS + 1 <= KAMDTW_LANES ? 1 : -1];

static size_t matcher_workspace(KamdtwMatcher matcher, const KamdtwConfig *c)
{
    switch (matcher) {
    case KAMDTW_MATCHER_PLAIN: return kamdtw_mdtw_workspace_size(c->capacity);
    case KAMDTW_MATCHER_STRIPS:
    case KAMDTW_MATCHER_STRIPS_AVX2: return kamdtw_strips_workspace_size(c->window, c->capacity);
    default: return kamdtw_mdtw_lanes_workspace_size(c->capacity);
    }
}

/* The instruction set of a strips matcher. */
static KamdtwStripsIsa strips_isa(KamdtwMatcher matcher)
{
    return matcher == KAMDTW_MATCHER_STRIPS ? KAMDTW_STRIPS_AVX512
           : matcher == KAMDTW_MATCHER_STRIPS_AVX2 ? KAMDTW_STRIPS_AVX2 : KAMDTW_STRIPS_NONE;
}

int kamdtw_detector_matcher(const KamdtwConfig *config, char *err, size_t err_size)
{
    switch (config->matcher) {
    case KAMDTW_MATCHER_AUTO: {
        KamdtwStripsIsa best = kamdtw_strips_best();
        if (best == KAMDTW_STRIPS_NONE || matcher_workspace(KAMDTW_MATCHER_STRIPS, config) > KAMDTW_STRIPS_BUDGET)
            return KAMDTW_MATCHER_LANES;
        return best == KAMDTW_STRIPS_AVX512 ? KAMDTW_MATCHER_STRIPS : KAMDTW_MATCHER_STRIPS_AVX2;
    }
    case KAMDTW_MATCHER_PLAIN:
    case KAMDTW_MATCHER_LANES:
        return config->matcher;
    case KAMDTW_MATCHER_STRIPS:
    case KAMDTW_MATCHER_STRIPS_AVX2:
        if (kamdtw_strips_supported(strips_isa(config->matcher)))
            return config->matcher;
        snprintf(err, err_size, "the %s matcher needs a CPU with %s; this one has none",
                 config->matcher == KAMDTW_MATCHER_STRIPS ? "strips" : "strips-avx2",
                 config->matcher == KAMDTW_MATCHER_STRIPS ? "AVX-512F/DQ" : "AVX2");
        return -1;
    }
    snprintf(err, err_size, "matcher = %d: must be 0 (auto), 1 (plain), 2 (lanes), 3 (strips) or 4 (strips-avx2)",
             (int)config->matcher);
    return -1;
}

const char *kamdtw_matcher_name(KamdtwMatcher matcher)
{
    switch (matcher) {
    case KAMDTW_MATCHER_PLAIN: return "plain (one joint after the other)";
    case KAMDTW_MATCHER_LANES: return "lanes (all joints at once, SSE2)";
    case KAMDTW_MATCHER_STRIPS: return "strips (anti-diagonals, AVX-512)";
    case KAMDTW_MATCHER_STRIPS_AVX2: return "strips (anti-diagonals, AVX2)";
    default: return "auto";
    }
}

/* A step's matrix cells from which `threads = 0` (auto) wakes the helpers: below it, waking them and
 * waiting for them costs more than the part they would take (about 20-50 us a run, against some
 * 0.4 ns a cell with the strips). */
#define KAMDTW_AUTO_THREADS_MIN_CELLS (1 << 20)

/* The threads a configuration's steps match with: what was asked for, at most one per channel, one
 * for the lanes matcher (which matches every channel at once); auto: two where the machine has two
 * processors or more (more would not pay: a step has at most eight channels). */
static int threads_of(const KamdtwConfig *c, KamdtwMatcher matcher)
{
    int wanted = c->threads == 0 ? (kamdtw_cpu_count() >= 2 ? 2 : 1) : c->threads;
    if (matcher == KAMDTW_MATCHER_LANES)
        return 1;
    return wanted < channels_of(c) ? wanted : channels_of(c);
}

/* The helpers and their workspaces; -1 (err set, nothing left allocated) if they cannot be made. */
static int start_workers(KamdtwDetector *det, char *err, size_t err_size)
{
    int threads = threads_of(&det->config, det->matcher), p;
    size_t work = det->matcher == KAMDTW_MATCHER_PLAIN ? kamdtw_mdtw_workspace_size(det->config.capacity)
                                                       : matcher_workspace(det->matcher, &det->config);
    det->threads_min_cells = det->config.threads == 0 ? KAMDTW_AUTO_THREADS_MIN_CELLS : 0;
    if (threads < 2)
        return 0;
    for (p = 1; p < threads; p++) {
        det->part_work[p] = calloc(1, work);        /* the strips want it zeroed */
        if (det->part_work[p] == NULL)
            break;
    }
    det->workers = p == threads ? kamdtw_workers_start(threads) : NULL;
    if (det->workers == NULL) {
        for (p = 1; p < threads; p++) {
            free(det->part_work[p]);
            det->part_work[p] = NULL;
        }
        if (det->config.threads == 0)       /* auto: one thread does it all, as with threads = 1 */
            return 0;
        snprintf(err, err_size, "threads = %d: cannot start %d helper threads", det->config.threads, threads - 1);
        return -1;
    }
    return 0;
}

int kamdtw_detector_threads(const KamdtwDetector *det) { return kamdtw_workers_threads(det->workers); }

/* The helpers and their workspaces, none left. */
static void stop_workers(KamdtwDetector *det)
{
    int p;
    kamdtw_workers_stop(det->workers);
    det->workers = NULL;
    for (p = 1; p < KAMDTW_MAX_THREADS; p++) {
        free(det->part_work[p]);
        det->part_work[p] = NULL;
    }
}

int kamdtw_detector_set_threads(KamdtwDetector *det, int threads, char *err, size_t err_size)
{
    if (threads < 0 || threads > KAMDTW_MAX_THREADS) {
        snprintf(err, err_size, "threads = %d: must be 0 (auto) or 1..%d", threads, KAMDTW_MAX_THREADS);
        return -1;
    }
    stop_workers(det);
    det->config.threads = threads;
    return start_workers(det, err, err_size);
}

int kamdtw_detector_init(KamdtwDetector *det, const KamdtwConfig *config, char *err, size_t err_size)
{
    int nj = config->chain.n_joints, m = config->window, cap = config->capacity;
    size_t ref_bytes, win_bytes;
    int matcher, lanes, strips;

    memset(det, 0, sizeof *det);
    if (nj < 1 || nj > KAMDTW_MAX_JOINTS) {
        snprintf(err, err_size, "nJoints = %d: must be 1..%d", nj, KAMDTW_MAX_JOINTS);
        return -1;
    }
    if (m < 2) {
        snprintf(err, err_size, "window = %d: must be at least 2 samples", m);
        return -1;
    }
    if (cap < 2) {
        snprintf(err, err_size, "reference capacity = %d: must be at least 2 samples", cap);
        return -1;
    }
    if (!(config->lever_min > 0.0) || !isfinite(config->lever_min)) {
        snprintf(err, err_size, "lever.min = %g: must be a positive number", config->lever_min);
        return -1;
    }
    if (config->lever_mode < KAMDTW_LEVER_CLAMP || config->lever_mode >= KAMDTW_LEVER_MODES) {
        snprintf(err, err_size, "lever.mode = %d: must be 0 (clamp), 1 (regularized) or 2 (residual)",
                 (int)config->lever_mode);
        return -1;
    }
    if (config->force_mode != KAMDTW_FORCE_FIXED && !KAMDTW_FORCE_MOVES(config->force_mode)) {
        snprintf(err, err_size, "force.mode = %d: must be 0 (fixed), 1 (payload) or 2 (wrench)", (int)config->force_mode);
        return -1;
    }
    if (KAMDTW_FORCE_MOVES(config->force_mode)) {
        int i;
        if (config->force.frame != KAMDTW_FORCE_BASE) {
            snprintf(err, err_size, "force.mode = %d (%s) needs force.frame = 0 (base): force.x/y/z is the "
                     "direction of gravity in the base frame", (int)config->force_mode,
                     config->force_mode == KAMDTW_FORCE_PAYLOAD ? "payload" : "wrench");
            return -1;
        }
        for (i = 0; i < 9; i++) {
            double x = i < 3 ? config->payload.com[i] : config->payload.inertia[i - 3];
            if (!isfinite(x)) {
                snprintf(err, err_size, "the payload's %s = %g: must be finite", i < 3 ? "centre of mass" : "inertia", x);
                return -1;
            }
        }
        if (!(config->gravity > 0.0) || !isfinite(config->gravity)) {
            snprintf(err, err_size, "force.gravity = %g: must be a positive number (m/s^2)", config->gravity);
            return -1;
        }
        if (config->motion_source != KAMDTW_MOTION_ESTIMATE && config->motion_source != KAMDTW_MOTION_INPUTS) {
            snprintf(err, err_size, "velocity.source = %d: must be 0 (estimate from q) or 1 (inputs qd, qdd)",
                     (int)config->motion_source);
            return -1;
        }
        if (config->filter_window < KAMDTW_FILTER_MIN_WINDOW || config->filter_window > KAMDTW_FILTER_MAX_WINDOW) {
            snprintf(err, err_size, "velocity.window = %d: must be %d..%d samples", config->filter_window,
                     KAMDTW_FILTER_MIN_WINDOW, KAMDTW_FILTER_MAX_WINDOW);
            return -1;
        }
        if (!(config->sample_time > 0.0) || !isfinite(config->sample_time)) {
            snprintf(err, err_size, "velocity.sampleTime = %g: must be a positive number (s)", config->sample_time);
            return -1;
        }
    }
    if (config->force_channel != KAMDTW_FORCE_CHANNEL_FORCE && config->force_channel != KAMDTW_FORCE_CHANNEL_PROJECTION) {
        snprintf(err, err_size, "force.channel = %d: must be 0 (the task force) or 1 (its projection)",
                 (int)config->force_channel);
        return -1;
    }
    if (!(config->force_lever_scale >= 0.0) || !isfinite(config->force_lever_scale)) {
        snprintf(err, err_size, "force.leverScale = %g: must be a length of 0 (unweighted) or more (m)",
                 config->force_lever_scale);
        return -1;
    }
    if (config->deviation_filter != KAMDTW_DEVIATION_NONE && config->deviation_filter != KAMDTW_DEVIATION_MEDIAN3 &&
        config->deviation_filter != KAMDTW_DEVIATION_MEDIAN3_CHANNELS) {
        snprintf(err, err_size, "deviation.filter = %d: must be 0 (none), 1 (median of three of the deviations) or "
                 "2 (median of three of the matched channels)", (int)config->deviation_filter);
        return -1;
    }
    if (config->threads < 0 || config->threads > KAMDTW_MAX_THREADS) {
        snprintf(err, err_size, "threads = %d: must be 0 (auto) or 1..%d", config->threads, KAMDTW_MAX_THREADS);
        return -1;
    }
    matcher = kamdtw_detector_matcher(config, err, err_size);
    if (matcher < 0)
        return -1;
    det->config = *config;
    det->matcher = (KamdtwMatcher)matcher;
    ref_bytes = sizeof(double) * (size_t)nj * (size_t)cap;
    win_bytes = sizeof(double) * (size_t)nj * (size_t)m;
    det->ref_q = (double *)malloc(ref_bytes);
    det->ref_deviation = (double *)malloc(ref_bytes);
    det->ref_lever = (double *)malloc(ref_bytes);
    det->ref_scaled = (double *)malloc(ref_bytes);
    det->win_scaled = (double *)calloc(1, win_bytes);      /* zeroed: a snapshot holds the whole window */
    det->win_deviation = (double *)calloc(1, win_bytes);
    det->ordered_scaled = (double *)malloc(sizeof(double) * (size_t)nj * (size_t)m);
    det->ordered_deviation = (double *)malloc(sizeof(double) * (size_t)nj * (size_t)m);
    det->mdtw_work = calloc(1, matcher_workspace(det->matcher, config));      /* the strips want it zeroed */
    lanes = det->matcher == KAMDTW_MATCHER_LANES;
    strips = strips_isa(det->matcher) != KAMDTW_STRIPS_NONE;
    if (lanes) {
        det->ref_lanes = (double *)calloc((size_t)cap * KAMDTW_LANES, sizeof(double));
        det->ordered_lanes = (double *)calloc((size_t)m * KAMDTW_LANES, sizeof(double));
    }
    if (strips)
        det->ref_phased = (double *)calloc((size_t)channels_of(config) * kamdtw_strips_reference_size(cap),
                                           sizeof(double));
    det->dtw_work = (double *)malloc(sizeof(double) * 2 * (size_t)cap);
    if (has_force_channel(config)) {     /* the task force's own channel */
        det->ref_force = (double *)malloc(sizeof(double) * (size_t)cap);
        det->win_force = (double *)calloc((size_t)m, sizeof(double));
        det->ordered_force = (double *)malloc(sizeof(double) * (size_t)m);
        if (det->matcher == KAMDTW_MATCHER_PLAIN)        /* the others match it beside the joints */
            det->force_work = calloc(1, kamdtw_mdtw_workspace_size(cap));
        if (!det->ref_force || !det->win_force || !det->ordered_force ||
            (det->matcher == KAMDTW_MATCHER_PLAIN && !det->force_work)) {
            kamdtw_detector_free(det);
            snprintf(err, err_size, "out of memory for a reference of %d samples", cap);
            return -1;
        }
    }
    if (KAMDTW_FORCE_MOVES(config->force_mode)) {    /* the reference's motion, for its file */
        det->ref_qd = (double *)malloc(ref_bytes);
        det->ref_qdd = (double *)malloc(ref_bytes);
        if (!det->ref_qd || !det->ref_qdd) {
            kamdtw_detector_free(det);
            snprintf(err, err_size, "out of memory for a reference of %d samples", cap);
            return -1;
        }
    }
    det->force_match.start = det->force_match.end = -1;
    if (!det->ref_q || !det->ref_deviation || !det->ref_lever || !det->ref_scaled || !det->win_scaled ||
        !det->win_deviation || !det->ordered_scaled || !det->ordered_deviation || !det->mdtw_work ||
        !det->dtw_work || (lanes && (!det->ref_lanes || !det->ordered_lanes)) || (strips && !det->ref_phased)) {
        snprintf(err, err_size, "out of memory for a detector of %d joints, window %d, reference capacity %d",
                 nj, m, cap);
        kamdtw_detector_free(det);
        return -1;
    }
    if (start_workers(det, err, err_size) != 0) {
        kamdtw_detector_free(det);
        return -1;
    }
    kamdtw_motion_filter_init(&det->motion, config->filter_window, config->sample_time);
    kamdtw_motion_filter_init(&det->ref_motion, config->filter_window, config->sample_time);
    kamdtw_despike_reset(&det->despike);
    kamdtw_motion_delay_reset(&det->delay);
    kamdtw_despike_reset(&det->channels);
    kamdtw_despike_reset(&det->ref_channels);
    kamdtw_detector_clear_window(det);
    return 0;
}

size_t kamdtw_detector_memory(const KamdtwConfig *c)
{
    size_t nj = (size_t)c->chain.n_joints, cap = (size_t)c->capacity, m = (size_t)c->window;
    char err[128];
    int matcher = kamdtw_detector_matcher(c, err, sizeof err);
    size_t layout = matcher == KAMDTW_MATCHER_LANES ? KAMDTW_LANES * sizeof(double) * (cap + m)   /* interleaved */
                  : strips_isa((KamdtwMatcher)matcher) != KAMDTW_STRIPS_NONE
                      ? sizeof(double) * (size_t)channels_of(c) * kamdtw_strips_reference_size(c->capacity)
                  : 0;
    size_t parts;
    if (matcher < 0)
        return 0;
    parts = (size_t)threads_of(c, (KamdtwMatcher)matcher) - 1;    /* the helpers' own workspaces */
    return parts * (matcher == KAMDTW_MATCHER_PLAIN ? kamdtw_mdtw_workspace_size(c->capacity)
                                                    : matcher_workspace((KamdtwMatcher)matcher, c)) +
           (KAMDTW_FORCE_MOVES(c->force_mode) ? 6 : 4) * sizeof(double) * nj * cap +    /* reference */
           4 * sizeof(double) * nj * m + layout +                                 /* window */
           matcher_workspace((KamdtwMatcher)matcher, c) + 2 * sizeof(double) * cap +  /* matcher, DTW rows */
           (has_force_channel(c)                                                 /* the task force's channel */
                ? sizeof(double) * (cap + 2 * m) +
                      (matcher == KAMDTW_MATCHER_PLAIN ? kamdtw_mdtw_workspace_size(c->capacity) : 0)
                : 0);
}

void kamdtw_detector_free(KamdtwDetector *det)
{
    stop_workers(det);
    free(det->ref_q);
    free(det->ref_deviation);
    free(det->ref_lever);
    free(det->ref_scaled);
    free(det->win_scaled);
    free(det->win_deviation);
    free(det->ordered_scaled);
    free(det->ordered_deviation);
    free(det->mdtw_work);
    free(det->dtw_work);
    free(det->ref_lanes);
    free(det->ordered_lanes);
    free(det->ref_phased);
    free(det->ref_force);
    free(det->win_force);
    free(det->ordered_force);
    free(det->force_work);
    free(det->ref_qd);
    free(det->ref_qdd);
    memset(det, 0, sizeof *det);
}

static void clear_results(KamdtwDetector *det)
{
    int k;
    det->ready = 0;
    for (k = 0; k < KAMDTW_MAX_JOINTS; k++) {
        det->match[k].cost = 0.0;
        det->match[k].start = -1;
        det->match[k].end = -1;
        det->raw_cost[k] = 0.0;
    }
    det->force_match.cost = 0.0;
    det->force_match.start = det->force_match.end = -1;
}

void kamdtw_detector_clear_window(KamdtwDetector *det)
{
    det->fill = 0;
    det->head = 0;
    clear_results(det);
}

void kamdtw_detector_clear_reference(KamdtwDetector *det)
{
    det->reference_length = 0;
    det->ref_motion_measured = 0;
    kamdtw_despike_reset(&det->ref_channels);
    clear_results(det);
}

/* Fills *why (if not NULL) for a refused value; returns 1. */
static int refuse(double value, int joint, const char *name, KamdtwRejection *why)
{
    if (why != NULL) {
        why->joint = joint;
        why->value_name = name;
        why->value = value;
    }
    return 1;
}

/* Whether a value lies outside +-KAMDTW_SAMPLE_LIMIT (NaN included), filling *why if so. */
static int out_of_range(double value, int joint, const char *name, KamdtwRejection *why)
{
    return fabs(value) <= KAMDTW_SAMPLE_LIMIT ? 0 : refuse(value, joint, name, why);
}

/* What every sample the detector keeps meets (kamdtw_detector_observe refuses the others, and a
 * restored snapshot is refused unless its samples meet it too): its deviation, lever and scaled
 * deviation of each joint (arrays of stride `stride`), checked joint by joint in that order, and in
 * lever.mode RESIDUAL its task force, which the force channel matches, within +-KAMDTW_SAMPLE_LIMIT;
 * a lever, a length, not negative. Returns 0, or -1 with *why (the force's joint is -1). */
static int check_sample(const KamdtwConfig *c, const double *deviation, const double *lever, const double *scaled,
                        size_t stride, double force, KamdtwRejection *why)
{
    int k;
    for (k = 0; k < c->chain.n_joints; k++) {
        size_t at = (size_t)k * stride;
        if (out_of_range(deviation[at], k, "deviation", why) || out_of_range(lever[at], k, "lever", why) ||
            (lever[at] < 0.0 && refuse(lever[at], k, "lever", why)) || out_of_range(scaled[at], k, "scaled", why))
            return -1;
    }
    if (has_force_channel(c) && out_of_range(force, -1, "force", why))
        return -1;
    return 0;
}

/* The rest of an observation once the signed levers are known. */
static int observe_levers(KamdtwDetector *det, const double *signed_lever, const double *deviation,
                          KamdtwRejection *why)
{
    const KamdtwConfig *c = &det->config;
    double lever[KAMDTW_MAX_JOINTS], scaled[KAMDTW_MAX_JOINTS];
    double fit = 0.0, norm = 0.0, force = 0.0, value = 0.0;
    int k, nj = c->chain.n_joints;
    for (k = 0; k < nj; k++) {
        lever[k] = fabs(signed_lever[k]);
        fit += signed_lever[k] * deviation[k];
        norm += signed_lever[k] * signed_lever[k];
    }
    /* The task force along the direction, least squares over the joints; none without a lever. */
    if (norm > c->lever_min * c->lever_min && isfinite(fit)) {
        force = fit / norm;
        value = c->force_channel == KAMDTW_FORCE_CHANNEL_PROJECTION ? fit / sqrt(norm) : force;
        /* weighted by how well the levers pin F down (its variance goes as 1 / |s|^2): near a pose
         * where every lever is small, F of a small deviation is huge and says little */
        if (c->force_lever_scale > 0.0)
            value *= norm / (norm + c->force_lever_scale * c->force_lever_scale);
    }
    for (k = 0; k < nj; k++) {
        if (c->method != KAMDTW_METHOD_KA_MDTW) {
            scaled[k] = deviation[k];
        } else if (c->lever_mode == KAMDTW_LEVER_REGULARIZED) {
            scaled[k] = deviation[k] * lever[k] / (lever[k] * lever[k] + c->lever_min * c->lever_min);
        } else if (c->lever_mode == KAMDTW_LEVER_RESIDUAL) {
            scaled[k] = deviation[k] - signed_lever[k] * force;
        } else {
            double l = lever[k] > c->lever_min ? lever[k] : c->lever_min;
            scaled[k] = deviation[k] / l;
        }
    }
    if (check_sample(c, deviation, lever, scaled, 1, force, why) != 0 ||
        (c->lever_mode == KAMDTW_LEVER_RESIDUAL && out_of_range(value, -1, "force.scaled", why)))
        return -1;                              /* checked before anything is kept: no trace */
    memcpy(det->lever, lever, sizeof(double) * (size_t)nj);
    memcpy(det->deviation, deviation, sizeof(double) * (size_t)nj);
    memcpy(det->scaled, scaled, sizeof(double) * (size_t)nj);
    memcpy(det->scaled_raw, scaled, sizeof(double) * (size_t)nj);
    det->force_estimate = force;
    det->force_value = det->force_value_raw = value;
    return 0;
}

/* The last observed sample's channels (n joints', then the force channel's where there is one) from
 * raw through filter into scaled and *force_value. */
static void median_of_channels(const KamdtwDetector *det, KamdtwDespike *filter, const double *raw, double force_raw,
                               double *scaled, double *force_value)
{
    double channels[KAMDTW_DESPIKE_MAX];
    int nj = det->config.chain.n_joints, n = channels_of(&det->config);
    memcpy(channels, raw, sizeof(double) * (size_t)nj);
    if (n > nj)
        channels[nj] = force_raw;
    kamdtw_despike_push(filter, n, channels, channels);
    memcpy(scaled, channels, sizeof(double) * (size_t)nj);
    *force_value = n > nj ? channels[nj] : force_raw;
}

void kamdtw_detector_filter_channels(KamdtwDetector *det, KamdtwDespike *filter)
{
    if (det->config.deviation_filter == KAMDTW_DEVIATION_MEDIAN3_CHANNELS)
        median_of_channels(det, filter, det->scaled_raw, det->force_value_raw, det->scaled, &det->force_value);
}

int kamdtw_detector_filter_deviation(const KamdtwDetector *det, KamdtwDespike *filter, const double *deviation,
                                     double *out, KamdtwRejection *why)
{
    int k, nj = det->config.chain.n_joints;
    for (k = 0; k < nj; k++)
        if (out_of_range(deviation[k], k, "deviation", why))
            return -1;
    if (det->config.deviation_filter == KAMDTW_DEVIATION_MEDIAN3)
        kamdtw_despike_push(filter, nj, deviation, out);
    else if (out != deviation)
        memcpy(out, deviation, sizeof(double) * (size_t)nj);
    return 0;
}

void kamdtw_detector_delay_motion(const KamdtwDetector *det, KamdtwMotionDelay *delay, const double *q,
                                  const double *qd, const double *qdd, double *q_out, double *qd_out, double *qdd_out)
{
    int k, nj = det->config.chain.n_joints;
    if (det->config.deviation_filter == KAMDTW_DEVIATION_MEDIAN3) {
        kamdtw_motion_delay_push(delay, nj, q, qd, qdd, q_out, qd_out, qdd_out);
        return;
    }
    for (k = 0; k < nj; k++) {
        if (q_out != NULL) q_out[k] = q[k];
        if (qd_out != NULL) qd_out[k] = qd != NULL ? qd[k] : 0.0;
        if (qdd_out != NULL) qdd_out[k] = qdd != NULL ? qdd[k] : 0.0;
    }
}

int kamdtw_detector_observe(KamdtwDetector *det, const double *q, const double *deviation, KamdtwRejection *why)
{
    double signed_lever[KAMDTW_MAX_JOINTS];
    kamdtw_signed_levers(&det->config.chain, &det->config.force, q, signed_lever);
    return observe_levers(det, signed_lever, deviation, why);
}

int kamdtw_detector_observe_motion(KamdtwDetector *det, const double *q, const double *qd, const double *qdd,
                                   const double *deviation, KamdtwRejection *why)
{
    const KamdtwConfig *c = &det->config;
    double signed_lever[KAMDTW_MAX_JOINTS];
    if (!KAMDTW_FORCE_MOVES(c->force_mode))
        return kamdtw_detector_observe(det, q, deviation, why);
    if (c->force_mode == KAMDTW_FORCE_WRENCH)
        kamdtw_wrench_levers(&c->chain, &c->payload, c->force.direction, c->gravity, q, qd, qdd, signed_lever);
    else
        kamdtw_payload_levers(&c->chain, c->force.direction, c->gravity, q, qd, qdd, signed_lever, NULL);
    if (observe_levers(det, signed_lever, deviation, why) != 0)
        return -1;
    memcpy(det->qd, qd, sizeof(double) * (size_t)c->chain.n_joints);
    memcpy(det->qdd, qdd, sizeof(double) * (size_t)c->chain.n_joints);
    return 0;
}

/* Reference sample j into the matcher's own layout, if it has one: each joint's scaled deviation,
 * then (RESIDUAL) the task force. */
static void put_layouts(KamdtwDetector *det, int j)
{
    int k, cap = det->config.capacity, nj = det->config.chain.n_joints;
    for (k = 0; k < channels_of(&det->config); k++) {
        double value = k < nj ? det->ref_scaled[(size_t)k * cap + j] : det->ref_force[j];
        if (det->ref_lanes != NULL)
            det->ref_lanes[(size_t)j * KAMDTW_LANES + k] = value;
        if (det->ref_phased != NULL) {
            double *stored = det->ref_phased + (size_t)k * kamdtw_strips_reference_size(cap);
            kamdtw_strips_reference_put(stored, cap, j, value);
        }
    }
}

int kamdtw_detector_append_observed(KamdtwDetector *det, const double *q)
{
    int k, j = det->reference_length, cap = det->config.capacity;
    double scaled[KAMDTW_MAX_JOINTS], force_value = det->force_value;
    if (j >= cap)
        return -1;
    memcpy(scaled, det->scaled, sizeof scaled);
    /* MEDIAN3_CHANNELS: the reference's channels through its own filter, from the sample's channels
     * as observed, so that a reference taught and the same one read back from its file are one */
    if (det->config.deviation_filter == KAMDTW_DEVIATION_MEDIAN3_CHANNELS)
        median_of_channels(det, &det->ref_channels, det->scaled_raw, det->force_value_raw, scaled, &force_value);
    /* The reference is scaled once, here, not at every comparison (section 3). */
    for (k = 0; k < det->config.chain.n_joints; k++) {
        det->ref_q[k * cap + j] = q[k];
        det->ref_deviation[k * cap + j] = det->deviation[k];
        det->ref_lever[k * cap + j] = det->lever[k];
        det->ref_scaled[k * cap + j] = scaled[k];
        if (det->ref_qd != NULL) {
            det->ref_qd[k * cap + j] = det->qd[k];
            det->ref_qdd[k * cap + j] = det->qdd[k];
        }
    }
    if (det->ref_force != NULL)
        det->ref_force[j] = force_value;
    put_layouts(det, j);
    det->reference_length = j + 1;
    return 0;
}

int kamdtw_detector_step(KamdtwDetector *det, const double *q, const double *deviation, KamdtwRejection *why)
{
    if (kamdtw_detector_observe(det, q, deviation, why) != 0)
        return -1;
    kamdtw_detector_push_observed(det);
    return 0;
}

/* One step's matching, split by channels into parts (workers.h): each part matches its channels
 * with its own workspace, so every channel's result is the one a single thread gives. */
typedef struct {
    KamdtwDetector *det;
    int m, n, parts;
    const double *a[KAMDTW_LANES], *b[KAMDTW_LANES], *stored[KAMDTW_LANES];
    KamdtwMatch match[KAMDTW_LANES];
    int prune;      /* the strips prune by the previous step's matches (whose results were ready) */
    size_t cells[KAMDTW_MAX_THREADS];   /* matrix cells each part computed */
} MatchJob;

/* An upper bound of channel k's cost by which the strips prune (strips.h): the straight path along
 * where the previous step matched, one sample on, as the window has moved by one
 * (kamdtw_mdtw_line_bound); +inf where there was no previous match. Any path gives an upper bound, so
 * the results never depend on it, only the cells computed. */
static double channel_bound(const MatchJob *job, int k)
{
    const KamdtwDetector *det = job->det;
    const KamdtwMatch *before = k < det->config.chain.n_joints ? &det->match[k] : &det->force_match;
    int j0, j1;
    if (!job->prune || before->start < 0 || before->end < before->start)
        return INFINITY;
    j1 = before->end + 1 < job->n ? before->end + 1 : job->n - 1;
    j0 = before->start + 1 < j1 ? before->start + 1 : j1;
    return kamdtw_mdtw_line_bound(job->a[k], job->m, job->b[k], job->n, j0, j1);
}

static void match_part(void *context, int part)
{
    MatchJob *job = (MatchJob *)context;
    KamdtwDetector *det = job->det;
    const int channels = channels_of(&det->config), nj = det->config.chain.n_joints;
    const int lo = channels * part / job->parts, hi = channels * (part + 1) / job->parts;
    void *work = part == 0 ? det->mdtw_work : det->part_work[part];
    int k;
    job->cells[part] = 0;
    if (hi <= lo)
        return;
    if (det->matcher == KAMDTW_MATCHER_PLAIN) {    /* the baseline: one channel after the other */
        for (k = lo; k < hi; k++)
            kamdtw_mdtw(job->a[k], job->m, job->b[k], job->n, k < nj ? work : det->force_work, &job->match[k]);
        job->cells[part] = (size_t)(hi - lo) * (size_t)job->m * (size_t)job->n;
        return;
    }
    {
        double bounds[KAMDTW_LANES];
        for (k = lo; k < hi; k++)
            bounds[k - lo] = channel_bound(job, k);
        job->cells[part] = kamdtw_mdtw_strips(strips_isa(det->matcher), job->a + lo, job->m, job->b + lo,
                                              job->stored + lo, det->config.capacity, job->n, hi - lo, bounds, work,
                                              job->match + lo);
    }
}

void kamdtw_detector_push_observed(KamdtwDetector *det)
{
    const int nj = det->config.chain.n_joints, m = det->config.window, cap = det->config.capacity;
    const int n = det->reference_length, channels = channels_of(&det->config);
    const int matched_before = det->ready;       /* det->match holds the previous step's */
    int k, slot, i;

    /* FIFO: only the newest sample is scaled; the others keep the values they were pushed with. */
    if (det->fill < m) {
        slot = det->fill++;
    } else {
        slot = det->head;
        det->head = (det->head + 1) % m;
    }
    for (k = 0; k < nj; k++) {
        det->win_scaled[k * m + slot] = det->scaled[k];
        det->win_deviation[k * m + slot] = det->deviation[k];
    }
    if (det->win_force != NULL)
        det->win_force[slot] = det->force_value;
    det->ready = det->fill == m && n >= 2;
    det->cells = 0;
    if (!det->ready)
        return;
    if (det->ref_force != NULL) {               /* the task force's window in time order (and as a lane) */
        for (i = 0; i < m; i++) {
            det->ordered_force[i] = det->win_force[det->head + i < m ? det->head + i : det->head + i - m];
            if (det->ordered_lanes != NULL)
                det->ordered_lanes[(size_t)i * KAMDTW_LANES + nj] = det->ordered_force[i];
        }
    }
    for (k = 0; k < nj; k++) {                  /* the window in time order, joint-major (and as lanes) */
        const double *ws = det->win_scaled + k * m, *wd = det->win_deviation + k * m;
        for (i = 0; i < m; i++) {
            int s = det->head + i < m ? det->head + i : det->head + i - m;
            det->ordered_scaled[k * m + i] = ws[s];
            det->ordered_deviation[k * m + i] = wd[s];
            if (det->ordered_lanes != NULL)
                det->ordered_lanes[(size_t)i * KAMDTW_LANES + k] = ws[s];
        }
    }
    /* The task force is one more channel of the same matcher, channel nj (channels_of): every matcher
     * gives each channel exactly kamdtw_mdtw's result, so its match is the plain matcher's. */
    if (det->matcher == KAMDTW_MATCHER_LANES) {  /* every channel at once (SSE2): one thread */
        KamdtwMatch match[KAMDTW_LANES];
        kamdtw_mdtw_lanes(det->ordered_lanes, m, det->ref_lanes, n, channels, det->mdtw_work, match);
        memcpy(det->match, match, sizeof(KamdtwMatch) * (size_t)nj);
        if (det->ref_force != NULL)
            det->force_match = match[nj];
    } else {
        MatchJob job;
        job.det = det;
        job.m = m;
        job.n = n;
        job.prune = matched_before;
        job.parts = det->workers != NULL &&
                            (size_t)m * (size_t)n * (size_t)channels >= (size_t)det->threads_min_cells
                        ? kamdtw_workers_threads(det->workers) : 1;
        for (k = 0; k < channels; k++) {
            job.a[k] = k < nj ? det->ordered_scaled + (size_t)k * m : det->ordered_force;
            job.b[k] = k < nj ? det->ref_scaled + (size_t)k * cap : det->ref_force;
            job.stored[k] = det->ref_phased != NULL ? det->ref_phased + (size_t)k * kamdtw_strips_reference_size(cap)
                                                    : NULL;
        }
        if (job.parts > 1)
            kamdtw_workers_run(det->workers, match_part, &job);
        else
            match_part(&job, 0);
        memcpy(det->match, job.match, sizeof(KamdtwMatch) * (size_t)nj);
        if (det->ref_force != NULL)
            det->force_match = job.match[nj];
        for (i = 0; i < job.parts; i++)
            det->cells += job.cells[i];
    }
    if (det->matcher == KAMDTW_MATCHER_LANES)
        det->cells = (size_t)m * (size_t)n * (size_t)channels;
    for (k = 0; k < nj; k++) {
        /* The paper's "realistic error": unscaled window against the unscaled matched section. */
        KamdtwMatch *match = &det->match[k];
        int len = match->end - match->start + 1;
        const double *section = det->ref_deviation + (size_t)k * cap + match->start;
        det->raw_cost[k] = strips_isa(det->matcher) != KAMDTW_STRIPS_NONE
                               ? kamdtw_dtw_strips(strips_isa(det->matcher), det->ordered_deviation + k * m, m, section,
                                                   len, det->mdtw_work)
                               : kamdtw_dtw(det->ordered_deviation + k * m, m, section, len, det->dtw_work);
    }
}

/* ---------------------------------------------------------------- snapshots
 * Layout: the detector struct itself (its pointers are meaningless in a snapshot and are replaced on
 * restore), then the reference arrays (reference_length samples per joint) and the window arrays. */

/* Copies n bytes between a detector's array (from element first) and a snapshot at offset at: to
 * out when saving, from in when restoring, neither when only measuring (then the array is not
 * touched: a snapshot's own pointers mean nothing). */
static size_t move(double *array, size_t first, unsigned char *out, const unsigned char *in, size_t at, size_t n)
{
    if (out != NULL)
        memcpy(out + at, array + first, n);
    if (in != NULL)
        memcpy(array + first, in + at, n);
    return at + n;
}

/* The snapshot's arrays after the struct, in one order for measuring, saving and restoring. */
static size_t walk(const KamdtwDetector *det, unsigned char *out, const unsigned char *in)
{
    int nj = det->config.chain.n_joints, cap = det->config.capacity, m = det->config.window, k;
    size_t at = sizeof *det, len = sizeof(double) * (size_t)det->reference_length;
    for (k = 0; k < nj; k++) {
        at = move(det->ref_q, (size_t)k * cap, out, in, at, len);
        at = move(det->ref_deviation, (size_t)k * cap, out, in, at, len);
        at = move(det->ref_lever, (size_t)k * cap, out, in, at, len);
        at = move(det->ref_scaled, (size_t)k * cap, out, in, at, len);
    }
    if (has_force_channel(&det->config)) {
        at = move(det->ref_force, 0, out, in, at, len);
        at = move(det->win_force, 0, out, in, at, sizeof(double) * (size_t)m);
    }
    at = move(det->win_scaled, 0, out, in, at, sizeof(double) * (size_t)nj * (size_t)m);
    at = move(det->win_deviation, 0, out, in, at, sizeof(double) * (size_t)nj * (size_t)m);
    if (KAMDTW_FORCE_MOVES(det->config.force_mode))
        for (k = 0; k < nj; k++) {
            at = move(det->ref_qd, (size_t)k * cap, out, in, at, len);
            at = move(det->ref_qdd, (size_t)k * cap, out, in, at, len);
        }
    return at;
}

size_t kamdtw_detector_state_size(const KamdtwDetector *det) { return walk(det, NULL, NULL); }

void kamdtw_detector_save(const KamdtwDetector *det, unsigned char *out)
{
    memcpy(out, det, sizeof *det);
    walk(det, out, NULL);
}

/* "joint[2].scaled = nan is not finite": a value of a snapshot that no sample the detector keeps has. */
static void describe_refused(const KamdtwRejection *why, char *out, size_t size)
{
    char name[32];
    if (why->joint < 0)         /* the force channel's: "force" (F) or "force.scaled" (what it matches) */
        snprintf(name, sizeof name, "%s", strcmp(why->value_name, "force") == 0 ? "force.estimate" : why->value_name);
    else
        snprintf(name, sizeof name, "joint[%d].%s", why->joint + 1, why->value_name);
    snprintf(out, size, "%s = %g %s", name, why->value,
             !isfinite(why->value) ? "is not finite" : why->value < 0.0 && strcmp(why->value_name, "lever") == 0
             ? "is negative" : "exceeds 1e+300");
}

/* A match as the detector leaves it: one within the reference of n samples while ready, none
 * (cost 0, start and end -1) otherwise. */
static int match_is_real(const KamdtwMatch *match, int ready, int n)
{
    if (!ready)
        return match->cost == 0.0 && match->start == -1 && match->end == -1;
    return match->cost >= 0.0 && match->cost <= DBL_MAX && match->start >= 0 && match->start <= match->end &&
           match->end < n;
}

/* A median filter of a snapshot: 0..2 samples held, every value one a kept sample can have. */
static int check_despike(const KamdtwDespike *filter, const char *what, char *err, size_t err_size)
{
    int i, k;
    if (filter->fill < 0 || filter->fill > 2) {
        snprintf(err, err_size, "detector state is corrupt: %s holds %d samples (0..2)", what, filter->fill);
        return -1;
    }
    for (i = 0; i < 2; i++)
        for (k = 0; k < KAMDTW_DESPIKE_MAX; k++)
            if (!(fabs(filter->before[i][k]) <= KAMDTW_SAMPLE_LIMIT)) {     /* values it kept */
                snprintf(err, err_size, "detector state is corrupt: %s holds value %d = %g", what, k + 1,
                         filter->before[i][k]);
                return -1;
            }
    return 0;
}

/* The snapshot's scalars (before anything is reserved by them): what a detector that ran can hold. */
static int check_snapshot_scalars(const KamdtwDetector *s, char *err, size_t err_size)
{
    const KamdtwConfig *c = &s->config;
    const int nj = c->chain.n_joints, n = s->reference_length, m = c->window;
    const int residual = has_force_channel(c);
    const KamdtwMotionFilter *filters[2] = {&s->motion, &s->ref_motion};
    KamdtwRejection why;
    char value[96];
    int k, f, i;
    /* the window fills from slot 0 and wraps only when full; ready exactly when a match can run */
    if (nj < 1 || nj > KAMDTW_MAX_JOINTS || m < 2 || c->capacity < 2 || n < 0 || n > c->capacity || s->fill < 0 ||
        s->fill > m || s->head < 0 || s->head >= m || (s->fill < m && s->head != 0) ||
        s->ready != (s->fill == m && n >= 2)) {
        snprintf(err, err_size, "detector state is corrupt: %d joints, window %d, capacity %d, a reference of %d "
                 "samples, a window holding %d from slot %d, ready = %d", nj, m, c->capacity, n, s->fill, s->head,
                 s->ready);
        return -1;
    }
    for (f = 0; f < 2; f++) {   /* the motion filters index their rings by fill and head, newest last */
        const KamdtwMotionFilter *mf = filters[f];
        if (mf->window != c->filter_window || mf->fill < 0 || mf->fill > mf->window || mf->head < 0 ||
            (mf->window > 0 && mf->head >= mf->window) ||
            (mf->fill < mf->window && mf->head != (mf->fill > 0 ? mf->fill - 1 : 0)) ||
            memcmp(&mf->sample_time, &c->sample_time, sizeof mf->sample_time) != 0 ||
            (KAMDTW_FORCE_MOVES(c->force_mode) && mf->window < KAMDTW_FILTER_MIN_WINDOW)) {
            snprintf(err, err_size, "detector state is corrupt: %s motion filter (window %d, sample time %g s, holding %d "
                     "samples, the newest in slot %d) is not one of velocity.window = %d, velocity.sampleTime = %g s",
                     f == 0 ? "the" : "the reference's", mf->window, mf->sample_time, mf->fill, mf->head,
                     c->filter_window, c->sample_time);
            return -1;
        }
        for (i = 0; i < KAMDTW_FILTER_MAX_WINDOW; i++)
            for (k = 0; k < KAMDTW_MAX_JOINTS; k++)
                if (!isfinite(mf->q[i][k])) {   /* it holds only inputs q, which are finite */
                    snprintf(err, err_size, "detector state is corrupt: %s motion filter's joint[%d].q = %g is not "
                             "finite", f == 0 ? "the" : "the reference's", k + 1, mf->q[i][k]);
                    return -1;
                }
    }
    /* the last sample: one the detector accepted (or none: zeros); its force is not finite only where
     * no channel matches it */
    if (check_sample(c, s->deviation, s->lever, s->scaled, 1, s->force_estimate, &why) != 0) {
        describe_refused(&why, value, sizeof value);
        snprintf(err, err_size, "detector state is corrupt: the last sample's %s", value);
        return -1;
    }
    if (isnan(s->force_estimate) || !(fabs(s->force_value) <= KAMDTW_SAMPLE_LIMIT)) {
        snprintf(err, err_size, "detector state is corrupt: force.estimate = %g, force.scaled = %g", s->force_estimate,
                 s->force_value);
        return -1;
    }
    if (check_despike(&s->despike, "the deviations' filter", err, err_size) != 0 ||
        check_despike(&s->channels, "the channels' filter", err, err_size) != 0 ||
        check_despike(&s->ref_channels, "the reference channels' filter", err, err_size) != 0)
        return -1;
    for (k = 0; k < KAMDTW_MAX_JOINTS; k++)
        if (!(fabs(s->scaled_raw[k]) <= KAMDTW_SAMPLE_LIMIT)) {
            snprintf(err, err_size, "detector state is corrupt: the last sample's joint[%d].scaled before the "
                     "channels' filter = %g", k + 1, s->scaled_raw[k]);
            return -1;
        }
    if (!(fabs(s->force_value_raw) <= KAMDTW_SAMPLE_LIMIT)) {
        snprintf(err, err_size, "detector state is corrupt: force.scaled before the channels' filter = %g",
                 s->force_value_raw);
        return -1;
    }
    if (s->delay.fill < 0 || s->delay.fill > 1) {
        snprintf(err, err_size, "detector state is corrupt: the motion delay holds %d samples (0..1)", s->delay.fill);
        return -1;
    }
    for (k = 0; k < KAMDTW_MAX_JOINTS; k++)
        if (!isfinite(s->delay.q[k]) || !isfinite(s->delay.qd[k]) || !isfinite(s->delay.qdd[k])) {  /* inputs */
            snprintf(err, err_size, "detector state is corrupt: the motion delay holds joint[%d].q = %g, qd = %g, "
                     "qdd = %g", k + 1, s->delay.q[k], s->delay.qd[k], s->delay.qdd[k]);
            return -1;
        }
    for (k = 0; k < nj; k++) {
        const KamdtwMatch *match = &s->match[k];
        if (!match_is_real(match, s->ready, n) ||
            !(s->ready ? s->raw_cost[k] >= 0.0 && s->raw_cost[k] <= DBL_MAX : s->raw_cost[k] == 0.0)) {
            snprintf(err, err_size, "detector state is corrupt: joint[%d]'s match (reference samples %d..%d, cost %g, "
                     "raw cost %g) is not one %s", k + 1, match->start, match->end, match->cost, s->raw_cost[k],
                     s->ready ? "in the reference" : "of a detector that is not ready (none)");
            return -1;
        }
    }
    if (!match_is_real(&s->force_match, s->ready && residual, n)) {
        snprintf(err, err_size, "detector state is corrupt: the force channel's match (reference samples %d..%d, "
                 "cost %g) is not one %s", s->force_match.start, s->force_match.end, s->force_match.cost,
                 s->ready && residual ? "in the reference" : "of a channel that does not match (none)");
        return -1;
    }
    return 0;
}

/* Element i of the array that starts at offset at of a snapshot (whose arrays are not aligned). */
static double snapshot_value(const unsigned char *in, size_t at, size_t i)
{
    double value;
    memcpy(&value, in + at + i * sizeof value, sizeof value);
    return value;
}

/* The snapshot's reference and window (laid out as walk lays them out after the struct s): samples
 * the detector kept. Checked in the bytes, before anything is reserved or replaced. */
static int check_snapshot_arrays(const KamdtwDetector *s, const unsigned char *in, char *err, size_t err_size)
{
    const KamdtwConfig *c = &s->config;
    const int nj = c->chain.n_joints, m = c->window, n = s->reference_length;
    const size_t row = sizeof(double) * (size_t)n, per_joint = 4 * row;     /* q, deviation, lever, scaled */
    const size_t reference = sizeof *s, forces = reference + (size_t)nj * per_joint;
    const size_t window = forces + (has_force_channel(c) ? row + sizeof(double) * (size_t)m : 0);
    const size_t window_deviation = window + sizeof(double) * (size_t)nj * (size_t)m;
    double deviation[KAMDTW_MAX_JOINTS], lever[KAMDTW_MAX_JOINTS], scaled[KAMDTW_MAX_JOINTS];
    KamdtwRejection why;
    char value[96];
    int j, k;
    for (j = 0; j < n; j++) {
        for (k = 0; k < nj; k++) {
            const size_t at = reference + (size_t)k * per_joint;
            double q = snapshot_value(in, at, (size_t)j);
            if (!isfinite(q)) {                 /* an input, which is finite */
                snprintf(err, err_size, "detector state is corrupt: reference sample %d of %d: joint[%d].q = %g is "
                         "not finite", j + 1, n, k + 1, q);
                return -1;
            }
            deviation[k] = snapshot_value(in, at + row, (size_t)j);
            lever[k] = snapshot_value(in, at + 2 * row, (size_t)j);
            scaled[k] = snapshot_value(in, at + 3 * row, (size_t)j);
        }
        if (check_sample(c, deviation, lever, scaled, 1, window > forces ? snapshot_value(in, forces, (size_t)j) : 0.0,
                         &why) != 0) {
            describe_refused(&why, value, sizeof value);
            snprintf(err, err_size, "detector state is corrupt: reference sample %d of %d: %s", j + 1, n, value);
            return -1;
        }
    }
    for (j = 0; j < m; j++) {                   /* every slot: a sample pushed, or zero */
        int refused = 0;
        for (k = 0; !refused && k < nj; k++) {
            const size_t i = (size_t)k * (size_t)m + (size_t)j;
            refused = out_of_range(snapshot_value(in, window_deviation, i), k, "deviation", &why) ||
                      out_of_range(snapshot_value(in, window, i), k, "scaled", &why);
        }
        if (!refused && window > forces)
            refused = out_of_range(snapshot_value(in, forces + row, (size_t)j), -1, "force", &why);
        if (refused) {
            describe_refused(&why, value, sizeof value);
            snprintf(err, err_size, "detector state is corrupt: window slot %d of %d: %s", j + 1, m, value);
            return -1;
        }
    }
    if (KAMDTW_FORCE_MOVES(c->force_mode)) {     /* the reference's qd, qdd: inputs or estimates, finite */
        const size_t motion = window_deviation + sizeof(double) * (size_t)nj * (size_t)m;
        for (k = 0; k < 2 * nj; k++)
            for (j = 0; j < n; j++) {
                double x = snapshot_value(in, motion + (size_t)k * row, (size_t)j);
                if (!isfinite(x)) {
                    snprintf(err, err_size, "detector state is corrupt: reference sample %d of %d: joint[%d].%s = %g "
                             "is not finite", j + 1, n, k / 2 + 1, k % 2 ? "qdd" : "qd", x);
                    return -1;
                }
            }
    }
    if ((s->ref_motion_measured != 0 && s->ref_motion_measured != 1) ||
        (s->ref_motion_measured && !KAMDTW_FORCE_MOVES(c->force_mode))) {
        snprintf(err, err_size, "detector state is corrupt: the reference's motion is marked measured (%d) in "
                 "force.mode %d", s->ref_motion_measured, (int)c->force_mode);
        return -1;
    }
    for (k = 0; k < KAMDTW_MAX_JOINTS; k++)
        if (!isfinite(s->qd[k]) || !isfinite(s->qdd[k])) {
            snprintf(err, err_size, "detector state is corrupt: the last sample's joint[%d].qd = %g, qdd = %g", k + 1,
                     s->qd[k], s->qdd[k]);
            return -1;
        }
    return 0;
}

int kamdtw_detector_restore(KamdtwDetector *det, const unsigned char *in, size_t size, char *err, size_t err_size)
{
    KamdtwDetector saved;
    size_t need;
    if (size < sizeof saved) {
        snprintf(err, err_size, "detector state of %u bytes is truncated", (unsigned)size);
        return -1;
    }
    memcpy(&saved, in, sizeof saved);
    if (check_snapshot_scalars(&saved, err, err_size) != 0)
        return -1;
    need = walk(&saved, NULL, NULL);            /* sizes only: the pointers are not touched */
    if (size != need) {
        snprintf(err, err_size, "detector state has %u bytes, expected %u", (unsigned)size, (unsigned)need);
        return -1;
    }
    if (check_snapshot_arrays(&saved, in, err, err_size) != 0)
        return -1;
    saved.config.threads = det->config.threads;     /* this instance's threads: they change no result */
    if ((saved.config.matcher == KAMDTW_MATCHER_STRIPS || saved.config.matcher == KAMDTW_MATCHER_STRIPS_AVX2) &&
        !kamdtw_strips_supported(strips_isa(saved.config.matcher)))
        saved.config.matcher = KAMDTW_MATCHER_AUTO;    /* saved on a CPU with other instructions: same results */
    {   /* scalars and results from the snapshot, buffers from init; det is replaced only now */
        KamdtwDetector fresh;
        if (kamdtw_detector_init(&fresh, &saved.config, err, err_size) != 0)
            return -1;
        kamdtw_detector_free(det);
        *det = saved;
        det->ref_q = fresh.ref_q;
        det->ref_deviation = fresh.ref_deviation;
        det->ref_lever = fresh.ref_lever;
        det->ref_scaled = fresh.ref_scaled;
        det->win_scaled = fresh.win_scaled;
        det->win_deviation = fresh.win_deviation;
        det->ordered_scaled = fresh.ordered_scaled;
        det->ordered_deviation = fresh.ordered_deviation;
        det->mdtw_work = fresh.mdtw_work;
        det->dtw_work = fresh.dtw_work;
        det->ref_lanes = fresh.ref_lanes;
        det->ordered_lanes = fresh.ordered_lanes;
        det->ref_phased = fresh.ref_phased;
        det->ref_force = fresh.ref_force;
        det->win_force = fresh.win_force;
        det->ordered_force = fresh.ordered_force;
        det->force_work = fresh.force_work;
        det->ref_qd = fresh.ref_qd;
        det->ref_qdd = fresh.ref_qdd;
        det->workers = fresh.workers;           /* this instance's threads, not the saving one's */
        memcpy(det->part_work, fresh.part_work, sizeof det->part_work);
        det->threads_min_cells = fresh.threads_min_cells;
        det->matcher = fresh.matcher;           /* this CPU's, not the saving one's */
    }
    walk(det, NULL, in);
    {   /* the matcher's layout of the reference is derived, not stored */
        int j;
        for (j = 0; j < det->reference_length; j++)
            put_layouts(det, j);
    }
    return 0;
}
