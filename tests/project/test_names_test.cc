// Test names that ctest can carry: catch_discover_tests hands the names to CMake as a list, and
// a name with '[', ']' or ';' in it breaks that list. One such name ("... (-pi/2, pi/2]") once
// merged the 31 test cases after it into a single ctest test that matched no test case and
// passed with none run.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/source_lines.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;

// "file:line: name" for each TEST_CASE under `root` whose name ctest cannot carry
std::vector<std::string> bad_names(const fs::path& root) {
  std::vector<std::string> out;
  const std::regex test_re(R"(TEST_CASE\s*\(\s*"((?:[^"\\]|\\.)*)\")");
  twinpick::testing::for_each_source_line(root, {".cc"}, [&](const fs::path& file, int n, const std::string& line) {
    std::smatch m;
    if (!std::regex_search(line, m, test_re)) return;
    const std::string name = m[1].str();
    if (name.find_first_of("[];") != std::string::npos)
      out.push_back(fs::relative(file, root).string() + ":" + std::to_string(n) + ": " + name);
  });
  return out;
}

TEST_CASE("no test name holds a character that breaks ctest's list of tests", "[project]") {
  for (const auto& v : bad_names(twinpick::testing::source_path("tests"))) FAIL_CHECK(v);
}

TEST_CASE("the test-name check finds a bracket in a name", "[project]") {
  twinpick::testing::TempDir dir("test_names");
  std::ofstream(dir.path() / "a_test.cc") << "TEST_CASE(\"fine, (a, b)\", \"[x]\") {}\n"
                                          << "TEST_CASE(\"half-open (0, 1]\", \"[x]\") {}\n";
  const auto found = bad_names(dir.path());
  REQUIRE(found.size() == 1);
  CHECK(found[0] == "a_test.cc:2: half-open (0, 1]");
}

}  // namespace
