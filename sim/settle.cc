#include "sim/settle.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace twinpick::sim {

namespace {

constexpr double kDampingTimeConstant = 0.25;  // s

std::uint64_t fnv1a(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

std::uint64_t cache_key(const World& world, const Settle& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  const SceneSpec& spec = world.spec();
  h = fnv1a(h, spec.mjcf.data(), spec.mjcf.size());
  for (const auto& [name, bytes] : spec.assets) {
    h = fnv1a(h, name.data(), name.size());
    h = fnv1a(h, bytes.data(), bytes.size());
  }
  // (World::step's phantom-contact guard changes what settles)
  const double params[] = {s.max_time, s.linear_tol, s.angular_tol, s.hold_time,
                           kDampingTimeConstant, kPhantomDepth};
  h = fnv1a(h, params, sizeof(params));
  const char* version = mj_versionString();
  h = fnv1a(h, version, std::strlen(version));
  return h;
}

struct CacheHeader {
  char magic[8];
  std::uint64_t key;
  std::int32_t nq;
  std::int32_t converged;
  double max_linear, max_angular, sim_time;
};

constexpr char kMagic[8] = {'T', 'P', 'S', 'E', 'T', 'L', '0', '1'};

bool read_cache(const std::string& file, std::uint64_t key, World& world, SettleReport* report) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return false;
  CacheHeader h{};
  in.read(reinterpret_cast<char*>(&h), sizeof(h));
  if (!in || std::memcmp(h.magic, kMagic, 8) != 0 || h.key != key || h.nq != world.model()->nq) {
    return false;
  }
  std::vector<double> qpos(h.nq);
  in.read(reinterpret_cast<char*>(qpos.data()), sizeof(double) * qpos.size());
  if (!in) return false;
  world.set_state(qpos);
  report->converged = h.converged != 0;
  report->max_linear = h.max_linear;
  report->max_angular = h.max_angular;
  report->sim_time = h.sim_time;
  report->from_cache = true;
  return true;
}

void write_cache(const std::string& file, std::uint64_t key, const std::vector<double>& qpos,
                 int nq, const SettleReport& r) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(file).parent_path(), ec);
  if (ec) return;
  CacheHeader h{};
  std::memcpy(h.magic, kMagic, 8);
  h.key = key;
  h.nq = nq;
  h.converged = r.converged ? 1 : 0;
  h.max_linear = r.max_linear;
  h.max_angular = r.max_angular;
  h.sim_time = r.sim_time;
  const std::string tmp = file + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(&h), sizeof(h));
    out.write(reinterpret_cast<const char*>(qpos.data()), sizeof(double) * qpos.size());
    if (!out) return;
  }
  std::filesystem::rename(tmp, file, ec);
  if (ec) std::filesystem::remove(tmp, ec);
}

}  // namespace

std::string settle_cache_dir() {
  if (const char* dir = std::getenv("TWINPICK_CACHE_DIR")) return dir;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME")) return std::string(xdg) + "/twinpick";
  if (const char* home = std::getenv("HOME")) return std::string(home) + "/.cache/twinpick";
  return "";
}

SettleReport settle(World& world, const Settle& settings, const std::string& cache_dir) {
  const auto t0 = std::chrono::steady_clock::now();
  SettleReport report;
  const std::uint64_t key = cache_key(world, settings);
  if (settings.cache && !cache_dir.empty()) {
    char name[32];
    std::snprintf(name, sizeof(name), "%016llx.qpos", static_cast<unsigned long long>(key));
    report.cache_file = cache_dir + "/settle/" + name;
    if (read_cache(report.cache_file, key, world, &report)) {
      report.wall_time =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return report;
    }
  }
  mjModel* m = world.model();
  mjData* d = world.data();
  const int n = static_cast<int>(world.spec().parcels.size());
  // drag on the parcels' free joints while settling (restored afterwards)
  std::vector<double> saved_damping(m->dof_damping, m->dof_damping + m->nv);
  for (int i = 0; i < n; ++i) {
    const int body = world.parcel_body(i);
    const int dof = m->body_dofadr[body];
    const double mass = m->body_mass[body];
    for (int k = 0; k < 3; ++k) {
      m->dof_damping[dof + k] = mass / kDampingTimeConstant;
      m->dof_damping[dof + 3 + k] = m->body_inertia[3 * body + k] / kDampingTimeConstant;
    }
  }
  const std::vector<int>& rq = world.robot_qpos();
  const std::vector<int>& rd = world.robot_dofs();
  std::vector<double> home(rq.size());
  for (std::size_t i = 0; i < rq.size(); ++i) home[i] = d->qpos[rq[i]];
  double calm_since = -1.0;
  while (d->time < settings.max_time) {
    world.step();
    ++report.steps;
    // the arm holds still at home (it is not part of what settles)
    for (std::size_t i = 0; i < rq.size(); ++i) {
      d->qpos[rq[i]] = home[i];
      d->qvel[rd[i]] = 0.0;
    }
    double max_lin = 0.0, max_ang = 0.0;
    for (int i = 0; i < n; ++i) {
      const int dof = m->body_dofadr[world.parcel_body(i)];
      const double* v = d->qvel + dof;
      max_lin = std::max(max_lin, std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
      max_ang = std::max(max_ang, std::sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]));
    }
    report.max_linear = max_lin;
    report.max_angular = max_ang;
    if (max_lin < settings.linear_tol && max_ang < settings.angular_tol) {
      if (calm_since < 0) calm_since = d->time;
      if (d->time - calm_since >= settings.hold_time) {
        report.converged = true;
        break;
      }
    } else {
      calm_since = -1.0;
    }
  }
  report.sim_time = d->time;
  if (d->warning[mjWARN_CONTACTFULL].number > 0 || d->warning[mjWARN_CNSTRFULL].number > 0) {
    throw std::runtime_error(
        "settle: MuJoCo ran out of contact or constraint slots (" +
        std::to_string(d->warning[mjWARN_CONTACTFULL].number) + " contact, " +
        std::to_string(d->warning[mjWARN_CNSTRFULL].number) +
        " constraint overflows); the scene's <size nconmax/njmax> is too small for this clutter");
  }
  std::copy(saved_damping.begin(), saved_damping.end(), m->dof_damping);
  // the settled state is this qpos with zero velocity; the cache stores it as it is (before
  // set_state's normalization), so fresh and cached runs both end at set_state(settled)
  const std::vector<double> settled = world.qpos();
  world.set_state(settled);
  if (settings.cache && !report.cache_file.empty()) {
    write_cache(report.cache_file, key, settled, world.model()->nq, report);
  }
  report.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace twinpick::sim
