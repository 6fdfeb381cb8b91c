/* workers.c: the fork-join pool of workers.h. One lock guards the pool; a run bumps a generation
 * counter that wakes the helpers, each takes its part and the last one done wakes the caller. */
#include "kamdtw/workers.h"

#include <stdlib.h>

#ifdef _WIN32
#include <windows.h>
typedef SRWLOCK Lock;
typedef CONDITION_VARIABLE Signal;
typedef HANDLE Thread;
#define lock_init(l) InitializeSRWLock(l)
#define lock_free(l) ((void)(l))
#define lock_take(l) AcquireSRWLockExclusive(l)
#define lock_give(l) ReleaseSRWLockExclusive(l)
#define signal_init(s) InitializeConditionVariable(s)
#define signal_free(s) ((void)(s))
#define signal_wait(s, l) SleepConditionVariableSRW(s, l, INFINITE, 0)
#define signal_one(s) WakeConditionVariable(s)
#define signal_all(s) WakeAllConditionVariable(s)
#else
#include <pthread.h>
#include <unistd.h>
typedef pthread_mutex_t Lock;
typedef pthread_cond_t Signal;
typedef pthread_t Thread;
#define lock_init(l) pthread_mutex_init(l, NULL)
#define lock_free(l) pthread_mutex_destroy(l)
#define lock_take(l) pthread_mutex_lock(l)
#define lock_give(l) pthread_mutex_unlock(l)
#define signal_init(s) pthread_cond_init(s, NULL)
#define signal_free(s) pthread_cond_destroy(s)
#define signal_wait(s, l) pthread_cond_wait(s, l)
#define signal_one(s) pthread_cond_signal(s)
#define signal_all(s) pthread_cond_broadcast(s)
#endif

typedef struct {
    KamdtwWorkers *pool;
    int part;
} Helper;

struct KamdtwWorkers {
    int threads, started;           /* parts of a run; helper threads running */
    Lock lock;
    Signal go, done;
    unsigned long generation;       /* runs posted so far */
    int pending, quit;              /* helpers still at the current run's parts; stop asked for */
    KamdtwTask task;
    void *context;
    Thread thread[KAMDTW_MAX_THREADS];
    Helper helper[KAMDTW_MAX_THREADS];
};

static void serve(Helper *helper)
{
    KamdtwWorkers *w = helper->pool;
    unsigned long seen = 0;
    lock_take(&w->lock);
    for (;;) {
        KamdtwTask task;
        void *context;
        while (w->generation == seen && !w->quit)
            signal_wait(&w->go, &w->lock);
        if (w->quit)
            break;
        seen = w->generation;
        task = w->task;
        context = w->context;
        lock_give(&w->lock);
        task(context, helper->part);
        lock_take(&w->lock);
        if (--w->pending == 0)
            signal_one(&w->done);
    }
    lock_give(&w->lock);
}

#ifdef _WIN32
static DWORD WINAPI helper_main(LPVOID arg)
{
    serve((Helper *)arg);
    return 0;
}

static int thread_start(Thread *t, Helper *h)
{
    *t = CreateThread(NULL, 0, helper_main, h, 0, NULL);
    return *t != NULL ? 0 : -1;
}

static void thread_join(Thread t)
{
    WaitForSingleObject(t, INFINITE);
    CloseHandle(t);
}

int kamdtw_cpu_count(void)
{
    SYSTEM_INFO info;
    GetSystemInfo(&info);
    return info.dwNumberOfProcessors > 0 ? (int)info.dwNumberOfProcessors : 1;
}
#else
static void *helper_main(void *arg)
{
    serve((Helper *)arg);
    return NULL;
}

static int thread_start(Thread *t, Helper *h) { return pthread_create(t, NULL, helper_main, h) == 0 ? 0 : -1; }

static void thread_join(Thread t) { pthread_join(t, NULL); }

int kamdtw_cpu_count(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (int)n : 1;
}
#endif

KamdtwWorkers *kamdtw_workers_start(int threads)
{
    KamdtwWorkers *w;
    int i;
    if (threads < 2 || threads > KAMDTW_MAX_THREADS)
        return NULL;
    w = (KamdtwWorkers *)calloc(1, sizeof *w);
    if (w == NULL)
        return NULL;
    w->threads = threads;
    lock_init(&w->lock);
    signal_init(&w->go);
    signal_init(&w->done);
    for (i = 1; i < threads; i++) {
        w->helper[i].pool = w;
        w->helper[i].part = i;
        if (thread_start(&w->thread[i], &w->helper[i]) != 0) {
            kamdtw_workers_stop(w);
            return NULL;
        }
        w->started++;
    }
    return w;
}

int kamdtw_workers_threads(const KamdtwWorkers *workers) { return workers != NULL ? workers->threads : 1; }

void kamdtw_workers_run(KamdtwWorkers *w, KamdtwTask task, void *context)
{
    if (w == NULL) {
        task(context, 0);
        return;
    }
    lock_take(&w->lock);
    w->task = task;
    w->context = context;
    w->pending = w->threads - 1;
    w->generation++;
    signal_all(&w->go);
    lock_give(&w->lock);
    task(context, 0);
    lock_take(&w->lock);
    while (w->pending > 0)
        signal_wait(&w->done, &w->lock);
    lock_give(&w->lock);
}

void kamdtw_workers_stop(KamdtwWorkers *w)
{
    int i;
    if (w == NULL)
        return;
    lock_take(&w->lock);
    w->quit = 1;
    signal_all(&w->go);
    lock_give(&w->lock);
    for (i = 1; i <= w->started; i++)
        thread_join(w->thread[i]);
    signal_free(&w->done);
    signal_free(&w->go);
    lock_free(&w->lock);
    free(w);
}
