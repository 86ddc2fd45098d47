// Process-wide heap settings for a process that handles camera frames.
#pragma once

namespace twinpick::sim {

// Keeps the heap that one frame's temporaries freed mapped for the next frame: blocks up to 32 MiB
// come from the heap (not a fresh mmap each), and up to 256 MiB may lie free at its top before it
// is given back to the kernel. glibc's own thresholds adapt to the largest block the process freed
// before; without these settings a pipeline's temporaries (tens of MB per 1280x720 frame set)
// were faulted in again on every frame in `twinpick perceive` and not in the benchmark, which
// ran `stereo_quad` in 59 ms and `depth_clusters` in 150 against 111 and 254 (which frees
// trimmed the heap was not traced; these settings remove the faults).
// Call once, first thing in main(). Returns false where the C library has no such settings or
// refuses them (a sanitizer's allocator), and then changes nothing.
bool keep_freed_frames_mapped();

}  // namespace twinpick::sim
