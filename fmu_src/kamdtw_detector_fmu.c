/* kamdtw_detector_fmu.c: the KaMdtwDetector FMU, a thin adapter between its variables
 * (modelDescription/KaMdtwDetector.toml) and the FMI-free detector library (kamdtw/). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer/fmu_layer.h"
#include "KaMdtwDetector_variables.h"
#include "kamdtw/detector.h"
#include "kamdtw/reference_csv.h"
#include "kamdtw/threshold_profile.h"

#if KAMDTWDETECTOR_MAX_JOINTS != KAMDTW_MAX_JOINTS
#error "variable table and detector library disagree on the number of joints"
#endif

/* The table's choices of each enumerated parameter are the library's enum, value for value and in
 * number (C99 has no static_assert: a false condition is an array of size -1). */
#define SAME_AS_TABLE(library, table) typedef char same_as_table_##table[(int)(library) == (int)(table) ? 1 : -1]
SAME_AS_TABLE(KAMDTW_DH_STANDARD, KAMDTWDETECTOR_DH_CONVENTION_STANDARD);
SAME_AS_TABLE(KAMDTW_DH_MODIFIED, KAMDTWDETECTOR_DH_CONVENTION_MODIFIED);
SAME_AS_TABLE(KAMDTW_DH_CONVENTIONS, KAMDTWDETECTOR_DH_CONVENTION_CHOICES);
SAME_AS_TABLE(KAMDTW_FORCE_BASE, KAMDTWDETECTOR_FORCE_FRAME_BASE);
SAME_AS_TABLE(KAMDTW_FORCE_TOOL, KAMDTWDETECTOR_FORCE_FRAME_TOOL);
SAME_AS_TABLE(KAMDTW_FORCE_FRAMES, KAMDTWDETECTOR_FORCE_FRAME_CHOICES);
SAME_AS_TABLE(KAMDTW_METHOD_KA_MDTW, KAMDTWDETECTOR_METHOD_KA_MDTW);
SAME_AS_TABLE(KAMDTW_METHOD_MDTW, KAMDTWDETECTOR_METHOD_MDTW);
SAME_AS_TABLE(KAMDTW_METHODS, KAMDTWDETECTOR_METHOD_CHOICES);
SAME_AS_TABLE(KAMDTW_LEVER_CLAMP, KAMDTWDETECTOR_LEVER_MODE_CLAMP);
SAME_AS_TABLE(KAMDTW_LEVER_REGULARIZED, KAMDTWDETECTOR_LEVER_MODE_REGULARIZED);
SAME_AS_TABLE(KAMDTW_LEVER_RESIDUAL, KAMDTWDETECTOR_LEVER_MODE_RESIDUAL);
SAME_AS_TABLE(KAMDTW_LEVER_MODES, KAMDTWDETECTOR_LEVER_MODE_CHOICES);
SAME_AS_TABLE(KAMDTW_FORCE_FIXED, KAMDTWDETECTOR_FORCE_MODE_FIXED);
SAME_AS_TABLE(KAMDTW_FORCE_PAYLOAD, KAMDTWDETECTOR_FORCE_MODE_PAYLOAD);
SAME_AS_TABLE(KAMDTW_FORCE_WRENCH, KAMDTWDETECTOR_FORCE_MODE_WRENCH);
SAME_AS_TABLE(KAMDTW_FORCE_MODES, KAMDTWDETECTOR_FORCE_MODE_CHOICES);
SAME_AS_TABLE(KAMDTW_MOTION_ESTIMATE, KAMDTWDETECTOR_VELOCITY_SOURCE_ESTIMATE);
SAME_AS_TABLE(KAMDTW_MOTION_INPUTS, KAMDTWDETECTOR_VELOCITY_SOURCE_INPUTS);
SAME_AS_TABLE(KAMDTW_MOTION_SOURCES, KAMDTWDETECTOR_VELOCITY_SOURCE_CHOICES);
SAME_AS_TABLE(KAMDTW_MATCHER_AUTO, KAMDTWDETECTOR_MATCHER_AUTO);
SAME_AS_TABLE(KAMDTW_MATCHER_PLAIN, KAMDTWDETECTOR_MATCHER_PLAIN);
SAME_AS_TABLE(KAMDTW_MATCHER_LANES, KAMDTWDETECTOR_MATCHER_LANES);
SAME_AS_TABLE(KAMDTW_MATCHER_STRIPS, KAMDTWDETECTOR_MATCHER_STRIPS);
SAME_AS_TABLE(KAMDTW_MATCHER_STRIPS_AVX2, KAMDTWDETECTOR_MATCHER_STRIPS_AVX2);
SAME_AS_TABLE(KAMDTW_MATCHERS, KAMDTWDETECTOR_MATCHER_CHOICES);
SAME_AS_TABLE(KAMDTW_FORCE_CHANNEL_FORCE, KAMDTWDETECTOR_FORCE_CHANNEL_FORCE);
SAME_AS_TABLE(KAMDTW_FORCE_CHANNEL_PROJECTION, KAMDTWDETECTOR_FORCE_CHANNEL_PROJECTION);
SAME_AS_TABLE(KAMDTW_FORCE_CHANNELS, KAMDTWDETECTOR_FORCE_CHANNEL_CHOICES);
SAME_AS_TABLE(KAMDTW_DEVIATION_NONE, KAMDTWDETECTOR_DEVIATION_FILTER_NONE);
SAME_AS_TABLE(KAMDTW_DEVIATION_MEDIAN3, KAMDTWDETECTOR_DEVIATION_FILTER_MEDIAN3);
SAME_AS_TABLE(KAMDTW_DEVIATION_MEDIAN3_CHANNELS, KAMDTWDETECTOR_DEVIATION_FILTER_MEDIAN3_CHANNELS);
SAME_AS_TABLE(KAMDTW_DEVIATION_FILTERS, KAMDTWDETECTOR_DEVIATION_FILTER_CHOICES);

