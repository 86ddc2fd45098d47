// Sweeps: scenario overrides, plans, the episode pool, rows, merging (see sim/sweep.h).
//
// Overrides work on a small tree of their own rather than on YAML::Node: every node records
// whether it came from the file (with its line) or from a --set, quoted scalars stay quoted (a
// quoted "3" is a string, which the scenario reader refuses as a number), and the text written
// back records where each of its lines came from, so that parse_scenario's messages can point
// at the file's own line or at the --set that caused them.
#include "sim/sweep.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "sim/render_job.h"
#include "sim/scenario.h"
#include "sim/stopwatch.h"

namespace twinpick::sim {

namespace fs = std::filesystem;

namespace {

using OrderedJson = nlohmann::ordered_json;

constexpr const char* kSweepSchema = "twinpick.sweep/1";
constexpr const char* kEpisodeSchema = "twinpick.episode/1";
constexpr std::size_t kMaxEpisodes = 1000000;
constexpr int kMaxDepth = 64;
constexpr std::size_t kMaxMessage = 2000;  // characters of a row's message
// the file name parse_scenario gets for overridden text; its messages are rewritten
constexpr const char* kOverrideFile = "<overrides>";
constexpr const char* kDefaultFile = "<default>";

// ---- text ----------------------------------------------------------------------------------

std::string join(const std::vector<std::string>& parts, const std::string& separator) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) out += (i ? separator : "") + parts[i];
  return out;
}

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t");
  return s.substr(first, last - first + 1);
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  if (from.empty()) return s;
  for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

// one line: carriage returns dropped, line breaks as " | ", at most kMaxMessage characters
std::string one_line(const std::string& s) {
  std::string out;
  for (const char c : s) {
    if (c == '\r') continue;
    if (c == '\n') {
      out += " | ";
    } else {
      out += c;
    }
  }
  if (out.size() > kMaxMessage) out = out.substr(0, kMaxMessage - 3) + "...";
  return out;
}

// shortest text that reads back to the same double, always with a '.' or an exponent
std::string format_double(double x) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), x);
  std::string text(buf, result.ptr);
  if (text.find_first_of(".eEn") == std::string::npos) text += ".0";
  return text;
}

std::string read_text(const fs::path& path, bool* ok) {
  std::ifstream in(path, std::ios::binary);
  *ok = static_cast<bool>(in);
  std::ostringstream text;
  if (*ok) text << in.rdbuf();
  return text.str();
}


// ---- keys ----------------------------------------------------------------------------------

// one step of a key: a mapping key or a list index
struct KeyPart {
  std::string name;
  std::size_t index = 0;
  bool is_index = false;
};

bool is_name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
}

// "cameras[1].noise_sigma" -> {cameras, [1], noise_sigma}; false if it is not such a key
bool parse_key(const std::string& key, std::vector<KeyPart>* parts) {
  parts->clear();
  std::size_t i = 0;
  while (i < key.size()) {
    if (key[i] == '[') {
      if (parts->empty()) return false;
      const std::size_t close = key.find(']', i);
      if (close == std::string::npos || close == i + 1 || close - i > 8) return false;
      KeyPart p;
      p.is_index = true;
      for (std::size_t j = i + 1; j < close; ++j) {
        if (key[j] < '0' || key[j] > '9') return false;
        p.index = p.index * 10 + static_cast<std::size_t>(key[j] - '0');
      }
      parts->push_back(p);
      i = close + 1;
      if (i < key.size() && key[i] != '.' && key[i] != '[') return false;
      if (i < key.size() && key[i] == '.' && ++i == key.size()) return false;
    } else {
      const std::size_t begin = i;
      while (i < key.size() && is_name_char(key[i])) ++i;
      if (i == begin) return false;
      parts->push_back({key.substr(begin, i - begin), 0, false});
      if (i < key.size() && key[i] == '.') {
        ++i;
        if (i == key.size()) return false;
      } else if (i < key.size() && key[i] != '[') {
        return false;
      }
    }
  }
  return !parts->empty();
}

std::string key_text(const std::vector<KeyPart>& parts) {
  std::string out;
  for (const KeyPart& p : parts) {
    if (p.is_index) {
      out += "[" + std::to_string(p.index) + "]";
    } else {
      out += (out.empty() ? "" : ".") + p.name;
    }
  }
  return out;
}

// ---- a YAML tree that remembers where each node came from ----------------------------------

struct Tree {
  enum class Kind { kNull, kScalar, kSequence, kMap };
  Kind kind = Kind::kNull;
  std::string scalar;
  bool quoted = false;      // a quoted (or block) scalar: a string, never a number or a bool
  std::string tag;          // an explicit tag other than the non-specific ones; "" none
  std::vector<Tree> items;  // sequence
  std::vector<std::pair<Tree, Tree>> entries;  // mapping: key, value
  int line = 0;                                // 1-based line in the file; 0 = not from the file
  int origin = -1;  // index of the override that made this node; -1 = the file
};

Tree to_tree(const YAML::Node& node, int origin, int depth) {
  if (depth > kMaxDepth) throw std::runtime_error("nested more than 64 levels deep");
  Tree t;
  t.origin = origin;
  if (origin < 0 && !node.Mark().is_null()) t.line = node.Mark().line + 1;
  const std::string& tag = node.Tag();
  if (!tag.empty() && tag != "?" && tag != "!") t.tag = tag;
  switch (node.Type()) {
    case YAML::NodeType::Scalar:
      t.kind = Tree::Kind::kScalar;
      t.scalar = node.Scalar();
      t.quoted = tag == "!";
      break;
    case YAML::NodeType::Sequence:
      t.kind = Tree::Kind::kSequence;
      for (const YAML::Node& item : node) t.items.push_back(to_tree(item, origin, depth + 1));
      break;
    case YAML::NodeType::Map:
      t.kind = Tree::Kind::kMap;
      for (auto it = node.begin(); it != node.end(); ++it)
        t.entries.emplace_back(to_tree(it->first, origin, depth + 1),
                               to_tree(it->second, origin, depth + 1));
      break;
    default:
      break;
  }
  return t;
}

void set_origin(Tree& t, int origin) {
  t.origin = origin;
  t.line = 0;
  for (Tree& item : t.items) set_origin(item, origin);
  for (auto& [key, value] : t.entries) {
    set_origin(key, origin);
    set_origin(value, origin);
  }
}

Tree* find_entry(Tree& map, const std::string& key) {
  for (auto& [k, v] : map.entries)
    if (k.kind == Tree::Kind::kScalar && k.scalar == key) return &v;
  return nullptr;
}

const Tree* find_entry(const Tree& map, const std::string& key) {
  for (const auto& [k, v] : map.entries)
    if (k.kind == Tree::Kind::kScalar && k.scalar == key) return &v;
  return nullptr;
}

std::string describe(const Tree& t) {
  switch (t.kind) {
    case Tree::Kind::kNull:
      return "empty";
    case Tree::Kind::kSequence:
      return "a list";
    case Tree::Kind::kMap:
      return "a mapping";
    case Tree::Kind::kScalar:
      break;
  }
  return "the value '" + t.scalar + "'";
}

