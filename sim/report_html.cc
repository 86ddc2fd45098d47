#include "sim/report_html.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "sim/render_job.h"

namespace twinpick::sim {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kSchema = "twinpick.episode/1";
constexpr const char* kDash = "\xe2\x80\x94";  // em dash: a value the report does not have

struct Swatch {
  const char* key;  // as in report.json
  const char* label;
  const char* colour;
};

// outcomes differ in hue and in lightness (green, amber, red, slate)
constexpr std::array<Swatch, 4> kOutcomes = {{{"sorted", "sorted", "#1a9850"},
                                              {"mis_sorted", "mis-sorted", "#e08214"},
                                              {"dropped", "dropped", "#d73027"},
                                              {"left", "left", "#7b8794"}}};
// event kinds in the order of one pick (docs/episode_report.md), then the exceptional ones
constexpr std::array<Swatch, 14> kKinds = {{{"perceive", "perceive", "#4e79a7"},
                                            {"plan", "plan", "#76b7b2"},
                                            {"approach", "approach", "#59a14f"},
                                            {"read_label", "read label", "#d4a800"},
                                            {"grasp", "grasp", "#f28e2b"},
                                            {"lift", "lift", "#b07aa1"},
                                            {"transfer", "transfer", "#9c755f"},
                                            {"release", "release", "#e377c2"},
                                            {"retreat", "retreat", "#8cd17d"},
                                            {"retry", "retry", "#e15759"},
                                            {"skip", "skip", "#79706e"},
                                            {"topple", "push over", "#ff9da7"},
                                            {"fault", "fault", "#b10026"},
                                            {"home", "home", "#a5acb5"}}};
// the cycle split (the perceive and plan colours of the timeline, motion orange)
constexpr Swatch kPerception = {"perception_s", "perception", "#4e79a7"};
constexpr Swatch kPlanning = {"planning_s", "planning", "#76b7b2"};
constexpr Swatch kMotion = {"motion_s", "motion", "#f28e2b"};
constexpr Swatch kOther = {"", "other", "#c3c8cf"};

const Swatch* find_swatch(const std::array<Swatch, 4>& list, const std::string& key) {
  for (const auto& s : list)
    if (key == s.key) return &s;
  return nullptr;
}

const Swatch* find_kind(const std::string& key) {
  for (const auto& s : kKinds)
    if (key == s.key) return &s;
  return nullptr;
}

// text for HTML (and XML): the five special characters as entities, control characters as U+FFFD
std::string esc(const std::string& s) {
  std::string out;
  out.reserve(s.size() + 16);
  for (const char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      case '\t':
      case '\n':
      case '\r':
        out += c;
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
          out += "\xef\xbf\xbd";
        } else {
          out += c;
        }
    }
  }
  return out;
}

// a relative path inside the report directory, or nothing (absolute, "..", or with a scheme)
bool inside_report_dir(const std::string& file) {
  if (file.empty() || file[0] == '/' || file[0] == '\\' || file.find(':') != std::string::npos)
    return false;
  for (const auto& part : fs::path(file))
    if (part == "..") return false;
  return true;
}

