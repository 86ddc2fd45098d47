// An off-screen OpenGL context for MuJoCo's renderer: OSMesa (CPU, llvmpipe) or EGL (a GPU
// device when one exists, else Mesa's software device).
//
// The backend library is loaded at run time (dlopen, RTLD_GLOBAL) and nothing in twinpick links
// libGL, libOSMesa or libEGL: MuJoCo's GL loader picks the library that is present in the
// process, and with two present it picks the wrong one (measured: OSMesa + EGL both linked ->
// "gladLoadGL error"). Hence one backend per process; everything above this class is one code
// path. A context is current on the thread that created it.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "sim/scenario.h"

namespace twinpick::sim {

class GlContextError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class GlContext {
 public:
  virtual ~GlContext() = default;
  virtual RenderBackend backend() const = 0;
  // e.g. "OSMesa: llvmpipe (LLVM 15.0.6, 256 bits)"
  virtual std::string description() const = 0;
  // makes the context current on the calling thread
  virtual void make_current() = 0;
};

// Creates and makes current a context for `requested` (kAuto: EGL if it initializes, else
// OSMesa). Throws GlContextError saying what failed and what to do (install a package, use
// render.backend: osmesa). Only one backend can be used per process.
std::unique_ptr<GlContext> make_gl_context(RenderBackend requested);

}  // namespace twinpick::sim
