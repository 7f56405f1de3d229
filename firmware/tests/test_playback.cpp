#include <gtest/gtest.h>

#include <vector>

#include "legfw/playback.hpp"

using namespace legfw;
using Step = Playback::Step;

namespace {
void push(Playback& p, int16_t a, int16_t b = 0) {
  const int16_t raw[2] = {a, b};
  ASSERT_TRUE(p.push(raw));
}
double rad(int raw) { return raw * spec::kAngleScaleRad; }
}  // namespace

TEST(Playback, InterpolatesAtTheCommandRateAndHitsEverySample) {
  Playback p;
  p.begin(2, 20000, 10000, 2);  // 50 Hz samples, 100 Hz commands, 2 periods of lead
  double q[2];
  EXPECT_EQ(p.step(q), Step::kNone);
  push(p, 0, 100);
  push(p, 1000, 300);
  EXPECT_EQ(p.step(q), Step::kNone);  // lead not filled yet
  push(p, 2000, -100);
  ASSERT_EQ(p.step(q), Step::kPlay);
  EXPECT_EQ(q[0], 0.0);
  EXPECT_EQ(q[1], rad(100));
  ASSERT_EQ(p.step(q), Step::kPlay);  // half-way between samples 0 and 1
  EXPECT_DOUBLE_EQ(q[0], rad(500));
  EXPECT_DOUBLE_EQ(q[1], rad(200));
  ASSERT_EQ(p.step(q), Step::kPlay);
  EXPECT_EQ(q[0], rad(1000));  // exactly the sample, not an approximation
  ASSERT_EQ(p.step(q), Step::kPlay);
  ASSERT_EQ(p.step(q), Step::kPlay);
  EXPECT_EQ(q[0], rad(2000));
  EXPECT_EQ(q[1], rad(-100));
  // sample 3 is late: playback waits on the current point instead of skipping
  EXPECT_EQ(p.step(q), Step::kUnderrun);
  EXPECT_EQ(q[0], rad(2000));
  EXPECT_EQ(p.underrun_steps(), 1u);
  push(p, 3000, 0);
  ASSERT_EQ(p.step(q), Step::kPlay);
  EXPECT_DOUBLE_EQ(q[0], rad(2500));
  p.end_of_stream();
  ASSERT_EQ(p.step(q), Step::kPlay);
  EXPECT_EQ(q[0], rad(3000));
  EXPECT_EQ(p.step(q), Step::kHold);  // the end: hold the last sample
  EXPECT_EQ(q[0], rad(3000));
  EXPECT_EQ(p.step(q), Step::kHold);
  EXPECT_TRUE(p.finished());
}

TEST(Playback, CommandsSlowerThanSamplesDecimateButEndOnTheLastSample) {
  Playback p;
  p.begin(1, 10000, 25000, 0);
  double q[1];
  for (int k = 0; k < 6; ++k) push(p, static_cast<int16_t>(100 * k));
  p.end_of_stream();
  std::vector<double> got;
  for (int i = 0; i < 5; ++i) {
    p.step(q);
    got.push_back(q[0]);
  }
  EXPECT_EQ(got[0], rad(0));
  EXPECT_DOUBLE_EQ(got[1], rad(250));  // t = 25 ms
  EXPECT_EQ(got[2], rad(500));         // t = 50 ms = sample 5, the last
  EXPECT_EQ(got[3], rad(500));
}

TEST(Playback, BufferFullUntilPlaybackFreesSlots) {
  Playback p;
  p.begin(1, 10000, 10000, 0);
  for (std::size_t k = 0; k < Playback::kCapacity; ++k) push(p, static_cast<int16_t>(k));
  EXPECT_TRUE(p.full());
  const int16_t raw[1] = {0};
  EXPECT_FALSE(p.push(raw));
  double q[1];
  p.step(q);  // plays sample 0
  EXPECT_TRUE(p.full());
  p.step(q);  // sample 1: sample 0 is no longer needed
  EXPECT_FALSE(p.full());
  EXPECT_EQ(q[0], rad(1));
}