typedef KaMdtwDetectorVariables Vars;

typedef struct {
    KamdtwDetector detector;
    int teaching;
    int full_warned;
    int step_warned;    /* force.mode 1, 2: a step not of velocity.sampleTime was reported (not in the FMU state) */
    KamdtwThresholdProfile profile;     /* thresholdProfileFile's; rows 0: the constant thresholds */
} DetectorData;

/* force.mode 1, 2: what a sample's motion came to before it is accepted (motion_of). */
typedef struct {
    double qd[KAMDTW_MAX_JOINTS], qdd[KAMDTW_MAX_JOINTS];
    KamdtwMotionFilter motion, ref_motion;   /* the filters once this sample is in */
} SampleMotion;

#define ERR_SIZE 1024

static FmuStatus fail(FmuInstance *fmu, const char *message)
{
    fmu_log(fmu, FMU_ERROR, NULL, "%s", message);
    return FMU_ERROR;
}

static int is_absolute(const char *path)
{
    return path[0] == '/' || path[0] == '\\' || (path[0] && path[1] == ':');
}

/* The file an input parameter names (name = path): an absolute path as it is, another relative to
 * the resources folder, where a packaged FMU carries its files. NULL after logging why (no
 * resources folder to be relative to, out of memory). */
static char *resolve_path(FmuInstance *fmu, const char *name, const char *path)
{
    char *full;
    int absolute = is_absolute(path);
    if (!absolute && fmu->resource_dir == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s '%s' is relative to the resources folder, but this instance has none: %s",
                name, path, fmu->no_resources);
        return NULL;
    }
    full = (char *)malloc((absolute ? 0 : strlen(fmu->resource_dir) + 1) + strlen(path) + 1);
    if (full == NULL)
        fmu_log(fmu, FMU_ERROR, NULL, "out of memory for the path of %s", name);
    else if (absolute)
        strcpy(full, path);
    else
        sprintf(full, "%s/%s", fmu->resource_dir, path);
    return full;
}

static int check_parameters(FmuInstance *fmu, const Vars *v)
{
    char err[ERR_SIZE];
    int k, moves = v->force_mode == 1 || v->force_mode == 2;   /* the levers take qd, qdd */
    err[0] = '\0';             /* the Reals are finite: the variable table says so, the layer refuses others */
    if (v->nJoints < 1 || v->nJoints > KAMDTW_MAX_JOINTS)
        snprintf(err, sizeof err, "nJoints = %d: must be 1..%d", v->nJoints, KAMDTW_MAX_JOINTS);
    else if (v->dh_convention != 0 && v->dh_convention != 1)
        snprintf(err, sizeof err, "dh.convention = %d: must be 0 (standard) or 1 (modified)", v->dh_convention);
    else if (v->force_frame != 0 && v->force_frame != 1)
        snprintf(err, sizeof err, "force.frame = %d: must be 0 (base) or 1 (tool)", v->force_frame);
    else if (v->force_mode < 0 || v->force_mode > 2)
        snprintf(err, sizeof err, "force.mode = %d: must be 0 (fixed direction), 1 (payload) or 2 (wrench)",
                 v->force_mode);
    else if (moves && v->force_frame != 0)
        snprintf(err, sizeof err, "force.mode = %d (%s) needs force.frame = 0 (base), not %d: force.x/y/z is "
                 "then the direction of gravity in the base frame", v->force_mode,
                 v->force_mode == 1 ? "payload" : "wrench", v->force_frame);
    else if (moves && v->velocity_source != 0 && v->velocity_source != 1)
        snprintf(err, sizeof err, "velocity.source = %d: must be 0 (estimate from q) or 1 (inputs qd, qdd)",
                 v->velocity_source);
    else if (moves && (v->velocity_window < KAMDTW_FILTER_MIN_WINDOW ||
                                    v->velocity_window > KAMDTW_FILTER_MAX_WINDOW))
        snprintf(err, sizeof err, "velocity.window = %d: must be %d..%d samples", v->velocity_window,
                 KAMDTW_FILTER_MIN_WINDOW, KAMDTW_FILTER_MAX_WINDOW);
    else if (v->force_channel != 0 && v->force_channel != 1)
        snprintf(err, sizeof err, "force.channel = %d: must be 0 (the task force) or 1 (its projection on the levers)",
                 v->force_channel);
    else if (v->deviation_filter < 0 || v->deviation_filter > 2)
        snprintf(err, sizeof err, "deviation.filter = %d: must be 0 (none), 1 (median of three of the deviations) or 2 "
                 "(median of three of the matched channels)", v->deviation_filter);
    else if (v->method != 0 && v->method != 1)
        snprintf(err, sizeof err, "method = %d: must be 0 (KA-mDTW) or 1 (mDTW)", v->method);
    else if (v->window < 2)
        snprintf(err, sizeof err, "window = %d: must be at least 2 samples", v->window);
    else if (v->referenceCapacity < 2 || v->referenceCapacity > KAMDTW_REFERENCE_MAX_SAMPLES)
        snprintf(err, sizeof err, "referenceCapacity = %d: must be 2..%d", v->referenceCapacity,
                 KAMDTW_REFERENCE_MAX_SAMPLES);
    if (err[0] == '\0' && !(v->lever_min > 0.0))
        snprintf(err, sizeof err, "lever.min = %g: must be > 0", v->lever_min);
    if (err[0] == '\0' && v->force_mode == 2 && !(v->payload_mass > 0.0))
        snprintf(err, sizeof err, "payload.mass = %g: must be > 0 (kg) for force.mode = 2 (wrench)", v->payload_mass);
    if (err[0] == '\0' && moves && !(v->force_gravity > 0.0))
        snprintf(err, sizeof err, "force.gravity = %g: must be > 0 (m/s^2)", v->force_gravity);
    if (err[0] == '\0' && moves && !(v->velocity_sampleTime > 0.0))
        snprintf(err, sizeof err, "velocity.sampleTime = %g: must be > 0 (s)", v->velocity_sampleTime);
    if (err[0] == '\0' && v->force_x == 0.0 && v->force_y == 0.0 && v->force_z == 0.0)
        snprintf(err, sizeof err, "force.x/y/z = (0, 0, 0): the contact-force direction must not be zero");
    if (err[0] == '\0') {
        double direction[3] = {v->force_x, v->force_y, v->force_z};
        if (!kamdtw_normalize(direction))
            snprintf(err, sizeof err, "force.x/y/z = (%g, %g, %g): the contact-force direction is too small to "
                     "normalize; its largest component must be at least %g in magnitude (a normal double)",
                     v->force_x, v->force_y, v->force_z, DBL_MIN);
    }
    for (k = 0; err[0] == '\0' && k < v->nJoints; k++)
        if (v->joint_type[k] != 0 && v->joint_type[k] != 1)
            snprintf(err, sizeof err, "joint[%d].type = %d: must be 0 (revolute) or 1 (prismatic)", k + 1,
                     v->joint_type[k]);
    if (err[0] != '\0') {
        fmu_log(fmu, FMU_ERROR, NULL, "%s", err);
        return 0;
    }
    return 1;
}

