#include "sim/gl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <mutex>
#include <vector>

namespace twinpick::sim {

namespace {

// the backend this process committed to (MuJoCo's GL loader binds to one library per process)
std::mutex g_backend_mutex;
bool g_backend_chosen = false;
RenderBackend g_backend = RenderBackend::kOsmesa;

void commit_backend(RenderBackend backend) {
  std::lock_guard<std::mutex> lock(g_backend_mutex);
  if (g_backend_chosen && g_backend != backend) {
    throw GlContextError(
        std::string("render.backend: this process already renders with ") + to_string(g_backend) +
        "; one backend per process (run a new process for " + to_string(backend) + ")");
  }
  g_backend_chosen = true;
  g_backend = backend;
}

template <class F>
F load_symbol(void* lib, const char* name, const char* lib_name) {
  void* sym = dlsym(lib, name);
  if (!sym) throw GlContextError(std::string(lib_name) + ": missing symbol " + name);
  return reinterpret_cast<F>(sym);
}

using GetStringFn = const unsigned char* (*)(unsigned int);

std::string gl_renderer_string(void* lib) {
  auto get_string = reinterpret_cast<GetStringFn>(dlsym(lib, "glGetString"));
  if (!get_string) return "unknown renderer";
  const unsigned char* s = get_string(0x1F01);  // GL_RENDERER
  return s ? reinterpret_cast<const char*>(s) : "unknown renderer";
}

// ---- OSMesa ------------------------------------------------------------------------------

class OsmesaContext final : public GlContext {
 public:
  OsmesaContext() {
    lib_ = dlopen("libOSMesa.so.8", RTLD_NOW | RTLD_GLOBAL);
    if (!lib_) lib_ = dlopen("libOSMesa.so.6", RTLD_NOW | RTLD_GLOBAL);
    if (!lib_) {
      throw GlContextError(
          "render.backend osmesa: cannot load libOSMesa (install Debian's libosmesa6, e.g. "
          "scripts/setup)");
    }
    auto create = load_symbol<OSMesaContext (*)(GLenum, GLint, GLint, GLint, OSMesaContext)>(
        lib_, "OSMesaCreateContextExt", "libOSMesa");
    make_current_ = load_symbol<GLboolean (*)(OSMesaContext, void*, GLenum, GLsizei, GLsizei)>(
        lib_, "OSMesaMakeCurrent", "libOSMesa");
    destroy_ = load_symbol<void (*)(OSMesaContext)>(lib_, "OSMesaDestroyContext", "libOSMesa");
    ctx_ = create(OSMESA_RGBA, 24, 8, 0, nullptr);
    if (!ctx_) throw GlContextError("render.backend osmesa: OSMesaCreateContextExt failed");
    // MuJoCo renders into its own framebuffer objects; the window buffer only has to exist
    buffer_.resize(kSide * kSide * 4);
    make_current();
    description_ = "OSMesa: " + gl_renderer_string(lib_);
  }
  ~OsmesaContext() override {
    if (ctx_) destroy_(ctx_);
    // the library stays loaded: MuJoCo holds function pointers into it
  }
  RenderBackend backend() const override { return RenderBackend::kOsmesa; }
  std::string description() const override { return description_; }
  void make_current() override {
    if (!make_current_(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, kSide, kSide)) {
      throw GlContextError("render.backend osmesa: OSMesaMakeCurrent failed");
    }
  }

 private:
  static constexpr int kSide = 16;
  void* lib_ = nullptr;
  OSMesaContext ctx_ = nullptr;
  GLboolean (*make_current_)(OSMesaContext, void*, GLenum, GLsizei, GLsizei) = nullptr;
  void (*destroy_)(OSMesaContext) = nullptr;
  std::vector<unsigned char> buffer_;
  std::string description_;
};

// ---- EGL ---------------------------------------------------------------------------------

class EglContext final : public GlContext {
 public:
  EglContext() {
    lib_ = dlopen("libEGL.so.1", RTLD_NOW | RTLD_GLOBAL);
    if (!lib_) {
      throw GlContextError(
          "render.backend egl: cannot load libEGL.so.1 (install Debian's libegl1 and a driver, "
          "or use render.backend: osmesa)");
    }
    try {
      init();
    } catch (...) {
      // unload so that a fallback to OSMesa finds only libOSMesa in the process
      dlclose(lib_);
      throw;
    }
  }

