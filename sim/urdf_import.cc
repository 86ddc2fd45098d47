#include "sim/urdf_import.h"

#include <mujoco/mujoco.h>
#include <tinyxml2.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace twinpick::sim {

namespace {

struct VfsDeleter {
  void operator()(mjVFS* vfs) const {
    mj_deleteVFS(vfs);
    delete vfs;
  }
};
using VfsPtr = std::unique_ptr<mjVFS, VfsDeleter>;

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;

// mjVFS holds 2000 file names of 1000 bytes: keep it off the stack
VfsPtr make_vfs() {
  VfsPtr vfs(new mjVFS);
  mj_defaultVFS(vfs.get());
  return vfs;
}

// puts `text` into `vfs` as `name` (MuJoCo strips the directory part of the name)
void add_to_vfs(mjVFS* vfs, const std::string& name, const std::string& text) {
  if (mj_makeEmptyFileVFS(vfs, name.c_str(), static_cast<int>(text.size())) != 0) {
    throw std::runtime_error(name + ": cannot add the file to MuJoCo's virtual file system");
  }
  const int index = mj_findFileVFS(vfs, name.c_str());
  std::memcpy(vfs->filedata[index], text.data(), text.size());
}

// MuJoCo's messages end with a newline and sometimes span lines: one line, trimmed
std::string one_line(const char* message) {
  std::string s(message);
  for (char& c : s)
    if (c == '\n') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// offset of the first character of 1-based `line` in `text` (npos past the end)
std::size_t line_start(const std::string& text, int line) {
  std::size_t at = 0;
  for (int l = 1; l < line && at != std::string::npos; ++l) {
    at = text.find('\n', at);
    if (at != std::string::npos) ++at;
  }
  return at;
}

// offset of the '>' that ends the tag starting at `at`, skipping quoted values (npos if none)
std::size_t tag_end(const std::string& text, std::size_t at) {
  char quote = 0;
  for (; at < text.size(); ++at) {
    if (quote != 0) {
      if (text[at] == quote) quote = 0;
    } else if (text[at] == '"' || text[at] == '\'') {
      quote = text[at];
    } else if (text[at] == '>') {
      return at;
    }
  }
  return std::string::npos;
}

// the URDF text with the <mujoco> block we need: the URDF's own block (MuJoCo accepts one) with
// the compiler attributes we need set, or a new one as the first child of <robot>. The block is
// written on one line where the old one began (padded with the newlines it spanned) or right
// after the <robot ...> tag, so MuJoCo's line numbers stay those of the file. Text tinyxml2
// cannot parse is returned unchanged, so that MuJoCo reports the XML error in its own words.
std::string with_mujoco_block(const std::string& urdf_path, const std::string& text) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(text.c_str(), text.size()) != tinyxml2::XML_SUCCESS) return text;
  const tinyxml2::XMLElement* robot = doc.RootElement();
  if (robot == nullptr || std::strcmp(robot->Name(), "robot") != 0) {
    throw std::runtime_error(urdf_path + ": not a URDF (the root element is <" +
                             (robot ? robot->Name() : "") + ">, expected <robot>)");
  }
  const tinyxml2::XMLElement* own = robot->FirstChildElement("mujoco");
  if (own != nullptr && own->NextSiblingElement("mujoco") != nullptr) {
    throw std::runtime_error(urdf_path + ": more than one <mujoco> block (MuJoCo reads one)");
  }
  tinyxml2::XMLDocument block;
  tinyxml2::XMLElement* mujoco =
      own ? own->DeepClone(&block)->ToElement() : block.NewElement("mujoco");
  block.InsertEndChild(mujoco);
  tinyxml2::XMLElement* compiler = mujoco->FirstChildElement("compiler");
  if (compiler == nullptr)
    compiler = mujoco->InsertFirstChild(block.NewElement("compiler"))->ToElement();
  // keep <visual> geoms, keep bodies of fixed links (tool0, cameras mount on them), and take
  // masses only from <inertial> so that MuJoCo and control::RobotDescription agree
  compiler->SetAttribute("discardvisual", "false");
  compiler->SetAttribute("fusestatic", "false");
  compiler->SetAttribute("inertiafromgeom", "false");
  tinyxml2::XMLPrinter printer(nullptr, /*compact=*/true);
  block.Print(&printer);
  const std::string line = printer.CStr();