// The built-in defaults as a tree: the lists a file leaves out are copied from here.
const Tree& defaults_tree() {
  static const Tree tree = to_tree(YAML::Load(to_yaml(default_scenario())), -1, 0);
  return tree;
}

// Sets `parts` of `root` to `value`; returns what is wrong ("" if nothing).
std::string set_path(Tree& root, const std::vector<KeyPart>& parts, Tree value, int origin) {
  Tree* cur = &root;
  const Tree* def = &defaults_tree();
  std::string path;
  for (const KeyPart& p : parts) {
    if (!p.is_index) {
      if (cur->kind == Tree::Kind::kNull) {
        cur->kind = Tree::Kind::kMap;
        cur->origin = origin;
      }
      if (cur->kind != Tree::Kind::kMap) {
        return (path.empty() ? "the scenario" : path) + " is " + describe(*cur) + ", not a mapping";
      }
      def = def && def->kind == Tree::Kind::kMap ? find_entry(*def, p.name) : nullptr;
      Tree* child = find_entry(*cur, p.name);
      if (!child) {
        Tree key;
        key.kind = Tree::Kind::kScalar;
        key.scalar = p.name;
        key.origin = origin;
        Tree empty;
        empty.origin = origin;
        cur->entries.emplace_back(std::move(key), std::move(empty));
        child = &cur->entries.back().second;
      }
      path += (path.empty() ? "" : ".") + p.name;
      cur = child;
    } else {
      // a list the file leaves out (created just now): the defaults it stands for
      if (cur->kind == Tree::Kind::kNull && cur->origin == origin) {
        if (def && def->kind == Tree::Kind::kSequence) {
          *cur = *def;
          set_origin(*cur, origin);
        } else {
          cur->kind = Tree::Kind::kSequence;
        }
      }
      if (cur->kind != Tree::Kind::kSequence) {
        return path + " is " + describe(*cur) + ", not a list";
      }
      const std::size_t n = cur->items.size();
      if (p.index >= n) {
        if (n == 0) return path + " has no entries";
        return path + " has " + std::to_string(n) + (n == 1 ? " entry (" : " entries (") + path +
               "[0]" + (n == 1 ? "" : " to " + path + "[" + std::to_string(n - 1) + "]") + ")";
      }
      def = def && def->kind == Tree::Kind::kSequence && p.index < def->items.size()
                ? &def->items[p.index]
                : nullptr;
      path += "[" + std::to_string(p.index) + "]";
      cur = &cur->items[p.index];
    }
  }
  *cur = std::move(value);
  return "";
}

// Writes a tree as block YAML, recording for each line the override it came from (-1: the
// file) and its line in the file.
class Emitter {
 public:
  std::string text;
  std::vector<int> origins;     // per line (0-based)
  std::vector<int> file_lines;  // per line; 0 = unknown

  void document(const Tree& root) {
    if (nested(root)) {
      block(root, 0);
    } else if (root.kind != Tree::Kind::kNull) {
      text += inline_text(root);
      end_line(root.origin, root.line);
    }
  }

 private:
  static bool nested(const Tree& t) {
    return (t.kind == Tree::Kind::kMap && !t.entries.empty()) ||
           (t.kind == Tree::Kind::kSequence && !t.items.empty());
  }

  static std::string inline_text(const Tree& t) {
    switch (t.kind) {
      case Tree::Kind::kNull:
        return "~";
      case Tree::Kind::kMap:
        return "{}";
      case Tree::Kind::kSequence:
        return "[]";
      case Tree::Kind::kScalar:
        break;
    }
    // a plain scalar read from YAML is a valid plain scalar in block context, except one that
    // spans lines
    const bool plain = !t.quoted && t.scalar.find('\n') == std::string::npos;
    return plain ? t.scalar : yaml_quote(t.scalar);
  }

  void end_line(int origin, int file_line) {
    text += "\n";
    origins.push_back(origin);
    file_lines.push_back(file_line);
  }

  // after "key:" or "-": the value inline, or a nested block on the lines below
  void value(const Tree& v, int indent, int origin, int file_line) {
    if (!v.tag.empty()) text += " !<" + v.tag + ">";
    if (!nested(v)) text += " " + inline_text(v);
    end_line(origin, file_line);
    if (nested(v)) block(v, indent + 2);
  }

  void block(const Tree& t, int indent) {
    const std::string pad(static_cast<std::size_t>(indent), ' ');
    if (t.kind == Tree::Kind::kMap) {
      for (const auto& [k, v] : t.entries) {
        text += pad + inline_text(k) + ":";
        value(v, indent, v.origin >= 0 ? v.origin : k.origin, k.line > 0 ? k.line : v.line);
      }
    } else {
      for (const Tree& item : t.items) {
        text += pad + "-";
        value(item, indent, item.origin, item.line);
      }
    }
  }
};

// An override: one key set to one value.
struct Override {
  std::string key;  // canonical
  std::vector<KeyPart> parts;
  std::string value;   // YAML text
  std::string label;   // how messages name it: "--set key=value"
  bool listed = true;  // named in "(with ...)" after a problem elsewhere (not the seed of --seeds)
};

// parse_scenario's messages about the overridden text, pointed back at the file or the override
std::vector<std::string> remap_problems(const ScenarioError& error, const Emitter& emitted,
                                        const std::vector<Override>& overrides,
                                        const std::string& filename) {
  std::vector<std::string> labels;
  for (const Override& o : overrides)
    if (o.listed) labels.push_back(o.label);
  const std::string tag = kOverrideFile;
  std::vector<std::string> out;
  for (const std::string& m : error.messages()) {
    if (!starts_with(m, tag)) {
      out.push_back(m);
      continue;
    }
    std::string rest = m.substr(tag.size());
    std::size_t line = 0;
    if (!rest.empty() && rest[0] == ':') {
      std::size_t i = 1;
      while (i < rest.size() && rest[i] >= '0' && rest[i] <= '9')
        line = line * 10 + (rest[i++] - '0');
      rest = rest.substr(i);
    }
    if (starts_with(rest, ": ")) rest = rest.substr(2);
    int origin = -1;
    int file_line = 0;
    if (line >= 1 && line <= emitted.origins.size()) {
      origin = emitted.origins[line - 1];
      file_line = emitted.file_lines[line - 1];
    } else {
      for (std::size_t k = 0; k < overrides.size() && origin < 0; ++k) {
        const std::string& key = overrides[k].key;
        if (starts_with(rest, key + ": ") || starts_with(rest, key + ".") ||
            starts_with(rest, key + "["))
          origin = static_cast<int>(k);
      }
    }
    if (origin >= 0 && origin < static_cast<int>(overrides.size())) {
      const Override& o = overrides[static_cast<std::size_t>(origin)];
      if (starts_with(rest, o.key + ": ")) rest = rest.substr(o.key.size() + 2);
      out.push_back(o.label + ": " + rest);
    } else {
      out.push_back(filename + (file_line > 0 ? ":" + std::to_string(file_line) : "") + ": " +
                    rest + (labels.empty() ? "" : " (with " + join(labels, ", ") + ")"));
    }
  }
  return out;
}