static void make_config(const Vars *v, int capacity, KamdtwConfig *c)
{
    int k;
    memset(c, 0, sizeof *c);
    c->chain.n_joints = v->nJoints;
    c->chain.convention = v->dh_convention ? KAMDTW_DH_MODIFIED : KAMDTW_DH_STANDARD;
    for (k = 0; k < v->nJoints; k++) {
        c->chain.a[k] = v->joint_a[k];
        c->chain.alpha[k] = v->joint_alpha[k];
        c->chain.d[k] = v->joint_d[k];
        c->chain.offset[k] = v->joint_offset[k];
        c->chain.type[k] = v->joint_type[k] ? KAMDTW_PRISMATIC : KAMDTW_REVOLUTE;
    }
    kamdtw_pose_from_xyz_rpy(&c->chain.tool, v->tool_x, v->tool_y, v->tool_z, v->tool_roll, v->tool_pitch,
                             v->tool_yaw);
    c->force.frame = v->force_frame ? KAMDTW_FORCE_TOOL : KAMDTW_FORCE_BASE;
    c->force.direction[0] = v->force_x;
    c->force.direction[1] = v->force_y;
    c->force.direction[2] = v->force_z;
    kamdtw_normalize(c->force.direction);          /* check_parameters made sure it can be */
    c->window = v->window;
    c->method = v->method ? KAMDTW_METHOD_MDTW : KAMDTW_METHOD_KA_MDTW;
    c->lever_min = v->lever_min;
    c->lever_mode = (KamdtwLeverMode)v->lever_mode;
    c->capacity = capacity;
    c->matcher = (KamdtwMatcher)v->matcher;
    c->force_mode = (KamdtwForceMode)v->force_mode;
    if (KAMDTW_FORCE_MOVES(c->force_mode)) {       /* unused otherwise: kept zero, as before the mode */
        c->gravity = v->force_gravity;
        c->motion_source = v->velocity_source ? KAMDTW_MOTION_INPUTS : KAMDTW_MOTION_ESTIMATE;
        c->filter_window = v->velocity_window;
        c->sample_time = v->velocity_sampleTime;
    }
    if (c->force_mode == KAMDTW_FORCE_WRENCH) {
        double com[3] = {v->payload_com_x, v->payload_com_y, v->payload_com_z};
        double inertia[6] = {v->payload_inertia_xx, v->payload_inertia_xy, v->payload_inertia_xz,
                             v->payload_inertia_yy, v->payload_inertia_yz, v->payload_inertia_zz};
        kamdtw_payload_per_mass(v->payload_mass, com, inertia, &c->payload);
    }
    c->force_channel = v->force_channel ? KAMDTW_FORCE_CHANNEL_PROJECTION : KAMDTW_FORCE_CHANNEL_FORCE;
    c->deviation_filter = (KamdtwDeviationFilter)v->deviation_filter;    /* the table's range: 0..2 */
    c->force_lever_scale = v->force_leverScale;
    c->threads = v->threads;
}

