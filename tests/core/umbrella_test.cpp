// include/treerecon/treerecon.h includes every public header (#18: one include for embedders),
// and compiles on its own: this file includes nothing else before it.
#include "treerecon/treerecon.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

TEST(Umbrella, ListsEveryPublicHeader) {
  const fs::path include = fs::path(TREERECON_SOURCE_DIR) / "include";
  std::ifstream in(include / "treerecon" / "treerecon.h");
  ASSERT_TRUE(in) << "treerecon.h missing";
  std::stringstream text;
  text << in.rdbuf();
  int headers = 0;
  for (const auto& entry : fs::recursive_directory_iterator(include / "treerecon")) {
    if (entry.path().extension() != ".h" || entry.path().parent_path() == include / "treerecon") continue;
    const std::string name = fs::relative(entry.path(), include).generic_string();
    EXPECT_NE(text.str().find("#include \"" + name + "\""), std::string::npos)
        << name << " is not in include/treerecon/treerecon.h";
    ++headers;
  }
  EXPECT_GT(headers, 50);
}
