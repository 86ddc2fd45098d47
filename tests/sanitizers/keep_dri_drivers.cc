// Sanitizer build only (linked into every test executable when TWINPICK_SANITIZE is ON).
//
// eglTerminate makes Mesa's EGL unload its DRI driver (swrast_dri.so for llvmpipe). The driver
// keeps a few blocks of its own state (4 x 56 bytes after two EGL contexts) that only its globals
// point to; once the driver is unmapped LeakSanitizer reports them as leaks from
// "<unknown module>", which no suppression can name. A program that only uses MuJoCo and EGL,
// with mjr_freeContext before eglTerminate, reports the same four blocks. Opening the drivers
// with RTLD_NODELETE keeps them mapped until exit, so LeakSanitizer scans their globals and still
// reports any block that nothing points to.
#include <dlfcn.h>

#include <cstring>

extern "C" void* dlopen(const char* file, int mode) {
  using DlopenFn = void* (*)(const char*, int);
  // the next definition is the sanitizer's interceptor, then glibc's
  static const auto next_dlopen = reinterpret_cast<DlopenFn>(dlsym(RTLD_NEXT, "dlopen"));
  if (file && std::strstr(file, "/dri/") && std::strstr(file, "_dri.so")) mode |= RTLD_NODELETE;
  return next_dlopen(file, mode);
}
