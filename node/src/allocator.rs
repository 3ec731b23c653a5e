//! Memory that stays flat over hours (issue 22). glibc's malloc serves blocks above a threshold
//! with their own mmap and returns them on free, but it raises that threshold to the size of
//! every such block freed, up to 32 MB: after the first 640×480 frame (921,600 bytes) every
//! frame buffer of the DDS reader, the decoded message and the debug image comes from the heaps
//! of several threads' arenas instead, where freed frames fragment them and the resident size
//! creeps up. Fixing the threshold keeps frame-sized buffers on mmap. Measured with the soak
//! bench (two nodes, 4 minutes at 30 Hz, `docs/benchmarks.md`): +12 % RSS from warm-up to the
//! end with glibc's default, +0.5 to +1.8 % with the threshold fixed. No allocator crate is
//! needed for this: it is one documented `mallopt` call.

/// Blocks from this size on get their own mapping (glibc's initial threshold, kept fixed).
const MMAP_THRESHOLD_BYTES: i32 = 256 * 1024;

/// Keeps frame-sized allocations out of the heap arenas (glibc); a no-op elsewhere. Call once,
/// first thing in `main`. `GLIBC_TUNABLES=glibc.malloc.mmap_threshold=...` set by the user wins.
pub fn keep_frames_on_mmap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if !std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("mmap_threshold")) {
        // SAFETY: mallopt only changes the allocator's parameters; it is called before any
        // other thread exists.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES);
        }
    }
}
