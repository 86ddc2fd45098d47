#include "sim/allocator.h"

#include <cstdlib>  // (defines __GLIBC__ where it is glibc)

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace twinpick::sim {

bool keep_freed_frames_mapped() {
#if defined(__GLIBC__)
  // (mallopt returns 1 on success; a sanitizer's interceptor returns 0 and ignores the call)
  constexpr int kMmapThreshold = 32 << 20;   // bytes: the most glibc's adaptive threshold reaches
  constexpr int kTrimThreshold = 256 << 20;  // bytes
  return mallopt(M_MMAP_THRESHOLD, kMmapThreshold) == 1 && mallopt(M_TRIM_THRESHOLD, kTrimThreshold) == 1;
#else
  return false;
#endif
}

}  // namespace twinpick::sim
