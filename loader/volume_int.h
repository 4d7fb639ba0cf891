/* loader/volume_int: private to the volume readers. volume.c dispatches to
 * the format readers declared here (volume_nrrd.c, volume_nifti.c,
 * volume_meta.c); they and
 * the dispatcher share the io helpers of volume_io.c, which use none of them. */
#ifndef RTP_LOADER_VOLUME_INT_H
#define RTP_LOADER_VOLUME_INT_H

#include <stdbool.h>
#include <stdint.h>

#include "loader/loader.h"

/* ---- the readers (one file each), called by rtp_volume_read ------------ */

/* Each fills out (already zeroed, source set, spacing 1 and slope 1) and
 * returns 0 or an RTP_E* code with diag; rtp_volume_read frees out after a
 * failure. */
int rtp_volume_read_nrrd(const char *path, const struct rtp_volume_read_opts *o,
                         struct rtp_volume *out, struct rtp_diag *diag);
int rtp_volume_read_nifti(const char *path, const struct rtp_volume_read_opts *o,
                          struct rtp_volume *out, struct rtp_diag *diag);
int rtp_volume_read_meta(const char *path, const struct rtp_volume_read_opts *o,
                         struct rtp_volume *out, struct rtp_diag *diag);
/* DICOM through GDCM (volume_dicom.cpp, C++): path is a folder or one file
 * of it. Only the programs that link build/loader/volume_dicom.o (and GDCM)
 * have it; elsewhere the symbol is weak and NULL (volume.c says so). */
int rtp_volume_read_dicom(const char *path, const struct rtp_volume_read_opts *o,
                          struct rtp_volume *out, struct rtp_diag *diag);
/* Whether path looks like DICOM: "DICM" at byte 128. */
bool rtp_volume_is_dicom(const char *path);

/* ---- io helpers (volume_io.c) ------------------------------------------ */

/* Opens path read-only for a reader without ever blocking: stat first (a
 * FIFO, device, directory or socket is refused by kind, never opened),
 * then open(O_NONBLOCK) and fstat again (the same regular file). who names
 * the file that referred to path in messages (NULL: path is the input).
 * Returns 0 with *fd (the caller closes it) and *size, or RTP_EIO naming
 * the file and the reason ("permission denied", "is a FIFO"). fd may be
 * NULL: the file is checked and closed. */
int rtp_volume_open(const char *path, const char *who, int *fd, uint64_t *size,
                    struct rtp_diag *diag);

/* Maps [offset, offset+nbytes) of path read-only into out (map_, data). */
int rtp_volume_map(const char *path, uint64_t offset, uint64_t nbytes, struct rtp_volume *out,
                   struct rtp_diag *diag);
/* The same on an open descriptor (not closed); path names it. */
int rtp_volume_map_fd(int fd, const char *path, uint64_t offset, uint64_t nbytes,
                      struct rtp_volume *out, struct rtp_diag *diag);
/* Inflates a gzip stream starting at byte file_offset of the file (fd, or
 * name opened when fd < 0; fd is not closed): skips offset decompressed
 * bytes, then reads exactly nbytes into a new buffer (out->heap_, data).
 * A stream that ends early or is corrupt is RTP_EFORMAT; nothing after
 * nbytes is read. */
int rtp_volume_inflate(const char *name, int fd, uint64_t file_offset, uint64_t offset,
                       uint64_t nbytes, const struct rtp_volume_read_opts *o,
                       struct rtp_volume *out, struct rtp_diag *diag);
/* Deflate's best ratio: a gzip file of n bytes inflates to at most this. */
uint64_t rtp_volume_gzip_cap(uint64_t n);

#endif
