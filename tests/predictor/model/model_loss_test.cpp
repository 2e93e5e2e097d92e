// The model's loss terms against values computed by hand.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <tuple>

#include "predictor/model/mtr_net.hpp"
#include "predictor/model/scene_inputs.hpp"

namespace intentloop::mtr {
namespace {

TEST(ModelLoss, GaussianNllMatchesTheFormula) {
  // mu (1, 2), log sigma (0, ln 2), rho 0.25; ground truth (2, 0): dx = 1, dy = -2.
  const torch::Tensor traj = torch::tensor({1.0f, 2.0f, 0.0f, std::log(2.0f), 0.25f, 0.0f, 0.0f}).view({1, 7});
  const torch::Tensor gt = torch::tensor({2.0f, 0.0f}).view({1, 2});
  const double s1 = 1, s2 = 2, rho = 0.25, dx = 1, dy = -2;
  const double expected = std::log(s1) + std::log(s2) + 0.5 * std::log(1 - rho * rho) +
                          (dx * dx / (s1 * s1) + dy * dy / (s2 * s2) - 2 * rho * dx * dy / (s1 * s2)) / (2 * (1 - rho * rho));
  EXPECT_NEAR(gaussian_nll(traj, gt).item<double>(), expected, 1e-5);
  // MTR's clamps: sigma no smaller than 0.2 m, |rho| no larger than 0.5.
  const torch::Tensor tight = torch::tensor({2.0f, 0.0f, -9.0f, -9.0f, 0.9f, 0.0f, 0.0f}).view({1, 7});
  EXPECT_NEAR(gaussian_nll(tight, gt).item<double>(), 2 * -1.609 + 0.5 * std::log(0.75), 1e-4);
}

TEST(ModelLoss, ThePositiveQueryIsTheIntentionPointNearestTheLastValidEndpoint) {
  const torch::Tensor points = torch::tensor({0.0f, 0.0f, 10.0f, 0.0f, 20.0f, 5.0f}).view({1, 3, 2});
  torch::Tensor future = torch::zeros({2, kFutureSteps, 4});
  torch::Tensor valid = torch::zeros({2, kFutureSteps}, torch::kBool);
  future[0][40][0] = 19.0f;  // target 0 leaves after step 40, at (19, 4)
  future[0][40][1] = 4.0f;
  valid[0].narrow(0, 0, 41).fill_(true);
  const torch::Tensor pts = points.expand({2, 3, 2}).contiguous();
  const torch::Tensor positive = positive_queries(pts, future, valid);  // target 1: no valid step, the origin
  EXPECT_EQ(positive[0].item<std::int64_t>(), 2);
  EXPECT_EQ(positive[1].item<std::int64_t>(), 0);
}

TEST(ModelLoss, LayersAverageAndOnlyThePositiveQueryIsRegressed) {
  // One target, two queries, one layer; the ground truth sits still at (0, 0).
  Output out;
  torch::Tensor traj = torch::zeros({1, 2, kFutureSteps, 7});
  traj.select(1, 1).select(-1, 0).fill_(100.0f);  // query 1 is far off, but query 0 is the positive
  out.trajectories = {traj, traj};
  out.scores = {torch::tensor({0.0f, 0.0f}).view({1, 2}), torch::tensor({0.0f, 0.0f}).view({1, 2})};
  out.dense = torch::zeros({1, kFutureSteps, 4});
  Batch b;
  b.intention_points = torch::tensor({1.0f, 0.0f, 50.0f, 0.0f}).view({1, 2, 2});
  b.target_future = torch::zeros({1, kFutureSteps, 4});
  b.target_future_valid = torch::ones({1, kFutureSteps}, torch::kBool);
  b.agent_future = torch::ones({1, kFutureSteps, 4});  // dense error 1 per channel and step
  b.agent_future_valid = torch::ones({1, kFutureSteps}, torch::kBool);
  MtrTrainConfig w;
  const LossTerms t = loss(out, b, w);
  EXPECT_NEAR(t.reg.item<double>(), kFutureSteps * 0.5 * std::log(1.0), 1e-4);  // sigma 1, rho 0, no error: log terms only
  EXPECT_NEAR(t.vel.item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(t.cls.item<double>(), std::log(2.0), 1e-5);
  EXPECT_NEAR(t.dense.item<double>(), kFutureSteps * 4.0, 1e-3);
  EXPECT_NEAR(t.total.item<double>(), w.weight_cls * std::log(2.0) + w.weight_dense * kFutureSteps * 4.0, 1e-3);
}

TEST(ModelLoss, AnchorPathsStartAtTheAgentAndReachReachablePoints) {
  const torch::Tensor points = torch::tensor({40.0f, 0.0f, 30.0f, 10.0f}).view({1, 2, 2});
  const torch::Tensor speed = torch::tensor({5.0f});
  const torch::Tensor a = anchor_paths(points, speed);
  ASSERT_EQ(a.sizes(), (std::vector<std::int64_t>{1, 2, kFutureSteps, 2}));
  EXPECT_NEAR(a[0][0][kFutureSteps - 1][0].item<double>(), 40.0, 1e-3);  // 40 m in 8 s from 5 m/s: reachable
  EXPECT_NEAR(a[0][0][0][0].item<double>(), 0.5, 0.05);                 // 0.1 s at about 5 m/s
  EXPECT_NEAR(a[0][1][kFutureSteps - 1][1].item<double>(), 10.0, 1e-3);
}


// A random scene of `agents` agents, `polylines` polylines and `targets`
// targets, every index valid, with futures: enough for the net and its loss.
Batch random_batch(const MtrModelConfig& c, std::int64_t agents, std::int64_t polylines, std::int64_t targets, std::int64_t queries) {
  const std::int64_t tokens = agents + polylines;
  Batch b;
  b.agents = agents;
  b.polylines = polylines;
  b.agent_points = torch::randn({agents, kHistorySteps, kAgentFeatures});
  b.agent_valid = torch::ones({agents, kHistorySteps}, torch::kBool);
  b.map_points = torch::randn({polylines, c.map_points_per_polyline, kMapFeatures});
  b.map_valid = torch::ones({polylines, c.map_points_per_polyline}, torch::kBool);
  b.token_pose = torch::randn({tokens, 3}) * 20.0;
  b.token_neighbours = torch::randint(tokens, {tokens, c.encoder_neighbours}, torch::kLong);
  b.target_token = torch::arange(targets, torch::kLong);
  b.target_context_agents = torch::randint(agents, {targets, c.target_agents}, torch::kLong);
  b.target_context_polylines = torch::randint(polylines, {targets, c.target_polylines}, torch::kLong) + agents;
  b.target_speed = torch::rand({targets}) * 10.0;
  b.intention_points = torch::randn({targets, queries, 2}) * 30.0;
  b.target_future = torch::randn({targets, kFutureSteps, kFutureFeatures}) * 10.0;
  b.target_future_valid = torch::ones({targets, kFutureSteps}, torch::kBool);
  b.agent_future = torch::randn({agents, kFutureSteps, kFutureFeatures}) * 10.0;
  b.agent_future_valid = torch::ones({agents, kFutureSteps}, torch::kBool);
  return b;
}

TEST(ModelLoss, DecodingOnlyThePositiveQueryGivesTheFullDecodesLossAndGradients) {
  const MtrConfig config = load_mtr_config(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/tiny.yaml");
  torch::manual_seed(3);
  Net net(config.model);
  const Batch b = random_batch(config.model, 7, 40, 4, 16);
  auto loss_and_grads = [&](const torch::Tensor& positive) {
    net->zero_grad(/*set_to_none=*/true);
    const Output out = net->forward(b, positive);
    const LossTerms t = loss(out, b, config.train);
    t.total.backward();
    std::vector<torch::Tensor> grads;
    for (const torch::Tensor& p : net->parameters()) grads.push_back(p.grad().defined() ? p.grad().clone() : torch::zeros_like(p));
    return std::make_tuple(t.total.item<double>(), grads, out);
  };
  const auto [full_loss, full_grads, full_out] = loss_and_grads({});
  const torch::Tensor positive = positive_queries(b.intention_points, b.target_future, b.target_future_valid);
  const auto [loss_value, grads, out] = loss_and_grads(positive);
  EXPECT_NEAR(loss_value, full_loss, 1e-5 * std::abs(full_loss));
  const torch::Tensor rows = torch::arange(b.target_token.size(0), torch::kLong);
  for (std::size_t l = 0; l < out.trajectories.size(); ++l) {
    ASSERT_EQ(out.trajectories[l].size(1), 1);
    EXPECT_TRUE(torch::allclose(out.trajectories[l].select(1, 0), full_out.trajectories[l].index({rows, positive}), 1e-4, 1e-4)) << l;
  }
  ASSERT_EQ(grads.size(), full_grads.size());
  // Rounding only, against the largest gradient: some are zero but for rounding
  // (a key's bias cannot change a softmax), so no per-parameter ratio.
  double largest_difference = 0.0, largest_gradient = 0.0;
  for (std::size_t i = 0; i < grads.size(); ++i) {
    largest_difference = std::max(largest_difference, (grads[i] - full_grads[i]).abs().max().item<double>());
    largest_gradient = std::max(largest_gradient, full_grads[i].abs().max().item<double>());
  }
  EXPECT_LT(largest_difference, 1e-3 * largest_gradient);
  EXPECT_GT(full_grads.front().abs().sum().item<double>(), 0.0);
  // An output decoded for other positives is refused.
  const Output wrong = net->forward(b, (positive + 1) % b.intention_points.size(1));
  EXPECT_THROW(loss(wrong, b, config.train), std::invalid_argument);
}

// The encoder's stages over two halves of the rows, joined after each stage as
// the two training replicas join them, give encode()'s encoding and dense loss.
TEST(ModelLoss, EncoderStagesOverTwoRowHalvesGiveTheWholeEncoding) {
  const MtrConfig config = load_mtr_config(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/tiny.yaml");
  torch::manual_seed(4);
  Net net(config.model);
  torch::NoGradGuard no_grad;
  const Batch b = random_batch(config.model, 7, 41, 4, 16);
  const Encoding whole = net->encode(b);
  const std::int64_t N = b.agents + b.polylines;
  const std::array<Rows, 2> agents = {Rows{0, 4}, Rows{4, 3}}, polylines = {Rows{0, 21}, Rows{21, 20}}, tokens = {Rows{0, 24}, Rows{24, N - 24}};
  std::array<torch::Tensor, 2> agent_tokens, map_tokens, poses, rows, features, dense;
  for (int r = 0; r < 2; ++r) {
    std::tie(agent_tokens[r], map_tokens[r]) = net->embed_tokens(b, agents[r], polylines[r]);
    poses[r] = net->neighbour_poses(b, tokens[r]);
  }
  torch::Tensor x = torch::cat({agent_tokens[0], agent_tokens[1], map_tokens[0], map_tokens[1]}, 0);
  for (int l = 0; l < config.model.encoder_layers; ++l) {
    for (int r = 0; r < 2; ++r) rows[r] = net->encoder_layer(l, x, b, poses[r], tokens[r]);
    x = torch::cat({rows[0], rows[1]}, 0);
  }
  for (int r = 0; r < 2; ++r) std::tie(features[r], dense[r]) = net->dense_future(x, b, agents[r]);
  EXPECT_TRUE(torch::allclose(x, whole.tokens, 1e-5, 1e-5));
  EXPECT_TRUE(torch::allclose(torch::cat({features[0], features[1]}, 0), whole.agents, 1e-5, 1e-5));
  EXPECT_TRUE(torch::allclose(torch::cat({dense[0], dense[1]}, 0), whole.dense, 1e-5, 1e-5));
  const double summed = (dense_loss(dense[0], b, agents[0]) + dense_loss(dense[1], b, agents[1])).item<double>();
  EXPECT_NEAR(summed, dense_loss(whole.dense, b).item<double>(), 1e-5 * std::abs(summed));
  EXPECT_GT(summed, 0.0);
}

}  // namespace
}  // namespace intentloop::mtr
