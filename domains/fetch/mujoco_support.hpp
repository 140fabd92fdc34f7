#pragma once
// MuJoCo 2.2 plumbing shared by the Fetch domain, its tests and benchmarks: owning pointers, model
// loading with readable errors, and error/warning handlers that turn MuJoCo's fatal errors into C++
// exceptions instead of exit().
//
// Why throwing works: MuJoCo requires mju_user_error not to return. Debian's libmujoco is built
// with unwind tables (.eh_frame), so a C++ exception thrown from the handler unwinds through
// MuJoCo's C frames; the tests check this (stack overflow inside mj_step). The mjData it happened
// in is left half-updated and must be reset (mj_resetData) before reuse.

#include <mujoco/mujoco.h>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace dempref {

// A fatal MuJoCo error (mju_error) raised as a C++ exception by the installed handler.
class MujocoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct MjModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using MjModelPtr = std::unique_ptr<mjModel, MjModelDeleter>;
using MjDataPtr = std::unique_ptr<mjData, MjDataDeleter>;

// Installs the throwing error handler and a warning handler that records the message per thread
// (never prints). Idempotent and cheap; every loader below calls it.
void InstallMujocoHandlers();

// The last MuJoCo warning text raised on the calling thread ("" if none). MuJoCo reports each kind
// of warning once per mjData until it is reset, so callers also read mjData::warning counters.
std::string LastMujocoWarning();

// One in-memory file of a model: name as referenced by <include file=...> or the top-level name.
struct MjcfFile {
  std::string name;
  std::string text;
};

// Both loaders install the handlers above and the collision early-outs of collision_prefilter.hpp.

// Compiles MJCF from memory through a MuJoCo virtual file system (files[0] is the top-level file,
// the others may be included by name). Throws std::invalid_argument with MuJoCo's message prefixed
// by `where` on parse or compile errors.
MjModelPtr LoadMjcfFromMemory(const std::vector<MjcfFile>& files, const std::string& where);

// Compiles an MJCF file from disk (includes and meshes resolve relative to it). Throws
// std::invalid_argument naming the path when the file is missing, unreadable or does not compile.
MjModelPtr LoadMjcfFromFile(const std::string& path);

// mj_makeData that throws MujocoError instead of returning null.
MjDataPtr MakeMjData(const mjModel& model);

}  // namespace dempref
