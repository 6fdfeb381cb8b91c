/* detector.h: the KA-mDTW detector, FMI-free. A constant configuration (KamdtwConfig) and a
 * detector holding the reference, the FIFO window, the workspace and the latest results.
 * All memory is reserved by kamdtw_detector_init; stepping never allocates.
 */
#ifndef KAMDTW_DETECTOR_H
#define KAMDTW_DETECTOR_H

#include "kamdtw/prefix.h"

#include <stddef.h>
#include "kamdtw/kinematics.h"
#include "kamdtw/matching.h"
#include "kamdtw/motion_filter.h"
#include "kamdtw/despike.h"
#include "kamdtw/workers.h"

/* Each enum here is one of the FMU's enumerated parameters (method, lever.mode, force.mode,
 * velocity.source, matcher), and its count define the number of its values: the FMU checks both
 * against the choices of its variable table (kamdtw_detector_fmu.c), so that they cannot disagree. */
typedef enum { KAMDTW_METHOD_KA_MDTW = 0, KAMDTW_METHOD_MDTW = 1 } KamdtwMethod;
#define KAMDTW_METHODS 2

/* What KA-mDTW matches of a deviation d whose signed lever is s (|s| = l, the lever length):
 * CLAMP         d / max(l, lever_min): the paper's scaling; it jumps where a lever passes near zero;
 * REGULARIZED   d l / (l^2 + lever_min^2): the same where l >> lever_min, going smoothly to 0
 *               where the joint cannot see the force, so a small lever can no longer blow up;
 * RESIDUAL      d - s F, with F = sum s_j d_j / sum s_j^2 the force along the task direction that
 *               best explains all joints together (0 where no joint has a lever): what is left of
 *               each joint's deviation once the task's own force is taken out, in its unit. The
 *               task force F itself, which the residuals no longer hold (a missing part, a wrong
 *               payload, a misaligned insertion act along it), is matched as a channel of its own:
 *               force_match, against the reference's F. */
typedef enum { KAMDTW_LEVER_CLAMP = 0, KAMDTW_LEVER_REGULARIZED = 1, KAMDTW_LEVER_RESIDUAL = 2 } KamdtwLeverMode;
#define KAMDTW_LEVER_MODES 3

/* What the RESIDUAL mode's force channel matches of the task force F = sum s_k d_k / sum s_k^2:
 * FORCE       F itself (the deviation's unit per metre: N for torques in N m). Its noise grows as the
 *             levers shrink (as 1 / |s|): near a pose where every lever is small a glitch of one joint's
 *             deviation makes it huge, and one threshold over the cycle is set by those poses.
 * PROJECTION  F |s| = sum s_k d_k / |s|, the deviation's component along the levers, in the deviation's
 *             own unit (N m, A): never more than |d|, its noise that of d at every pose. */
typedef enum { KAMDTW_FORCE_CHANNEL_FORCE = 0, KAMDTW_FORCE_CHANNEL_PROJECTION = 1 } KamdtwForceChannel;
#define KAMDTW_FORCE_CHANNELS 2

/* What the detector does against glitches of one sample in the deviations given to it (the FMU's
 * deviation.filter):
 * NONE     nothing;
 * MEDIAN3  each deviation's median of the sample and the two before it (despike.h), before anything
 *          else: a glitch of one sample vanishes, any change of two samples or more passes one sample
 *          late; the levers take the sample before's motion, the median's instant. A reference's
 *          deviations are taken as they are (a taught reference already holds the filter's output);
 * MEDIAN3_CHANNELS  the same median of each matched channel instead (each joint's scaled deviation or
 *          residual, and the task force's channel), computed from the sample's own deviations and
 *          motion; a reference's channels get it too, from its first sample on, so a reference holds
 *          the deviations and q as they were given (despike.h says why the channels). */
typedef enum {
    KAMDTW_DEVIATION_NONE = 0, KAMDTW_DEVIATION_MEDIAN3 = 1, KAMDTW_DEVIATION_MEDIAN3_CHANNELS = 2
} KamdtwDeviationFilter;
#define KAMDTW_DEVIATION_FILTERS 3

