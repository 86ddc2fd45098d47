// The layering of DESIGN.md holds in the sources, not only in the CMake target graph:
// perception/ and control/ never include MuJoCo or GL, sim/ and hardware/ never include each
// other, nothing includes upward.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include "tests/support/source_lines.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;

struct Rule {
  std::string folder;                  // relative to the source root
  std::vector<std::string> forbidden;  // include prefixes
  std::string exempt;                  // a subfolder the rule does not cover ("" none)
};

std::vector<std::string> violations(const Rule& rule, const fs::path& source_root) {
  std::vector<std::string> out;
  const std::regex include_re(R"(^\s*#\s*include\s*[<"]([^>"]+)[>"])");
  twinpick::testing::for_each_source_line(
      source_root / rule.folder, {".h", ".cc"}, [&](const fs::path& file, int n, const std::string& line) {
        const std::string rel = fs::relative(file, source_root).string();
        if (!rule.exempt.empty() && rel.rfind(rule.exempt, 0) == 0) return;
        std::smatch m;
        if (!std::regex_search(line, m, include_re)) return;
        for (const auto& f : rule.forbidden)
          if (m[1].str().rfind(f, 0) == 0) out.push_back(rel + ":" + std::to_string(n) + ": " + line);
      });
  return out;
}

TEST_CASE("no source includes across the layers", "[layering]") {
  const std::vector<Rule> rules = {
      {"perception", {"mujoco/", "GL/", "EGL/", "sim/", "hardware/", "control/", "apps/"}, ""},
      {"control",
       {"mujoco/", "GL/", "EGL/", "sim/", "hardware/", "apps/", "control/cell/"},
       "control/cell/"},
      {"control/cell", {"mujoco/", "GL/", "EGL/", "sim/", "hardware/", "apps/"}, ""},
      {"hardware", {"mujoco/", "GL/", "EGL/", "sim/", "apps/"}, ""},
      {"sim", {"hardware/", "apps/"}, ""},
  };
  for (const auto& rule : rules) {
    for (const auto& v : violations(rule, twinpick::testing::source_path(""))) FAIL_CHECK(v);
  }
}

TEST_CASE("the layering check finds a forbidden include", "[layering]") {
  // the check is only as good as its ability to fail: a fake tree with one bad include
  twinpick::testing::TempDir dir("layering");
  const fs::path f = dir.path() / "perception" / "bad.cc";
  fs::create_directories(f.parent_path());
  std::ofstream(f) << "// fine\n#include <vector>\n  #include <mujoco/mujoco.h>\n";
  const auto found = violations({"perception", {"mujoco/"}, ""}, dir.path());
  REQUIRE(found.size() == 1);
  CHECK(found[0] == "perception/bad.cc:3:   #include <mujoco/mujoco.h>");
}

}  // namespace
