// report.html: self-contained (keyframes inline, no URL), user text escaped, one SVG per plot,
// well-formed, and the same bytes for the same report.
#include "sim/report_html.h"

#include <tinyxml2.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "tests/support/temp_dir.h"

namespace twinpick::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kHostile = "<script>alert(1)</script>&\"";
constexpr const char* kHostileEscaped = "&lt;script&gt;alert(1)&lt;/script&gt;&amp;&quot;";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string base64_decode(const std::string& text) {
  static const std::string kAlphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  unsigned v = 0;
  int bits = 0;
  for (const char c : text) {
    if (c == '=') break;
    const auto k = kAlphabet.find(c);
    if (k == std::string::npos) return "(not base64)";
    v = v << 6 | static_cast<unsigned>(k);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>(v >> bits & 0xff);
    }
  }
  return out;
}

std::size_t count(const std::string& haystack, const std::string& needle) {
  std::size_t n = 0;
  for (auto at = haystack.find(needle); at != std::string::npos; at = haystack.find(needle, at + 1))
    ++n;
  return n;
}

// an episode of 12 parcels with every outcome, every event kind and user text that is HTML
json synthetic_report() {
  const char* outcomes[] = {"sorted", "sorted", "mis_sorted", "sorted", "dropped", "left",
                            "sorted", "sorted", "mis_sorted", "sorted", "sorted",  "left"};
  json parcels = json::array();
  json events = json::array();
  double t = 0.0;
  events.push_back(
      {{"t", t}, {"duration", 1.2}, {"kind", "home"}, {"parcel", ""}, {"detail", "to home"}});
  t += 1.2;
  for (int i = 0; i < 12; ++i) {
    char id[16];
    std::snprintf(id, sizeof id, "P%04d", i + 1);
    const std::string outcome = outcomes[i];
    const int true_bin = i % 3 + 1;
    const bool left = outcome == "left";
    json p = {{"id", id},
              {"index", i},
              {"true_bin", true_bin},
              {"outcome", outcome},
              {"final_place", "bin " + std::to_string(true_bin)},
              {"reason", ""},
              {"attempts", 1},
              {"label", "BIN:" + std::to_string(true_bin) + ";ID:" + id},
              {"chosen_bin", true_bin},
              {"cycle_s", nullptr},
              {"perception_s", nullptr},
              {"planning_s", nullptr},
              {"motion_s", nullptr},
              {"centre_error_mm", 0.4 + 0.3 * (i % 5)},
              {"t_picked", nullptr},
              {"t_released", nullptr}};
    if (outcome == "mis_sorted") {
      p["chosen_bin"] = true_bin % 3 + 1;
      p["final_place"] = "bin " + std::to_string(true_bin % 3 + 1);
    }
    if (outcome == "dropped") {
      p["final_place"] = "floor";
      p["reason"] = "seal broke in transfer (peel moment)";
      p["attempts"] = 2;
    }
    if (i == 2) p["label"] = kHostile;
    if (left) {
      p["final_place"] = "table";
      p["reason"] = i == 5 ? std::string("unreachable: ") + kHostile : std::string("not detected");
      p["attempts"] = i == 5 ? 1 : 0;
      p["label"] = nullptr;
      p["chosen_bin"] = nullptr;
      p["centre_error_mm"] = nullptr;
      if (i == 5) {
        events.push_back({{"t", t},
                          {"duration", 0.3},
                          {"kind", "perceive"},
                          {"parcel", id},
                          {"detail", "stereo_quad"}});
        events.push_back({{"t", t + 0.3},
                          {"duration", 0.0},
                          {"kind", "skip"},
                          {"parcel", id},
                          {"detail", kHostile}});
        t += 0.3;
      }
      parcels.push_back(p);
      continue;
    }
    const double perception = 0.2 + 0.02 * (i % 4), planning = 0.04 + 0.01 * (i % 3);
    const double motion = 2.6 + 0.15 * (i % 6) + (outcome == "dropped" ? 1.5 : 0.0);
    p["perception_s"] = perception;
    p["planning_s"] = planning;
    p["motion_s"] = motion;
    p["cycle_s"] = perception + planning + motion;
    const double start = t;
    auto add = [&](const char* kind, double d, const std::string& detail = "") {
      events.push_back(
          {{"t", t}, {"duration", d}, {"kind", kind}, {"parcel", id}, {"detail", detail}});
      t += d;
    };
    add("perceive", perception, "stereo_quad: " + std::to_string(12 - i) + " parcels");
    add("plan", planning);
    const double step = motion / 7.0;
    add("approach", step);
    add("read_label", step * 0.5, i == 2 ? kHostile : "BIN:" + std::to_string(true_bin));
    add("grasp", step * 0.5);
    if (outcome == "dropped") {
      add("retry", 0.0, "no seal");
      add("grasp", step * 0.5);
      t += step * 0.5;
    }
    add("lift", step);
    add("transfer", step * 1.5);
    add("release", step * 0.5);
    add("retreat", step * 1.5);
    p["t_picked"] = start + perception + planning + step * 2;
    p["t_released"] = t - step * 1.5;
    parcels.push_back(p);
  }
  events.push_back({{"t", t},
                    {"duration", 0.0},
                    {"kind", "fault"},
                    {"parcel", ""},
                    {"detail", "joint 3 following error"}});
  events.push_back({{"t", t}, {"duration", 1.1}, {"kind", "home"}, {"parcel", ""}, {"detail", ""}});
  t += 1.1;

  json report = {
      {"schema", "twinpick.episode/1"},
      {"scenario",
       {{"name", "default <mixed>"},
        {"seed", 7},
        {"file", "scenarios/default.yaml"},
        {"fingerprint", "9f3a2b41c07d5e66"},
        {"pipeline", "stereo_quad"},
        {"robot", "ur5e"},
        {"tool", "suction"}}},
      {"result",
       {{"passed", false},
        {"stop_reason", "driver_fault"},
        {"message", std::string("joint 3 following error ") + kHostile}}},
      {"summary",
       {{"parcels_total", 12},
        {"sorted", 7},
        {"mis_sorted", 2},
        {"dropped", 1},
        {"left", 2},
        {"sorted_fraction", 7.0 / 12.0},
        {"picks_attempted", 11},
        {"picks_succeeded", 10},
        {"first_try_success_rate", 0.9},
        {"pick_success_rate", 0.909},
        {"cycle_mean_s", 3.31},
        {"cycle_p95_s", 4.6},
        {"cycle_perception_mean_s", 0.23},
        {"cycle_planning_mean_s", 0.05},
        {"cycle_motion_mean_s", 3.03},
        {"picks_per_hour", 1087.6},
        {"sim_time_s", t},
        {"wall_time_s", 14.2},
        {"real_time_factor", t / 14.2},
        {"perception_calls", 11},
        {"perception_wall_ms_mean", 310.4},
        {"planning_wall_ms_mean", 12.1},
        {"centre_error_median_mm", 1.0},
        {"centre_error_p95_mm", 1.6},
        {"labels_read", 9},
        {"labels_wrong", 1}}},
      {"parcels", parcels},
      {"events", events},
      {"expect",
       {{{"name", "min_sorted_fraction"},
         {"limit", 0.95},
         {"value", 7.0 / 12.0},
         {"passed", false}},
        {{"name", "max_dropped"}, {"limit", 1}, {"value", 1}, {"passed", true}},
        {{"name", "max_cycle_p95_s"}, {"limit", 5.0}, {"value", 4.6}, {"passed", true}}}},
      {"keyframes",
       {{{"file", "keyframes/000_start_top.png"}, {"t", 0.0}, {"caption", "start: top camera"}},
        {{"file", "keyframes/001_missing.png"}, {"t", 6.5}, {"caption", kHostile}}}},
      {"video", "overview.mp4"},
      {"files", {"scenario.resolved.yaml", "report.json", "junit.xml", "report.html"}}};
  return report;
}

