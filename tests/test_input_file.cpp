// common/core/input_file.h on paths made for each case in a temporary folder:
// a file, a missing path, a folder, a dangling symbolic link, a loop of links.
#include "common/core/input_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

class InputFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("fc_input_file_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const char* name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(InputFileTest, NamesWhatIsWrongWithThePath) {
  std::ofstream(Path("a.png")) << "x";
  EXPECT_EQ(InputFileProblem(Path("a.png")), "");
  EXPECT_EQ(InputFileProblem(Path("none.png")), "does not exist");
  EXPECT_EQ(InputFileProblem(Path("a.png") + "/b.png"), "does not exist");  // a file used as a folder
  EXPECT_EQ(InputFileProblem(dir_.string()), "is a folder, not a file");
  fs::create_symlink(Path("gone.png"), Path("dangling.png"));
  EXPECT_EQ(InputFileProblem(Path("dangling.png")), "is a symbolic link to a missing file");
  fs::create_symlink(Path("loop2"), Path("loop1"));
  fs::create_symlink(Path("loop1"), Path("loop2"));
  EXPECT_EQ(InputFileProblem(Path("loop1")), "is a loop of symbolic links");
  fs::create_symlink(Path("a.png"), Path("link.png"));
  EXPECT_EQ(InputFileProblem(Path("link.png")), "");
}

}  // namespace
}  // namespace filmcolor
