#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "usard/daemon/persistence.hpp"
#include "usard/testing/files.hpp"

namespace usard::daemon {
namespace {

class PersistenceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("usard-persist-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    ASSERT_TRUE(ensureDirectory(dir_.string()).has_value());
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::permissions(dir_, std::filesystem::perms::owner_all, ec);
    std::filesystem::remove_all(dir_, ec);
  }
  std::filesystem::path dir_;
};

TEST_F(PersistenceTest, WritesAndReplaces) {
  const auto file = dir_ / "status.json";
  ASSERT_TRUE(writeFileAtomically(file.string(), "one").has_value());
  ASSERT_TRUE(writeFileAtomically(file.string(), "two").has_value());
  EXPECT_EQ(usard::testing::readWholeFile(file), "two");
  for (const auto& e : std::filesystem::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().filename(), "status.json") << "no temporary file is left behind";
  }
}

TEST_F(PersistenceTest, AFailedWriteKeepsTheOldFile) {
  const auto file = dir_ / "victims.json";
  ASSERT_TRUE(writeFileAtomically(file.string(), "known victims").has_value());
  if (::geteuid() == 0) {
    // root ignores permissions; make the target a directory to force failure.
    const auto blocked = dir_ / "blocked";
    std::filesystem::create_directories(blocked / "x");
    auto r = writeFileAtomically(blocked.string(), "new");
    EXPECT_FALSE(r.has_value());
  } else {
    std::filesystem::permissions(dir_, std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
    auto r = writeFileAtomically(file.string(), "new");
    EXPECT_FALSE(r.has_value());
    ASSERT_FALSE(r.error().message.empty());
    std::filesystem::permissions(dir_, std::filesystem::perms::owner_all);
  }
  EXPECT_EQ(usard::testing::readWholeFile(file), "known victims");
}

TEST_F(PersistenceTest, MissingDirectoryIsAClearError) {
  auto r = writeFileAtomically((dir_ / "no" / "such" / "dir" / "f").string(), "x");
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("cannot create"), std::string::npos);
}

TEST_F(PersistenceTest, EnsureDirectoryRefusesAFile) {
  const auto file = dir_ / "plain";
  ASSERT_TRUE(writeFileAtomically(file.string(), "x").has_value());
  EXPECT_FALSE(ensureDirectory(file.string()).has_value());
}

}  // namespace
}  // namespace usard::daemon
