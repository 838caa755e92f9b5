// OutputFile: checked streaming writes. /dev/full stands for a full disk: every write to it
// fails with ENOSPC, which must surface with the file's name, not vanish.
#include <rgbdflow/output_file.hpp>

#include <gtest/gtest.h>

#include <sys/resource.h>

#include <csignal>

#include <fstream>
#include <sstream>

namespace rgbdflow {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const char* name) {
  const fs::path d = fs::path(::testing::TempDir()) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(OutputFile, WritesPrintsAndRenamesThePartialFileAtClose) {
  const fs::path d = temp_dir("output_file_ok");
  {
    OutputFile f(d / "sub" / "a.csv", /*partial=*/true);
    f.write("x,y\n");
    f.print("%d,%.3f\n", 7, 0.5);
    f.print("%s\n", std::string(2000, 'z').c_str());  // longer than the inline buffer
    EXPECT_TRUE(fs::exists(d / "sub" / "a.csv.partial"));
    EXPECT_FALSE(fs::exists(d / "sub" / "a.csv"));
    f.close();
    f.close();  // a no-op
  }
  EXPECT_FALSE(fs::exists(d / "sub" / "a.csv.partial"));
  EXPECT_EQ(read(d / "sub" / "a.csv"), "x,y\n7,0.500\n" + std::string(2000, 'z') + "\n");
}

TEST(OutputFile, AFullDiskFailsWithTheFileNamed) {
  const fs::path d = temp_dir("output_file_full");
  fs::create_symlink("/dev/full", d / "t.csv");
  OutputFile f(d / "t.csv");
  f.write("small");  // buffered: the failure shows at the flush
  try {
    f.close();
    FAIL() << "close() on /dev/full did not fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write " + (d / "t.csv").string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No space left on device"), std::string::npos) << e.what();
  }
  OutputFile big(d / "t.csv");
  EXPECT_THROW(big.write(std::string(1 << 20, 'x')), std::runtime_error);  // past the buffer: at once
}

TEST(OutputFile, AStreamWhoseWriteFailedIsNeverRenamedEvenWhenTheDiskHasRoomAgain) {
  // A file size limit (RLIMIT_FSIZE) stands for a disk that fills and then frees: writes past it
  // fail with EFBIG, and once the limit is raised again the flush would succeed.
  const fs::path d = temp_dir("output_file_torn");
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  const auto previous = std::signal(SIGXFSZ, SIG_IGN);  // else the kernel kills the writer
  OutputFile f(d / "t.csv", /*partial=*/true);
  rlimit small = old;
  small.rlim_cur = 4096;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  EXPECT_THROW(f.write(std::string(1 << 16, 'x')), std::runtime_error);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &old), 0);
  std::signal(SIGXFSZ, previous);
  try {
    f.close();
    FAIL() << "close() renamed a stream whose write had failed";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("an earlier write failed"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(d / "t.csv"));
  EXPECT_TRUE(fs::exists(d / "t.csv.partial"));
}

TEST(OutputFile, AnUnclosedPartialFileStaysUnlessNothingWasWritten) {
  const fs::path d = temp_dir("output_file_unclosed");
  { OutputFile f(d / "empty.csv", /*partial=*/true); }  // a run refused before its first tick
  EXPECT_FALSE(fs::exists(d / "empty.csv.partial"));
  EXPECT_FALSE(fs::exists(d / "empty.csv"));
  {
    OutputFile f(d / "begun.csv", /*partial=*/true);
    f.write("x,y\n");
  }  // a run that failed mid-way: the data stays, under the .partial name
  EXPECT_EQ(read(d / "begun.csv.partial"), "x,y\n");
  EXPECT_FALSE(fs::exists(d / "begun.csv"));
}

TEST(OutputFile, AFolderThatCannotBeCreatedIsAnError) {
  EXPECT_THROW(OutputFile("/proc/no/such/file.csv"), std::runtime_error);
  const fs::path d = temp_dir("output_file_closed");
  OutputFile f(d / "c.csv");
  f.close();
  EXPECT_THROW(f.write("late"), std::runtime_error);
}

}  // namespace
}  // namespace rgbdflow