static void read_inputs(const Vars *v, double *q, double *deviation)
{
    int k;
    for (k = 0; k < v->nJoints; k++) {
        q[k] = v->joint_q[k];
        deviation[k] = v->joint_tau[k] - v->joint_tauNominal[k];
    }
}

/* The threshold in force: the profile's at the matched section's end, where there is a profile (and
 * for the force channel, a threshold_F column); joint -1 is the force channel. A constant threshold
 * <= 0 switches the channel off either way. */
static double threshold_now(const Vars *v, const KamdtwThresholdProfile *profile, int joint, int end)
{
    double constant = joint < 0 ? v->force_threshold : v->joint_threshold[joint];
    int row;
    if (profile->rows == 0 || constant <= 0.0 || (joint < 0 && !profile->has_force))
        return constant;
    row = kamdtw_profile_row(profile, end);
    return joint < 0 ? profile->force[row] : profile->joint[(size_t)row * (size_t)profile->n_joints + (size_t)joint];
}

static void write_outputs(Vars *v, const DetectorData *data)
{
    const KamdtwDetector *det = &data->detector;
    int k, any = 0;
    for (k = 0; k < v->nJoints; k++) {
        double threshold = threshold_now(v, &data->profile, k, det->match[k].end);
        int alarm = det->ready && threshold > 0.0 && det->match[k].cost > threshold;
        v->joint_lever[k] = det->lever[k];
        v->joint_deviation[k] = det->deviation[k];
        v->joint_scaled[k] = det->scaled[k];
        v->joint_cost[k] = det->match[k].cost;
        v->joint_rawCost[k] = det->raw_cost[k];
        v->joint_matchStart[k] = det->match[k].start;
        v->joint_matchEnd[k] = det->match[k].end;
        v->joint_alarm[k] = alarm;
        any |= alarm;
    }
    {   /* the task force's channel (lever.mode 2) */
        double threshold = threshold_now(v, &data->profile, -1, det->force_match.end);
        int force_alarm = det->ready && det->ref_force != NULL && threshold > 0.0 && det->force_match.cost > threshold;
        v->force_cost = det->force_match.cost;
        v->force_matchStart = det->force_match.start;
        v->force_matchEnd = det->force_match.end;
        v->force_alarm = force_alarm;
        any |= force_alarm;
    }
    v->alarm = any;
    v->ready = det->ready;
    v->referenceLength = det->reference_length;
    v->windowFill = det->fill;
    v->force_estimate = det->force_estimate;
    v->force_scaled = det->ref_force != NULL ? det->force_value : 0.0;
}

/* What is wrong with a refused sample, e.g. "joint[2].deviation = inf (tau - tauNominal) is not finite";
 * deviation_source says where its deviation came from. */
static void describe_rejection(const KamdtwRejection *why, const char *deviation_source, char *out, size_t size)
{
    const char *source = strcmp(why->value_name, "deviation") == 0 ? deviation_source
                         : strcmp(why->value_name, "lever") == 0 ? "the lever length at q"
                         : "the deviation as lever.mode matches it";
    const char *verdict = isfinite(why->value) ? "exceeds 1e+300, beyond which a matching cost could overflow"
                                               : "is not finite";
    if (why->joint < 0 && strcmp(why->value_name, "force") == 0)   /* lever.mode 2: the task force */
        snprintf(out, size, "force.estimate = %g (the task force that best explains the deviations) %s", why->value,
                 verdict);
    else if (why->joint < 0)    /* what the force channel matches of it */
        snprintf(out, size, "force.scaled = %g (what the task force's channel matches) %s", why->value, verdict);
    else
        snprintf(out, size, "joint[%d].%s = %g (%s) %s", why->joint + 1, why->value_name, why->value, source, verdict);
}

static FmuStatus load_reference(FmuInstance *fmu, DetectorData *data, KamdtwReferenceTable *table)
{
    KamdtwDetector *det = &data->detector;
    Vars *v = (Vars *)fmu->variables;
    KamdtwRejection why;
    char reason[ERR_SIZE];
    int r, k, nj = table->n_joints;
    int measured = KAMDTW_FORCE_MOVES(det->config.force_mode) && det->config.motion_source == KAMDTW_MOTION_INPUTS &&
                   table->qd != NULL;
    double q[KAMDTW_MAX_JOINTS], dev[KAMDTW_MAX_JOINTS], qd[KAMDTW_MAX_JOINTS], qdd[KAMDTW_MAX_JOINTS];
    for (r = 0; r < table->rows; r++) {
        for (k = 0; k < nj; k++) {
            q[k] = table->q[k * table->rows + r];
            dev[k] = table->deviation[k * table->rows + r];
        }
        if (KAMDTW_FORCE_MOVES(det->config.force_mode)) {
            /* the file's qd, qdd where it has them and the detector takes measured ones (velocity.source 1),
             * as taught from the inputs; else estimated, as taught */
            kamdtw_motion_filter_push(&det->ref_motion, nj, q, qd, qdd);
            if (measured)
                for (k = 0; k < nj; k++) {
                    qd[k] = table->qd[k * table->rows + r];
                    qdd[k] = table->qdd[k * table->rows + r];
                }
        }
        if (kamdtw_detector_observe_motion(det, q, qd, qdd, dev, &why) != 0) {
            char column[32];
            snprintf(column, sizeof column, "column deviation%d", why.joint + 1);
            describe_rejection(&why, column, reason, sizeof reason);
            fmu_log(fmu, FMU_ERROR, NULL, "referenceFile '%s', sample %d of %d: %s", v->referenceFile, r + 1,
                    table->rows, reason);
            return FMU_ERROR;
        }
        kamdtw_detector_append_observed(det, q);
    }
    det->ref_motion_measured = measured;
    fmu_log(fmu, FMU_OK, "logEvents", "reference of %d samples loaded%s", table->rows,
            measured ? " with its qd, qdd" : "");
    return FMU_OK;
}

