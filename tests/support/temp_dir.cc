#include "tests/support/temp_dir.h"

#include <unistd.h>

#include <atomic>
#include <cstdlib>

namespace twinpick::testing {

TempDir::TempDir(const std::string& tag) {
  static std::atomic<int> counter{0};
  path_ = std::filesystem::path(TWINPICK_BINARY_DIR) / "test_tmp" /
          (tag + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  if (keep_ || std::getenv("TWINPICK_KEEP_TEST_TMP") != nullptr) return;
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string source_path(const std::string& relative) {
  return (std::filesystem::path(TWINPICK_SOURCE_DIR) / relative).string();
}

}  // namespace twinpick::testing