/* Which force the levers are measured for:
 * FIXED    a unit force of constant direction (force.direction, base or tool frame): the paper's;
 * PAYLOAD  a carried payload's weight and inertia, base frame: s_k = J_v,k(q)^T (down - a_c / gravity)
 *          with down = force.direction (where gravity points) and a_c the TCP point's acceleration
 *          from q, qd, qdd (kamdtw_payload_levers). A payload of mass m then gives deviations
 *          m * gravity * s_k however the arm accelerates, so deviation / lever stays its weight.
 * WRENCH   the payload's whole wrench at the TCP, base frame: s_k = J_k(q)^T [f; n] / gravity per unit
 *          mass of a payload of the stated shape (config.payload: centre of mass, inertia per unit
 *          mass), f = gravity down - a_c at its centre of mass and n its moment about the TCP, that of
 *          f at the centre of mass's offset less I alpha + omega x I omega (kamdtw_wrench_levers): its
 *          mass scale is what is matched, the task force its weight, as PAYLOAD's, which it is for a
 *          point mass at the TCP. */
typedef enum { KAMDTW_FORCE_FIXED = 0, KAMDTW_FORCE_PAYLOAD = 1, KAMDTW_FORCE_WRENCH = 2 } KamdtwForceMode;
#define KAMDTW_FORCE_MODES 3

/* Whether a force mode's levers take the sample's qd and qdd (PAYLOAD, WRENCH): then the motion
 * filters, the motion inputs and the reference's qd, qdd are used. */
#define KAMDTW_FORCE_MOVES(mode) ((mode) == KAMDTW_FORCE_PAYLOAD || (mode) == KAMDTW_FORCE_WRENCH)

/* Where force.mode PAYLOAD and WRENCH take qd and qdd from (the FMU's velocity.source). */
typedef enum { KAMDTW_MOTION_ESTIMATE = 0, KAMDTW_MOTION_INPUTS = 1 } KamdtwMotionSource;
#define KAMDTW_MOTION_SOURCES 2

/* How a step runs its matcher; all give the same results, bit for bit. */
typedef enum {
    KAMDTW_MATCHER_AUTO = 0,    /* strips where the CPU has them and the workspace fits, else lanes */
    KAMDTW_MATCHER_PLAIN = 1,   /* one joint after the other, row by row (kamdtw_mdtw): the baseline */
    KAMDTW_MATCHER_LANES = 2,   /* all joints at once as interleaved lanes (kamdtw_mdtw_lanes), any CPU */
    KAMDTW_MATCHER_STRIPS = 3,  /* anti-diagonal strips in AVX-512 registers (strips.h) */
    KAMDTW_MATCHER_STRIPS_AVX2 = 4  /* the same strips in AVX2 registers */
} KamdtwMatcher;
#define KAMDTW_MATCHERS 5

/* Workspace the strips matcher may take before AUTO falls back to lanes. */
#define KAMDTW_STRIPS_BUDGET ((size_t)64 << 20)

typedef struct {
    KamdtwChain chain;
    KamdtwForce force;        /* unit direction */
    int window;               /* m >= 2 */
    KamdtwMethod method;
    double lever_min;         /* scaled = deviation / max(lever, lever_min) (CLAMP) */
    KamdtwLeverMode lever_mode;
    int capacity;             /* reference samples reserved */
    KamdtwMatcher matcher;    /* as asked for; the detector's `matcher` is what runs */
    KamdtwForceMode force_mode;
    double gravity;           /* PAYLOAD: |g|, m/s^2 (> 0) */
    KamdtwMotionSource motion_source;
    int filter_window;        /* PAYLOAD: the motion filter's N (motion_filter.h) */
    double sample_time;       /* PAYLOAD: the motion filter's h, s (> 0) */
    KamdtwForceChannel force_channel;           /* RESIDUAL: what the force channel matches */
    double force_lever_scale;   /* RESIDUAL: L, m (>= 0): the channel's value weighted by |s|^2 / (|s|^2 + L^2) */
    KamdtwDeviationFilter deviation_filter;
    KamdtwPayload payload;    /* WRENCH: the payload's shape, per unit mass (else zero) */
    int threads;              /* threads a step's matching may use: 0 auto (detector.c's rule), 1 one, 2..KAMDTW_MAX_THREADS */
} KamdtwConfig;

