// Walks the source files under a folder line by line, for the tests that check the sources
// themselves (tests/project/).
#pragma once

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

namespace twinpick::testing {

// Calls `line(path, n, text)` for every line (n from 1) of every regular file under `root`
// whose extension is one of `extensions` (".cc", ".h"), in directory order.
inline void for_each_source_line(
    const std::filesystem::path& root, const std::vector<std::string>& extensions,
    const std::function<void(const std::filesystem::path&, int, const std::string&)>& line) {
  if (!std::filesystem::exists(root)) return;
  for (const auto& e : std::filesystem::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const std::string ext = e.path().extension().string();
    bool wanted = false;
    for (const auto& x : extensions) wanted = wanted || ext == x;
    if (!wanted) continue;
    std::ifstream in(e.path());
    std::string text;
    int n = 0;
    while (std::getline(in, text)) line(e.path(), ++n, text);
  }
}

}  // namespace twinpick::testing
