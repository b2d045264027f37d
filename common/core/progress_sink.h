// What the long computations report their progress to (GenerateTable,
// RenderScene): the library counts work done and never prints; a front end
// passes a sink that draws (common/cli/progress.h ProgressBar) or nothing.
#pragma once

#include <cstddef>

namespace filmcolor {

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  // n more units done; called from any thread.
  virtual void Add(std::size_t n) = 0;
  // The work is complete.
  virtual void Finish() {}
};

}  // namespace filmcolor
