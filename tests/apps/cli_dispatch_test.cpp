// The two executables (docs/cli.md): the light treerecon runs the scan commands itself and execs
// treerecon-full, beside it, for the others, with the same argv, output and exit codes.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::run_cli;
using test::run_program;

std::string full_cli() { return (fs::path(TREERECON_CLI).parent_path() / "treerecon-full").string(); }

std::string after(const std::string& s, const std::string& marker) {
  const auto at = s.find(marker);
  return at == std::string::npos ? std::string() : s.substr(at);
}

TEST(CliDispatch, HelpListsEveryCommandOfTheFullExecutable) {
  const auto light = run_cli("--help");
  const auto full = run_program(full_cli(), "--help");
  ASSERT_EQ(light.exit_code, 0);
  ASSERT_EQ(full.exit_code, 0) << full.err;
  const auto commands = after(light.out, "Subcommands:");
  EXPECT_NE(commands.find("\n  image "), std::string::npos) << light.out;
  EXPECT_NE(commands.find("\n  cloud "), std::string::npos) << light.out;
  // Same names, same descriptions, same order.
  EXPECT_EQ(commands, after(full.out, "Subcommands:"));
}

TEST(CliDispatch, OtherCommandsRunInTheFullExecutableWithTheSameArgv) {
  // --help of a full-only command: its own options, and the usage line names the light binary.
  const auto h = run_cli("image --help");
  EXPECT_EQ(h.exit_code, 0) << h.err;
  EXPECT_NE(h.out.find("--species"), std::string::npos) << h.out;
  EXPECT_NE(h.out.find(std::string(TREERECON_CLI) + " image"), std::string::npos) << h.out;
  const auto h2 = run_cli("--help image");  // help before the command: the command's help too
  EXPECT_EQ(h2.exit_code, 0) << h2.err;
  EXPECT_EQ(h2.out, h.out);

  // Global options before the command, errors and exit codes exactly as treerecon-full's.
  const auto dir = test::temp_dir();
  const std::string args = "--quiet --report " + (dir / "r.json").string() + " render " + (dir / "none.json").string() +
                           " -o " + (dir / "v.png").string();
  const auto light = run_cli(args);
  const auto full = run_program(full_cli(), args);
  EXPECT_EQ(light.exit_code, 1);
  EXPECT_EQ(light.err, "error: " + (dir / "none.json").string() + ": no such file\n") << light.err;
  EXPECT_EQ(light.exit_code, full.exit_code);
  EXPECT_EQ(light.err, full.err);

  const auto missing_input = run_cli("volume");
  EXPECT_EQ(missing_input.exit_code, 1);
  EXPECT_EQ(missing_input.err, run_program(full_cli(), "volume").err);
}

TEST(CliDispatch, MissingFullExecutableIsAClearError) {
  const auto dir = test::temp_dir();
  const auto lone = dir / "treerecon";
  fs::copy_file(TREERECON_CLI, lone);
  fs::permissions(lone, fs::perms::owner_all);
  // The scan commands need no sibling.
  const auto info = run_program(lone.string(), "info " + std::string(TREERECON_SOURCE_DIR) + "/examples/scan_small.xyz");
  EXPECT_EQ(info.exit_code, 0) << info.err;
  EXPECT_NE(info.out.find("bounds:"), std::string::npos) << info.out;
  const auto r = run_program(lone.string(), "--quiet image x.png -o y.glb");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "error: " + (dir / "treerecon-full").string() +
                       ": missing; this command runs treerecon-full, installed beside treerecon\n");
}

// The point of the split: a scan command loads none of the photo, ray-casting or web libraries.
TEST(CliDispatch, LightExecutableNeedsNoOpenCvEmbreeOrHttplib) {
  if (std::system("command -v readelf >/dev/null 2>&1") != 0) GTEST_SKIP() << "readelf not found";
  const auto r = run_program("readelf", std::string("-d ") + TREERECON_CLI);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("libtbb"), std::string::npos) << r.out;  // the reading works
  for (const char* lib : {"opencv", "embree", "httplib", "libssl", "libcrypto", "lapack", "libX11"}) {
    EXPECT_EQ(r.out.find(lib), std::string::npos) << lib << " is NEEDED:\n" << r.out;
  }
  const auto full = run_program("readelf", "-d " + full_cli());
  EXPECT_NE(full.out.find("libopencv_core"), std::string::npos) << full.out;
}

}  // namespace
}  // namespace treerecon