/* thresholdProfileFile into data->profile (none: rows 0). */
static FmuStatus load_profile(FmuInstance *fmu, DetectorData *data)
{
    const Vars *v = (const Vars *)fmu->variables;
    char err[ERR_SIZE], *path;
    int rc;
    if (v->thresholdProfileFile == NULL || v->thresholdProfileFile[0] == '\0')
        return FMU_OK;
    path = resolve_path(fmu, "thresholdProfileFile", v->thresholdProfileFile);
    if (path == NULL)
        return FMU_ERROR;
    rc = kamdtw_profile_read(path, v->nJoints, &data->profile, err, sizeof err);
    free(path);
    if (rc != 0)
        return fail(fmu, err);
    fmu_log(fmu, FMU_OK, "logEvents", "threshold profile of %d rows loaded%s", data->profile.rows,
            data->profile.has_force ? ", with the force channel's" : "");
    return FMU_OK;
}

static const char *first_non_finite(const Vars *v, int *joint)
{
    int k, motion_inputs = (v->force_mode == 1 || v->force_mode == 2) && v->velocity_source == 1;
    for (k = 0; k < v->nJoints; k++) {
        *joint = k + 1;
        if (!isfinite(v->joint_q[k])) return "q";
        if (!isfinite(v->joint_tau[k])) return "tau";
        if (!isfinite(v->joint_tauNominal[k])) return "tauNominal";
        if (motion_inputs && !isfinite(v->joint_qd[k])) return "qd";
        if (motion_inputs && !isfinite(v->joint_qdd[k])) return "qdd";
    }
    return NULL;
}

/* force.mode 1, 2: the sample's qd and qdd, and the filters as they are once it is accepted. A teach
 * sample is observed with the inputs qd, qdd (qd_in, qdd_in: as the levers take them) where
 * velocity.source = 1 (the reference file then carries them), else with the reference filter's
 * estimate, as the same reference read back from its file will be; a new reference (teach rising,
 * teachAppend false) restarts that filter. */
static void motion_of(const Vars *v, const DetectorData *data, const double *q, const double *qd_in,
                      const double *qdd_in, SampleMotion *out)
{
    const KamdtwDetector *det = &data->detector;
    double qd[KAMDTW_MAX_JOINTS], qdd[KAMDTW_MAX_JOINTS];
    int k, nj = v->nJoints;
    out->motion = det->motion;
    out->ref_motion = det->ref_motion;
    kamdtw_motion_filter_push(&out->motion, nj, q, out->qd, out->qdd);
    if (v->teach) {
        if (!data->teaching && !v->teachAppend)
            kamdtw_motion_filter_reset(&out->ref_motion);
        kamdtw_motion_filter_push(&out->ref_motion, nj, q, qd, qdd);
        memcpy(out->qd, qd, sizeof qd);
        memcpy(out->qdd, qdd, sizeof qdd);
    }
    if (v->velocity_source == 1) {
        for (k = 0; k < nj; k++) {
            out->qd[k] = qd_in[k];
            out->qdd[k] = qdd_in[k];
        }
    }
}

/* Reads the inputs into q and dev and observes them (levers, deviations, scaled deviations): q as the
 * levers take it (deviation.filter median3: the sample before's, kamdtw_detector_delay_motion), dev as
 * the detector takes it (through its filter). A
 * sample with a non-finite input, or whose derived values the detector refuses, is logged as a
 * warning naming the joint and the value and leaves the detector and the outputs as they were; a
 * step's (t not NULL) is counted in rejectedSamples. Returns whether the sample was accepted. */