// Applies the overrides to the base text (itself validated first) and validates the result.
// Returns the text; `scenario`, when given, receives the parsed result.
std::string apply(const std::string& yaml_text, const std::vector<Override>& overrides,
                  const std::string& filename, Scenario* scenario) {
  parse_scenario(yaml_text, filename);  // the file's own problems, with its own lines
  Tree root;
  try {
    root = to_tree(YAML::Load(yaml_text), -1, 0);
  } catch (const std::exception& e) {
    throw ScenarioError({filename + ": " + e.what()});
  }
  for (std::size_t k = 0; k < overrides.size(); ++k) {
    const Override& o = overrides[k];
    Tree value;
    try {
      value = to_tree(YAML::Load(o.value), static_cast<int>(k), 0);
    } catch (const YAML::Exception& e) {
      throw ScenarioError({o.label + ": the value is not valid YAML (" + e.msg + ")"});
    } catch (const std::exception& e) {
      throw ScenarioError({o.label + ": " + e.what()});
    }
    const std::string why = set_path(root, o.parts, std::move(value), static_cast<int>(k));
    if (!why.empty()) throw ScenarioError({o.label + ": " + why});
  }
  Emitter emitted;
  emitted.document(root);
  try {
    Scenario s = parse_scenario(emitted.text, kOverrideFile);
    if (scenario) *scenario = std::move(s);
  } catch (const ScenarioError& e) {
    throw ScenarioError(remap_problems(e, emitted, overrides, filename));
  }
  return emitted.text;
}

Override make_override(const std::string& key, const std::string& value, const std::string& label) {
  Override o;
  o.value = value;
  o.label = label;
  if (!parse_key(key, &o.parts)) {
    throw ScenarioError({label + ": '" + key +
                         "' is not a key (names joined by '.', [i] for a list item, e.g. "
                         "cameras[1].noise_sigma)"});
  }
  o.key = key_text(o.parts);
  return o;
}

// ---- flags ---------------------------------------------------------------------------------

// Splits "a,[b, c],'d,e'" at the commas outside brackets and quotes; false if unbalanced.
bool split_values(const std::string& text, std::vector<std::string>* values) {
  values->clear();
  int depth = 0;
  char quote_char = 0;
  char last = ',';  // the last character outside quotes that is not a space
  std::string item;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quote_char) {
      item += c;
      if (quote_char == '"' && c == '\\' && i + 1 < text.size()) {
        item += text[++i];
      } else if (c == quote_char) {
        quote_char = 0;
        last = c;
      }
      continue;
    }
    // a quote opens a quoted scalar only where a YAML token starts
    if ((c == '"' || c == '\'') && (last == ',' || last == '[' || last == '{' || last == ':')) {
      quote_char = c;
      item += c;
      continue;
    }
    if (c == '[' || c == '{') ++depth;
    if (c == ']' || c == '}') {
      if (--depth < 0) return false;
    }
    if (c == ',' && depth == 0) {
      values->push_back(trim(item));
      item.clear();
      last = ',';
      continue;
    }
    item += c;
    if (c != ' ' && c != '\t') last = c;
  }
  if (depth != 0 || quote_char) return false;
  values->push_back(trim(item));
  return true;
}

SweepSet parse_set(const std::string& arg) {
  const std::string where = "--set " + arg;
  const std::size_t eq = arg.find('=');
  if (eq == std::string::npos) throw SweepError(where + ": expected key=value[,value...]");
  const std::string key = trim(arg.substr(0, eq));
  std::vector<KeyPart> parts;
  if (!parse_key(key, &parts)) {
    throw SweepError(where + ": '" + key +
                     "' is not a key (names joined by '.', [i] for a list item, e.g. "
                     "cameras[1].noise_sigma)");
  }
  SweepSet set;
  set.key = key_text(parts);
  if (set.key == "seed") throw SweepError(where + ": vary the seed with --seeds A:B");
  if (!split_values(arg.substr(eq + 1), &set.values)) {
    throw SweepError(where + ": unbalanced brackets or quotes in the values");
  }
  for (std::size_t i = 0; i < set.values.size(); ++i) {
    if (set.values[i].empty()) {
      throw SweepError(where + ": value " + std::to_string(i + 1) +
                       " is empty (write \"\" for an empty string)");
    }
    for (std::size_t j = 0; j < i; ++j)
      if (set.values[j] == set.values[i])
        throw SweepError(where + ": value '" + set.values[i] + "' is given twice");
  }
  return set;
}

bool parse_u64(const std::string& text, std::uint64_t* value) {
  if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) return false;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), *value);
  return result.ec == std::errc() && result.ptr == text.data() + text.size();
}

void parse_seeds(const std::string& arg, std::uint64_t* first, std::uint64_t* last) {
  const std::size_t colon = arg.find(':');
  const std::string a = trim(arg.substr(0, colon));
  const std::string b = colon == std::string::npos ? a : trim(arg.substr(colon + 1));
  if (!parse_u64(a, first) || !parse_u64(b, last)) {
    throw SweepError("--seeds " + arg +
                     ": expected A:B (integers >= 0, A <= B, both included) or one seed A");
  }
  if (*first > *last) throw SweepError("--seeds " + arg + ": A > B (the range is A:B, A <= B)");
}

void parse_shard(const std::string& arg, int* index, int* count) {
  const std::size_t slash = arg.find('/');
  std::uint64_t i = 0, n = 0;
  const bool ok = slash != std::string::npos && parse_u64(trim(arg.substr(0, slash)), &i) &&
                  parse_u64(trim(arg.substr(slash + 1)), &n) && n >= 1 && n <= kMaxEpisodes &&
                  i < n;
  if (!ok) {
    throw SweepError("--shard " + arg +
                     ": expected i/N with 0 <= i < N (i counts from 0: the two shards of N = 2 "
                     "are 0/2 and 1/2)");
  }
  *index = static_cast<int>(i);
  *count = static_cast<int>(n);
}

std::size_t combinations(const SweepPlan& plan) {
  std::size_t n = 1;
  for (const SweepSet& s : plan.sets) n *= s.values.size();
  return n;
}

std::vector<Override> episode_overrides(const SweepPlan& plan, const SweepEpisode& e) {
  std::vector<Override> out;
  for (std::size_t k = 0; k < plan.sets.size(); ++k) {
    const std::string& key = plan.sets[k].key;
    out.push_back(make_override(key, e.values[k], "--set " + key + "=" + e.values[k]));
  }
  const std::string seed = std::to_string(e.seed);
  out.push_back(make_override("seed", seed, "--seeds (seed " + seed + ")"));
  out.back().listed = false;
  return out;
}