typedef struct {
    KamdtwConfig config;
    /* reference, joint-major with stride capacity: element (sample j, joint k) at [k*capacity + j] */
    int reference_length;
    double *ref_q, *ref_deviation, *ref_lever, *ref_scaled;
    double *ref_lanes;        /* lanes matcher: ref_scaled interleaved, [j * KAMDTW_LANES + k]; RESIDUAL:
                               * ref_force in lane k = n_joints */
    double *ref_phased;       /* strips matcher: ref_scaled per joint in the strips' phase layout (strips.h);
                               * RESIDUAL: ref_force so stored after the joints */
    double *ref_force;        /* the force channel (KA-mDTW, RESIDUAL): each reference sample's task force (else NULL) */
    double *ref_qd, *ref_qdd; /* PAYLOAD: the qd, qdd each reference sample's levers took, as ref_q (else NULL) */
    int ref_motion_measured;  /* PAYLOAD: whether some of them were measured (a file's, the inputs'), not
                               * estimated from q: then a written reference carries them (set by the caller) */
    KamdtwMatcher matcher;    /* the matcher that runs (never AUTO) */
    /* window: ring of the last m samples per joint, [k*m + slot]; head is the oldest slot */
    int fill, head;
    double *win_scaled, *win_deviation;
    double *win_force;        /* RESIDUAL: the window's task forces, [slot] (else NULL) */
    /* workspace */
    double *ordered_scaled, *ordered_deviation, *ordered_lanes, *ordered_force;
    void *mdtw_work, *force_work;   /* force_work: the plain matcher's for the task force (else NULL) */
    double *dtw_work;
    /* latest sample and results */
    double lever[KAMDTW_MAX_JOINTS], deviation[KAMDTW_MAX_JOINTS], scaled[KAMDTW_MAX_JOINTS];
    double force_estimate;    /* F of the last sample: sum s_k d_k / sum s_k^2, in every lever mode */
    double force_value;       /* what the force channel matches of it (force_channel): F, or F |s|, times
                               * |s|^2 / (|s|^2 + L^2) with force_lever_scale L > 0 */
    /* MEDIAN3_CHANNELS: the last sample's channels before their filter (scaled, force_value hold them
     * filtered), which the reference's own filter takes */
    double scaled_raw[KAMDTW_MAX_JOINTS], force_value_raw;
    double qd[KAMDTW_MAX_JOINTS], qdd[KAMDTW_MAX_JOINTS];   /* PAYLOAD: the last sample's, as observed */
    KamdtwMatch match[KAMDTW_MAX_JOINTS];
    KamdtwMatch force_match;  /* RESIDUAL: the task force's channel (cost 0, start/end -1 otherwise) */
    double raw_cost[KAMDTW_MAX_JOINTS];
    int ready;
    /* PAYLOAD: the motion filters, fed and read by the caller (the FMU): the live one by every accepted
     * sample, the reference's by the reference's samples only, so that a taught reference and the same
     * reference read back from its file (which holds no qd, qdd) get the same estimates. */
    KamdtwMotionFilter motion, ref_motion;
    /* MEDIAN3: the deviations' filter, fed by the caller through kamdtw_detector_filter_deviation with
     * every sample it keeps (not the reference's), and the motion delay that gives the levers the
     * motion of the sample the filter's output belongs to, fed through kamdtw_detector_delay_motion */
    KamdtwDespike despike;
    KamdtwMotionDelay delay;
    /* MEDIAN3_CHANNELS: the live channels' filter, fed by the caller through kamdtw_detector_filter_channels
     * with every sample it keeps, and the reference's, fed by kamdtw_detector_append_observed (restarted
     * with a new reference) */
    KamdtwDespike channels, ref_channels;
    size_t cells;             /* matrix cells computed by the last step (all channels; fewer than m n each
                               * where the strips pruned), for benchmarks */
    /* threads: the helpers that match some channels of a step (NULL: one thread), each with its own
     * matcher workspace (part_work[p] for part p >= 1; part 0 uses mdtw_work) */
    KamdtwWorkers *workers;
    void *part_work[KAMDTW_MAX_THREADS];
    int threads_min_cells;    /* a step's matrix cells from which the helpers are used (0: always) */
} KamdtwDetector;

/* The matcher a configuration runs on this CPU: AUTO resolved, or the one asked for; -1 (with a
 * message in err) when strips are asked for on a CPU without their instruction set. */
int kamdtw_detector_matcher(const KamdtwConfig *config, char *err, size_t err_size);
const char *kamdtw_matcher_name(KamdtwMatcher matcher);

/* The threads the detector's steps match with (1: no helpers; workers.h). */
int kamdtw_detector_threads(const KamdtwDetector *det);

/* Restarts the helpers for another `threads` (KamdtwConfig's); -1 (err set, the detector left with
 * one thread) for a count out of range or threads that cannot be started. */
int kamdtw_detector_set_threads(KamdtwDetector *det, int threads, char *err, size_t err_size);

/* Checks config and reserves all memory. Returns 0, or -1 with a message in err. */
int kamdtw_detector_init(KamdtwDetector *det, const KamdtwConfig *config, char *err, size_t err_size);
void kamdtw_detector_free(KamdtwDetector *det);

/* Largest magnitude a sample's deviation, lever or scaled deviation may have. A matching cost adds
 * one |a - b| per cell of a path through at most window + reference samples (at most 1,100,000):
 * within this limit no cost can overflow, so every output stays finite. */
