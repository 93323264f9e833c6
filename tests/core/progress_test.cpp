// Progress for embedders (#18): warnings reach a listener and warnings(), Output::None prints
// nothing, and cancel() stops the work at its next step with Cancelled.
#include "treerecon/core/progress.h"

#include <gtest/gtest.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <string>
#include <vector>

#include "treerecon/core/error.h"

namespace treerecon {
namespace {

TEST(Progress, NonePrintsNothingButKeepsWarnings) {
  Progress progress(Progress::Output::None);
  std::vector<std::string> heard;
  progress.set_warning_listener([&](const std::string& w) { heard.push_back(w); });
  testing::internal::CaptureStderr();
  progress.begin("step", 10);
  progress.update(5);
  progress.message("info");
  progress.warn("first");
  progress.warn("second");
  progress.end();
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(progress.warnings(), (std::vector<std::string>{"first", "second"}));
  EXPECT_EQ(heard, (std::vector<std::string>{"first", "second"}));
}

TEST(Progress, QuietStillPrintsWarnings) {
  Progress progress(true);
  testing::internal::CaptureStderr();
  progress.begin("step", 10);
  progress.warn("look");
  progress.end();
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "warning: look\n");
  EXPECT_EQ(progress.warnings(), std::vector<std::string>{"look"});
}

TEST(Progress, SilentKeepsNothingAndCannotBeCancelled) {
  testing::internal::CaptureStderr();
  Progress::silent().warn("dropped");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_TRUE(Progress::silent().warnings().empty());
  Progress::silent().cancel();
  EXPECT_FALSE(Progress::silent().cancelled());
  EXPECT_NO_THROW(Progress::silent().begin("step"));
  Progress::silent().end();
}

TEST(Progress, CancelStopsAtTheNextStep) {
  Progress progress(Progress::Output::None);
  progress.begin("first", 4);
  progress.update(1);
  progress.cancel();
  EXPECT_TRUE(progress.cancelled());
  try {
    progress.update(2);
    FAIL() << "update after cancel() did not throw";
  } catch (const Cancelled& e) {
    EXPECT_EQ(std::string(e.what()), "first: cancelled");
  }
  EXPECT_THROW(progress.begin("second"), Cancelled);
  EXPECT_NO_THROW(progress.end());
}

TEST(Progress, CancelFromAnotherThreadStopsAParallelLoop) {
  Progress progress(Progress::Output::None);
  constexpr std::size_t kItems = 1'000'000;
  std::atomic<std::size_t> done{0};
  progress.begin("loop", kItems);
  EXPECT_THROW(tbb::parallel_for(std::size_t{0}, kItems,
                                 [&](std::size_t i) {
                                   if (i == 1000) progress.cancel();
                                   progress.update(++done);
                                 }),
               Cancelled);
  EXPECT_LT(done.load(), kItems);
}

}  // namespace
}  // namespace treerecon
