// write_file_atomically: a reader sees the old file or the new one, never a
// part, even when the writer is killed at a random moment; an unwritable
// folder is one clear error and leaves the old file alone.
#include "flatmpc/index/atomic_file.hpp"

#include <gtest/gtest.h>
#include <signal.h>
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