static int accept_sample(FmuInstance *fmu, const double *t, double *q, double *dev)
{
    Vars *v = (Vars *)fmu->variables;
    DetectorData *data = (DetectorData *)fmu->data;
    KamdtwRejection why;
    char reason[ERR_SIZE];
    int joint = 0;
    const char *bad = first_non_finite(v, &joint);
    if (bad != NULL)
        snprintf(reason, sizeof reason, "joint[%d].%s is not finite", joint, bad);
    else {
        SampleMotion motion;
        KamdtwDespike despike = data->detector.despike, channels = data->detector.channels;
        KamdtwMotionDelay delay = data->detector.delay;
        double qd_in[KAMDTW_MAX_JOINTS], qdd_in[KAMDTW_MAX_JOINTS];
        int k, inputs = KAMDTW_FORCE_MOVES(data->detector.config.force_mode) && v->velocity_source == 1;
        read_inputs(v, q, dev);
        for (k = 0; k < v->nJoints; k++) {
            qd_in[k] = inputs ? v->joint_qd[k] : 0.0;
            qdd_in[k] = inputs ? v->joint_qdd[k] : 0.0;
        }
        /* the motion the levers are computed from (and the reference holds): with the median of three
         * the sample before's, the instant the median's output belongs to */
        kamdtw_detector_delay_motion(&data->detector, &delay, q, qd_in, qdd_in, q, qd_in, qdd_in);
        if (KAMDTW_FORCE_MOVES(data->detector.config.force_mode))
            motion_of(v, data, q, qd_in, qdd_in, &motion);
        if (kamdtw_detector_filter_deviation(&data->detector, &despike, dev, dev, &why) == 0 &&
            kamdtw_detector_observe_motion(&data->detector, q, motion.qd, motion.qdd, dev, &why) == 0) {
            kamdtw_detector_filter_channels(&data->detector, &channels);
            if (t != NULL) {                               /* a step's sample is in; initialization's is not */
                data->detector.despike = despike;
                data->detector.delay = delay;
                data->detector.channels = channels;
                if (KAMDTW_FORCE_MOVES(data->detector.config.force_mode)) {
                    data->detector.motion = motion.motion;
                    data->detector.ref_motion = motion.ref_motion;
                }
            }
            return 1;
        }
        describe_rejection(&why, "tau - tauNominal", reason, sizeof reason);
    }
    if (t != NULL) {
        v->rejectedSamples++;
        fmu_log(fmu, FMU_WARNING, NULL, "t = %g: %s; sample rejected (%d so far)", *t, reason, v->rejectedSamples);
    } else {
        fmu_log(fmu, FMU_WARNING, NULL, "at initialization: %s; sample rejected", reason);
    }
    return 0;
}

static FmuStatus initialize(FmuInstance *fmu)
{
    Vars *v = (Vars *)fmu->variables;
    DetectorData *data;
    KamdtwReferenceTable table;
    KamdtwConfig config;
    char err[ERR_SIZE];
    int capacity = v->referenceCapacity, have_table = 0;
    double q[KAMDTW_MAX_JOINTS], dev[KAMDTW_MAX_JOINTS];
    FmuStatus status = FMU_OK;

    if (!check_parameters(fmu, v))
        return FMU_ERROR;
    memset(&table, 0, sizeof table);
    if (v->referenceFile != NULL && v->referenceFile[0] != '\0') {
        char *path = resolve_path(fmu, "referenceFile", v->referenceFile);
        int rc;
        if (path == NULL)
            return FMU_ERROR;
        rc = kamdtw_reference_read(path, v->nJoints, KAMDTW_REFERENCE_MAX_SAMPLES, &table, err, sizeof err);
        free(path);
        if (rc != 0)
            return fail(fmu, err);
        have_table = 1;
        if (table.rows < 2 || table.rows < v->window) {
            fmu_log(fmu, FMU_ERROR, NULL, "referenceFile '%s' has %d samples: a reference needs at least 2 "
                    "and at least window = %d", v->referenceFile, table.rows, v->window);
            kamdtw_reference_table_free(&table);
            return FMU_ERROR;
        }
        if (table.rows > capacity)
            capacity = table.rows;
    }
    data = (DetectorData *)calloc(1, sizeof *data);
    if (data == NULL) {
        kamdtw_reference_table_free(&table);
        return fail(fmu, "out of memory");
    }
    fmu->data = data;
    if (load_profile(fmu, data) != FMU_OK) {
        kamdtw_reference_table_free(&table);
        return FMU_ERROR;
    }
    make_config(v, capacity, &config);
    if (kamdtw_detector_matcher(&config, err, sizeof err) < 0) {   /* an FMU moves between machines: not fatal */
        fmu_log(fmu, FMU_WARNING, NULL, "matcher = %d: %s; the fastest matcher this CPU runs is used instead",
                v->matcher, err);
        config.matcher = KAMDTW_MATCHER_AUTO;
        status = FMU_WARNING;
    }
    if (kamdtw_detector_init(&data->detector, &config, err, sizeof err) != 0) {
        kamdtw_reference_table_free(&table);
        return fail(fmu, err);
    }
    fmu_log(fmu, FMU_OK, "logEvents", "matcher: %s, %d thread(s), %.1f MB", kamdtw_matcher_name(data->detector.matcher),
            kamdtw_detector_threads(&data->detector),
            (double)kamdtw_detector_memory(&config) / 1e6);
    if (have_table) {
        FmuStatus loaded = load_reference(fmu, data, &table);
        kamdtw_reference_table_free(&table);
        if (loaded != FMU_OK)
            return loaded;
    }
    /* Initial outputs describe the current inputs; nothing enters the window before a step. */
    if (!accept_sample(fmu, NULL, q, dev))
        status = FMU_WARNING;           /* the initial outputs then describe no sample: zeros */
    write_outputs(v, data);
    v->rejectedSamples = 0;
    return status;
}

