// write_file_atomically: a reader sees the old file or the new one, never a
// part, even when the writer is killed at a random moment; a full disk and
// an unwritable folder are one clear error and leave the old file alone.
#include "flatmpc/index/atomic_file.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace flatmpc {
namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(AtomicFile, KilledWriterLeavesTheOldOrTheNewFile) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("flatmpc_atomic_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "store.fmpc").string();
  const std::string old_content(1 << 20, 'a'), new_content(8 << 20, 'b');
  ASSERT_TRUE(index::write_file_atomically(path, old_content));
  std::mt19937 rng(5);
  int saw_old = 0, saw_new = 0;
  for (int round = 0; round < 12; ++round) {
    const pid_t child = ::fork();
    if (child == 0) {  // writes the new content over and over until killed
      for (int i = 0; i < 1000; ++i) (void)index::write_file_atomically(path, new_content);
      ::_exit(0);
    }
    ::usleep(std::uniform_int_distribution<int>(1000, 60000)(rng));
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    const std::string now = slurp(path);
    ASSERT_TRUE(now == old_content || now == new_content)
        << "round " << round << ": " << now.size() << " bytes, a mixture";
    saw_old += now == old_content;
    saw_new += now == new_content;
    ASSERT_TRUE(index::write_file_atomically(path, old_content));  // back to the old one
  }
  EXPECT_GT(saw_new + saw_old, 0);
  std::filesystem::remove_all(dir);
}

// A full disk, as a file-size limit: the write fails with one line, the
// temporary file is removed and the old file is untouched.
TEST(AtomicFile, FullDiskIsOneClearErrorAndKeepsTheOldFile) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("flatmpc_full_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "store.fmpc").string();
  const std::string old_content(1000, 'a');
  ASSERT_TRUE(index::write_file_atomically(path, old_content));
  const pid_t child = ::fork();
  if (child == 0) {
    ::signal(SIGXFSZ, SIG_IGN);  // a write past the limit then fails with EFBIG
    const rlimit limit{1 << 16, 1 << 16};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    const auto r = index::write_file_atomically(path, std::string(1 << 20, 'b'));
    const bool clear = !r && r.error().code == index::ErrorCode::kIo &&
                       r.error().message.find("write failed") != std::string::npos &&
                       r.error().message.find(path) != std::string::npos;
    ::_exit(clear ? 0 : 1);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "no clear error for a full disk";
  EXPECT_EQ(slurp(path), old_content);
  int files = 0;
  for ([[maybe_unused]] const auto& f : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1) << "the temporary file was left behind";
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, UnwritableFolderIsOneClearError) {
  auto r = index::write_file_atomically("/nonexistent/dir/out.csv", "x");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, index::ErrorCode::kIo);
  EXPECT_NE(r.error().message.find("/nonexistent/dir/out.csv"), std::string::npos);
  EXPECT_EQ(r.error().message.find('\n'), std::string::npos);
  if (::geteuid() == 0) return;  // root may write anywhere: the next case needs a user
  const auto dir = std::filesystem::temp_directory_path() / "flatmpc_readonly";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "keep") << "old";
  std::filesystem::permissions(
      dir, std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
  EXPECT_FALSE(index::write_file_atomically((dir / "keep").string(), "new"));
  EXPECT_EQ(slurp((dir / "keep").string()), "old");
  std::filesystem::permissions(dir, std::filesystem::perms::owner_all);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace flatmpc