// a relative path as a URL: every byte but unreserved ones and '/' percent-encoded
std::string url(const std::string& file) {
  static const char* kHex = "0123456789ABCDEF";
  std::string out;
  for (const char c : file) {
    const auto u = static_cast<unsigned char>(c);
    if ((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' ||
        c == '.' || c == '_' || c == '~' || c == '/') {
      out += c;
    } else {
      out += '%';
      out += kHex[u >> 4];
      out += kHex[u & 15];
    }
  }
  return out;
}

// json access that never throws: a missing key or a wrong type reads as null / empty

const json& at(const json& j, const char* key) {
  static const json kNull;
  if (!j.is_object()) return kNull;
  const auto it = j.find(key);
  return it == j.end() ? kNull : *it;
}

const json& items(const json& j, const char* key) {
  static const json kEmpty = json::array();
  const json& a = at(j, key);
  return a.is_array() ? a : kEmpty;
}

std::optional<double> number(const json& j) {
  if (!j.is_number()) return std::nullopt;
  return j.get<double>();
}

std::string text(const json& j) {
  if (j.is_string()) return j.get<std::string>();
  if (j.is_null()) return "";
  return j.dump();
}

// number formatting: printf in the C locale, no "-0.0"

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  std::string s = buf;
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

// a coordinate in an SVG
std::string c1(double v) { return fixed(v, 1); }

// a value in a table (HTML): integers as written, other numbers with `digits` decimals
std::string show(const json& j, int digits, const std::string& unit = "") {
  if (j.is_null()) return kDash;
  if (j.is_number_integer()) return j.dump() + unit;
  if (j.is_number()) return fixed(j.get<double>(), digits) + unit;
  return esc(text(j));
}

std::string percent(const json& j) {
  const auto v = number(j);
  return v ? fixed(100.0 * *v, 1) + " %" : kDash;
}

// a limit or value of an expect check: four significant digits
std::string compact(const json& j) {
  if (j.is_null()) return kDash;
  if (j.is_number_integer()) return j.dump();
  if (!j.is_number()) return esc(text(j));
  const double v = j.get<double>();
  if (std::fabs(v) >= 1e4) return fixed(v, 0);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// plots

struct Ticks {
  double top = 1.0;  // the axis ends here (a multiple of step)
  double step = 1.0;
  int decimals = 0;
  std::vector<double> values;  // 0, step, ..., top
};

// 1-2-5 ticks from 0 to at least max_value, about `target` of them
Ticks nice_ticks(double max_value, int target) {
  Ticks t;
  const double hi = max_value > 0 && std::isfinite(max_value) ? max_value : 1.0;
  const double raw = hi / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / mag;
  t.step = (r <= 1.0 ? 1.0 : r <= 2.0 ? 2.0 : r <= 5.0 ? 5.0 : 10.0) * mag;
  const int n = std::max(1, static_cast<int>(std::ceil(hi / t.step - 1e-9)));
  t.top = n * t.step;
  t.decimals = std::max(0, static_cast<int>(-std::floor(std::log10(t.step) + 1e-9)));
  for (int k = 0; k <= n; ++k) t.values.push_back(k * t.step);
  return t;
}

// a plot's drawing area in viewBox units (all plots are 960 wide and scale with the page)
struct Frame {
  double width = 960.0, height = 300.0;
  double left = 68.0, right = 18.0, top = 14.0, bottom = 44.0;
  double x0() const { return left; }
  double x1() const { return width - right; }
  double y0() const { return top; }
  double y1() const { return height - bottom; }  // the baseline
};

std::string svg_open(const std::string& id, double width, double height, const std::string& label) {
  return "<svg id=\"" + id + "\" class=\"plot\" viewBox=\"0 0 " + c1(width) + " " + c1(height) +
         "\" role=\"img\" aria-label=\"" + esc(label) + "\">";
}

std::string line(double x0, double y0, double x1, double y1, const char* cls) {
  return "<line class=\"" + std::string(cls) + "\" x1=\"" + c1(x0) + "\" y1=\"" + c1(y0) +
         "\" x2=\"" + c1(x1) + "\" y2=\"" + c1(y1) + "\" />";
}

std::string svg_text(double x, double y, const char* anchor, const char* cls, const std::string& s,
                     const std::string& transform = "") {
  std::string out = "<text class=\"" + std::string(cls) + "\" x=\"" + c1(x) + "\" y=\"" + c1(y) +
                    "\" text-anchor=\"" + anchor + "\"";
  if (!transform.empty()) out += " transform=\"" + transform + "\"";
  return out + ">" + esc(s) + "</text>";
}

// the placeholder for a plot without data: still an <svg>, so the page keeps its shape
std::string no_data_svg(const std::string& id, const std::string& why) {
  return svg_open(id, 960, 72, "no data") +
         "<rect class=\"nodata-box\" x=\"1\" y=\"1\" width=\"958\" height=\"70\" rx=\"6\" />" +
         svg_text(480, 42, "middle", "nodata", "no data: " + why) + "</svg>\n";
}

std::string legend(const std::vector<const Swatch*>& swatches) {
  std::string out = "<div class=\"legend\">";
  for (const Swatch* s : swatches)
    out +=
        "<span><i style=\"background:" + std::string(s->colour) + "\"></i>" + s->label + "</span>";
  return out + "</div>\n";
}

// horizontal grid lines with their values at the left, the title up the left side
std::string y_axis(const Frame& f, const Ticks& t, const std::string& title) {
  std::string out;
  for (const double v : t.values) {
    const double y = f.y1() - v / t.top * (f.y1() - f.y0());
    out += line(f.x0(), y, f.x1(), y, v == 0.0 ? "axis" : "grid");
    out += svg_text(f.x0() - 7, y + 4, "end", "tick", fixed(v, t.decimals));
  }
  const double yc = (f.y0() + f.y1()) / 2;
  out += svg_text(0, 0, "middle", "axis-title", title, "translate(18," + c1(yc) + ") rotate(-90)");
  return out;
}

struct Segment {
  double value;
  const char* colour;
};

struct Bar {
  std::string label;              // under the bar
  std::string title;              // the tooltip
  std::vector<Segment> segments;  // stacked from the baseline
};

struct RefLine {
  double value;
  std::string label;
};

// stacked bars over a categorical x axis (one bar per parcel)
std::string bar_plot(const std::string& id, const std::vector<Bar>& bars,
                     const std::string& y_title, const std::string& x_title,
                     const std::vector<RefLine>& refs) {
  Frame f;
  f.right = 112.0;  // room for the reference lines' labels
  const std::size_t n = bars.size();
  const bool rotate = n > 16;
  f.bottom = rotate ? 78.0 : 48.0;
  f.height = 300.0 + f.bottom - 44.0;
  double hi = 0.0;
  for (const auto& b : bars) {
    double sum = 0.0;
    for (const auto& s : b.segments) sum += std::max(0.0, s.value);
    hi = std::max(hi, sum);
  }
  for (const auto& r : refs) hi = std::max(hi, r.value);
  const Ticks t = nice_ticks(hi * 1.05, 5);
  const double plot_h = f.y1() - f.y0();
  const double slot = (f.x1() - f.x0()) / static_cast<double>(n);
  const double bar_w = std::min(44.0, slot * 0.72);
  // label every k-th bar so that rotated labels keep 13 units apart
  const std::size_t every =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(13.0 / slot)));

  std::string out = svg_open(id, f.width, f.height, y_title + " per " + x_title);
  out += y_axis(f, t, y_title);
  for (std::size_t i = 0; i < n; ++i) {
    const Bar& b = bars[i];
    const double cx = f.x0() + slot * (static_cast<double>(i) + 0.5);
    out += "<g><title>" + esc(b.title) + "</title>";
    double base = 0.0;
    for (const auto& s : b.segments) {
      const double v = std::max(0.0, s.value);
      if (v <= 0.0) continue;
      const double y_top = f.y1() - (base + v) / t.top * plot_h;
      const double h = v / t.top * plot_h;
      out += "<rect x=\"" + c1(cx - bar_w / 2) + "\" y=\"" + c1(y_top) + "\" width=\"" + c1(bar_w) +
             "\" height=\"" + c1(std::max(h, 0.5)) + "\" fill=\"" + s.colour + "\" />";
      base += v;
    }
    out += "</g>";
    if (i % every != 0) continue;
    if (rotate) {
      out += svg_text(cx + 3, f.y1() + 12, "end", "tick", b.label,
                      "rotate(-45 " + c1(cx + 3) + " " + c1(f.y1() + 12) + ")");
    } else {
      out += svg_text(cx, f.y1() + 17, "middle", "tick", b.label);
    }
  }
  // reference lines, labelled right of the plot (labels pushed apart where lines are close)
  std::vector<std::pair<double, const RefLine*>> ys;
  for (const auto& r : refs) ys.push_back({f.y1() - r.value / t.top * plot_h, &r});
  std::sort(ys.begin(), ys.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double last = -1e9;
  for (const auto& [y, r] : ys) {
    out += line(f.x0(), y, f.x1(), y, "ref");
    const double y_label = std::max(y + 4, last + 13);
    out += svg_text(f.x1() + 6, y_label, "start", "ref-label", r->label);
    last = y_label;
  }
  out += svg_text((f.x0() + f.x1()) / 2, f.height - 8, "middle", "axis-title", x_title);
  return out + "</svg>\n";
}

struct Event {
  double t = 0.0, duration = 0.0;
  std::string kind, parcel, detail;
};

// a parcel's time in the episode: from its first event to the end of its last
struct Span {
  std::string parcel;
  double t0 = 0.0, t1 = 0.0;
};

// the episode as a Gantt chart, x = simulated time: a lane of parcels (coloured by outcome, the
// id inside), then one lane per event kind
std::string timeline_svg(const json& report) {
  std::vector<Event> events;
  for (const auto& e : items(report, "events")) {
    const auto t = number(at(e, "t"));
    if (!t) continue;
    Event ev;
    ev.t = *t;
    ev.duration = std::max(0.0, number(at(e, "duration")).value_or(0.0));
    ev.kind = text(at(e, "kind"));
    ev.parcel = text(at(e, "parcel"));
    ev.detail = text(at(e, "detail"));
    events.push_back(std::move(ev));
  }
  if (events.empty()) return no_data_svg("plot-timeline", "the report has no events");

  // lanes: the known kinds that occur in their order, then unknown ones as they first occur
  std::vector<std::string> lanes;
  for (const auto& k : kKinds)
    if (std::any_of(events.begin(), events.end(), [&](const Event& e) { return e.kind == k.key; }))
      lanes.push_back(k.key);
  for (const auto& e : events)
    if (std::find(lanes.begin(), lanes.end(), e.kind) == lanes.end()) lanes.push_back(e.kind);
  std::vector<Span> spans;  // in order of first event
  for (const auto& e : events) {
    if (e.parcel.empty()) continue;
    auto it = std::find_if(spans.begin(), spans.end(),
                           [&](const Span& s) { return s.parcel == e.parcel; });
    if (it == spans.end()) {
      spans.push_back({e.parcel, e.t, e.t + e.duration});
    } else {
      it->t0 = std::min(it->t0, e.t);
      it->t1 = std::max(it->t1, e.t + e.duration);
    }
  }

  double t_end = number(at(at(report, "summary"), "sim_time_s")).value_or(0.0);
  for (const auto& e : events) t_end = std::max(t_end, e.t + e.duration);
  const Ticks t = nice_ticks(t_end, 10);

  constexpr double kLane = 24.0;
  const double parcel_lane = spans.empty() ? 0.0 : kLane + 6.0;  // and a gap under it
  Frame f;
  f.left = 92.0;
  f.top = 8.0;
  f.bottom = 46.0;
  f.height = f.top + parcel_lane + kLane * static_cast<double>(lanes.size()) + f.bottom;
  auto x_of = [&](double v) { return f.x0() + v / t.top * (f.x1() - f.x0()); };
  auto lane_y = [&](std::size_t i) {
    return f.y0() + parcel_lane + kLane * static_cast<double>(i);
  };
  // the parcel's id inside a bar where it fits (DejaVu Sans 10 px: about 6.2 px a character)
  auto id_fits = [](const std::string& id, double w) {
    return !id.empty() && w >= 6.2 * static_cast<double>(id.size()) + 6;
  };

  std::string out = svg_open("plot-timeline", f.width, f.height, "episode timeline");
  for (std::size_t i = 0; i < lanes.size(); ++i) {
    const double y = lane_y(i);
    if (i % 2 == 0) {
      out += "<rect class=\"lane\" x=\"" + c1(f.x0()) + "\" y=\"" + c1(y) + "\" width=\"" +
             c1(f.x1() - f.x0()) + "\" height=\"" + c1(kLane) + "\" />";
    }
    const Swatch* s = find_kind(lanes[i]);
    out += svg_text(f.x0() - 8, y + kLane / 2 + 4, "end", "lane-label", s ? s->label : lanes[i]);
  }
  if (!spans.empty())
    out += svg_text(f.x0() - 8, f.y0() + kLane / 2 + 4, "end", "lane-label strong", "parcel");
  for (const double v : t.values) {
    const double x = x_of(v);
    out += line(x, f.y0(), x, f.y1(), v == 0.0 ? "axis" : "grid");
    out += svg_text(x, f.y1() + 16, "middle", "tick", fixed(v, t.decimals));
  }
  out += line(f.x0(), f.y1(), f.x1(), f.y1(), "axis");

  for (const auto& sp : spans) {
    std::string outcome;
    for (const auto& p : items(report, "parcels"))
      if (text(at(p, "id")) == sp.parcel) outcome = text(at(p, "outcome"));
    const Swatch* s = find_swatch(kOutcomes, outcome);
    const double x = x_of(sp.t0);
    const double w = std::max(1.5, x_of(sp.t1) - x - 1.0);  // a 1-unit gap to the next parcel
    const std::string title = sp.parcel + " (" +
                              (s                 ? s->label
                               : outcome.empty() ? "no outcome"
                                                 : outcome) +
                              "): " + fixed(sp.t0, 2) + " \xe2\x80\x93 " + fixed(sp.t1, 2) + " s";
    out += "<g><title>" + esc(title) + "</title><rect x=\"" + c1(x) + "\" y=\"" + c1(f.y0() + 2) +
           "\" width=\"" + c1(w) + "\" height=\"" + c1(kLane - 4) + "\" rx=\"3\" fill=\"" +
           (s ? s->colour : kOther.colour) + "\" />";
    if (id_fits(sp.parcel, w))
      out += svg_text(x + w / 2, f.y0() + kLane / 2 + 3.5, "middle", "in-bar", sp.parcel);
    out += "</g>";
  }
  for (const auto& e : events) {
    const auto lane =
        static_cast<std::size_t>(std::find(lanes.begin(), lanes.end(), e.kind) - lanes.begin());
    const Swatch* s = find_kind(e.kind);
    const std::string colour = s ? s->colour : kOther.colour;
    const double y = lane_y(lane);
    std::string title = (s ? std::string(s->label) : e.kind);
    if (!e.parcel.empty()) title += " " + e.parcel;
    title += ": t " + fixed(e.t, 2) + " s";
    if (e.duration > 0) title += ", " + fixed(e.duration, 2) + " s";
    if (!e.detail.empty()) title += " \xe2\x80\x94 " + e.detail;
    out += "<g><title>" + esc(title) + "</title>";
    const double x = x_of(e.t);
    if (e.duration > 0) {
      const double w = std::max(1.5, x_of(e.t + e.duration) - x);
      out += "<rect x=\"" + c1(x) + "\" y=\"" + c1(y + 4) + "\" width=\"" + c1(w) + "\" height=\"" +
             c1(kLane - 8) + "\" rx=\"2\" fill=\"" + colour + "\" />";
      if (id_fits(e.parcel, w))
        out += svg_text(x + w / 2, y + kLane / 2 + 3.5, "middle", "in-bar", e.parcel);
    } else {
      // an instant (a fault, a skip): a diamond
      const double yc = y + kLane / 2;
      out += "<path d=\"M" + c1(x) + " " + c1(yc - 7) + " L" + c1(x + 6) + " " + c1(yc) + " L" +
             c1(x) + " " + c1(yc + 7) + " L" + c1(x - 6) + " " + c1(yc) + " Z\" fill=\"" + colour +
             "\" stroke=\"#ffffff\" stroke-width=\"1\" />";
    }
    out += "</g>";
  }
  out +=
      svg_text((f.x0() + f.x1()) / 2, f.height - 8, "middle", "axis-title", "simulated time (s)");
  return out + "</svg>\n";
}

std::string cycle_section(const json& report) {
  const json& summary = at(report, "summary");
  std::vector<Bar> bars;
  bool other = false;
  const std::size_t total = items(report, "parcels").size();
  for (const auto& p : items(report, "parcels")) {
    const auto cycle = number(at(p, "cycle_s"));
    Bar b;
    b.label = text(at(p, "id"));
    double sum = 0.0;
    for (const Swatch* s : {&kPerception, &kPlanning, &kMotion}) {
      const auto v = number(at(p, s->key));
      if (v) b.segments.push_back({*v, s->colour});
      sum += v.value_or(0.0);
    }
    // what the split does not explain, so that the bar is as tall as the cycle
    if (cycle && *cycle > sum + 1e-3) {
      b.segments.push_back({*cycle - sum, kOther.colour});
      other = true;
    }
    if (b.segments.empty()) continue;
    auto secs = [&](const char* key) {
      const auto v = number(at(p, key));
      return v ? fixed(*v, 2) : std::string(kDash);
    };
    b.title = b.label + ": cycle " + secs("cycle_s") + " s = perception " + secs("perception_s") +
              " + planning " + secs("planning_s") + " + motion " + secs("motion_s") + " s";
    bars.push_back(std::move(b));
  }
  std::string out = "<section id=\"cycle\"><h2>Cycle time per parcel</h2>\n";
  if (bars.empty())
    return out + no_data_svg("plot-cycle", "no parcel has a cycle time") + "</section>\n";
  std::vector<const Swatch*> keys = {&kPerception, &kPlanning, &kMotion};
  if (other) keys.push_back(&kOther);
  out += legend(keys);
  std::vector<RefLine> refs;
  if (const auto m = number(at(summary, "cycle_mean_s")))
    refs.push_back({*m, "mean " + fixed(*m, 2) + " s"});
  if (const auto p = number(at(summary, "cycle_p95_s")))
    refs.push_back({*p, "p95 " + fixed(*p, 2) + " s"});
  out += bar_plot("plot-cycle", bars, "cycle time (s)", "parcel", refs);
  if (bars.size() < total) {
    out += "<p class=\"note\">" + std::to_string(bars.size()) + " of " + std::to_string(total) +
           " parcels have a cycle time.</p>\n";
  }
  return out + "</section>\n";
}

std::string centre_error_section(const json& report) {
  const json& summary = at(report, "summary");
  std::vector<Bar> bars;
  std::vector<const Swatch*> keys;
  const std::size_t total = items(report, "parcels").size();
  for (const auto& p : items(report, "parcels")) {
    const auto e = number(at(p, "centre_error_mm"));
    if (!e) continue;
    const std::string outcome = text(at(p, "outcome"));
    const Swatch* s = find_swatch(kOutcomes, outcome);
    const Swatch* key = s ? s : &kOther;
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) keys.push_back(key);
    Bar b;
    b.label = text(at(p, "id"));
    b.title = b.label + " (" + (s ? s->label : outcome) + "): " + fixed(*e, 2) + " mm";
    b.segments.push_back({*e, key->colour});
    bars.push_back(std::move(b));
  }
  std::string out = "<section id=\"centre-error\"><h2>Perception centre error per parcel</h2>\n";
  if (bars.empty()) {
    return out + no_data_svg("plot-centre-error", "no parcel has a centre error") + "</section>\n";
  }
  // the legend in the outcomes' own order
  std::sort(keys.begin(), keys.end(), [](const Swatch* a, const Swatch* b) {
    auto rank = [](const Swatch* s) {
      const Swatch* f = find_swatch(kOutcomes, s->key);
      return f ? f - kOutcomes.data() : static_cast<std::ptrdiff_t>(kOutcomes.size());
    };
    return rank(a) < rank(b);
  });
  out += legend(keys);
  std::vector<RefLine> refs;
  if (const auto m = number(at(summary, "centre_error_median_mm")))
    refs.push_back({*m, "median " + fixed(*m, 2) + " mm"});
  if (const auto p = number(at(summary, "centre_error_p95_mm")))
    refs.push_back({*p, "p95 " + fixed(*p, 2) + " mm"});
  out += bar_plot("plot-centre-error", bars, "centre error (mm)", "parcel", refs);
  if (bars.size() < total) {
    out += "<p class=\"note\">" + std::to_string(bars.size()) + " of " + std::to_string(total) +
           " parcels have a centre error (the others were not detected or not matched).</p>\n";
  }
  return out + "</section>\n";
}

