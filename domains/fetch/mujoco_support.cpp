#include "domains/fetch/mujoco_support.hpp"

#include <cstring>
#include <fstream>
#include <mutex>

#include "domains/fetch/collision_prefilter.hpp"

namespace dempref {
namespace {

thread_local std::string t_last_warning;

void ThrowingErrorHandler(const char* message) {
  throw MujocoError(std::string("MuJoCo error: ") + message);
}

void RecordingWarningHandler(const char* message) { t_last_warning = message; }

// MuJoCo 2.2's compiler swaps the global handler pointers while it runs and restores them after;
// two compiles at once could leave its private handler installed for good, so loads take turns.
// (A thread that hits mju_error while another compiles gets the compiler's exception type instead.)
std::mutex& LoadMutex() {
  static std::mutex mutex;
  return mutex;
}

std::string Trimmed(const char* text) {
  std::string s(text);
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

// mjVFS holds fixed arrays of 2000 names (about 2 MB): heap only, freed with its files.
struct VfsDeleter {
  void operator()(mjVFS* vfs) const {
    mj_deleteVFS(vfs);
    delete vfs;
  }
};

}  // namespace

void InstallMujocoHandlers() {
  // Once: the pointers are process-wide, and rewriting them while other threads simulate is a race.
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = ThrowingErrorHandler;
    mju_user_warning = RecordingWarningHandler;
  });
}

std::string LastMujocoWarning() { return t_last_warning; }

MjModelPtr LoadMjcfFromMemory(const std::vector<MjcfFile>& files, const std::string& where) {
  if (files.empty()) throw std::invalid_argument(where + ": no MJCF files given");
  std::unique_ptr<mjVFS, VfsDeleter> vfs(new mjVFS);
  mj_defaultVFS(vfs.get());
  for (const MjcfFile& file : files) {
    if (file.name.empty() || file.name.size() >= mjMAXVFSNAME) {
      throw std::invalid_argument(where + ": bad in-memory file name \"" + file.name + "\"");
    }
    const int size = static_cast<int>(file.text.size());
    if (mj_makeEmptyFileVFS(vfs.get(), file.name.c_str(), size) != 0) {
      throw std::invalid_argument(where + ": could not add \"" + file.name +
                                  "\" to the MuJoCo VFS");
    }
    std::memcpy(vfs->filedata[vfs->nfile - 1], file.text.data(), file.text.size());
  }
  char error[1024] = "";
  mjModel* model = nullptr;
  {
    std::lock_guard<std::mutex> lock(LoadMutex());
    InstallMujocoHandlers();
    InstallCollisionPrefilters();
    model = mj_loadXML(files[0].name.c_str(), vfs.get(), error, sizeof(error));
  }
  if (model == nullptr) throw std::invalid_argument(where + ": " + Trimmed(error));
  return MjModelPtr(model);
}

MjModelPtr LoadMjcfFromFile(const std::string& path) {
  // MuJoCo's message for a missing file is a TinyXML code dump; say it plainly first.
  if (!std::ifstream(path).good()) {
    throw std::invalid_argument("MJCF file \"" + path + "\": cannot open it for reading");
  }
  char error[1024] = "";
  mjModel* model = nullptr;
  {
    std::lock_guard<std::mutex> lock(LoadMutex());
    InstallMujocoHandlers();
    InstallCollisionPrefilters();
    model = mj_loadXML(path.c_str(), nullptr, error, sizeof(error));
  }
  if (model == nullptr)
    throw std::invalid_argument("MJCF file \"" + path + "\": " + Trimmed(error));
  return MjModelPtr(model);
}

MjDataPtr MakeMjData(const mjModel& model) {
  InstallMujocoHandlers();
  mjData* data = mj_makeData(&model);
  if (data == nullptr) throw MujocoError("mj_makeData failed (out of memory?)");
  return MjDataPtr(data);
}

}  // namespace dempref
