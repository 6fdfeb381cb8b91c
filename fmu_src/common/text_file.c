/* text_file.c: see text_file.h. */
#if (defined(__unix__) || defined(__APPLE__)) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L           /* openat, O_DIRECTORY, O_CLOEXEC, fdopen */
#endif
#include "common/text_file.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

const char *text_file_shown(const char *path, char *out)
{
    size_t len = strlen(path), head = 80, tail = TEXT_FILE_SHOWN_SIZE - 1 - 80 - 3;
    if (len < TEXT_FILE_SHOWN_SIZE) {
        memcpy(out, path, len + 1);
    } else {
        memcpy(out, path, head);
        memcpy(out + head, "...", 3);
        memcpy(out + head + 3, path + len - tail, tail + 1);
    }
    return out;
}

static int is_missing(int error)
{
#ifdef ENOTDIR
    if (error == ENOTDIR)
        return 1;
#endif
    return error == ENOENT;
}

#if defined(_POSIX_C_SOURCE) && _POSIX_C_SOURCE >= 200809L
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

/* Opens a path longer than the system takes at once by walking it one directory at a time. */
static int open_by_parts(const char *path, int flags, mode_t mode)
{
    char *copy = (char *)malloc(strlen(path) + 1), *part, *next;
    int dir, fd = -1, error;
    if (copy == NULL) {
        errno = ENOMEM;
        return -1;
    }
    strcpy(copy, path);
    dir = open(copy[0] == '/' ? "/" : ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    for (part = copy; dir >= 0; part = next) {
        while (*part == '/')
            part++;
        for (next = part; *next != '\0' && *next != '/'; next++)
            ;
        if (*next == '/')
            *next++ = '\0';
        while (*next == '/')
            next++;
        if (*next == '\0') {                  /* the last part: the file itself */
            fd = openat(dir, *part ? part : ".", flags, mode);
            break;
        }
        fd = openat(dir, part, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
        error = errno;
        close(dir);
        errno = error;
        dir = fd;
        fd = -1;
    }
    error = errno;
    if (dir >= 0)
        close(dir);
    free(copy);
    errno = error;
    return fd;
}

static int open_path(const char *path, int flags, mode_t mode)
{
    int fd = open(path, flags, mode);
    if (fd < 0 && errno == ENAMETOOLONG)
        fd = open_by_parts(path, flags, mode);
    return fd;
}

/* NULL for a regular file, else why it cannot be read or written as one. */
static const char *not_regular(int fd, struct stat *st)
{
    if (fstat(fd, st) != 0)
        return strerror(errno);
    if (S_ISREG(st->st_mode))
        return NULL;
    if (S_ISDIR(st->st_mode))
        return "it is a directory, not a regular file";
    if (S_ISFIFO(st->st_mode))
        return "it is a FIFO (named pipe), not a regular file";
    if (S_ISCHR(st->st_mode) || S_ISBLK(st->st_mode))
        return "it is a device, not a regular file";
    return "it is not a regular file";
}

char *text_file_read(const char *path, const char *what, size_t max_bytes, size_t *size, int *missing, char *err,
                     size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE], *text = NULL;
    const char *why;
    struct stat st;
    size_t have = 0, length = 0;
    int fd = open_path(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC, 0);
    if (missing != NULL)
        *missing = fd < 0 && is_missing(errno);
    if (fd < 0) {
        snprintf(err, err_size, "cannot open %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
        return NULL;
    }
    why = not_regular(fd, &st);
    if (why == NULL && (unsigned long long)st.st_size > (unsigned long long)max_bytes) {
        snprintf(err, err_size, "cannot read %s '%s': it is larger than %lu bytes", what,
                 text_file_shown(path, shown), (unsigned long)max_bytes);
        close(fd);
        return NULL;
    }
    if (why == NULL && (text = (char *)malloc((length = (size_t)st.st_size) + 1)) == NULL)
        why = "out of memory";
    while (why == NULL && have < length) {
        ssize_t got = read(fd, text + have, length - have);
        if (got < 0 && errno == EINTR)
            continue;
        if (got < 0)
            why = strerror(errno);
        else if (got == 0)
            break;                            /* shorter than it was a moment ago: what is there */
        else
            have += (size_t)got;
    }
    close(fd);
    if (why != NULL) {
        snprintf(err, err_size, "cannot read %s '%s': %s", what, text_file_shown(path, shown), why);
        free(text);
        return NULL;
    }
    text[have] = '\0';
    *size = have;
    return text;
}

/* path opened for writing text, created or emptied; NULL with *why the reason. */
static FILE *create_text(const char *path, const char **why)
{
    struct stat st;
    FILE *f = NULL;
    /* not truncated before it is known to be a regular file; O_NONBLOCK: a FIFO must not block */
    int fd = open_path(path, O_WRONLY | O_CREAT | O_NONBLOCK | O_NOCTTY | O_CLOEXEC, 0666);
    if (fd < 0) {
        *why = errno == ENXIO ? "it is a FIFO (named pipe) or a device, not a regular file" : strerror(errno);
        return NULL;
    }
    *why = not_regular(fd, &st);
    if (*why == NULL && (ftruncate(fd, 0) != 0 || fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) & ~O_NONBLOCK) != 0))
        *why = strerror(errno);
    if (*why == NULL && (f = fdopen(fd, "w")) == NULL)
        *why = strerror(errno);
    if (*why != NULL)
        close(fd);
    return f;
}