std::string header_section(const json& report) {
  const json& scenario = at(report, "scenario");
  const json& result = at(report, "result");
  const json& passed = at(result, "passed");
  const char* badge = passed.is_boolean() ? (passed.get<bool>() ? "pass" : "fail") : "unknown";
  const char* word = passed.is_boolean() ? (passed.get<bool>() ? "PASSED" : "FAILED") : "UNKNOWN";
  std::string name = text(at(scenario, "name"));
  if (name.empty()) name = "(unnamed scenario)";

  std::string out =
      "<header>\n<div class=\"title\"><div><div class=\"kicker\">twinpick episode</div><h1>" +
      esc(name) + "</h1></div><span class=\"badge " + badge + "\">" + word +
      "</span></div>\n<dl class=\"meta\">";
  auto meta = [&](const char* key, const std::string& html) {
    out += "<div><dt>" + std::string(key) + "</dt><dd>" + html + "</dd></div>";
  };
  auto or_dash = [](const std::string& html) { return html.empty() ? std::string(kDash) : html; };
  auto code = [&](const std::string& s) {
    return s.empty() ? std::string(kDash) : "<code>" + esc(s) + "</code>";
  };
  meta("seed", show(at(scenario, "seed"), 0));
  meta("pipeline", or_dash(esc(text(at(scenario, "pipeline")))));
  meta("robot", or_dash(esc(text(at(scenario, "robot")))));
  meta("tool", or_dash(esc(text(at(scenario, "tool")))));
  meta("scenario file", code(text(at(scenario, "file"))));
  std::string fp = text(at(scenario, "fingerprint"));
  if (fp.size() > 12) fp = fp.substr(0, 12) + "\xe2\x80\xa6";
  meta("fingerprint", code(fp));
  out += "</dl>\n<div class=\"stop " + std::string(badge) + "\"><b>stop reason:</b> <code>" +
         esc(text(at(result, "stop_reason"))) + "</code>";
  const std::string message = text(at(result, "message"));
  if (!message.empty()) out += "<span class=\"message\">" + esc(message) + "</span>";
  out += "</div>\n";
  const std::string schema = text(at(report, "schema"));
  if (schema != kSchema) {
    out += "<div class=\"warning\">schema is <code>" + esc(schema.empty() ? "(none)" : schema) +
           "</code>, not <code>" + kSchema + "</code>: some values may be missing.</div>\n";
  }
  return out + "</header>\n";
}

