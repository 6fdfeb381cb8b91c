/* workers.h: a detector's own helper threads, a fork-join pool. The threads are created when the
 * detector is initialized and sleep between steps, so a step creates no thread and allocates
 * nothing; each instance has its own, so that many instances in one host never share or wait on
 * another's. POSIX threads, or the Win32 API on Windows (Vista and later: condition variables).
 *
 * kamdtw_workers_run(w, task, context) calls task(context, part) for part = 0 .. threads - 1, part
 * 0 on the calling thread, the others on the helpers, and returns when every part is done. The
 * parts must write disjoint memory; what each computes does not depend on which thread runs it, so
 * results are the same with any number of threads.
 */
#ifndef KAMDTW_WORKERS_H
#define KAMDTW_WORKERS_H

#include "kamdtw/prefix.h"

#define KAMDTW_MAX_THREADS 8

typedef void (*KamdtwTask)(void *context, int part);
typedef struct KamdtwWorkers KamdtwWorkers;

/* threads - 1 helper threads (2 <= threads <= KAMDTW_MAX_THREADS); NULL if they cannot be made. */
KamdtwWorkers *kamdtw_workers_start(int threads);

/* The number of parts a run splits into (the helpers and the calling thread). */
int kamdtw_workers_threads(const KamdtwWorkers *workers);

void kamdtw_workers_run(KamdtwWorkers *workers, KamdtwTask task, void *context);

/* Wakes the helpers to end, joins them and frees the pool; NULL is a no-op. */
void kamdtw_workers_stop(KamdtwWorkers *workers);

/* Logical processors this process may run on (at least 1). */
int kamdtw_cpu_count(void);

#endif