FILE *text_file_create(const char *path, const char *what, char *err, size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE];
    const char *why;
    FILE *f = create_text(path, &why);
    if (f == NULL)
        snprintf(err, err_size, "cannot write %s '%s': %s", what, text_file_shown(path, shown), why);
    return f;
}

int text_file_replace(const char *path, const char *what, int (*write_text)(FILE *f, void *context, char *err, size_t err_size),
                      void *context, char *err, size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE], *temporary;
    struct stat st;
    const char *why;
    FILE *f;
    int fd, status;
    if (strlen(path) >= 4096) {           /* no rename takes it at once: in place */
        if ((f = text_file_create(path, what, err, err_size)) == NULL)
            return -1;
        status = write_text(f, context, err, err_size);
        if (fclose(f) != 0 && status == 0) {
            snprintf(err, err_size, "error writing %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
            status = -1;
        }
        return status;
    }
    fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd >= 0) {
        why = not_regular(fd, &st);
        close(fd);
        if (why != NULL) {
            snprintf(err, err_size, "cannot write %s '%s': %s", what, text_file_shown(path, shown), why);
            return -1;
        }
    }
    temporary = (char *)malloc(strlen(path) + 32);
    if (temporary == NULL) {
        snprintf(err, err_size, "cannot write %s '%s': out of memory", what, text_file_shown(path, shown));
        return -1;
    }
    sprintf(temporary, "%s.part-%ld", path, (long)getpid());
    if ((f = create_text(temporary, &why)) == NULL) {      /* named by the file it is for */
        snprintf(err, err_size, "cannot write %s '%s': %s", what, text_file_shown(path, shown), why);
        free(temporary);
        return -1;
    }
    status = write_text(f, context, err, err_size);
    if (status == 0 && (fflush(f) != 0 || fsync(fileno(f)) != 0)) {
        snprintf(err, err_size, "error writing %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
        status = -1;
    }
    if (fclose(f) != 0 && status == 0) {
        snprintf(err, err_size, "error writing %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
        status = -1;
    }
    if (status == 0 && rename(temporary, path) != 0) {
        snprintf(err, err_size, "cannot replace %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
        status = -1;
    }
    if (status != 0)
        remove(temporary);
    free(temporary);
    return status;
}

#else   /* plain C99: no path walking, no file types beyond what fopen and fseek tell */

char *text_file_read(const char *path, const char *what, size_t max_bytes, size_t *size, int *missing, char *err,
                     size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE], *text;
    FILE *f = fopen(path, "rb");
    long n;
    if (missing != NULL)
        *missing = f == NULL && is_missing(errno);
    if (f == NULL) {
        snprintf(err, err_size, "cannot open %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        snprintf(err, err_size, "cannot read %s '%s': it is not a regular file", what, text_file_shown(path, shown));
        fclose(f);
        return NULL;
    }
    if ((unsigned long)n > (unsigned long)max_bytes) {
        snprintf(err, err_size, "cannot read %s '%s': it is larger than %lu bytes", what,
                 text_file_shown(path, shown), (unsigned long)max_bytes);
        fclose(f);
        return NULL;
    }
    text = (char *)malloc((size_t)n + 1);
    if (text == NULL || fread(text, 1, (size_t)n, f) != (size_t)n) {
        snprintf(err, err_size, "cannot read %s '%s': %s", what, text_file_shown(path, shown),
                 text == NULL ? "out of memory" : strerror(errno));
        free(text);
        fclose(f);
        return NULL;
    }
    fclose(f);
    text[n] = '\0';
    *size = (size_t)n;
    return text;
}

FILE *text_file_create(const char *path, const char *what, char *err, size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE];
    FILE *f = fopen(path, "w");
    if (f == NULL)
        snprintf(err, err_size, "cannot write %s '%s': %s", what, text_file_shown(path, shown), strerror(errno));
    return f;
}

int text_file_replace(const char *path, const char *what, int (*write_text)(FILE *f, void *context, char *err, size_t err_size),
                      void *context, char *err, size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE], *temporary = (char *)malloc(strlen(path) + 16);
    FILE *f;
    int status;
    if (temporary == NULL) {
        snprintf(err, err_size, "cannot write %s '%s': out of memory", what, text_file_shown(path, shown));
        return -1;
    }
    sprintf(temporary, "%s.part", path);
    if ((f = text_file_create(temporary, what, err, err_size)) == NULL) {
        free(temporary);
        return -1;
    }
    status = write_text(f, context, err, err_size);
    if (fclose(f) != 0 && status == 0) {
        snprintf(err, err_size, "error writing %s '%s'", what, text_file_shown(path, shown));
        status = -1;
    }
    /* C99's rename need not replace an existing file (Windows' does not): the old one goes first */
    if (status == 0 && rename(temporary, path) != 0 && (remove(path) != 0 || rename(temporary, path) != 0)) {
        snprintf(err, err_size, "cannot replace %s '%s'", what, text_file_shown(path, shown));
        status = -1;
    }
    if (status != 0)
        remove(temporary);
    free(temporary);
    return status;
}

