// What this `toda` binary is: the project version, the git commit it was
// built from ("-modified" when the tree had uncommitted changes to tracked
// files), the build type, the compiler, the LibTorch it was built against
// and whether its CUDA sources were compiled. `toda version` prints it; the
// definition is generated at every build (cmake/WriteBuildInfo.cmake), so a
// new commit relinks the binary and recompiles nothing else.
#pragma once

#include <string>

namespace toda::client {

struct BuildInfo {
  std::string version;
  std::string commit;
  std::string build_type;
  std::string compiler;
  std::string torch_version;
  std::string cuda;  // "ON" or "OFF"
};

BuildInfo build_info();

}  // namespace toda::client