std::size_t shard_size(std::size_t episodes, int index, int count) {
  const auto i = static_cast<std::size_t>(index);
  return episodes > i ? (episodes - i - 1) / static_cast<std::size_t>(count) + 1 : 0;
}

// ---- rows ----------------------------------------------------------------------------------

std::vector<std::string> row_columns(const std::vector<SweepSet>& sets) {
  std::vector<std::string> c = {"index", "id", "seed"};
  for (const SweepSet& s : sets) c.push_back(s.key);
  for (const char* k : {"status", "passed", "stop_reason"}) c.push_back(k);
  for (const std::string& k : summary_keys())
    if (!is_timing_key(k)) c.push_back(k);
  c.push_back("message");
  return c;
}

std::vector<std::string> timing_columns() {
  std::vector<std::string> c = {"index", "id", "episode_wall_s"};
  for (const std::string& k : summary_keys())
    if (is_timing_key(k)) c.push_back(k);
  return c;
}

OrderedJson summary_value(const SweepRow& r, const std::string& key) {
  if (!r.summary.is_object() || !r.summary.contains(key)) return nullptr;
  return r.summary.at(key);
}

OrderedJson row_object(const SweepPlan& plan, const SweepRow& r) {
  const bool error = r.status == "error";
  OrderedJson j;
  j["index"] = r.episode.index;
  j["id"] = r.episode.id;
  j["seed"] = r.episode.seed;
  for (std::size_t k = 0; k < plan.sets.size(); ++k) j[plan.sets[k].key] = r.episode.values[k];
  j["status"] = r.status;
  j["passed"] = error ? OrderedJson() : OrderedJson(r.status == "passed");
  j["stop_reason"] = error ? OrderedJson() : OrderedJson(r.stop_reason);
  for (const std::string& k : summary_keys())
    if (!is_timing_key(k)) j[k] = summary_value(r, k);
  j["message"] = r.message;
  return j;
}

std::string value_text(const OrderedJson& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_number_unsigned()) return std::to_string(v.get<std::uint64_t>());
  if (v.is_number_integer()) return std::to_string(v.get<std::int64_t>());
  if (v.is_number_float()) return format_double(v.get<double>());
  if (v.is_string()) return v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string csv_cell(const OrderedJson& v) {
  if (v.is_null()) return "";
  if (!v.is_string()) return value_text(v);
  const std::string s = v.get<std::string>();
  const bool needs_quotes = s.find_first_of(",\"\n\r") != std::string::npos ||
                            (!s.empty() && (s.front() == ' ' || s.back() == ' '));
  return needs_quotes ? "\"" + replace_all(s, "\"", "\"\"") + "\"" : s;
}

std::string json_line(const OrderedJson& row) {
  std::string out = "{";
  bool first = true;
  for (auto it = row.begin(); it != row.end(); ++it) {
    out += (first ? "" : ", ") + value_text(OrderedJson(it.key())) + ": " + value_text(it.value());
    first = false;
  }
  return out + "}";
}

std::string rows_json_text(const std::vector<OrderedJson>& rows) {
  if (rows.empty()) return "[]\n";
  std::string out = "[\n";
  for (std::size_t i = 0; i < rows.size(); ++i)
    out += json_line(rows[i]) + (i + 1 < rows.size() ? ",\n" : "\n");
  return out + "]\n";
}

std::string csv_text(const std::vector<std::string>& columns,
                     const std::vector<OrderedJson>& rows) {
  std::string out = join(columns, ",") + "\n";
  for (const OrderedJson& row : rows) {
    std::vector<std::string> cells;
    for (const std::string& c : columns)
      cells.push_back(csv_cell(row.contains(c) ? row.at(c) : OrderedJson()));
    out += join(cells, ",") + "\n";
  }
  return out;
}

std::string number_or_dash(double sum, int n) {
  if (n == 0) return "-";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4g", sum / n);
  return buf;
}

// per combination of set values (in plan order): episodes, outcomes and the means of the main
// figures over the episodes with a report
std::string aggregate_table(const std::vector<std::string>& set_keys,
                            const std::vector<OrderedJson>& rows) {
  static const std::vector<std::string> kMetrics = {"sorted_fraction", "pick_success_rate",
                                                    "cycle_mean_s", "picks_per_hour",
                                                    "centre_error_median_mm"};
  struct Group {
    std::vector<std::string> labels;
    int n = 0, passed = 0, failed = 0, errors = 0;
    std::vector<double> sum = std::vector<double>(kMetrics.size(), 0.0);
    std::vector<int> count = std::vector<int>(kMetrics.size(), 0);
  };
  std::vector<Group> groups;
  for (const OrderedJson& row : rows) {
    std::vector<std::string> labels;
    for (const std::string& k : set_keys) {
      const OrderedJson& v = row.at(k);
      labels.push_back(v.is_string() ? v.get<std::string>() : v.dump());
    }
    auto g = std::find_if(groups.begin(), groups.end(),
                          [&](const Group& x) { return x.labels == labels; });
    if (g == groups.end()) {
      groups.push_back(Group{labels});
      g = groups.end() - 1;
    }
    ++g->n;
    const std::string status = row.at("status").get<std::string>();
    if (status == "passed") ++g->passed;
    if (status == "failed") ++g->failed;
    if (status == "error") ++g->errors;
    for (std::size_t m = 0; m < kMetrics.size(); ++m) {
      const auto it = row.find(kMetrics[m]);
      if (it != row.end() && it->is_number()) {
        g->sum[m] += it->get<double>();
        ++g->count[m];
      }
    }
  }
  // the table: one header line, one line per group; labels left, numbers right
  std::vector<std::string> header =
      set_keys.empty() ? std::vector<std::string>{"episodes"} : set_keys;
  const std::size_t nlabels = header.size();
  for (const char* h : {"n", "passed", "failed", "errors"}) header.push_back(h);
  for (const std::string& m : kMetrics) header.push_back(m);
  std::vector<std::vector<std::string>> table = {header};
  for (const Group& g : groups) {
    std::vector<std::string> line = set_keys.empty() ? std::vector<std::string>{"all"} : g.labels;
    for (int v : {g.n, g.passed, g.failed, g.errors}) line.push_back(std::to_string(v));
    for (std::size_t m = 0; m < kMetrics.size(); ++m)
      line.push_back(number_or_dash(g.sum[m], g.count[m]));
    table.push_back(line);
  }
  std::vector<std::size_t> width(header.size(), 0);
  for (const auto& line : table)
    for (std::size_t c = 0; c < line.size(); ++c) width[c] = std::max(width[c], line[c].size());
  std::string out =
      "aggregate per combination of set values (means over the episodes with a report):\n";
  for (const auto& line : table) {
    std::string text;
    for (std::size_t c = 0; c < line.size(); ++c) {
      const std::string pad(width[c] - line[c].size(), ' ');
      text += "  " + (c < nlabels ? line[c] + pad : pad + line[c]);
    }
    out += text.substr(0, text.find_last_not_of(' ') + 1) + "\n";
  }
  return out;
}