  const tinyxml2::XMLElement* anchor = own ? own : robot;
  std::size_t begin = line_start(text, anchor->GetLineNum());
  if (begin != std::string::npos) begin = text.find(own ? "<mujoco" : "<robot", begin);
  const std::size_t gt = begin == std::string::npos ? begin : tag_end(text, begin);
  if (gt == std::string::npos) {
    throw std::runtime_error(urdf_path + ": cannot find the <" + anchor->Name() + "> tag");
  }
  if (own == nullptr) {
    if (text[gt - 1] == '/') {
      throw std::runtime_error(urdf_path + ": <robot/> has no links");
    }
    return text.substr(0, gt + 1) + line + text.substr(gt + 1);
  }
  std::size_t end = gt + 1;
  if (text[gt - 1] != '/') {
    const std::size_t close = text.find("</mujoco", gt);
    end = close == std::string::npos ? close : tag_end(text, close);
    if (end == std::string::npos) {
      throw std::runtime_error(urdf_path + ": cannot find the end of the <mujoco> block");
    }
    ++end;
  }
  const auto newlines = std::count(text.begin() + begin, text.begin() + end, '\n');
  return text.substr(0, begin) + line + std::string(newlines, '\n') + text.substr(end);
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// a path under the temp directory that no other call, thread or process uses
std::filesystem::path unique_temp_path() {
  static std::atomic<unsigned> counter{0};
  std::random_device random;
  std::ostringstream name;
  name << "twinpick_urdf_" << ::getpid() << "_" << counter++ << "_" << std::hex << random()
       << random() << ".xml";
  return std::filesystem::temp_directory_path() / name.str();
}

// removes a file when it goes out of scope
class FileRemover {
 public:
  explicit FileRemover(std::filesystem::path path) : path_(std::move(path)) {}
  ~FileRemover() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  FileRemover(const FileRemover&) = delete;
  FileRemover& operator=(const FileRemover&) = delete;

 private:
  std::filesystem::path path_;
};

// loads `text` (named `name` in the VFS) or throws with MuJoCo's message
ModelPtr load_from_memory(const std::string& urdf_path, const std::string& name,
                          const std::string& text, const char* what) {
  VfsPtr vfs = make_vfs();
  add_to_vfs(vfs.get(), name, text);
  char error[1024] = "";
  ModelPtr model(mj_loadXML(name.c_str(), vfs.get(), error, sizeof(error)));
  if (!model) {
    throw std::runtime_error(urdf_path + ": MuJoCo could not load " + what + ": " +
                             one_line(error));
  }
  return model;
}

struct Loaded {
  std::string mjcf;
  ModelPtr model;  // compiled from the URDF
};

Loaded load(const std::string& urdf_path) {
  const std::string urdf = read_file(urdf_path);
  if (urdf.empty()) {
    // (an empty file must not reach mj_makeEmptyFileVFS: mju_error would end the process)
    throw std::runtime_error(urdf_path + (std::filesystem::is_regular_file(urdf_path)
                                              ? ": the URDF file is empty"
                                              : ": cannot open URDF (check the path)"));
  }
  const std::string text = with_mujoco_block(urdf_path, urdf);

  // the file keeps its absolute name so that MuJoCo's model directory is the URDF's (mesh
  // files, if a URDF had any, are looked up there)
  const std::string name = std::filesystem::absolute(urdf_path).string();
  Loaded loaded;
  {
    // mj_saveLastXML saves the model of the last mj_loadXML in this process
    static std::mutex mutex;
    const std::lock_guard<std::mutex> lock(mutex);
    loaded.model = load_from_memory(urdf_path, name, text, "the URDF");
    const std::filesystem::path saved = unique_temp_path();
    const FileRemover remover(saved);
    char error[1024] = "";
    if (mj_saveLastXML(saved.string().c_str(), loaded.model.get(), error, sizeof(error)) != 1) {
      throw std::runtime_error(urdf_path + ": MuJoCo could not save the imported model as MJCF (" +
                               saved.string() + "): " + one_line(error));
    }
    loaded.mjcf = read_file(saved);
    if (loaded.mjcf.empty()) {
      throw std::runtime_error(urdf_path + ": cannot read MuJoCo's saved MJCF back from " +
                               saved.string());
    }
  }
  // the text must compile on its own, to the same model
  const ModelPtr again = load_from_memory(urdf_path, name + ".mjcf.xml", loaded.mjcf,
                                          "the MJCF it saved for the URDF");
  if (again->nbody != loaded.model->nbody || again->njnt != loaded.model->njnt ||
      again->ngeom != loaded.model->ngeom) {
    throw std::runtime_error(urdf_path +
                             ": MuJoCo's saved MJCF does not match the URDF model "
                             "(another thread called mj_loadXML during the import?)");
  }
  return loaded;
}

}  // namespace

std::string urdf_to_mjcf(const std::string& urdf_path) { return load(urdf_path).mjcf; }

UrdfImport import_urdf(const std::string& urdf_path) {
  Loaded loaded = load(urdf_path);
  const mjModel* m = loaded.model.get();
  UrdfImport out;
  out.mjcf = std::move(loaded.mjcf);
  out.model_name = m->names;  // 2.2.2: the model name is the first entry of the name table
  for (int b = 1; b < m->nbody; ++b) {
    out.bodies.emplace_back(mj_id2name(m, mjOBJ_BODY, b));
    if (m->body_parentid[b] == 0) {
      if (!out.root_body.empty()) {
        throw std::runtime_error(urdf_path + ": more than one root link ('" + out.root_body +
                                 "', '" + out.bodies.back() + "')");
      }
      out.root_body = out.bodies.back();
    }
  }
  for (int j = 0; j < m->njnt; ++j) {
    const char* name = mj_id2name(m, mjOBJ_JOINT, j);
    if (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE) {
      throw std::runtime_error(urdf_path + ": joint '" + (name ? name : "") +
                               "' is not a single-dof hinge or slide in MuJoCo");
    }
    out.joints.emplace_back(name ? name : "");
  }
  return out;
}

}  // namespace twinpick::sim