// sorted / mis-sorted / dropped / left as one proportional strip
std::string outcome_strip(const json& summary) {
  struct Part {
    const Swatch* s;
    double n;
  };
  std::vector<Part> parts;
  double sum = 0.0;
  for (const auto& s : kOutcomes) {
    const double n = std::max(0.0, number(at(summary, s.key)).value_or(0.0));
    parts.push_back({&s, n});
    sum += n;
  }
  if (sum <= 0.0) return "";
  constexpr double kW = 960.0, kH = 30.0;
  std::string out =
      "<svg id=\"plot-outcomes\" class=\"strip\" viewBox=\"0 0 960 30\" role=\"img\" "
      "aria-label=\"outcomes\">";
  double x = 0.0;
  for (const auto& p : parts) {
    if (p.n <= 0.0) continue;
    const double w = p.n / sum * kW;
    const std::string label = fixed(p.n, 0) + " " + p.s->label;
    out += "<g><title>" + esc(label) + "</title><rect x=\"" + c1(x) + "\" y=\"0\" width=\"" +
           c1(w) + "\" height=\"" + c1(kH) + "\" fill=\"" + p.s->colour + "\" />";
    // the count and its word where they fit, else the count alone (bold 13 px: 8 units a character)
    const std::string count = fixed(p.n, 0);
    if (w >= 8.0 * static_cast<double>(label.size()) + 10) {
      out += svg_text(x + w / 2, 19.5, "middle", "in-strip", label);
    } else if (w >= 8.0 * static_cast<double>(count.size()) + 6) {
      out += svg_text(x + w / 2, 19.5, "middle", "in-strip", count);
    }
    out += "</g>";
    x += w;
  }
  return out + "</svg>\n";
}