// ---- sweep.json ----------------------------------------------------------------------------

OrderedJson plan_json(const SweepPlan& plan) {
  OrderedJson sets = OrderedJson::array();
  for (const SweepSet& s : plan.sets) sets.push_back({{"key", s.key}, {"values", s.values}});
  OrderedJson j;
  j["schema"] = kSweepSchema;
  j["scenario"] = {{"file", plan.scenario_file},
                   {"name", plan.scenario_name},
                   {"fingerprint", plan.fingerprint}};
  j["seeds"] = {{"first", plan.seed_first}, {"last", plan.seed_last}};
  j["sets"] = sets;
  j["episodes"] = plan.episodes();
  j["shard"] = {{"index", plan.shard_index},
                {"count", plan.shard_count},
                {"episodes", shard_size(plan.episodes(), plan.shard_index, plan.shard_count)}};
  j["columns"] = row_columns(plan.sets);
  j["timing_columns"] = timing_columns();
  return j;
}

SweepPlan plan_from_json(const OrderedJson& j, const std::string& where) {
  SweepPlan plan;
  std::size_t episodes = 0;
  try {
    if (j.at("schema").get<std::string>() != kSweepSchema) {
      throw SweepError(where + ": schema '" + j.at("schema").get<std::string>() + "', expected " +
                       kSweepSchema);
    }
    plan.scenario_file = j.at("scenario").at("file").get<std::string>();
    plan.scenario_name = j.at("scenario").at("name").get<std::string>();
    plan.fingerprint = j.at("scenario").at("fingerprint").get<std::string>();
    plan.seed_first = j.at("seeds").at("first").get<std::uint64_t>();
    plan.seed_last = j.at("seeds").at("last").get<std::uint64_t>();
    for (const auto& s : j.at("sets"))
      plan.sets.push_back(
          {s.at("key").get<std::string>(), s.at("values").get<std::vector<std::string>>()});
    plan.shard_index = j.at("shard").at("index").get<int>();
    plan.shard_count = j.at("shard").at("count").get<int>();
    episodes = j.at("episodes").get<std::size_t>();
  } catch (const nlohmann::json::exception& e) {
    throw SweepError(where + ": not a sweep description (" + e.what() + ")");
  }
  if (plan.seed_first > plan.seed_last || plan.seed_last - plan.seed_first >= kMaxEpisodes ||
      plan.shard_count < 1 || plan.shard_index < 0 || plan.shard_index >= plan.shard_count ||
      episodes != plan.episodes()) {
    throw SweepError(where + ": inconsistent sweep description (seeds, shard or episode count)");
  }
  return plan;
}

// ---- running -------------------------------------------------------------------------------

// Reads the fields a row needs from a report; throws naming every missing or mistyped key.
void read_report(const nlohmann::json& report, SweepRow* row) {
  if (!report.is_object())
    throw std::runtime_error(std::string("report.json: expected a JSON object, got ") +
                             report.type_name());
  std::vector<std::string> missing, wrong;
  const auto field = [&](const nlohmann::json& parent, const std::string& prefix,
                         const std::string& key) -> const nlohmann::json* {
    if (!parent.is_object() || !parent.contains(key)) {
      missing.push_back(prefix + key);
      return nullptr;
    }
    return &parent.at(key);
  };
  const nlohmann::json* schema = field(report, "", "schema");
  if (schema && (!schema->is_string() || schema->get<std::string>() != kEpisodeSchema)) {
    throw std::runtime_error("report.json: schema " + schema->dump() + ", expected \"" +
                             kEpisodeSchema + "\"");
  }
  const nlohmann::json* result = field(report, "", "result");
  const nlohmann::json empty = nlohmann::json::object();
  const nlohmann::json& r = result ? *result : empty;
  const nlohmann::json* passed = result ? field(r, "result.", "passed") : nullptr;
  const nlohmann::json* stop = result ? field(r, "result.", "stop_reason") : nullptr;
  const nlohmann::json* message = result ? field(r, "result.", "message") : nullptr;
  if (passed && !passed->is_boolean()) wrong.push_back("result.passed (expected true or false)");
  if (stop && !stop->is_string()) wrong.push_back("result.stop_reason (expected a string)");
  if (message && !message->is_string()) wrong.push_back("result.message (expected a string)");
  const nlohmann::json* summary = field(report, "", "summary");
  nlohmann::json numbers = nlohmann::json::object();
  if (summary) {
    for (const std::string& k : summary_keys()) {
      const nlohmann::json* v = field(*summary, "summary.", k);
      if (!v) continue;
      if (!v->is_number() && !v->is_null()) {
        wrong.push_back("summary." + k + " (expected a number or null)");
      } else {
        numbers[k] = *v;
      }
    }
  }
  if (!missing.empty() || !wrong.empty()) {
    std::string what = "report.json:";
    if (!missing.empty()) what += " missing " + join(missing, ", ");
    if (!missing.empty() && !wrong.empty()) what += ";";
    if (!wrong.empty()) what += " wrong type: " + join(wrong, ", ");
    throw std::runtime_error(what);
  }
  row->status = passed->get<bool>() ? "passed" : "failed";
  row->stop_reason = stop->get<std::string>();
  row->message = one_line(message->get<std::string>());
  row->summary = std::move(numbers);
}

// a message without the sweep's own folder in it (rows must not depend on --out)
std::string clean_message(const std::string& what, const fs::path& out) {
  std::string m = one_line(what);
  std::error_code ec;
  const fs::path absolute = fs::absolute(out, ec);
  if (!ec) m = replace_all(m, absolute.lexically_normal().string() + "/", "");
  m = replace_all(m, out.string() + "/", "");
  return m;
}

SweepRow run_episode(const SweepPlan& plan, const SweepEpisode& e, const EpisodeRunner& runner,
                     const fs::path& out) {
  SweepRow row;
  row.episode = e;
  const auto t0 = WallClock::now();
  try {
    const fs::path dir = out / "episodes" / e.id;
    std::error_code ec;
    fs::remove_all(dir, ec);
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
      throw std::runtime_error(dir.string() + ": cannot create the episode folder (" +
                               ec.message() + ")");
    const std::string scenario = (dir / "scenario.yaml").string();
    write_file_atomic(scenario, resolve_episode(plan, e));
    read_report(runner(scenario, dir.string()), &row);
  } catch (const std::exception& ex) {
    row.status = "error";
    row.stop_reason.clear();
    row.summary = nullptr;
    row.message = clean_message(ex.what(), out);
  } catch (...) {
    row.status = "error";
    row.stop_reason.clear();
    row.summary = nullptr;
    row.message = "unknown error";
  }
  row.wall_s = seconds_since(t0);
  return row;
}