#define KAMDTW_SAMPLE_LIMIT 1e300

/* Why a sample was refused: its joint (0-based), the derived value ("deviation", "lever" or
 * "scaled") and what it came out as (not finite, or beyond KAMDTW_SAMPLE_LIMIT). */
typedef struct {
    int joint;
    const char *value_name;
    double value;
} KamdtwRejection;

/* Lever lengths, deviation and scaled deviation of one sample, into det->lever/deviation/scaled.
 * Returns 0, or -1 for a sample whose derived values are not all finite and within
 * +-KAMDTW_SAMPLE_LIMIT (an overflowing deviation, a lever or scaled value that is not finite):
 * then *why (if not NULL) says which, and the detector is left as it was. */
int kamdtw_detector_observe(KamdtwDetector *det, const double *q, const double *deviation, KamdtwRejection *why);

/* kamdtw_detector_observe with the joint velocities and accelerations of the sample, which force.mode
 * PAYLOAD needs for its levers (FIXED ignores them: then it is kamdtw_detector_observe, bit for bit). */
int kamdtw_detector_observe_motion(KamdtwDetector *det, const double *q, const double *qd, const double *qdd,
                                   const double *deviation, KamdtwRejection *why);

/* The deviation of a sample as the detector takes it: through the filter config.deviation_filter, whose
 * state is *filter (a copy of det->despike that the caller keeps once the sample is: an observation
 * may still refuse it), or as it is. Returns 0, or -1 with *why for a deviation that is not within
 * +-KAMDTW_SAMPLE_LIMIT before filtering (which observe would refuse unfiltered); then out and *filter
 * are left as they were. out may be deviation. */
int kamdtw_detector_filter_deviation(const KamdtwDetector *det, KamdtwDespike *filter, const double *deviation,
                                     double *out, KamdtwRejection *why);

/* The motion of a sample as the detector takes it for its levers (before the motion filters, which
 * are fed with it): with config.deviation_filter MEDIAN3 the sample before's, through the delay *delay
 * (a copy of det->delay that the caller keeps once the sample is, as for the deviation's filter), so
 * that the median's output and its levers belong to one instant; else the sample's own. qd, qdd may be
 * NULL (the levers take none: zeros); each output may be NULL or its input. */
void kamdtw_detector_delay_motion(const KamdtwDetector *det, KamdtwMotionDelay *delay, const double *q,
                                  const double *qd, const double *qdd, double *q_out, double *qd_out, double *qdd_out);

/* The last observed sample's channels as the detector matches them: with config.deviation_filter
 * MEDIAN3_CHANNELS each one's median with the two samples before (det->scaled and det->force_value
 * replaced, their values before kept in scaled_raw, force_value_raw), through *filter (a copy of
 * det->channels that the caller keeps once the sample is); else as observed. */
void kamdtw_detector_filter_channels(KamdtwDetector *det, KamdtwDespike *filter);

/* Appends the last observed sample to the reference; returns -1 when the reference is full. */
int kamdtw_detector_append_observed(KamdtwDetector *det, const double *q);
void kamdtw_detector_clear_reference(KamdtwDetector *det);
void kamdtw_detector_clear_window(KamdtwDetector *det);

/* Pushes the last observed sample into the window and, when ready (reference of >= 2 samples and a
 * full window), matches every joint: det->match[k], det->raw_cost[k]. */
void kamdtw_detector_push_observed(KamdtwDetector *det);

/* kamdtw_detector_observe, then kamdtw_detector_push_observed: 0, or -1 for a refused sample (the
 * detector is then left as it was). */
int kamdtw_detector_step(KamdtwDetector *det, const double *q, const double *deviation, KamdtwRejection *why);

/* Snapshot of everything a detector holds (configuration, reference, window, results), for an FMU
 * state: the size, writing it, and rebuilding a detector from it (allocating as init does). A
 * snapshot from outside may be forged: the restore refuses (-1, saying what in err, det left as it
 * was) one that holds what no run of a detector does: reference and window samples that observe
 * would refuse (and a reference q that is not finite), a window or motion filter whose counters do
 * not fit, matches outside the reference or while not ready. */
size_t kamdtw_detector_state_size(const KamdtwDetector *det);
void kamdtw_detector_save(const KamdtwDetector *det, unsigned char *out);
int kamdtw_detector_restore(KamdtwDetector *det, const unsigned char *in, size_t size, char *err, size_t err_size);

/* Bytes a detector of this configuration allocates (its whole memory besides the struct). */
size_t kamdtw_detector_memory(const KamdtwConfig *config);

#endif