std::string summary_section(const json& report) {
  const json& s = at(report, "summary");
  std::string out =
      "<section id=\"summary\"><h2>Summary</h2>\n" + outcome_strip(s) + "<div class=\"cards\">\n";
  auto group = [&](const char* title,
                   const std::vector<std::pair<std::string, std::string>>& rows) {
    out += "<table class=\"kv\"><caption>" + std::string(title) + "</caption>";
    for (const auto& [k, v] : rows) out += "<tr><th>" + k + "</th><td>" + v + "</td></tr>";
    out += "</table>\n";
  };
  const std::string total = show(at(s, "parcels_total"), 0);
  auto of_total = [&](const char* key) {
    return show(at(s, key), 0) + " <span class=\"dim\">of " + total + "</span>";
  };
  std::vector<std::pair<std::string, std::string>> parcel_rows = {
      {"sorted", of_total("sorted") + " <span class=\"dim\">(" + percent(at(s, "sorted_fraction")) + ")</span>"},
      {"mis-sorted", of_total("mis_sorted")},
      {"dropped", of_total("dropped")},
      {"left on table", of_total("left")},
      {"labels read", show(at(s, "labels_read"), 0) +
                          (at(s, "labels_wrong").is_number()
                               ? " <span class=\"dim\">(" + show(at(s, "labels_wrong"), 0) + " wrong)</span>"
                               : "")}};
  // parcels the scene's settle left off the table are not in the total
  if (number(at(s, "parcels_off_table")).value_or(0.0) > 0)
    parcel_rows.push_back({"off at start", show(at(s, "parcels_off_table"), 0) +
                                                             " <span class=\"dim\">(not counted)</span>"});
  group("Parcels", parcel_rows);
  group("Picks", {{"attempted", show(at(s, "picks_attempted"), 0)},
                  {"succeeded", show(at(s, "picks_succeeded"), 0)},
                  {"first-try success", percent(at(s, "first_try_success_rate"))},
                  {"overall success", percent(at(s, "pick_success_rate"))}});
  group("Cycle time", {{"mean", show(at(s, "cycle_mean_s"), 2, " s")},
                       {"p95", show(at(s, "cycle_p95_s"), 2, " s")},
                       {"perception mean", show(at(s, "cycle_perception_mean_s"), 2, " s")},
                       {"planning mean", show(at(s, "cycle_planning_mean_s"), 2, " s")},
                       {"motion mean", show(at(s, "cycle_motion_mean_s"), 2, " s")}});
  group("Throughput", {{"picks per hour", show(at(s, "picks_per_hour"), 0)},
                       {"simulated time", show(at(s, "sim_time_s"), 1, " s")},
                       {"wall time", show(at(s, "wall_time_s"), 1, " s")},
                       {"real-time factor", show(at(s, "real_time_factor"), 2, "\xc3\x97")}});
  group("Perception", {{"calls", show(at(s, "perception_calls"), 0)},
                       {"wall per call", show(at(s, "perception_wall_ms_mean"), 0, " ms")},
                       {"planning wall", show(at(s, "planning_wall_ms_mean"), 0, " ms")},
                       {"centre err. median", show(at(s, "centre_error_median_mm"), 2, " mm")},
                       {"centre err. p95", show(at(s, "centre_error_p95_mm"), 2, " mm")}});
  return out + "</div>\n</section>\n";
}

