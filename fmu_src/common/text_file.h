/* text_file.h: whole text files by path, for the FMUs' resources and reference files (plain C99,
 * with POSIX where there is POSIX).
 *
 * - Any length of path: where a path is longer than the system takes at once (PATH_MAX), it is
 *   opened one directory at a time (POSIX). An FMU's resources may sit deep in a tool's folders.
 * - Only regular files: a FIFO would block the open (and the FMU's caller) until a writer comes,
 *   a directory or a device is no text file. They are opened without blocking and refused by name.
 * - Messages name what the file is for, the path (shortened in the middle when very long, so
 *   that the reason after it still fits a message) and the reason.
 */
#ifndef COMMON_TEXT_FILE_H
#define COMMON_TEXT_FILE_H

#include <stddef.h>
#include <stdio.h>

#ifdef FMI2_FUNCTION_PREFIX      /* one copy per FMU when FMUs are linked statically */
#define TEXT_FILE_PASTE_(a, b) a##b
#define TEXT_FILE_PASTE(a, b) TEXT_FILE_PASTE_(a, b)
#define text_file_read TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_file_read)
#define text_file_create TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_file_create)
#define text_file_shown TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_file_shown)
#define text_file_replace TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_file_replace)
#define text_next_line TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_next_line)
#define text_trim TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_trim)
#define text_is_skipped TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_is_skipped)
#define text_refuse_nul TEXT_FILE_PASTE(FMI2_FUNCTION_PREFIX, text_refuse_nul)
#endif

/* Reads the regular file at path, at most max_bytes, into a NUL-terminated buffer the caller frees
 * (*size: its length). NULL with a message in err ("cannot open <what> '<path>': <reason>", ...);
 * *missing (if not NULL) is 1 when there is no such file, else 0. */
char *text_file_read(const char *path, const char *what, size_t max_bytes, size_t *size, int *missing, char *err,
                     size_t err_size);

/* Opens path for writing text, created or emptied; NULL with a message in err (also for a path
 * that exists and is not a regular file). */
FILE *text_file_create(const char *path, const char *what, char *err, size_t err_size);

/* Replaces the file at path with what write_text(f, context) writes (it returns 0, or -1 with a message
 * in err), whole or not at all: the text goes to a temporary file beside path, flushed to disk and
 * renamed over it once complete, so that an interrupted or failed write leaves the old file as it
 * was and no temporary behind. A path that exists and is not a regular file is refused. A path
 * longer than the system renames at once (PATH_MAX) is written in place. Returns 0 or -1. */
int text_file_replace(const char *path, const char *what, int (*write_text)(FILE *f, void *context, char *err, size_t err_size),
                      void *context, char *err, size_t err_size);

/* path for messages, into out (TEXT_FILE_SHOWN_SIZE bytes): as it is, or its start and end. */
#define TEXT_FILE_SHOWN_SIZE 241
const char *text_file_shown(const char *path, char *out);


/* The line syntax the project's text files share (the reference, the threshold profile, the
 * packaged start values). */

/* 0 if text (size bytes) holds no NUL byte; else -1 with "<what> '<path>' is not text (it contains a
 * NUL byte)" in err. A NUL would end a line early, where the line functions below stop. */
int text_refuse_nul(const char *text, size_t size, const char *what, const char *path, char *err, size_t err_size);

/* Splits text into lines in place, each ended by LF or CRLF (or the end of the text); returns the
 * next line or NULL. *lone_cr: the line holds a CR that ends no line (CR-only line ends). */
char *text_next_line(char **cursor, int *lone_cr);

/* s without its leading and trailing blanks (spaces, tabs), cut in place. */
char *text_trim(char *s);

/* 1 for a line that holds nothing but blanks, or a comment (its first non-blank is '#'). */
int text_is_skipped(const char *line);

#endif