std::string progress_line(const SweepPlan& plan, const SweepRow& r, std::size_t done,
                          std::size_t total) {
  std::string line = "[" + std::to_string(done) + "/" + std::to_string(total) + "] " +
                     r.episode.id + " seed " + std::to_string(r.episode.seed);
  for (std::size_t k = 0; k < plan.sets.size(); ++k)
    line += " " + plan.sets[k].key + "=" + r.episode.values[k];
  line += ": " + r.status;
  if (r.status == "error") {
    line += ": " + (r.message.size() > 200 ? r.message.substr(0, 197) + "..." : r.message);
    return line;
  }
  if (r.status == "failed" && !r.stop_reason.empty()) line += " (" + r.stop_reason + ")";
  const auto count = [&](const char* key) {
    const OrderedJson v = summary_value(r, key);
    return v.is_number() ? value_text(v) : std::string("?");
  };
  return line + ", sorted " + count("sorted") + "/" + count("parcels_total");
}

// the last non-empty lines of a log, joined
std::string log_tail(const std::string& path, std::size_t lines) {
  std::ifstream in(path);
  if (!in) return "no log.txt";
  std::vector<std::string> tail;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    if (line.size() > 300) line = line.substr(0, 297) + "...";
    tail.push_back(line);
    if (tail.size() > lines) tail.erase(tail.begin());
  }
  return tail.empty() ? "log.txt is empty" : "log.txt: " + join(tail, " | ");
}

void write_outputs(const fs::path& dir, const std::vector<std::string>& columns,
                   const std::vector<OrderedJson>& rows, const std::string& timing_csv,
                   const OrderedJson& plan) {
  write_file_atomic((dir / "rows.csv").string(), csv_text(columns, rows));
  write_file_atomic((dir / "rows.json").string(), rows_json_text(rows));
  write_file_atomic((dir / "timing.csv").string(), timing_csv);
  write_file_atomic((dir / "sweep.json").string(), plan.dump(2) + "\n");
}

void make_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw std::runtime_error(dir.string() + ": cannot create the output directory (" +
                             ec.message() + ")");
  }
}

fs::path normal_dir(const std::string& dir) {
  fs::path p = fs::path(dir).lexically_normal();
  if (!p.has_filename() && p.has_parent_path() && p != p.root_path()) p = p.parent_path();
  return p;
}

// ---- merging -------------------------------------------------------------------------------

// A finished sweep's outputs, checked against its own plan.
struct ShardOutput {
  std::string dir;
  SweepPlan plan;
  OrderedJson description;  // sweep.json
  std::vector<OrderedJson> rows;
  std::vector<std::pair<std::size_t, std::string>> timing;  // index, timing.csv line
};

ShardOutput read_shard(const std::string& dir) {
  ShardOutput s;
  s.dir = dir;
  bool ok = false;
  const std::string plan_text = read_text(fs::path(dir) / "sweep.json", &ok);
  if (!ok) throw SweepError(dir + ": no sweep.json (not an output directory of twinpick sweep)");
  try {
    s.description = OrderedJson::parse(plan_text);
  } catch (const nlohmann::json::exception& e) {
    throw SweepError(dir + "/sweep.json: not valid JSON (" + e.what() + ")");
  }
  s.plan = plan_from_json(s.description, dir + "/sweep.json");
  const std::string rows_text = read_text(fs::path(dir) / "rows.json", &ok);
  if (!ok) throw SweepError(dir + ": no rows.json (the sweep did not finish)");
  const std::vector<std::string> columns = row_columns(s.plan.sets);
  try {
    const OrderedJson rows = OrderedJson::parse(rows_text);
    for (const OrderedJson& row : rows) {
      std::vector<std::string> keys;
      for (auto it = row.begin(); it != row.end(); ++it) keys.push_back(it.key());
      if (keys != columns)
        throw SweepError(dir + "/rows.json: a row's keys are not the plan's columns");
      const std::size_t index = row.at("index").get<std::size_t>();
      if (row.at("id").get<std::string>() != episode_id(index)) {
        throw SweepError(dir + "/rows.json: episode " + std::to_string(index) + " has id " +
                         row.at("id").dump() + ", expected " + episode_id(index));
      }
      if (index >= s.plan.episodes() || index % static_cast<std::size_t>(s.plan.shard_count) !=
                                            static_cast<std::size_t>(s.plan.shard_index)) {
        throw SweepError(dir + "/rows.json: " + episode_id(index) + " is not an episode of shard " +
                         std::to_string(s.plan.shard_index) + "/" +
                         std::to_string(s.plan.shard_count));
      }
      s.rows.push_back(row);
    }
  } catch (const nlohmann::json::exception& e) {
    throw SweepError(dir + "/rows.json: not the rows of a sweep (" + e.what() + ")");
  }
  const std::string timing_text = read_text(fs::path(dir) / "timing.csv", &ok);
  if (!ok) throw SweepError(dir + ": no timing.csv (the sweep did not finish)");
  std::istringstream lines(timing_text);
  std::string line;
  if (!std::getline(lines, line) || line != join(timing_columns(), ","))
    throw SweepError(dir + "/timing.csv: the header is not " + join(timing_columns(), ","));
  while (std::getline(lines, line)) {
    std::uint64_t index = 0;
    if (!parse_u64(line.substr(0, line.find(',')), &index))
      throw SweepError(dir + "/timing.csv: a line without an episode index: " + line);
    s.timing.emplace_back(static_cast<std::size_t>(index), line);
  }
  return s;
}

// Throws unless `s` is a shard of the same sweep as `first`.
void check_same_sweep(const ShardOutput& s, const ShardOutput& first) {
  const auto differ = [&](const std::string& what, const std::string& a, const std::string& b) {
    throw SweepError(s.dir + ": not the same sweep as " + first.dir + ": " + what + " " + a +
                     " here, " + b + " there");
  };
  const auto seeds = [](const SweepPlan& p) {
    return std::to_string(p.seed_first) + ":" + std::to_string(p.seed_last);
  };
  const auto sets = [](const OrderedJson& d) { return d.at("sets").dump(); };
  if (s.plan.fingerprint != first.plan.fingerprint)
    differ("scenario fingerprint", s.plan.fingerprint, first.plan.fingerprint);
  if (seeds(s.plan) != seeds(first.plan)) differ("seeds", seeds(s.plan), seeds(first.plan));
  if (sets(s.description) != sets(first.description))
    differ("sets", sets(s.description), sets(first.description));
  if (s.plan.shard_count != first.plan.shard_count) {
    differ("shard count", std::to_string(s.plan.shard_count),
           std::to_string(first.plan.shard_count));
  }
}

}  // namespace

// ---- public API ----------------------------------------------------------------------------

std::string apply_overrides(const std::string& yaml_text,
                            const std::vector<std::pair<std::string, std::string>>& sets,
                            const std::string& filename) {
  std::vector<Override> overrides;
  for (const auto& [key, value] : sets)
    overrides.push_back(make_override(key, value, "--set " + key + "=" + value));
  return apply(yaml_text, overrides, filename, nullptr);
}

std::size_t SweepPlan::episodes() const {
  return static_cast<std::size_t>(seed_last - seed_first + 1) * combinations(*this);
}