#endif

/* ---------------------------------------------------------------- the text files' line syntax */

int text_refuse_nul(const char *text, size_t size, const char *what, const char *path, char *err, size_t err_size)
{
    if (memchr(text, '\0', size) == NULL)
        return 0;
    snprintf(err, err_size, "%s '%s' is not text (it contains a NUL byte)", what, path);
    return -1;
}

/* Splits text into lines in place, each ended by LF or CRLF (or the end of the text); returns the
 * next line or NULL. *lone_cr: the line holds a CR that ends no line (CR-only line ends). */
char *text_next_line(char **cursor, int *lone_cr)
{
    char *line = *cursor, *nl;
    size_t len;
    if (*line == '\0')
        return NULL;
    nl = strchr(line, '\n');
    if (nl != NULL) {
        *nl = '\0';
        *cursor = nl + 1;
    } else {
        *cursor = line + strlen(line);
    }
    len = strlen(line);
    if (nl != NULL && len > 0 && line[len - 1] == '\r')
        line[--len] = '\0';
    *lone_cr = memchr(line, '\r', len) != NULL;
    return line;
}

char *text_trim(char *s)
{
    char *end;
    while (*s == ' ' || *s == '\t')
        s++;
    end = s + strlen(s);
    while (end > s && (end[-1] == ' ' || end[-1] == '\t'))
        *--end = '\0';
    return s;
}

int text_is_skipped(const char *line)
{
    while (*line == ' ' || *line == '\t')
        line++;
    return *line == '\0' || *line == '#';
}
