// A fresh directory under the build tree, removed when the test ends, unless the environment
// sets TWINPICK_KEEP_TEST_TMP (to look at what a failing test wrote).
#pragma once

#include <filesystem>
#include <fstream>
#include <string>

namespace twinpick::testing {

class TempDir {
 public:
  explicit TempDir(const std::string& tag);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  // leaves the directory in place when the test ends (a failing test's evidence)
  void keep() { keep_ = true; }
  std::string str() const { return path_.string(); }

 private:
  std::filesystem::path path_;
  bool keep_ = false;
};

// Absolute path of a file in the source tree, e.g. source_path("scenarios/default.yaml").
std::string source_path(const std::string& relative);

// Writes `text` to the file `name` in `dir`; returns its path.
inline std::string write_file(const TempDir& dir, const std::string& name,
                              const std::string& text) {
  const std::string path = (dir.path() / name).string();
  std::ofstream(path) << text;
  return path;
}

}  // namespace twinpick::testing