SweepPlan plan_sweep(const SweepRequest& request) {
  SweepPlan plan;
  if (request.scenario_file.empty()) {
    plan.scenario_file = kDefaultFile;
    plan.scenario_text = to_yaml(default_scenario());
  } else {
    plan.scenario_file = request.scenario_file;
    bool ok = false;
    plan.scenario_text = read_text(request.scenario_file, &ok);
    if (!ok) throw ScenarioError({request.scenario_file + ": cannot open scenario file"});
  }
  const Scenario base = parse_scenario(plan.scenario_text, plan.scenario_file);
  plan.scenario_name = base.name;
  plan.fingerprint = hex64(fingerprint(base));

  plan.seed_first = plan.seed_last = base.seed;
  if (!request.seeds.empty()) parse_seeds(request.seeds, &plan.seed_first, &plan.seed_last);
  for (const std::string& arg : request.sets) {
    SweepSet set = parse_set(arg);
    for (const SweepSet& other : plan.sets) {
      if (other.key == set.key) throw SweepError("--set " + set.key + ": given twice");
      const auto inside = [](const std::string& a, const std::string& b) {
        return starts_with(a, b + ".") || starts_with(a, b + "[");
      };
      if (inside(set.key, other.key) || inside(other.key, set.key)) {
        throw SweepError("--set " + set.key + ": overlaps --set " + other.key +
                         " (one key lies inside the other)");
      }
    }
    plan.sets.push_back(std::move(set));
  }
  if (!request.shard.empty()) parse_shard(request.shard, &plan.shard_index, &plan.shard_count);

  // the size, without overflow
  const std::uint64_t seeds = plan.seed_last - plan.seed_first;  // + 1
  std::size_t n = seeds >= kMaxEpisodes ? kMaxEpisodes + 1 : static_cast<std::size_t>(seeds) + 1;
  for (const SweepSet& s : plan.sets) n = std::min(n * s.values.size(), kMaxEpisodes + 1);
  if (n > kMaxEpisodes) {
    throw SweepError("--seeds/--set: more than " + std::to_string(kMaxEpisodes) +
                     " episodes (seeds x the values of every --set)");
  }

  // every combination of values is a valid scenario (the seed cannot make one invalid)
  const std::size_t combos = combinations(plan);
  for (std::size_t c = 0; c < combos; ++c) {
    SweepEpisode e = plan_episode(plan, c);
    e.seed = plan.seed_first;
    apply(plan.scenario_text, episode_overrides(plan, e), plan.scenario_file, nullptr);
  }
  return plan;
}

std::string episode_id(std::size_t index) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "e%04zu", index);
  return buf;
}

SweepEpisode plan_episode(const SweepPlan& plan, std::size_t index) {
  if (index >= plan.episodes()) {
    throw std::out_of_range("episode " + std::to_string(index) + " of a plan of " +
                            std::to_string(plan.episodes()));
  }
  const std::size_t combos = combinations(plan);
  SweepEpisode e;
  e.index = index;
  e.id = episode_id(index);
  e.seed = plan.seed_first + index / combos;
  std::size_t rest = index % combos;
  e.values.resize(plan.sets.size());
  for (std::size_t k = plan.sets.size(); k-- > 0;) {
    const std::size_t n = plan.sets[k].values.size();
    e.values[k] = plan.sets[k].values[rest % n];
    rest /= n;
  }
  return e;
}

std::vector<SweepEpisode> shard_episodes(const SweepPlan& plan) {
  std::vector<SweepEpisode> out;
  for (std::size_t k = static_cast<std::size_t>(plan.shard_index); k < plan.episodes();
       k += static_cast<std::size_t>(plan.shard_count))
    out.push_back(plan_episode(plan, k));
  return out;
}

std::string resolve_episode(const SweepPlan& plan, const SweepEpisode& episode) {
  Scenario s;
  apply(plan.scenario_text, episode_overrides(plan, episode), plan.scenario_file, &s);
  // the episode's scenario lives in another folder than the file
  std::string& calibration = s.perception.calibration;
  if (!calibration.empty() && fs::path(calibration).is_relative()) {
    const fs::path base = plan.scenario_file == kDefaultFile
                              ? fs::path()
                              : fs::path(plan.scenario_file).parent_path();
    calibration = fs::absolute(base / calibration).lexically_normal().string();
  }
  return to_yaml(s);
}

const std::vector<std::string>& summary_keys() {
  // clang-format off
  static const std::vector<std::string> kKeys = {
      "parcels_total", "parcels_off_table", "sorted", "mis_sorted", "dropped", "left", "sorted_fraction",
      "picks_attempted", "picks_succeeded", "first_try_success_rate", "pick_success_rate",
      "cycle_mean_s", "cycle_p95_s",
      "cycle_perception_mean_s", "cycle_planning_mean_s", "cycle_motion_mean_s",
      "picks_per_hour",
      "sim_time_s", "wall_time_s", "real_time_factor",
      "perception_calls",
      "perception_wall_ms_mean", "planning_wall_ms_mean",
      "centre_error_median_mm", "centre_error_p95_mm",
      "labels_read", "labels_wrong"};
  // clang-format on
  return kKeys;
}

bool is_timing_key(const std::string& key) {
  return key.find("wall") != std::string::npos || key == "real_time_factor";
}

EpisodeRunner process_runner(std::vector<std::string> command) {
  if (command.empty()) throw std::invalid_argument("process_runner: empty command");
  return [command](const std::string& scenario, const std::string& dir) -> nlohmann::json {
    const fs::path report = fs::path(dir) / "report.json";
    const std::string log = (fs::path(dir) / "log.txt").string();
    std::error_code ec;
    fs::remove(report, ec);  // never read a report of an earlier run

    std::vector<std::string> args = command;
    for (const std::string& a : {scenario, std::string("--out"), dir, std::string("--quiet")})
      args.push_back(a);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);

    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, args[0].c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error(args[0] + ": cannot start (" + std::strerror(rc) + ")");
    int status = 0;
    while (waitpid(pid, &status, 0) < 0) {
      if (errno != EINTR) throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
    }
    if (WIFSIGNALED(status)) {
      const int sig = WTERMSIG(status);
      throw std::runtime_error("killed by signal " + std::to_string(sig) + " (" + strsignal(sig) +
                               "); " + log_tail(log, 5));
    }
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    if (code != 0 && code != 3) {
      const char* meaning = code == 1   ? " (a run-time error)"
                            : code == 2 ? " (a scenario error)"
                                        : "";
      throw std::runtime_error("exited with code " + std::to_string(code) + meaning + "; " +
                               log_tail(log, 5));
    }
    bool ok = false;
    const std::string text = read_text(report, &ok);
    if (!ok) {
      throw std::runtime_error("exited with code " + std::to_string(code) +
                               " but wrote no report.json; " + log_tail(log, 5));
    }
    try {
      return nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(std::string("report.json: not valid JSON (") + e.what() + ")");
    }
  };
}