// writes the report and its one keyframe into `dir`; returns the keyframe's bytes
std::string write_synthetic(const fs::path& dir) {
  fs::create_directories(dir / "keyframes");
  cv::Mat img(240, 320, CV_8UC3, cv::Scalar(60, 50, 40));
  cv::rectangle(img, {40, 60}, {140, 160}, cv::Scalar(60, 140, 200), -1);
  cv::rectangle(img, {180, 90}, {280, 200}, cv::Scalar(90, 180, 120), -1);
  cv::putText(img, "top", {10, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(255, 255, 255), 2);
  const std::string png = (dir / "keyframes/000_start_top.png").string();
  REQUIRE(cv::imwrite(png, img));
  std::ofstream(dir / "report.json") << synthetic_report().dump(2) << "\n";
  return slurp(png);
}

json empty_report() {
  return {{"schema", "twinpick.episode/1"},
          {"scenario",
           {{"name", "empty"},
            {"seed", 1},
            {"file", ""},
            {"fingerprint", ""},
            {"pipeline", "qr"},
            {"robot", "so101"},
            {"tool", "gripper"}}},
          {"result", {{"passed", true}, {"stop_reason", "nothing_detected"}, {"message", ""}}},
          {"summary",
           {{"parcels_total", 0},
            {"sorted", 0},
            {"mis_sorted", 0},
            {"dropped", 0},
            {"left", 0},
            {"cycle_mean_s", nullptr},
            {"centre_error_median_mm", nullptr}}},
          {"parcels", json::array()},
          {"events", json::array()},
          {"expect", json::array()},
          {"keyframes", json::array()},
          {"video", ""},
          {"files", json::array()}};
}

// every element of the page, depth first
void visit(const tinyxml2::XMLElement* e,
           const std::function<void(const tinyxml2::XMLElement&)>& f) {
  for (; e; e = e->NextSiblingElement()) {
    f(*e);
    visit(e->FirstChildElement(), f);
  }
}

TEST_CASE("base64_encode gives RFC 4648's test vectors", "[report_html]") {
  CHECK(base64_encode("") == "");
  CHECK(base64_encode("f") == "Zg==");
  CHECK(base64_encode("fo") == "Zm8=");
  CHECK(base64_encode("foo") == "Zm9v");
  CHECK(base64_encode("foob") == "Zm9vYg==");
  CHECK(base64_encode("fooba") == "Zm9vYmE=");
  CHECK(base64_encode("foobar") == "Zm9vYmFy");
  std::string all;
  for (int i = 0; i < 256; ++i) all += static_cast<char>(i);
  CHECK(base64_decode(base64_encode(all)) == all);
}

TEST_CASE("the page embeds its keyframe, names no URL and marks a missing keyframe",
          "[report_html]") {
  testing::TempDir dir("report_html_embed");
  const std::string png = write_synthetic(dir.path());
  const std::string html = render_report_html(slurp(dir.path() / "report.json"), dir.str());

  const std::string prefix = "src=\"data:image/png;base64,";
  REQUIRE(count(html, prefix) == 1);
  const auto begin = html.find(prefix) + prefix.size();
  const auto end = html.find('"', begin);
  REQUIRE(end != std::string::npos);
  CHECK(base64_decode(html.substr(begin, end - begin)) == png);

  CHECK(html.find("http://") == std::string::npos);
  CHECK(html.find("https://") == std::string::npos);
  CHECK(html.find("src=\"/") == std::string::npos);
  CHECK(html.find("href=\"/") == std::string::npos);
  CHECK(html.find("missing: keyframes/001_missing.png") != std::string::npos);
  CHECK(html.find("href=\"overview.mp4\"") != std::string::npos);

  // every src is inline data, every href a relative path
  tinyxml2::XMLDocument doc;
  REQUIRE(doc.Parse(html.c_str(), html.size()) == tinyxml2::XML_SUCCESS);
  int links = 0;
  visit(doc.RootElement(), [&](const tinyxml2::XMLElement& e) {
    if (const char* src = e.Attribute("src")) CHECK(std::string(src).rfind("data:image/", 0) == 0);
    if (const char* href = e.Attribute("href")) {
      ++links;
      INFO(href);
      CHECK(std::string(href).find(':') == std::string::npos);
    }
  });
  CHECK(links == 5);  // the video and four files
}

TEST_CASE("user text on the page is escaped", "[report_html]") {
  testing::TempDir dir("report_html_escape");
  write_synthetic(dir.path());
  const std::string html = render_report_html(slurp(dir.path() / "report.json"), dir.str());
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("alert(1)</") == std::string::npos);
  // the label, the skip's detail (in the timeline's tooltip and its table), a reason, the
  // message, the missing keyframe's caption and a read_label detail
  CHECK(count(html, kHostileEscaped) >= 7);
  CHECK(html.find("default &lt;mixed&gt;") != std::string::npos);
}