/* when: where the teach phase ended, for messages ("t = 1.2", "at fmi2Terminate"). */
static void end_teach(FmuInstance *fmu, DetectorData *data, const char *when, FmuStatus *status)
{
    Vars *v = (Vars *)fmu->variables;
    KamdtwDetector *det = &data->detector;
    char err[ERR_SIZE];
    data->teaching = 0;
    kamdtw_detector_clear_window(det);
    fmu_log(fmu, FMU_OK, "logEvents", "teach ended: reference frozen with %d samples", det->reference_length);
    if (det->reference_length < 2 || det->reference_length < v->window) {
        fmu_log(fmu, FMU_WARNING, NULL, "the taught reference has %d samples, fewer than window = %d: the "
                "matches span less than the reference phases the window holds", det->reference_length, v->window);
        *status = FMU_WARNING;
    }
    /* An output file is the importer's, not the FMU's: a relative path is taken, as a path typed on a
     * command line, relative to the process's working directory (the resources folder may be a
     * temporary copy, removed after the run). A reference that cannot be stored is an error. */
    if (v->referenceOutputFile != NULL && v->referenceOutputFile[0] != '\0' &&
        kamdtw_reference_write(v->referenceOutputFile, v->nJoints, det->reference_length, det->ref_q,
                               det->ref_deviation, det->ref_motion_measured ? det->ref_qd : NULL,
                               det->ref_motion_measured ? det->ref_qdd : NULL, (size_t)det->config.capacity, err,
                               sizeof err) != 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the taught reference (%d samples) was not stored: %s%s", when,
                det->reference_length, err, is_absolute(v->referenceOutputFile) ? "" :
                " (referenceOutputFile is relative to the working directory of the importing process)");
        *status = FMU_ERROR;
    }
}

static FmuStatus do_step(FmuInstance *fmu, double t, double h)
{
    Vars *v = (Vars *)fmu->variables;
    DetectorData *data = (DetectorData *)fmu->data;
    KamdtwDetector *det = &data->detector;
    double q[KAMDTW_MAX_JOINTS], dev[KAMDTW_MAX_JOINTS];
    FmuStatus status = FMU_OK;

    /* only the estimate from q (velocity.source 0) assumes even steps: qd, qdd given as inputs are the
       master's, whatever its steps */
    if (KAMDTW_FORCE_MOVES(det->config.force_mode) && v->velocity_source == 0 &&
        !data->step_warned && !(fabs(h - v->velocity_sampleTime) <= 0.01 * v->velocity_sampleTime)) {
        data->step_warned = 1;
        fmu_log(fmu, FMU_WARNING, NULL, "t = %g: communication step %g s, but velocity.sampleTime = %g s: the "
                "estimates of qd and qdd from q assume samples velocity.sampleTime apart (reported once)", t, h,
                v->velocity_sampleTime);
        status = FMU_WARNING;
    }
    if (!accept_sample(fmu, &t, q, dev))
        return FMU_WARNING;     /* dropped before anything changed, a teach phase's start or end included */
    if (v->teach) {
        if (!data->teaching) {
            data->teaching = 1;
            data->full_warned = 0;
            if (!v->teachAppend)
                kamdtw_detector_clear_reference(det);
            kamdtw_detector_clear_window(det);
            fmu_log(fmu, FMU_OK, "logEvents", "t = %g: teach started (%s)", t,
                    v->teachAppend ? "appending" : "new reference");
        }
        if (kamdtw_detector_append_observed(det, q) == 0)
            det->ref_motion_measured |= KAMDTW_FORCE_MOVES(det->config.force_mode) && v->velocity_source == 1;
        else if (!data->full_warned) {
            data->full_warned = 1;
            fmu_log(fmu, FMU_WARNING, NULL, "t = %g: the reference is full (referenceCapacity = %d); further "
                    "teach samples are not stored", t, det->config.capacity);
            status = FMU_WARNING;
        }
    } else {
        if (data->teaching) {
            char when[64];
            snprintf(when, sizeof when, "t = %g", t);
            end_teach(fmu, data, when, &status);
        }
        kamdtw_detector_push_observed(det);
    }
    write_outputs(v, data);
    return status;
}

/* A teach phase still open when the simulation ends is ended (and its reference written) here. */
static FmuStatus terminate(FmuInstance *fmu)
{
    DetectorData *data = (DetectorData *)fmu->data;
    FmuStatus status = FMU_OK;
    char when[64];
    snprintf(when, sizeof when, "at %s", fmu_names.terminate);
    if (data != NULL && data->teaching)
        end_teach(fmu, data, when, &status);
    return status;
}

static void release(FmuInstance *fmu)
{
    DetectorData *data = (DetectorData *)fmu->data;
    if (data == NULL)
        return;
    kamdtw_detector_free(&data->detector);
    kamdtw_profile_free(&data->profile);
    free(data);
}

static size_t state_size(const FmuInstance *fmu)
{
    const DetectorData *data = (const DetectorData *)fmu->data;
    return 2 * sizeof(int) + kamdtw_detector_state_size(&data->detector);
}

static void state_save(const FmuInstance *fmu, unsigned char *out)
{
    const DetectorData *data = (const DetectorData *)fmu->data;
    memcpy(out, &data->teaching, sizeof(int));
    memcpy(out + sizeof(int), &data->full_warned, sizeof(int));
    kamdtw_detector_save(&data->detector, out + 2 * sizeof(int));
}