  void init() {
    auto get_proc = load_symbol<void* (*)(const char*)>(lib_, "eglGetProcAddress", "libEGL");
    auto initialize =
        load_symbol<EGLBoolean (*)(EGLDisplay, EGLint*, EGLint*)>(lib_, "eglInitialize", "libEGL");
    auto choose_config =
        load_symbol<EGLBoolean (*)(EGLDisplay, const EGLint*, EGLConfig*, EGLint, EGLint*)>(
            lib_, "eglChooseConfig", "libEGL");
    auto bind_api = load_symbol<EGLBoolean (*)(EGLenum)>(lib_, "eglBindAPI", "libEGL");
    auto create_context =
        load_symbol<EGLContext (*)(EGLDisplay, EGLConfig, EGLContext, const EGLint*)>(
            lib_, "eglCreateContext", "libEGL");
    make_current_ = load_symbol<EGLBoolean (*)(EGLDisplay, EGLSurface, EGLSurface, EGLContext)>(
        lib_, "eglMakeCurrent", "libEGL");
    terminate_ = load_symbol<EGLBoolean (*)(EGLDisplay)>(lib_, "eglTerminate", "libEGL");
    destroy_context_ =
        load_symbol<EGLBoolean (*)(EGLDisplay, EGLContext)>(lib_, "eglDestroyContext", "libEGL");
    auto query_string =
        load_symbol<const char* (*)(EGLDisplay, EGLint)>(lib_, "eglQueryString", "libEGL");

    auto query_devices =
        reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(get_proc("eglQueryDevicesEXT"));
    auto platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(get_proc("eglGetPlatformDisplayEXT"));
    auto query_device_string =
        reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(get_proc("eglQueryDeviceStringEXT"));
    if (!query_devices || !platform_display) {
      throw GlContextError("render.backend egl: EGL_EXT_device_enumeration is not available");
    }
    // prefer a hardware device; Mesa's software device ("EGL_MESA_device_software") last
    EGLDeviceEXT devices[16];
    EGLint count = 0;
    query_devices(16, devices, &count);
    std::vector<EGLDeviceEXT> ordered;
    std::vector<EGLDeviceEXT> software;
    for (EGLint i = 0; i < count; ++i) {
      const char* ext = query_device_string ? query_device_string(devices[i], EGL_EXTENSIONS) : "";
      const bool is_software =
          ext && std::string(ext).find("EGL_MESA_device_software") != std::string::npos;
      (is_software ? software : ordered).push_back(devices[i]);
    }
    ordered.insert(ordered.end(), software.begin(), software.end());
    for (EGLDeviceEXT device : ordered) {
      EGLDisplay display = platform_display(EGL_PLATFORM_DEVICE_EXT, device, nullptr);
      EGLint major = 0, minor = 0;
      if (display != EGL_NO_DISPLAY && initialize(display, &major, &minor)) {
        display_ = display;
        break;
      }
    }
    if (display_ == EGL_NO_DISPLAY) {
      throw GlContextError("render.backend egl: no EGL device could be initialized (" +
                           std::to_string(count) +
                           " found); use render.backend: osmesa on machines without a GPU");
    }
    const EGLint config_attribs[] = {EGL_SURFACE_TYPE,
                                     EGL_PBUFFER_BIT,
                                     EGL_RED_SIZE,
                                     8,
                                     EGL_GREEN_SIZE,
                                     8,
                                     EGL_BLUE_SIZE,
                                     8,
                                     EGL_ALPHA_SIZE,
                                     8,
                                     EGL_DEPTH_SIZE,
                                     24,
                                     EGL_STENCIL_SIZE,
                                     8,
                                     EGL_RENDERABLE_TYPE,
                                     EGL_OPENGL_BIT,
                                     EGL_NONE};
    EGLConfig config = nullptr;
    EGLint num_configs = 0;
    if (!choose_config(display_, config_attribs, &config, 1, &num_configs) || num_configs < 1) {
      const EGLint minimal[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
      if (!choose_config(display_, minimal, &config, 1, &num_configs) || num_configs < 1) {
        throw GlContextError("render.backend egl: no OpenGL-capable EGL config");
      }
    }
    if (!bind_api(EGL_OPENGL_API)) throw GlContextError("render.backend egl: eglBindAPI failed");
    ctx_ = create_context(display_, config, EGL_NO_CONTEXT, nullptr);
    if (ctx_ == EGL_NO_CONTEXT) throw GlContextError("render.backend egl: eglCreateContext failed");
    make_current();
    const char* vendor = query_string(display_, EGL_VENDOR);
    description_ =
        std::string("EGL (") + (vendor ? vendor : "?") + "): " + gl_renderer_string(lib_);
  }
  ~EglContext() override {
    if (ctx_ != EGL_NO_CONTEXT) {
      make_current_(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      destroy_context_(display_, ctx_);
    }
    if (display_ != EGL_NO_DISPLAY) terminate_(display_);
  }
  RenderBackend backend() const override { return RenderBackend::kEgl; }
  std::string description() const override { return description_; }
  void make_current() override {
    if (!make_current_(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx_)) {
      throw GlContextError("render.backend egl: eglMakeCurrent (surfaceless) failed");
    }
  }

 private:
  void* lib_ = nullptr;
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext ctx_ = EGL_NO_CONTEXT;
  EGLBoolean (*make_current_)(EGLDisplay, EGLSurface, EGLSurface, EGLContext) = nullptr;
  EGLBoolean (*terminate_)(EGLDisplay) = nullptr;
  EGLBoolean (*destroy_context_)(EGLDisplay, EGLContext) = nullptr;
  std::string description_;
};

}  // namespace

std::unique_ptr<GlContext> make_gl_context(RenderBackend requested) {
  if (requested == RenderBackend::kAuto) {
    {
      std::lock_guard<std::mutex> lock(g_backend_mutex);
      if (g_backend_chosen) requested = g_backend;
    }
    if (requested == RenderBackend::kAuto) {
      try {
        auto egl = std::make_unique<EglContext>();
        commit_backend(RenderBackend::kEgl);
        return egl;
      } catch (const GlContextError&) {
        requested = RenderBackend::kOsmesa;
      }
    }
  }
  commit_backend(requested);
  if (requested == RenderBackend::kEgl) return std::make_unique<EglContext>();
  return std::make_unique<OsmesaContext>();
}

}  // namespace twinpick::sim