TEST_CASE("the page has an svg per plot, tooltips with parcel ids and is well-formed",
          "[report_html]") {
  testing::TempDir dir("report_html_svg");
  write_synthetic(dir.path());
  const json report = synthetic_report();
  const std::string html = render_report_html(report.dump(), dir.str());

  tinyxml2::XMLDocument doc;
  REQUIRE(doc.Parse(html.c_str(), html.size()) == tinyxml2::XML_SUCCESS);
  std::map<std::string, const tinyxml2::XMLElement*> svgs;
  visit(doc.RootElement(), [&](const tinyxml2::XMLElement& e) {
    if (std::string(e.Name()) == "svg") svgs[e.Attribute("id") ? e.Attribute("id") : ""] = &e;
  });
  REQUIRE(svgs.size() == 4);
  for (const char* id : {"plot-outcomes", "plot-timeline", "plot-cycle", "plot-centre-error"}) {
    INFO(id);
    CHECK(svgs.count(id) == 1);
  }
  // one tooltip per event and per parcel span (11 parcels have events), one names P0003's grasp
  int titles = 0;
  bool grasp_p0003 = false;
  visit(svgs["plot-timeline"]->FirstChildElement(), [&](const tinyxml2::XMLElement& e) {
    if (std::string(e.Name()) != "title") return;
    ++titles;
    if (std::string(e.GetText()).rfind("grasp P0003: t ", 0) == 0) grasp_p0003 = true;
  });
  CHECK(titles == static_cast<int>(report["events"].size()) + 11);
  CHECK(grasp_p0003);
  CHECK(html.find("simulated time (s)") != std::string::npos);
  CHECK(html.find("cycle time (s)") != std::string::npos);
  CHECK(html.find("centre error (mm)") != std::string::npos);
  // a bar per parcel with a cycle time, a bar per parcel with a centre error (the two left have
  // neither)
  int cycle_bars = 0, error_bars = 0;
  visit(svgs["plot-cycle"]->FirstChildElement(),
        [&](const tinyxml2::XMLElement& e) { cycle_bars += std::string(e.Name()) == "g"; });
  visit(svgs["plot-centre-error"]->FirstChildElement(),
        [&](const tinyxml2::XMLElement& e) { error_bars += std::string(e.Name()) == "g"; });
  CHECK(cycle_bars == 10);
  CHECK(error_bars == 10);
  CHECK(html.find("FAILED") != std::string::npos);
  CHECK(html.find("driver_fault") != std::string::npos);
}

