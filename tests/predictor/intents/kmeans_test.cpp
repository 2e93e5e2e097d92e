// Weighted k-means: determinism, exactly k centres, weighting, and Hamerly
// matching plain Lloyd.

#include <gtest/gtest.h>

#include <random>

#include "predictor/intents/kmeans.hpp"

namespace intentloop {
namespace {

Eigen::Matrix2Xd blobs(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 3.0);
  std::uniform_int_distribution<int> pick(0, 11);
  Eigen::Matrix2Xd p(2, n);
  for (int i = 0; i < n; ++i) {
    const int c = pick(rng);
    p(0, i) = 20.0 * (c % 4) + noise(rng);
    p(1, i) = 25.0 * (c / 4) + noise(rng);
  }
  return p;
}

TEST(KMeans, SameSeedSameCentres) {
  const Eigen::Matrix2Xd p = blobs(2000, 1);
  const KMeansResult a = kmeans(p, {}, {.k = 64, .seed = 7});
  const KMeansResult b = kmeans(p, {}, {.k = 64, .seed = 7});
  EXPECT_TRUE(a.centres.isApprox(b.centres, 0.0));
  EXPECT_EQ(a.assignment, b.assignment);
  const KMeansResult c = kmeans(p, {}, {.k = 64, .seed = 8});
  EXPECT_FALSE(a.centres.isApprox(c.centres, 1e-12));
}

TEST(KMeans, HamerlyIsNoWorseThanLloyd) {
  for (unsigned seed = 0; seed < 6; ++seed) {
    const Eigen::Matrix2Xd p = blobs(1500, 100 + seed);
    const KMeansResult fast = kmeans(p, {}, {.k = 64, .seed = seed, .algorithm = KMeansAlgorithm::hamerly});
    const KMeansResult ref = kmeans(p, {}, {.k = 64, .seed = seed, .algorithm = KMeansAlgorithm::lloyd});
    EXPECT_TRUE(fast.converged);
    EXPECT_LE(fast.inertia, ref.inertia * (1.0 + 1e-9)) << "seed " << seed;
    EXPECT_NEAR(fast.inertia, kmeans_inertia(p, {}, fast.centres), 1e-6 * fast.inertia);
  }
}

TEST(KMeans, ConvergedCentresAreWeightedMeansOfTheirPoints) {
  const Eigen::Matrix2Xd p = blobs(800, 3);
  std::vector<double> w(800);
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = 0.5 + static_cast<double>(i % 5);
  const KMeansResult r = kmeans(p, w, {.k = 16, .seed = 1});
  ASSERT_TRUE(r.converged);
  for (int j = 0; j < 16; ++j) {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    double mass = 0.0;
    for (int i = 0; i < 800; ++i) {
      if (r.assignment[static_cast<std::size_t>(i)] != j) continue;
      sum += w[static_cast<std::size_t>(i)] * p.col(i);
      mass += w[static_cast<std::size_t>(i)];
    }
    ASSERT_GT(mass, 0.0);
    EXPECT_TRUE((sum / mass).isApprox(r.centres.col(j), 1e-9));
  }
}

TEST(KMeans, WeightsShiftTheCentreByTheRatio) {
  Eigen::Matrix2Xd p(2, 2);
  p << 0.0, 8.0, 0.0, 4.0;
  for (double ratio : {1.0, 3.0, 5.0}) {
    const KMeansResult r = kmeans(p, {ratio, 1.0}, {.k = 1});
    EXPECT_NEAR(r.centres(0, 0), 8.0 / (ratio + 1.0), 1e-12);
    EXPECT_NEAR(r.centres(1, 0), 4.0 / (ratio + 1.0), 1e-12);
  }
}

TEST(KMeans, FewerDistinctPointsThanKStillGivesK) {
  Eigen::Matrix2Xd p(2, 12);
  // Three distinct positions: (0,0) x6, (5,0) x4, (0,9) x2.
  for (int i = 0; i < 12; ++i) {
    p(0, i) = i < 6 ? 0.0 : i < 10 ? 5.0 : 0.0;
    p(1, i) = i < 10 ? 0.0 : 9.0;
  }
  const KMeansResult r = kmeans(p, {}, {.k = 64, .seed = 3});
  EXPECT_TRUE(r.padded);
  EXPECT_EQ(r.distinct_points, 3u);
  ASSERT_EQ(r.centres.cols(), 64);
  EXPECT_DOUBLE_EQ(r.inertia, 0.0);
  // The padding repeats the heaviest position most: 61 extra centres cycle
  // through (0,0), (5,0), (0,9).
  int at_origin = 0, at_five = 0, at_nine = 0;
  for (int j = 0; j < 64; ++j) {
    const Eigen::Vector2d c = r.centres.col(j);
    at_origin += c.isApprox(Eigen::Vector2d(0, 0)) || c.norm() == 0.0;
    at_five += c.isApprox(Eigen::Vector2d(5, 0));
    at_nine += c.isApprox(Eigen::Vector2d(0, 9));
  }
  EXPECT_EQ(at_origin + at_five + at_nine, 64);
  EXPECT_EQ(at_origin, 1 + 21);
  EXPECT_EQ(at_five, 1 + 20);
  EXPECT_EQ(at_nine, 1 + 20);
  // A single point.
  const KMeansResult one = kmeans(Eigen::Matrix2Xd::Constant(2, 1, 2.5), {}, {.k = 64});
  EXPECT_EQ(one.centres.cols(), 64);
  EXPECT_TRUE(one.padded);
}

TEST(KMeans, RejectsBadInput) {
  const Eigen::Matrix2Xd p = blobs(10, 1);
  EXPECT_THROW(kmeans(Eigen::Matrix2Xd(2, 0), {}, {}), std::invalid_argument);
  EXPECT_THROW(kmeans(p, {}, {.k = 0}), std::invalid_argument);
  EXPECT_THROW(kmeans(p, {1.0, 2.0}, {}), std::invalid_argument);
  EXPECT_THROW(kmeans(p, std::vector<double>(10, 0.0), {}), std::invalid_argument);
  EXPECT_THROW(kmeans(p, std::vector<double>(10, -1.0), {}), std::invalid_argument);
  Eigen::Matrix2Xd nan = p;
  nan(0, 3) = std::nan("");
  EXPECT_THROW(kmeans(nan, {}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace intentloop