std::string pass_cell(const json& passed) {
  if (!passed.is_boolean()) return std::string("<td class=\"result\">") + kDash + "</td>";
  return passed.get<bool>() ? "<td class=\"result\"><span class=\"pill pass\">pass</span></td>"
                            : "<td class=\"result\"><span class=\"pill fail\">fail</span></td>";
}

std::string expect_section(const json& report) {
  std::string out = "<section id=\"expect\"><h2>Expect checks</h2>\n";
  const json& checks = items(report, "expect");
  if (checks.empty())
    return out + "<p class=\"note\">The scenario has no expect checks.</p>\n</section>\n";
  out +=
      "<table class=\"grid expect\"><thead><tr><th>check</th><th class=\"num\">limit</th>"
      "<th class=\"num\">value</th><th>result</th></tr></thead><tbody>\n";
  for (const auto& c : checks) {
    const json& passed = at(c, "passed");
    const char* cls = passed.is_boolean() ? (passed.get<bool>() ? "ok" : "bad") : "";
    out += "<tr class=\"" + std::string(cls) + "\"><td><code>" + esc(text(at(c, "name"))) +
           "</code></td><td class=\"num\">" + compact(at(c, "limit")) + "</td><td class=\"num\">" +
           compact(at(c, "value")) + "</td>" + pass_cell(passed) + "</tr>\n";
  }
  return out + "</tbody></table>\n</section>\n";
}

std::string timeline_section(const json& report) {
  std::string out = "<section id=\"timeline\"><h2>Episode timeline</h2>\n";
  out += timeline_svg(report);
  // the exceptional events in words: a tooltip does not print
  std::string rows;
  for (const auto& e : items(report, "events")) {
    const std::string kind = text(at(e, "kind"));
    if (kind != "retry" && kind != "skip" && kind != "topple" && kind != "fault") continue;
    rows += "<tr><td class=\"num\">" + show(at(e, "t"), 2, " s") +
            "</td><td><span class=\"kind\" style=\"background:" + find_kind(kind)->colour + "\">" +
            kind + "</span></td><td>" + esc(text(at(e, "parcel"))) + "</td><td>" +
            esc(text(at(e, "detail"))) + "</td></tr>\n";
  }
  if (!rows.empty()) {
    out +=
        "<table class=\"grid events\"><thead><tr><th "
        "class=\"num\">t</th><th>event</th><th>parcel</th>"
        "<th>detail</th></tr></thead><tbody>\n" +
        rows + "</tbody></table>\n";
  }
  return out + "</section>\n";
}

std::string parcels_section(const json& report) {
  std::string out = "<section id=\"parcels\"><h2>Parcels</h2>\n";
  const json& parcels = items(report, "parcels");
  if (parcels.empty())
    return out + "<p class=\"note\">The report has no parcels.</p>\n</section>\n";
  out +=
      "<table class=\"grid parcels\"><thead><tr><th>id</th><th class=\"num\">true bin</th>"
      "<th>outcome</th><th>place</th><th>reason</th><th class=\"num\">attempts</th><th>label</th>"
      "<th class=\"num\">chosen bin</th><th class=\"num\">cycle</th>"
      "<th class=\"num\">centre error</th></tr></thead><tbody>\n";
  for (const auto& p : parcels) {
    const std::string outcome = text(at(p, "outcome"));
    const Swatch* s = find_swatch(kOutcomes, outcome);
    const json& true_bin = at(p, "true_bin");
    const json& chosen = at(p, "chosen_bin");
    const bool wrong_bin = chosen.is_number() && true_bin.is_number() && chosen != true_bin;
    const json& label_json = at(p, "label");
    const std::string label =
        label_json.is_null() ? std::string(kDash) : "<code>" + esc(text(label_json)) + "</code>";
    out += "<tr><td><code>" + esc(text(at(p, "id"))) + "</code></td><td class=\"num\">" +
           show(true_bin, 0) +
           "</td><td><span class=\"pill\" style=\"background:" + (s ? s->colour : kOther.colour) +
           "\">" + esc(s ? s->label : outcome) + "</span></td><td>" +
           esc(text(at(p, "final_place"))) + "</td><td class=\"reason\">" +
           esc(text(at(p, "reason"))) + "</td><td class=\"num\">" + show(at(p, "attempts"), 0) +
           "</td><td>" + label + "</td><td class=\"num" + (wrong_bin ? " wrong" : "") + "\">" +
           show(chosen, 0) + "</td><td class=\"num\">" + show(at(p, "cycle_s"), 2, " s") +
           "</td><td class=\"num\">" + show(at(p, "centre_error_mm"), 2, " mm") + "</td></tr>\n";
  }
  return out + "</tbody></table>\n</section>\n";
}