TEST_CASE("an empty report renders with no-data notes, and a bare object does not throw",
          "[report_html]") {
  const std::string html = render_report_html(empty_report().dump(), "/nonexistent");
  CHECK(count(html, "no data: ") == 3);
  CHECK(count(html, "<svg") == 3);
  CHECK(html.find("PASSED") != std::string::npos);
  CHECK(html.find("The report has no parcels.") != std::string::npos);
  tinyxml2::XMLDocument doc;
  CHECK(doc.Parse(html.c_str(), html.size()) == tinyxml2::XML_SUCCESS);

  const std::string bare = render_report_html("{}", "/nonexistent");
  CHECK(bare.find("UNKNOWN") != std::string::npos);
  CHECK(bare.find("not <code>twinpick.episode/1</code>") != std::string::npos);
  CHECK_THROWS_AS(render_report_html("{\"schema\": ", "."), std::runtime_error);
  CHECK_THROWS_AS(render_report_html("[1, 2]", "."), std::runtime_error);
}

TEST_CASE("a keyframe path outside the report directory is not read", "[report_html]") {
  testing::TempDir dir("report_html_outside");
  write_synthetic(dir.path() / "run");
  json report = empty_report();
  const std::string absolute = (dir.path() / "run/keyframes/000_start_top.png").string();
  report["keyframes"] = {{{"file", "../run/keyframes/000_start_top.png"}, {"caption", "up"}},
                         {{"file", absolute}, {"caption", "absolute"}}};
  report["video"] = "javascript:alert(1)";
  const std::string html = render_report_html(report.dump(), (dir.path() / "run").string());
  CHECK(html.find("data:image") == std::string::npos);
  CHECK(count(html, "not embedded: ") == 2);
  CHECK(html.find("href=\"javascript") == std::string::npos);
}

TEST_CASE("same report, same bytes, and write_report_html writes report.html next to it",
          "[report_html]") {
  testing::TempDir dir("report_html_write");
  write_synthetic(dir.path());
  const std::string text = slurp(dir.path() / "report.json");
  const std::string a = render_report_html(text, dir.str());
  CHECK(a == render_report_html(text, dir.str()));
  write_report_html(dir.str());
  CHECK(slurp(dir.path() / "report.html") == a);
  write_report_html(dir.str());
  CHECK(slurp(dir.path() / "report.html") == a);

  testing::TempDir none("report_html_none");
  CHECK_THROWS_WITH(write_report_html(none.str()), Catch::Contains("report.json: cannot read"));
  testing::write_file(none, "report.json", "not json");
  CHECK_THROWS_WITH(write_report_html(none.str()),
                    Catch::Contains("report.json: report is not JSON"));
}

TEST_CASE("a sample page stays in the build tree for scripts/check-report-html", "[report_html]") {
  // <build>/test_out/report_html/report.html: the synthetic episode, to look at in a browser
  const fs::path dir = fs::path(TWINPICK_BINARY_DIR) / "test_out" / "report_html";
  fs::remove_all(dir);
  write_synthetic(dir);
  write_report_html(dir.string());
  CHECK(fs::file_size(dir / "report.html") > 10000);
}

}  // namespace
}  // namespace twinpick::sim