SweepResult run_sweep(const SweepPlan& plan, const EpisodeRunner& runner,
                      const SweepOptions& options) {
  if (options.jobs < 1)
    throw SweepError("--jobs " + std::to_string(options.jobs) + ": must be at least 1");
  const fs::path out = normal_dir(options.out_dir);
  make_dir(out / "episodes");
  // rows of an earlier run must not pass for this one's
  for (const char* f : {"rows.csv", "rows.json", "timing.csv"}) {
    std::error_code ec;
    fs::remove(out / f, ec);
  }
  const OrderedJson plan_description = plan_json(plan);
  write_file_atomic((out / "sweep.json").string(), plan_description.dump(2) + "\n");

  const std::vector<SweepEpisode> episodes = shard_episodes(plan);
  std::vector<SweepRow> rows(episodes.size());
  std::mutex mutex;
  std::size_t done = 0;
  const auto run_one = [&](std::size_t i) {
    rows[i] = run_episode(plan, episodes[i], runner, out);
    const std::lock_guard<std::mutex> lock(mutex);
    ++done;
    if (!options.progress) return;
    try {
      options.progress(progress_line(plan, rows[i], done, episodes.size()));
    } catch (...) {
      // progress is for people; a failing printer must not lose a row
    }
  };
  const std::size_t jobs =
      std::min<std::size_t>(static_cast<std::size_t>(options.jobs), episodes.size());
  std::size_t first = 0;
  if (jobs > 1 && options.warm_up) run_one(first++);
  std::atomic<std::size_t> next{first};
  const auto worker = [&] {
    for (std::size_t i = next++; i < episodes.size(); i = next++) run_one(i);
  };
  if (jobs <= 1) {
    worker();
  } else {
    std::vector<std::thread> threads;
    for (std::size_t j = 0; j < jobs; ++j) threads.emplace_back(worker);
    for (std::thread& t : threads) t.join();
  }

  SweepResult result;
  std::vector<OrderedJson> objects;
  std::string timing = join(timing_columns(), ",") + "\n";
  for (const SweepRow& r : rows) {
    objects.push_back(row_object(plan, r));
    std::vector<std::string> cells = {std::to_string(r.episode.index), r.episode.id,
                                      format_double(r.wall_s)};
    for (const std::string& k : summary_keys())
      if (is_timing_key(k)) cells.push_back(csv_cell(summary_value(r, k)));
    timing += join(cells, ",") + "\n";
    if (r.status == "passed") ++result.passed;
    if (r.status == "failed") ++result.failed;
    if (r.status == "error") ++result.errors;
  }
  write_outputs(out, row_columns(plan.sets), objects, timing, plan_description);
  std::vector<std::string> keys;
  for (const SweepSet& s : plan.sets) keys.push_back(s.key);
  result.aggregate = aggregate_table(keys, objects);
  result.rows = std::move(rows);
  return result;
}

MergeResult merge_sweeps(const std::string& out_dir, const std::vector<std::string>& shard_dirs) {
  if (shard_dirs.empty()) throw SweepError("merge: no shard directories given");
  std::vector<ShardOutput> shards;
  for (const std::string& dir : shard_dirs) shards.push_back(read_shard(dir));
  const ShardOutput& first = shards.front();
  for (const ShardOutput& s : shards) check_same_sweep(s, first);
  const SweepPlan& plan = first.plan;
  const std::string of_n = "/" + std::to_string(plan.shard_count);

  // each episode once
  std::map<int, const ShardOutput*> by_index;
  for (const ShardOutput& s : shards) {
    const auto [it, inserted] = by_index.emplace(s.plan.shard_index, &s);
    if (!inserted) {
      throw SweepError(s.dir + " and " + it->second->dir + " are both shard " +
                       std::to_string(s.plan.shard_index) + of_n +
                       ": their episodes would come twice");
    }
  }
  std::vector<const OrderedJson*> rows(plan.episodes(), nullptr);
  std::vector<const std::string*> timing(plan.episodes(), nullptr);
  for (const ShardOutput& s : shards) {
    for (const OrderedJson& row : s.rows) {
      const std::size_t index = row.at("index").get<std::size_t>();
      if (rows[index]) throw SweepError(s.dir + "/rows.json: " + episode_id(index) + " twice");
      rows[index] = &row;
    }
    for (const auto& [index, line] : s.timing) {
      if (index >= plan.episodes() || timing[index])
        throw SweepError(s.dir + "/timing.csv: episode " + std::to_string(index) +
                         " is not expected here");
      timing[index] = &line;
    }
    const std::size_t expected = shard_size(plan.episodes(), s.plan.shard_index, plan.shard_count);
    if (s.rows.size() != expected || s.timing.size() != expected) {
      throw SweepError(s.dir + ": " + std::to_string(s.rows.size()) + " rows, shard " +
                       std::to_string(s.plan.shard_index) + of_n + " has " +
                       std::to_string(expected) + " episodes");
    }
  }
  std::vector<std::string> missing;
  for (std::size_t k = 0; k < rows.size(); ++k)
    if (!rows[k]) missing.push_back(episode_id(k));
  if (!missing.empty()) {
    std::vector<std::string> absent;
    for (int i = 0; i < plan.shard_count; ++i)
      if (!by_index.count(i)) absent.push_back(std::to_string(i) + of_n);
    const std::size_t listed = std::min<std::size_t>(missing.size(), 20);
    std::string ids =
        join(std::vector<std::string>(missing.begin(), missing.begin() + listed), ", ");
    if (missing.size() > listed) ids += " and " + std::to_string(missing.size() - listed) + " more";
    throw SweepError("merge: " + std::to_string(missing.size()) + " of " +
                     std::to_string(plan.episodes()) + " episodes missing (" + ids + "): shard " +
                     join(absent, ", ") + " not given");
  }

  // write
  const fs::path out = normal_dir(out_dir);
  for (const ShardOutput& s : shards) {
    std::error_code ec;
    if (fs::exists(out) && fs::equivalent(out, s.dir, ec))
      throw SweepError(out_dir + ": is one of the shard directories; merge into another directory");
  }
  make_dir(out);
  MergeResult result;
  std::vector<OrderedJson> objects;
  std::string timing_csv = join(timing_columns(), ",") + "\n";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    objects.push_back(*rows[k]);
    timing_csv += *timing[k] + "\n";
    const std::string status = rows[k]->at("status").get<std::string>();
    if (status == "passed") ++result.passed;
    if (status == "failed") ++result.failed;
    if (status == "error") ++result.errors;
  }
  SweepPlan merged = plan;
  merged.scenario_file = first.plan.scenario_file;
  merged.shard_index = 0;
  merged.shard_count = 1;
  OrderedJson description = plan_json(merged);
  description["merged_from"] = shard_dirs;
  write_outputs(out, row_columns(plan.sets), objects, timing_csv, description);
  std::vector<std::string> keys;
  for (const SweepSet& s : plan.sets) keys.push_back(s.key);
  result.episodes = objects.size();
  result.aggregate = aggregate_table(keys, objects);
  return result;
}

}  // namespace twinpick::sim