/* The detector a state holds must be the one its variables configure, with a capacity that
 * initialize gives (referenceCapacity; more only for a longer reference file): checked before the
 * restore reserves memory by it. */
static int state_config_matches(const Vars *v, const KamdtwConfig *saved)
{
    KamdtwConfig want;
    int cap = saved->capacity, k;
    if (cap != v->referenceCapacity && !(cap > v->referenceCapacity && cap <= KAMDTW_REFERENCE_MAX_SAMPLES &&
                                         v->referenceFile != NULL && v->referenceFile[0] != '\0'))
        return 0;
    make_config(v, cap, &want);
    for (k = 0; k < 12; k++) {      /* the tool pose: sin and cos may differ in the last bit elsewhere */
        double got = k < 9 ? saved->chain.tool.R[k] : saved->chain.tool.p[k - 9];
        double wanted = k < 9 ? want.chain.tool.R[k] : want.chain.tool.p[k - 9];
        if (!(fabs(got - wanted) <= 1e-12 * (1.0 + fabs(wanted))))
            return 0;
    }
    return saved->chain.n_joints == want.chain.n_joints && saved->chain.convention == want.chain.convention &&
           memcmp(saved->chain.a, want.chain.a, sizeof want.chain.a) == 0 &&
           memcmp(saved->chain.alpha, want.chain.alpha, sizeof want.chain.alpha) == 0 &&
           memcmp(saved->chain.d, want.chain.d, sizeof want.chain.d) == 0 &&
           memcmp(saved->chain.offset, want.chain.offset, sizeof want.chain.offset) == 0 &&
           memcmp(saved->chain.type, want.chain.type, sizeof want.chain.type) == 0 &&
           saved->force.frame == want.force.frame &&
           memcmp(saved->force.direction, want.force.direction, sizeof want.force.direction) == 0 &&
           saved->window == want.window && saved->method == want.method &&
           memcmp(&saved->lever_min, &want.lever_min, sizeof want.lever_min) == 0 &&
           saved->lever_mode == want.lever_mode && saved->force_mode == want.force_mode &&
           memcmp(&saved->gravity, &want.gravity, sizeof want.gravity) == 0 &&
           saved->motion_source == want.motion_source && saved->filter_window == want.filter_window &&
           memcmp(&saved->sample_time, &want.sample_time, sizeof want.sample_time) == 0 &&
           memcmp(&saved->payload, &want.payload, sizeof want.payload) == 0 &&
           (saved->matcher == want.matcher || saved->matcher == KAMDTW_MATCHER_AUTO);  /* AUTO: asked for, CPU lacked */
}

static FmuStatus state_restore(FmuInstance *fmu, const unsigned char *in, size_t size)
{
    DetectorData *data = (DetectorData *)calloc(1, sizeof *data);
    const Vars *v = (const Vars *)fmu->variables;
    KamdtwDetector saved;
    char err[ERR_SIZE];
    fmu->data = data;
    if (data == NULL)
        return fail(fmu, "out of memory restoring a state");
    if (size < 2 * sizeof(int) + sizeof saved) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: detector state is truncated", fmu_names.set_state);
        return FMU_ERROR;
    }
    memcpy(&data->teaching, in, sizeof(int));
    memcpy(&data->full_warned, in + sizeof(int), sizeof(int));
    memcpy(&saved, in + 2 * sizeof(int), sizeof saved);
    if (!check_parameters(fmu, v))          /* the state's parameters meet what initialize asks of them */
        return FMU_ERROR;
    /* a teach phase starts with an empty window, and nothing enters it until the phase ends */
    if ((data->teaching != 0 && data->teaching != 1) || (data->full_warned != 0 && data->full_warned != 1) ||
        (data->teaching && saved.fill != 0)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's teach phase (teaching %d, full warned %d, window "
                "holding %d samples) is not one a run has: corrupt state", fmu_names.set_state, data->teaching, data->full_warned, saved.fill);
        return FMU_ERROR;
    }
    if (!state_config_matches(v, &saved.config)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's detector (%d joints, window %d, capacity %d) is not "
                "the one its parameters configure (nJoints %d, window %d, referenceCapacity %d): corrupt state",
                fmu_names.set_state, saved.config.chain.n_joints, saved.config.window, saved.config.capacity, v->nJoints, v->window,
                v->referenceCapacity);
        return FMU_ERROR;
    }
    if (kamdtw_detector_restore(&data->detector, in + 2 * sizeof(int), size - 2 * sizeof(int), err, sizeof err) != 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: %s", fmu_names.set_state, err);
        return FMU_ERROR;
    }
    /* the profile is a parameter's file, not state: read again, as initialize read it */
    return load_profile(fmu, data);
}

static void set_start_values(void *variables) { KaMdtwDetector_set_start_values((Vars *)variables); }

const FmuModel FMU_MODEL = {
    KAMDTWDETECTOR_MODEL_IDENTIFIER,
    KAMDTWDETECTOR_GUID,
    KaMdtwDetector_variables,
    KAMDTWDETECTOR_N_VARIABLES,
    sizeof(KaMdtwDetectorVariables),
    set_start_values,
    initialize,
    do_step,
    terminate,
    release,
    state_size,
    state_save,
    state_restore,
};