std::optional<std::string> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return std::nullopt;
  return ss.str();
}

// one keyframe as an <img> with its bytes inline, or a placeholder that says why not
std::string keyframe_figure(const json& k, const std::string& report_dir) {
  const std::string file = text(at(k, "file"));
  std::string caption = text(at(k, "caption"));
  if (const auto t = number(at(k, "t")))
    caption += (caption.empty() ? "" : " \xc2\xb7 ") + std::string("t = ") + fixed(*t, 2) + " s";
  std::string body;
  if (!inside_report_dir(file)) {
    body = "<div class=\"missing\">not embedded: " + esc(file.empty() ? "(no file named)" : file) +
           " (not a path inside the report directory)</div>";
  } else if (const auto bytes = read_bytes(fs::path(report_dir) / file); !bytes) {
    body = "<div class=\"missing\">missing: " + esc(file) + "</div>";
  } else {
    const char* mime = nullptr;
    if (bytes->compare(0, 8, "\x89PNG\r\n\x1a\n") == 0) mime = "image/png";
    if (bytes->compare(0, 3, "\xff\xd8\xff") == 0) mime = "image/jpeg";
    if (!mime) {
      body = "<div class=\"missing\">not a PNG or JPEG image: " + esc(file) + "</div>";
    } else {
      body = "<img alt=\"" + esc(caption.empty() ? file : caption) + "\" src=\"data:" + mime +
             ";base64," + base64_encode(*bytes) + "\" />";
    }
  }
  return "<figure>" + body + "<figcaption>" + esc(caption) + "<span class=\"file\">" + esc(file) +
         "</span></figcaption></figure>\n";
}

std::string keyframes_section(const json& report, const std::string& report_dir) {
  std::string out = "<section id=\"keyframes\"><h2>Keyframes</h2>\n";
  const json& frames = items(report, "keyframes");
  if (frames.empty())
    return out + "<p class=\"note\">The report has no keyframes.</p>\n</section>\n";
  out += "<div class=\"frames\">\n";
  for (const auto& k : frames) out += keyframe_figure(k, report_dir);
  return out + "</div>\n</section>\n";
}

// a local file as a relative link, or its name alone where it is no path inside the report
// directory
std::string file_link(const std::string& file, const std::string& text_html) {
  if (!inside_report_dir(file)) return text_html;
  return "<a href=\"" + esc(url(file)) + "\">" + text_html + "</a>";
}

std::string footer_section(const json& report) {
  std::string out = "<footer>\n";
  const std::string video = text(at(report, "video"));
  if (!video.empty()) {
    out += "<p class=\"video\">Video: " + file_link(video, "<code>" + esc(video) + "</code>") +
           "</p>\n";
  }
  const json& files = items(report, "files");
  if (!files.empty()) {
    out += "<p>Files: ";
    bool first = true;
    for (const auto& f : files) {
      const std::string name = text(f);
      out += (first ? "" : ", ") + file_link(name, "<code>" + esc(name) + "</code>");
      first = false;
    }
    out += "</p>\n";
  }
  return out + "<p class=\"dim\">Written by twinpick from report.json (" + kSchema +
         "). Hover a bar for its values.</p>\n</footer>\n";
}

