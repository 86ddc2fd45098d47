// sim::keep_freed_frames_mapped: a frame's worth of freed temporaries is still mapped when the
// next frame allocates them again, counted in page faults (not in time). Sanitizer builds bring
// their own allocator, which ignores the settings: there the call must say so.
#include <sys/resource.h>

#include <array>
#include <catch2/catch.hpp>
#include <cstring>
#include <memory>

#include "sim/allocator.h"

#if defined(__SANITIZE_ADDRESS__)
#define TWINPICK_OWN_ALLOCATOR 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define TWINPICK_OWN_ALLOCATOR 0
#endif
#endif
#ifndef TWINPICK_OWN_ALLOCATOR
#define TWINPICK_OWN_ALLOCATOR 1
#endif

namespace twinpick::sim {
namespace {

long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

// allocates and writes what a frame set's temporaries take (12 images of 8 MiB, 96 MiB: more
// than glibc's own thresholds keep), frees it, and returns the page faults it took
long one_frame() {
  constexpr std::size_t kImage = 8u << 20;
  std::array<std::unique_ptr<char[]>, 12> images;
  const long before = minor_faults();
  for (auto& image : images) {
    image.reset(new char[kImage]);
    std::memset(image.get(), 1, kImage);
  }
  return minor_faults() - before;
}

TEST_CASE("allocator: the next frame reuses the pages the last one freed", "[allocator]") {
  const bool applied = keep_freed_frames_mapped();
#if TWINPICK_OWN_ALLOCATOR && defined(__GLIBC__)
  REQUIRE(applied);
  one_frame();  // (faults them in, unless an earlier test in this process left them free)
  const long second = one_frame();
  const long third = one_frame();
  // 96 MiB is 24576 pages of 4 KiB: without the settings each frame faults them all in again
  CHECK(second < 500);
  CHECK(third < 500);
#else
  CHECK_FALSE(applied);
#endif
}

}  // namespace
}  // namespace twinpick::sim