// system fonts only (nothing to fetch); viewBox units of the plots scale with the page
constexpr const char* kCss = R"css(
:root { --ink: #1f2933; --dim: #616e7c; --line: #d9dee4; --panel: #ffffff; --bg: #f3f5f7;
        --pass: #1a9850; --fail: #d73027; }
* { box-sizing: border-box; }
body { margin: 0; background: var(--bg); color: var(--ink);
       font: 14px/1.45 "DejaVu Sans", "Liberation Sans", "Helvetica Neue", Arial, sans-serif; }
main { max-width: 1200px; margin: 0 auto; padding: 20px 24px 32px; }
header, section, footer { background: var(--panel); border: 1px solid var(--line); border-radius: 8px;
                          padding: 16px 20px; margin-bottom: 16px; }
h1 { margin: 0; font-size: 24px; font-weight: 700; }
h2 { margin: 0 0 12px; font-size: 16px; font-weight: 700; }
code { font-family: "DejaVu Sans Mono", "Liberation Mono", monospace; font-size: 12.5px; }
.kicker { color: var(--dim); font-size: 12px; text-transform: uppercase; letter-spacing: .08em; }
.title { display: flex; justify-content: space-between; align-items: center; gap: 16px; }
.badge { font-weight: 700; font-size: 15px; letter-spacing: .06em; color: #fff; padding: 6px 14px;
         border-radius: 6px; background: #7b8794; }
.badge.pass { background: var(--pass); } .badge.fail { background: var(--fail); }
dl.meta { display: flex; flex-wrap: wrap; gap: 6px 28px; margin: 12px 0 10px; }
dl.meta div { display: flex; gap: 6px; align-items: baseline; }
dl.meta dt { color: var(--dim); } dl.meta dd { margin: 0; font-weight: 600; }
.stop { padding: 8px 12px; border-radius: 6px; background: #eef1f4; border-left: 4px solid #7b8794; }
.stop.pass { background: #eaf6ee; border-left-color: var(--pass); }
.stop.fail { background: #fcebea; border-left-color: var(--fail); }
.stop .message { margin-left: 14px; }
.warning { margin-top: 10px; padding: 8px 12px; border-radius: 6px; background: #fff4e0; }
.dim, .note { color: var(--dim); } .note { margin: 8px 0 0; font-size: 13px; }
svg.strip { display: block; width: 100%; height: auto; border-radius: 4px; margin-bottom: 14px; }
.cards { display: grid; grid-template-columns: repeat(auto-fit, minmax(196px, 1fr)); gap: 12px 22px;
         align-items: start; }
table { border-collapse: collapse; }
table.kv { width: 100%; font-size: 13px; }
table.kv caption { text-align: left; font-weight: 700; font-size: 12px; color: var(--dim);
                   text-transform: uppercase; letter-spacing: .06em; padding-bottom: 4px;
                   border-bottom: 2px solid var(--line); }
table.kv th { text-align: left; font-weight: 400; color: var(--dim); padding: 3px 8px 3px 0;
              white-space: nowrap; }
table.kv td { text-align: right; padding: 3px 0; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.kv tr + tr th, table.kv tr + tr td { border-top: 1px solid #eef1f4; }
table.grid { width: 100%; font-size: 13px; }
table.grid th { text-align: left; color: var(--dim); font-weight: 600; padding: 6px 8px;
                border-bottom: 2px solid var(--line); white-space: nowrap; }
table.grid td { padding: 5px 8px; border-bottom: 1px solid #eef1f4; vertical-align: top; }
table.grid .num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.grid tr.bad td { background: #fcebea; }
table.grid td.reason { color: var(--dim); max-width: 260px; }
table.grid td.wrong { color: var(--fail); font-weight: 700; }
table.events { margin-top: 12px; }
table.expect, table.events { width: auto; min-width: 640px; }
table.expect td, table.expect th, table.events td, table.events th { padding-right: 28px; }
.pill, .kind { display: inline-block; color: #fff; font-size: 12px; font-weight: 600; padding: 1px 8px;
               border-radius: 10px; white-space: nowrap; }
.pill.pass { background: var(--pass); } .pill.fail { background: var(--fail); }
.legend { display: flex; flex-wrap: wrap; gap: 4px 18px; font-size: 13px; margin-bottom: 6px; }
.legend i { display: inline-block; width: 12px; height: 12px; border-radius: 2px; margin-right: 6px;
            vertical-align: -1px; }
svg.plot { display: block; width: 100%; height: auto; }
svg text { font-family: "DejaVu Sans", "Liberation Sans", Arial, sans-serif; fill: var(--ink); }
svg .tick { font-size: 11px; fill: #52606d; }
svg .lane-label { font-size: 12px; }
svg .strong { font-weight: 700; }
svg .axis-title { font-size: 12px; font-weight: 600; fill: #3e4c59; }
svg .in-bar { font-size: 10px; fill: #fff; }
svg .in-strip { font-size: 13px; font-weight: 700; fill: #fff; }
svg .ref-label { font-size: 11px; fill: #3e4c59; }
svg .nodata { font-size: 15px; fill: var(--dim); }
svg .nodata-box { fill: #f7f8fa; stroke: var(--line); stroke-dasharray: 4 3; }
svg line.grid { stroke: #e4e7eb; stroke-width: 1; }
svg line.axis { stroke: #7b8794; stroke-width: 1; }
svg line.ref { stroke: #3e4c59; stroke-width: 1.2; stroke-dasharray: 6 4; }
svg rect.lane { fill: #f5f7f9; }
.frames { display: grid; grid-template-columns: repeat(auto-fill, minmax(340px, 1fr)); gap: 14px; }
figure { margin: 0; border: 1px solid var(--line); border-radius: 6px; overflow: hidden; background: #fafbfc; }
figure img { display: block; width: 100%; height: auto; background: #000; }
figcaption { padding: 6px 10px; font-size: 13px; }
figcaption .file { display: block; color: var(--dim); font-size: 11.5px;
                   font-family: "DejaVu Sans Mono", "Liberation Mono", monospace; }
.missing { display: flex; align-items: center; justify-content: center; aspect-ratio: 4 / 3; padding: 12px;
           color: var(--fail); font-weight: 600; text-align: center; word-break: break-all;
           background: repeating-linear-gradient(45deg, #fdf1f0, #fdf1f0 10px, #fae3e1 10px, #fae3e1 20px); }
footer p { margin: 4px 0; }
a { color: #1f5fa8; }
)css";

}  // namespace

std::string base64_encode(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = static_cast<unsigned char>(bytes[i]) << 16 |
                       static_cast<unsigned char>(bytes[i + 1]) << 8 |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[v >> 18 & 63];
    out += kAlphabet[v >> 12 & 63];
    out += kAlphabet[v >> 6 & 63];
    out += kAlphabet[v & 63];
  }
  const std::size_t rest = bytes.size() - i;
  if (rest > 0) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (rest == 2) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[v >> 18 & 63];
    out += kAlphabet[v >> 12 & 63];
    out += rest == 2 ? kAlphabet[v >> 6 & 63] : '=';
    out += '=';
  }
  return out;
}

std::string render_report_html(const std::string& report_json_text, const std::string& report_dir) {
  json report;
  try {
    report = json::parse(report_json_text);
  } catch (const json::exception& e) {
    throw std::runtime_error(std::string("report is not JSON (") + e.what() + ")");
  }
  if (!report.is_object()) throw std::runtime_error("report is not a JSON object");

  const json& scenario = at(report, "scenario");
  const json& passed = at(at(report, "result"), "passed");
  std::string title = "twinpick episode: " + text(at(scenario, "name"));
  if (at(scenario, "seed").is_number()) title += " (seed " + at(scenario, "seed").dump() + ")";
  if (passed.is_boolean())
    title += passed.get<bool>() ? " \xe2\x80\x94 PASSED" : " \xe2\x80\x94 FAILED";

  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\" />\n"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\" />\n<title>" +
      esc(title) + "</title>\n<style>" + kCss + "</style>\n</head>\n<body>\n<main>\n";
  html += header_section(report);
  html += summary_section(report);
  html += expect_section(report);
  html += timeline_section(report);
  html += cycle_section(report);
  html += centre_error_section(report);
  html += parcels_section(report);
  html += keyframes_section(report, report_dir);
  html += footer_section(report);
  return html + "</main>\n</body>\n</html>\n";
}

void write_report_html(const std::string& report_dir) {
  const fs::path in = fs::path(report_dir) / "report.json";
  const auto text = read_bytes(in);
  if (!text) throw std::runtime_error(in.string() + ": cannot read");
  std::string html;
  try {
    html = render_report_html(*text, report_dir);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(in.string() + ": " + e.what());
  }
  write_file_atomic((fs::path(report_dir) / "report.html").string(), html);
}

}  // namespace twinpick::sim
